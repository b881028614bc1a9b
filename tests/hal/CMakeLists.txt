# hal/ tests. Tests labelled `socketcan` need a CAN interface (vcan0): they run
# natively where one exists, else inside the VM of toolchain/vcan-vm.sh; they
# fail, never skip, when CAN is missing.
foreach(part transport bus_load canopen driver exo device hc_exo vm)
  include(${CMAKE_CURRENT_SOURCE_DIR}/parts/${part}.cmake OPTIONAL)
endforeach()
