# coupling/: the haptic coupling loop as library code (the cycle's phases under
# the deadline monitor, the safety gate before the write, run() and its timing),
# the passive virtual guides between the operator's targets and the control
# points, the recording and replay of its inputs, and the gate that checks
# targets from the network before they reach the cycle.
hc_add_module(coupling
  SOURCES src/loop.cpp src/recording.cpp src/target_gate.cpp
  DEPS hc::rt hc::sim hc::control hc::guides hc::hal Threads::Threads)
