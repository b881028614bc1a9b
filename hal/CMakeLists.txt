# hal/: CAN transport (SocketCAN, an in-process virtual bus), CANopen / CiA 402,
# the exoskeleton driver, bus-load budget, candump logs. Depends on rt/ only.
hc_add_module(hal
  SOURCES src/can.cpp
  DEPS hc::rt Threads::Threads)
# each part adds its sources with target_sources(hc_hal PRIVATE ...)
foreach(part transport bus_load canopen driver exo)
  include(${CMAKE_CURRENT_SOURCE_DIR}/parts/${part}.cmake OPTIONAL)
endforeach()
# the Cyclone DDS bridge (hc::dds), a separate target: skipped when Cyclone DDS is absent
add_subdirectory(dds)
