find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(tinyxml2 REQUIRED)
hc_add_module(sim
  SOURCES src/lie.cpp src/model.cpp src/kinematics.cpp src/dynamics.cpp src/integrator.cpp
          src/tree_factor.cpp src/urdf.cpp src/models.cpp
  DEPS hc::rt Eigen3::Eigen)
target_link_libraries(hc_sim PRIVATE tinyxml2::tinyxml2)

# The shipped models (models/*.urdf): found in the source tree, at the install
# location, or in $HC_MODELS_DIR (see include/hc/sim/models.hpp).
set(HC_MODELS_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/haptic_coupling/models)
target_compile_definitions(hc_sim PRIVATE
  "HC_MODELS_DIR_BUILD=\"${CMAKE_CURRENT_SOURCE_DIR}/models\""
  "HC_MODELS_DIR_INSTALL=\"${CMAKE_INSTALL_FULL_DATADIR}/haptic_coupling/models\"")
install(FILES models/humanoid.urdf models/exo4.urdf models/README.md
        DESTINATION ${HC_MODELS_INSTALL_DIR})
