# coupling/: the haptic coupling loop as library code (the cycle's phases under
# the deadline monitor, the safety gate before the write) and a simulated
# exoskeleton to run it on.
hc_add_module(coupling
  SOURCES src/loop.cpp src/simulated_exo.cpp src/recording.cpp
  DEPS hc::rt hc::sim hc::control hc::hal Threads::Threads)
