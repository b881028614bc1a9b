# the simulated CiA 402 drives (hc-exo-sim, in-process tests), one file per job:
# dispatch + NMT + process data, the object dictionary, the SDO server, the CiA 402
# side, the heartbeat consumer, the joint plant with its scripted operator
target_sources(hc_hal PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/virtual_drive.cpp
                              ${CMAKE_CURRENT_SOURCE_DIR}/src/virtual_drive_od.cpp
                              ${CMAKE_CURRENT_SOURCE_DIR}/src/virtual_drive_sdo.cpp
                              ${CMAKE_CURRENT_SOURCE_DIR}/src/virtual_drive_cia402.cpp
                              ${CMAKE_CURRENT_SOURCE_DIR}/src/virtual_drive_heartbeat.cpp
                              ${CMAKE_CURRENT_SOURCE_DIR}/src/virtual_drive_plant.cpp
                              ${CMAKE_CURRENT_SOURCE_DIR}/src/drive_bus.cpp)
# the device: its configuration (validated), CanExo over one or more buses, the
# simulated exoskeleton (SimulatedExo) on in-process buses
target_sources(hc_hal PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/device_config.cpp
                              ${CMAKE_CURRENT_SOURCE_DIR}/src/can_exo.cpp
                              ${CMAKE_CURRENT_SOURCE_DIR}/src/simulated_exo.cpp)
