# Tests: one gtest executable per module, plus the support library every test
# links (the allocation guard). Timing is never asserted here: see tests/bench/.

if(HC_GTEST_FROM_SOURCE)
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
  add_subdirectory(/usr/src/googletest ${PROJECT_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
  if(NOT TARGET GTest::gtest_main)
    add_library(GTest::gtest ALIAS gtest)
    add_library(GTest::gtest_main ALIAS gtest_main)
  endif()
else()
  find_package(GTest REQUIRED)
endif()
include(GoogleTest)

find_package(Eigen3 3.3 QUIET NO_MODULE)

# Object library: the malloc/new replacements must be in every test executable.
add_library(hc_test_support OBJECT support/alloc_guard.cpp)
target_include_directories(hc_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(hc_test_support PRIVATE hc_warnings)
if(Eigen3_FOUND)
  target_link_libraries(hc_test_support PUBLIC Eigen3::Eigen)
  target_compile_definitions(hc_test_support PUBLIC EIGEN_RUNTIME_NO_MALLOC HC_HAVE_EIGEN=1)
endif()

# hc_add_test(NAME SOURCES ... DEPS ...)
# Extra compile options for the test programs' own sources only (the libraries and
# programs under test keep the build's): the asan preset sets -O0 there, which
# compiles the heavy test sources about 40 % faster and keeps the code under test
# at -O1.
set(HC_TEST_COMPILE_OPTIONS "" CACHE STRING "extra compile options for the test sources")
function(hc_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_compile_options(${name} PRIVATE ${HC_TEST_COMPILE_OPTIONS})
  target_link_libraries(${name} PRIVATE ${T_DEPS} hc_test_support GTest::gtest_main hc_warnings
                                        Threads::Threads)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 300)
endfunction()

hc_add_test(hc_rt_tests
  SOURCES rt/status_test.cpp rt/fixed_vector_test.cpp rt/spsc_ring_test.cpp
          rt/triple_buffer_test.cpp rt/histogram_test.cpp rt/event_ring_test.cpp
          rt/executor_test.cpp rt/deadline_monitor_test.cpp rt/rt_setup_test.cpp
          rt/event_logger_test.cpp
          support/alloc_guard_test.cpp
  DEPS hc::rt)

if(TARGET hc::sim)
  hc_add_test(hc_sim_tests
    SOURCES sim/lie_test.cpp sim/kinematics_test.cpp sim/dynamics_test.cpp
            sim/integrator_test.cpp sim/urdf_test.cpp sim/tree_factor_test.cpp
    DEPS hc::sim)
endif()

if(TARGET hc::control)
  hc_add_test(hc_control_tests SOURCES control/controller_test.cpp control/passivity_test.cpp
              control/infeasibility_test.cpp control/limits_test.cpp
              control/internal_test.cpp control/faults_test.cpp control/cycle_alloc_test.cpp
              control/contacts_test.cpp control/tree_solve_test.cpp
              DEPS hc::control)
  target_sources(hc_control_tests PRIVATE control/trajectory_test.cpp)
endif()

if(TARGET hc::control AND TARGET hc::hal)
  # issue 13: the device port's observer and passivity controller, on the simulated joint's physics
  hc_add_test(hc_device_port_tests SOURCES control/device_port_test.cpp DEPS hc::control hc::hal)
endif()

if(TARGET hc::coupling)
  hc_add_test(hc_coupling_tests SOURCES coupling/loop_test.cpp coupling/recording_test.cpp
              DEPS hc::coupling)
  # the gate between network targets and the cycle (pure library code, no DDS)
  hc_add_test(hc_coupling_target_gate_tests SOURCES coupling/target_gate_test.cpp
              DEPS hc::coupling)
  # the loop on a coupling scene with an environment: the shipped couple-table.yaml,
  # read from the source tree (the scene reader is hc-couple's, in apps/common)
  if(TARGET hc_app_scene)
    hc_add_test(hc_coupling_contact_tests SOURCES coupling/contact_loop_test.cpp
                DEPS hc::coupling hc_app_scene)
    target_compile_definitions(hc_coupling_contact_tests PRIVATE
      HC_COUPLE_SCENES_DIR="${PROJECT_SOURCE_DIR}/apps/hc_couple/scenes")
  endif()
  # the README's example main, on the shipped simulated device and scene, in real
  # time (serial: it is timed by the deadline monitor like any deployment)
  if(TARGET hc-couple-minimal)
    add_test(NAME example.couple_minimal
             COMMAND hc-couple-minimal ${PROJECT_SOURCE_DIR}/apps/devices/sim-exo4.yaml
                     ${PROJECT_SOURCE_DIR}/apps/hc_couple/scenes/couple.yaml 1)
    set_tests_properties(example.couple_minimal PROPERTIES RUN_SERIAL TRUE TIMEOUT 60
                         PASS_REGULAR_EXPRESSION "^1000 cycles, [0-9]+ overruns; no fault")
  endif()
  # hc-couple over SocketCAN against hc-exo-sim, a separate process (vcan0: the VM)
  if(TARGET hc-couple AND TARGET hc-exo-sim)
    add_test(NAME socketcan.couple_vs_exo_sim
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/coupling/couple_socketcan.sh
                     $<TARGET_FILE_DIR:hc-couple> ${PROJECT_SOURCE_DIR})
    set_tests_properties(socketcan.couple_vs_exo_sim
                         PROPERTIES LABELS socketcan RUN_SERIAL TRUE TIMEOUT 300)
  endif()
endif()

if(HC_WITH_LIBCCD)
  find_package(ccd REQUIRED)
  hc_add_test(hc_support_ccd_tests SOURCES support/alloc_guard_ccd_test.cpp DEPS ccd)
endif()

add_subdirectory(hal)
add_subdirectory(toolchain)

# hal/dds: the Cyclone DDS bridge (loopback-only, isolated per process: dds/dds_test_env.hpp)
if(TARGET hc::dds)
  hc_add_test(hc_dds_tests SOURCES dds/wire_test.cpp dds/bridge_test.cpp dds/threads_test.cpp
              dds/tsan_suppressions.cpp
              DEPS hc::dds hc_dds_types)
  # the coupling loop over the bridge (issue 14): targets in, state out, a plain-C peer
  if(TARGET hc::coupling_dds)
    hc_add_test(hc_dds_couple_tests SOURCES dds/couple_test.cpp
                DEPS hc::coupling_dds hc_dds_types)
  endif()
  # hc-dds against hc-couple: two processes over loopback DDS (a tag and domain per run)
  if(TARGET hc-couple AND TARGET hc-dds)
    add_test(NAME dds.hc_dds_vs_hc_couple
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/dds/hc_dds_cli.sh $<TARGET_FILE:hc-couple>
                     $<TARGET_FILE:hc-dds> ${PROJECT_SOURCE_DIR}/apps/hc_couple/scenes)
    # label realtime: hc-couple runs on the real clock; the sanitizer builds (3-10x
    # slower, beside other tests) miss its hard limit, so toolchain/check.sh leaves it
    # to the release build's run
    set_tests_properties(dds.hc_dds_vs_hc_couple PROPERTIES TIMEOUT 60 PASS_REGULAR_EXPRESSION "PASS"
                         LABELS realtime)
  endif()
endif()

if(HC_BUILD_APPS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/apps/CMakeLists.txt)
  add_subdirectory(apps)
endif()

if(HC_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# find_package(haptic_coupling) from an installed tree, as a user's project would.
if(NOT CMAKE_CROSSCOMPILING AND TARGET hc::sim)
  add_test(NAME install.consumer_project
           COMMAND ${CMAKE_COMMAND} -DHC_BUILD_DIR=${PROJECT_BINARY_DIR}
                   -DHC_CONSUMER_SRC=${CMAKE_CURRENT_SOURCE_DIR}/install/consumer
                   -DHC_WORK_DIR=${PROJECT_BINARY_DIR}/install-test
                   -DHC_GENERATOR=${CMAKE_GENERATOR}
                   "-DHC_CXX_FLAGS=${CMAKE_CXX_FLAGS}"
                   "-DHC_LINKER_FLAGS=${CMAKE_EXE_LINKER_FLAGS}"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/install/run_consumer.cmake)
  set_tests_properties(install.consumer_project PROPERTIES TIMEOUT 300)
endif()

# guides/: the virtual mechanisms
if(TARGET hc::guides)
  hc_add_test(hc_guides_tests SOURCES guides/guides_test.cpp DEPS hc::guides)
endif()

# contact/: the LCP solvers
if(TARGET hc::contact)
  hc_add_test(hc_contact_tests SOURCES contact/lcp_test.cpp DEPS hc::contact)
endif()

# contact/: collision detection (libccd); the differential test against FCL when found
if(TARGET hc::contact AND HC_WITH_LIBCCD)
  hc_add_test(hc_collision_tests SOURCES contact/collision_test.cpp DEPS hc::contact)
  find_package(fcl QUIET)
  if(fcl_FOUND)
    hc_add_test(hc_collision_fcl_tests SOURCES contact/fcl_differential_test.cpp
                DEPS hc::contact fcl)
  else()
    message(STATUS "FCL not found: the collision differential test is not built (apt-get install libfcl-dev)")
  endif()
endif()
