// TSan in the DDS tests: libddsc is not instrumented, so TSan sees only its calls
// through the interceptors (memcpy, free, recvmsg, sendmsg, ...) and none of its
// internal synchronisation, and reports races between Cyclone's own threads on
// Cyclone's own buffers (the recv thread's receive buffer, the gc thread's frees).
// Those interceptor calls from inside libddsc are suppressed; everything in our
// code (the bridge, the rings, the tests) stays checked.
extern "C" const char* __tsan_default_suppressions();
extern "C" const char* __tsan_default_suppressions() { return "called_from_lib:libddsc.so\n"; }
