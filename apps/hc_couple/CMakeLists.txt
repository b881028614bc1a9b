# hc-couple: the haptic coupling loop (coupling/) on a device file and a scene.
# Its defaults (the shipped simulated exoskeleton and scene) are compiled in.
set(hc_shipped_device ${PROJECT_SOURCE_DIR}/apps/devices/sim-exo4.yaml)
set(hc_shipped_scene ${CMAKE_CURRENT_SOURCE_DIR}/scenes/couple.yaml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${hc_shipped_device}
                                                                ${hc_shipped_scene})
file(READ ${hc_shipped_device} HC_SHIPPED_DEVICE)
file(READ ${hc_shipped_scene} HC_SHIPPED_SCENE)
configure_file(shipped.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/shipped.cpp @ONLY)

add_library(hc_couple_lib STATIC couple.cpp ${CMAKE_CURRENT_BINARY_DIR}/shipped.cpp)
target_include_directories(hc_couple_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hc_couple_lib PUBLIC hc_app_common hc_app_device hc_app_scene hc::coupling
                                           hc::control hc::hal hc::sim hc_app_loop
                                           nlohmann_json::nlohmann_json PRIVATE hc_warnings)
# DDS (--dds, --targets dds|both): only when the bridge is built (Cyclone DDS found);
# hc_coupling_dds brings the HC_HAVE_DDS definition
if(TARGET hc::coupling_dds)
  target_link_libraries(hc_couple_lib PUBLIC hc::coupling_dds)
endif()
add_executable(hc-couple main.cpp)
target_link_libraries(hc-couple PRIVATE hc_couple_lib hc_warnings)
install(TARGETS hc-couple RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
