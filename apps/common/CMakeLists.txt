# hc_app_common: small helpers shared by the hc-* programs (not RT code).
add_library(hc_app_common STATIC src/args.cpp src/can_args.cpp src/file.cpp src/gnuplot.cpp
                                 src/main.cpp src/process.cpp src/text.cpp)
target_include_directories(hc_app_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(hc_app_common PUBLIC cxx_std_20)
target_link_libraries(hc_app_common PUBLIC hc::rt PRIVATE hc_warnings)

# hc_app_yaml: the strict YAML reader every input file goes through (hc/app/yaml.hpp).
find_package(yaml-cpp REQUIRED)
# yaml-cpp 0.7 (Debian 12) exports the target `yaml-cpp`; 0.8 names it yaml-cpp::yaml-cpp.
if(TARGET yaml-cpp::yaml-cpp)
  set(HC_YAML_CPP_TARGET yaml-cpp::yaml-cpp)
else()
  set(HC_YAML_CPP_TARGET yaml-cpp)
endif()
add_library(hc_app_yaml STATIC src/yaml.cpp)
target_link_libraries(hc_app_yaml PUBLIC hc_app_common ${HC_YAML_CPP_TARGET} PRIVATE hc_warnings)

# hc_app_device: the device file (YAML -> hal::DeviceConfig, apps/DEVICES.md) and the
# device it describes, opened (simulated drives or SocketCAN buses: hc/app/device_open.hpp).
add_library(hc_app_device STATIC src/device_file.cpp src/device_open.cpp)
target_link_libraries(hc_app_device PUBLIC hc_app_yaml hc::hal PRIVATE hc_warnings)
# hc_app_scene: what scenes and coupling scenes share (manikin, controller, control
# points, guides; hc/app/scene_schema.hpp) and the coupling scene (hc/app/couple_scene.hpp,
# its targets: section hc/app/targets_section.hpp).
if(TARGET hc::control AND TARGET hc::guides)
  add_library(hc_app_scene STATIC src/scene_schema.cpp src/couple_scene.cpp)
  target_link_libraries(hc_app_scene PUBLIC hc_app_yaml hc::control hc::guides hc::sim
                                     PRIVATE hc_warnings)
  # the coupling scene's `targets:` section: coupling::TargetGate's limits
  target_sources(hc_app_scene PRIVATE src/targets_section.cpp)
  target_link_libraries(hc_app_scene PUBLIC hc::coupling)
endif()

# hc_app_loop: reporting the coupling loop alike in its programs (hc/app/loop_report.hpp:
# its fault log as JSON and text).
if(TARGET hc::coupling)
  add_library(hc_app_loop STATIC src/loop_report.cpp)
  target_link_libraries(hc_app_loop PUBLIC hc_app_common hc::coupling nlohmann_json::nlohmann_json
                                    PRIVATE hc_warnings)
endif()

# the shipped device files (apps/devices/), next to the scenes
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/../devices/
        DESTINATION ${CMAKE_INSTALL_DATADIR}/haptic_coupling/devices FILES_MATCHING PATTERN "*.yaml")
