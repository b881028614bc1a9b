# Google Benchmark: the cost of the rt/ primitives on the cycle path.
find_package(benchmark REQUIRED)
add_executable(hc_rt_bench rt_bench.cpp)
target_link_libraries(hc_rt_bench PRIVATE hc::rt benchmark::benchmark hc_warnings)
set_target_properties(hc_rt_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
# a smoke run in ctest so the benchmarks keep building and running; no timing asserted
add_test(NAME bench.rt_smoke COMMAND hc_rt_bench --benchmark_min_time=0.01)

# the manikin on the default humanoid (sim/models/humanoid.urdf)
if(TARGET hc::sim)
  add_executable(hc_sim_bench sim_bench.cpp)
  target_link_libraries(hc_sim_bench PRIVATE hc::sim benchmark::benchmark hc_warnings)
  set_target_properties(hc_sim_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  add_test(NAME bench.sim_smoke COMMAND hc_sim_bench --benchmark_min_time=0.01)
endif()

# the LCP solvers on contact-like problems of the default humanoid
if(TARGET hc::contact)
  add_executable(hc_contact_bench lcp_bench.cpp)
  target_link_libraries(hc_contact_bench PRIVATE hc::contact benchmark::benchmark hc_warnings)
  set_target_properties(hc_contact_bench PROPERTIES
                        RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  add_test(NAME bench.contact_smoke COMMAND hc_contact_bench --benchmark_min_time=0.01)
endif()

# collision detection on the humanoid's skin + 4 environment objects; the same
# narrow-phase queries through FCL when it is found (the ratio)
if(TARGET hc::contact AND HC_WITH_LIBCCD)
  add_executable(hc_collision_bench collision_bench.cpp)
  target_link_libraries(hc_collision_bench PRIVATE hc::contact benchmark::benchmark hc_warnings)
  find_package(fcl QUIET)
  if(fcl_FOUND)
    target_link_libraries(hc_collision_bench PRIVATE fcl)
    target_compile_definitions(hc_collision_bench PRIVATE HC_HAVE_FCL=1)
  endif()
  set_target_properties(hc_collision_bench PROPERTIES
                        RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  add_test(NAME bench.collision_smoke COMMAND hc_collision_bench --benchmark_min_time=0.01)
endif()

# one controller step on the default humanoid (6 points, gravity, joint limits)
if(TARGET hc::control)
  add_executable(hc_control_bench control_bench.cpp)
  target_link_libraries(hc_control_bench PRIVATE hc::control benchmark::benchmark hc_warnings)
  set_target_properties(hc_control_bench PROPERTIES
                        RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  add_test(NAME bench.control_smoke COMMAND hc_control_bench --benchmark_min_time=0.01)
endif()

# the HAL's per-cycle cost, 4 drives on the in-process virtual bus
add_executable(hc_hal_bench hal_bench.cpp)
target_link_libraries(hc_hal_bench PRIVATE hc::hal benchmark::benchmark hc_warnings)
set_target_properties(hc_hal_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
add_test(NAME bench.hal_smoke COMMAND hc_hal_bench --benchmark_min_time=0.01)

# guides/: one guides::step per guide type and with all five
if(TARGET hc::guides)
  add_executable(hc_guides_bench guides_bench.cpp)
  target_link_libraries(hc_guides_bench PRIVATE hc::guides benchmark::benchmark hc_warnings)
  set_target_properties(hc_guides_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  add_test(NAME bench.guides_smoke COMMAND hc_guides_bench --benchmark_min_time=0.01)
endif()

# hal/dds: the bridge's cycle-side calls, publish -> receive latency on loopback, and
# a synthetic 1 kHz cycle with the bridge publishing vs without (ratio counters)
if(TARGET hc::dds)
  add_executable(hc_dds_bench dds_bench.cpp)
  target_link_libraries(hc_dds_bench PRIVATE hc::dds hc_dds_types benchmark::benchmark hc_warnings)
  target_include_directories(hc_dds_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/dds)
  set_target_properties(hc_dds_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  # smoke: the cycle-side calls only (2000 cycles at 1 kHz, about 2 s)
  add_test(NAME bench.dds_smoke COMMAND hc_dds_bench --benchmark_filter=BM_CycleSideCalls)
endif()

# coupling/: the target gate's check() and poll()
if(TARGET hc::coupling)
  add_executable(hc_target_gate_bench target_gate_bench.cpp)
  target_link_libraries(hc_target_gate_bench PRIVATE hc::coupling benchmark::benchmark hc_warnings)
  set_target_properties(hc_target_gate_bench PROPERTIES
                        RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  add_test(NAME bench.target_gate_smoke COMMAND hc_target_gate_bench --benchmark_min_time=0.01)
endif()

# the real coupling cycle with the DDS bridge publishing and polling vs without (issue 14)
if(TARGET hc::coupling_dds)
  add_executable(hc_dds_couple_bench dds_couple_bench.cpp)
  target_link_libraries(hc_dds_couple_bench PRIVATE hc::coupling_dds benchmark::benchmark
                                                    hc_warnings)
  target_include_directories(hc_dds_couple_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/dds)
  set_target_properties(hc_dds_couple_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                                       ${PROJECT_BINARY_DIR}/bench)
endif()
