# hc-exo (the commissioning tool): its command line and JSON report, and its run on
# the simulated drives of a device file (in-process, no CAN needed);
# and the driver against hc-exo-sim over vcan0 in separate processes (label
# `socketcan`: needs vcan0 and can-utils, fails without them; RUN_SERIAL because
# every socketcan test shares vcan0).
# (only with the programs: cross builds have no nlohmann_json)
if(TARGET hc_exo_lib OR TARGET hc-exo-sim)
  find_package(nlohmann_json 3 REQUIRED)
endif()

if(TARGET hc_exo_lib)
  hc_add_test(hc_exo_tests SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/hc_exo_test.cpp
              DEPS hc_exo_lib hc_app_common hc_app_device nlohmann_json::nlohmann_json)
  # the shipped device files (apps/devices/) the tests run on
  target_compile_definitions(hc_exo_tests PRIVATE HC_EXO_EXE="$<TARGET_FILE:hc-exo>"
                                                  HC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(hc_exo_tests hc-exo)
endif()

# hc-exo-sim's options and summary, no CAN needed
if(TARGET hc_exo_sim_lib)
  hc_add_test(hc_exo_sim_tests SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/hc_exo_sim_test.cpp
              DEPS hc_exo_sim_lib hc_app_common nlohmann_json::nlohmann_json)
endif()

if(TARGET hc-exo-sim)
  add_executable(hc_exo_socketcan_tests ${CMAKE_CURRENT_SOURCE_DIR}/exo_socketcan_test.cpp)
  target_link_libraries(hc_exo_socketcan_tests PRIVATE hc::hal hc_app_common
                        nlohmann_json::nlohmann_json hc_test_support GTest::gtest_main hc_warnings
                        Threads::Threads)
  target_compile_definitions(hc_exo_socketcan_tests PRIVATE
                             HC_EXO_SIM_EXE="$<TARGET_FILE:hc-exo-sim>")
  add_dependencies(hc_exo_socketcan_tests hc-exo-sim)
  if(TARGET hc-exo)
    target_compile_definitions(hc_exo_socketcan_tests PRIVATE HC_EXO_EXE="$<TARGET_FILE:hc-exo>")
    add_dependencies(hc_exo_socketcan_tests hc-exo)
  endif()
  set_target_properties(hc_exo_socketcan_tests PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                                          ${PROJECT_BINARY_DIR}/tests)
  add_test(NAME socketcan.exo COMMAND hc_exo_socketcan_tests)
  set_tests_properties(socketcan.exo PROPERTIES LABELS socketcan RUN_SERIAL TRUE TIMEOUT 300)
endif()
