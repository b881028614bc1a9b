# the drives stop by themselves when the master dies (heartbeat consumer, 0x6007),
# measured from the drives' side against the opt-out baseline
hc_add_test(hc_hal_master_loss_tests SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/master_loss_test.cpp
            DEPS hc::hal)
# the simulated CiA 402 drives (VirtualDrive, DriveBus)
hc_add_test(hc_hal_drive_tests SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/virtual_drive_test.cpp
            DEPS hc::hal)
