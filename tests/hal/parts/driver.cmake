hc_add_test(hc_hal_driver_tests SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/exo_driver_test.cpp DEPS hc::hal)
# the fault matrix: each fault class measured on the bus (a sniffer port) from the
# fault, and the cycle's fault branches under the allocation guard
hc_add_test(hc_hal_fault_matrix_tests SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/exo_fault_matrix_test.cpp
            DEPS hc::hal)
