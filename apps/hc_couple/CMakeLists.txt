# hc-couple: the haptic coupling loop on a simulated exoskeleton (rt + hal + sim + control).
add_library(hc_couple_lib STATIC couple.cpp)
target_include_directories(hc_couple_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hc_couple_lib PUBLIC hc_app_common hc::coupling hc::control hc::hal hc::sim
                                           nlohmann_json::nlohmann_json PRIVATE hc_warnings)
add_executable(hc-couple main.cpp)
target_link_libraries(hc-couple PRIVATE hc_couple_lib hc_warnings)
install(TARGETS hc-couple RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
