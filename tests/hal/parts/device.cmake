# The device of issue 10: DeviceConfig validation, the scaling (direction, zero
# offset, ratios), the drive's mechanics checked at boot, CanExo on two in-process
# buses (through hal::SimulatedExo), judged on each bus's frames.
hc_add_test(hc_hal_device_tests
            SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/device_config_test.cpp
                    ${CMAKE_CURRENT_SOURCE_DIR}/scaling_test.cpp
                    ${CMAKE_CURRENT_SOURCE_DIR}/drive_scaling_test.cpp
                    ${CMAKE_CURRENT_SOURCE_DIR}/can_exo_test.cpp
            DEPS hc::hal)
# hal::SimulatedExo: the scripted operator, the clocks, the unbooted start, refusals
target_sources(hc_hal_device_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/simulated_exo_test.cpp)
