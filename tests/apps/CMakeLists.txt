# Tests of the hc-* programs: unit tests of their libraries, and integration
# tests that run the built programs. Timing is never asserted.
if(NOT TARGET hc-bench)
  return()
endif()
find_package(nlohmann_json 3 REQUIRED)

hc_add_test(hc_bench_tests
  SOURCES hc_bench_test.cpp
  DEPS hc_bench_lib hc_app_common nlohmann_json::nlohmann_json)
target_compile_definitions(hc_bench_tests PRIVATE HC_BENCH_EXE="$<TARGET_FILE:hc-bench>")
add_dependencies(hc_bench_tests hc-bench)
