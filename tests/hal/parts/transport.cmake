# CAN transport tests. hc_hal_transport_tests (virtual bus, candump) run anywhere.
# hc_hal_socketcan_tests need a CAN interface (vcan0, mtu 72) and fail when it is
# missing; they are one ctest test, labelled `socketcan`, RUN_SERIAL because they
# share vcan0 with every other test of that label and count frames on it.
hc_add_test(hc_hal_transport_tests SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/transport_test.cpp
            DEPS hc::hal)
# can-utils, if installed, reads our logs in a test (log2long parses candump lines)
find_program(HC_LOG2LONG log2long)
if(HC_LOG2LONG AND NOT CMAKE_CROSSCOMPILING)
  target_compile_definitions(hc_hal_transport_tests PRIVATE HC_LOG2LONG="${HC_LOG2LONG}")
endif()

# SocketCanTransport::receive() over an adopted unix datagram socket pair: no CAN
# interface needed, runs everywhere (the receive loop's bound, malformed frames)
hc_add_test(hc_hal_socketcan_receive_tests
            SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/socketcan_receive_test.cpp DEPS hc::hal)

add_executable(hc_hal_socketcan_tests ${CMAKE_CURRENT_SOURCE_DIR}/socketcan_test.cpp)
target_link_libraries(hc_hal_socketcan_tests PRIVATE hc::hal hc_test_support GTest::gtest_main
                                                     hc_warnings Threads::Threads)
set_target_properties(hc_hal_socketcan_tests PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                                        ${PROJECT_BINARY_DIR}/tests)
add_test(NAME socketcan.transport COMMAND hc_hal_socketcan_tests)
set_tests_properties(socketcan.transport PROPERTIES LABELS socketcan RUN_SERIAL TRUE TIMEOUT 300)
