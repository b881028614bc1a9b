# hc-exo: the commissioning tool (scan the drives, run them with a small torque
# profile as the hook of the coupling loop) on SocketCAN, or on the simulated drives
# of a device file. Everything but main() is in hc_exo_lib, which the tests link too.
# Its run is a coupling loop (hc::coupling): no hc-exo in builds without it.
if(NOT TARGET hc::coupling)
  message(STATUS "hc-exo: not built (needs hc::coupling: HC_WITH_SIM)")
  return()
endif()
add_library(hc_exo_lib STATIC cli.cpp exo.cpp report.cpp)
target_include_directories(hc_exo_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hc_exo_lib PUBLIC hc::coupling hc::hal hc_app_common hc_app_device hc_app_loop
                                        nlohmann_json::nlohmann_json PRIVATE hc_warnings)

add_executable(hc-exo main.cpp)
target_link_libraries(hc-exo PRIVATE hc_exo_lib hc_warnings)
install(TARGETS hc-exo RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
