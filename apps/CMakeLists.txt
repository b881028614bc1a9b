# The hc-* programs. Each lives in its own directory; apps/common holds what they
# share (argument parsing, child processes, files).
find_package(nlohmann_json 3 REQUIRED)

add_subdirectory(common)
add_subdirectory(hc_bench)
if(TARGET hc::sim)
  add_subdirectory(hc_model)
  if(TARGET hc::control)
    add_subdirectory(hc_scenario)
    add_subdirectory(hc_couple)
  endif()
endif()

# hc-dds: the DDS topics at a terminal (only with Cyclone DDS)
if(TARGET hc::dds)
  add_subdirectory(hc_dds)
endif()

# hal/ programs (hc-busload, hc-exo-sim, hc-exo), each in its own directory
foreach(app hc_busload hc_exo_sim hc_exo)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${app}/CMakeLists.txt)
    add_subdirectory(${app})
  endif()
endforeach()

# the README's example: the coupling loop in one main, on a device file and a scene
if(TARGET hc::coupling AND TARGET hc_app_scene)
  add_executable(hc-couple-minimal examples/couple_minimal.cpp)
  target_link_libraries(hc-couple-minimal PRIVATE hc_app_device hc_app_scene hc::coupling hc_warnings)
endif()
