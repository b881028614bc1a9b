# hc-scenario: runs a scene (apps/hc_scenario/SCENES.md) on the manikin.
# hc_scenario_lib holds everything but main(), which the tests link too.
add_library(hc_scenario_lib STATIC scene.cpp)
target_include_directories(hc_scenario_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hc_scenario_lib PUBLIC hc::control hc::guides hc::sim hc_app_common
                                             hc_app_scene PRIVATE hc_warnings)

target_sources(hc_scenario_lib PRIVATE scenarios.cpp cli.cpp drill_motion.cpp)
target_link_libraries(hc_scenario_lib PUBLIC nlohmann_json::nlohmann_json)
target_sources(hc_scenario_lib PRIVATE zwidth.cpp)  # issue 13: the device joint's Z-width
target_link_libraries(hc_scenario_lib PUBLIC hc::hal)
target_compile_definitions(hc_scenario_lib PRIVATE
  "HC_SCENES_DIR_BUILD=\"${CMAKE_CURRENT_SOURCE_DIR}/scenes\""
  "HC_SCENES_DIR_INSTALL=\"${CMAKE_INSTALL_FULL_DATADIR}/haptic_coupling/scenes\"")

add_executable(hc-scenario main.cpp)
target_link_libraries(hc-scenario PRIVATE hc_scenario_lib hc_warnings)
install(TARGETS hc-scenario RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY scenes/ DESTINATION ${CMAKE_INSTALL_DATADIR}/haptic_coupling/scenes
        FILES_MATCHING PATTERN "*.yaml")
