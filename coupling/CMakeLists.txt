# coupling/: the haptic coupling loop as library code (the cycle's phases under
# the deadline monitor, the safety gate before the write, run() and its timing),
# the passive virtual guides between the operator's targets and the control
# points, the recording and replay of its inputs, and the gate that checks
# targets from the network before they reach the cycle.
hc_add_module(coupling
  SOURCES src/loop.cpp src/recording.cpp src/target_gate.cpp
  DEPS hc::rt hc::sim hc::control hc::guides hc::hal Threads::Threads)

# The loop over the DDS bridge (hc/coupling/dds_link.hpp): only with Cyclone DDS
# (hal/dds defines hc::dds), so hc::coupling itself never depends on DDS.
if(TARGET hc::dds)
  add_library(hc_coupling_dds src/dds_link.cpp)
  add_library(hc::coupling_dds ALIAS hc_coupling_dds)
  target_link_libraries(hc_coupling_dds PUBLIC hc::coupling hc::dds PRIVATE hc_warnings)
  target_compile_definitions(hc_coupling_dds PUBLIC HC_HAVE_DDS=1)
endif()
