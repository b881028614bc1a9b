# haptic_coupling/msg/LoopTelemetry: the loop's health (see idl/haptic_coupling/msg/LoopTelemetry.idl,
# the same type as the DDS bridge publishes it on rt/<ns>/telemetry).
std_msgs/Header header
uint64 cycles
int64 cycle_p50_ns
int64 cycle_p99_ns
int64 cycle_max_ns
uint64 overruns
float64 energy_manikin_j
float64 energy_device_j
float64 energy_guides_j
uint32 fault_bits
bool safe_state
string safe_reason
uint64 refused_non_finite
uint64 refused_rotation
uint64 refused_workspace
uint64 refused_jump
uint64 refused_rate
uint64 refused_stale
uint64 refused_unknown
uint64 target_timeouts
uint64 state_dropped
