# hc-bench: timing benchmarks of the runtime (hc-bench jitter [--vs-cyclictest]) and the
# host readiness report (hc-bench doctor).
# Everything but main() is in hc_bench_lib, which the tests link too.
add_library(hc_bench_lib STATIC cli.cpp cyclictest.cpp doctor.cpp jitter.cpp plot.cpp)
target_include_directories(hc_bench_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hc_bench_lib PUBLIC hc_app_common hc::rt nlohmann_json::nlohmann_json
                                   PRIVATE hc_warnings)

add_executable(hc-bench main.cpp)
target_link_libraries(hc-bench PRIVATE hc_bench_lib hc_warnings)
install(TARGETS hc-bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
