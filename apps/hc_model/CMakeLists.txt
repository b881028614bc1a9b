# hc-model: inspects a URDF model as hc::sim loads it (hc-model info | fk).
# Everything but main() is in hc_model_lib, which the tests link too.
add_library(hc_model_lib STATIC cli.cpp config.cpp inspect.cpp)
target_include_directories(hc_model_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hc_model_lib PUBLIC hc_app_common hc::sim nlohmann_json::nlohmann_json
                                   PRIVATE hc_warnings)

add_executable(hc-model main.cpp)
target_link_libraries(hc-model PRIVATE hc_model_lib hc_warnings)
install(TARGETS hc-model RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
