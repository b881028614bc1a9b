# A real 4-drive arm exoskeleton with the shipped kinematics (sim/models/exo4.urdf)
# on SocketCAN: CiA 402 drives in cyclic synchronous torque on classic CAN at
# 1 Mbit/s (format: apps/DEVICES.md). Replace the drive values below by yours: the
# boot reads each drive's encoder resolution (0x608F), gear ratio (0x6091) and
# rated torque (0x6076) and refuses to start on a mismatch, naming node and object.
#
# Why two buses at 900 Hz: one cycle puts per drive an RPDO (4 bytes) and two TPDOs
# (6 bytes each) on the bus, plus one SYNC, the drives' heartbeats and the master's.
# Worst-case bit stuffing, the budget the drivers check before the loop starts
# (hc-busload --drives N --rate-hz R --heartbeat-ms 50 prints the same figures,
# without the master's heartbeat):
#   4 drives on one bus at 1000 Hz: 135.8 % of the bus: does not fit
#   4 drives on one bus at  500 Hz:  68.3 % (+ the master's heartbeat): fits, at half the rate
#   2 drives per bus    at 1000 Hz:  70.8 %: over the 70 % limit
#   2 drives per bus    at  900 Hz:  63.7 % (+ the master's heartbeat): fits
# The 30 % left is for what the budget does not count: SDO traffic, EMCYs, error
# frames and retransmissions. Two adapters (can0, can1) buy 1.8 x the rate of one.
name: exo4-can
urdf: exo4
hand_frame: exo_hand
rate_hz: 900                    # Hz: cycle and SYNC on both buses

buses:
  - {name: shoulder, interface: can0, bitrate: 1000000, max_load: 0.70}
  - {name: arm, interface: can1, bitrate: 1000000, max_load: 0.70}

# Harmonic drives of 100:1 behind 4096-count motor encoders (example values);
# rated torque 0: taken from each drive's 0x6076. Node ids unique across both buses,
# so that a log of either bus reads unambiguously.
joints:
  - joint: exo_shoulder_abduction
    bus: shoulder
    node_id: 1
    gear_ratio: 100               # motor revolutions per joint revolution
    encoder_counts_per_rev: 4096  # increments per motor revolution
    direction: 1                  # +1: the drive counts up as the URDF angle grows
    zero_offset_rad: 0.0          # the URDF angle where the drive reads 0 counts
    rated_torque_nm: 0            # 0: the drive's 0x6076
    torque_limit_nm: 8            # |tau| at the joint
    torque_rate_nm_s: 2000        # |dtau/dt| at the joint
  - joint: exo_shoulder_flexion
    bus: shoulder
    node_id: 2
    gear_ratio: 100
    encoder_counts_per_rev: 4096
    direction: 1
    zero_offset_rad: 0.0
    torque_limit_nm: 8
    torque_rate_nm_s: 2000
  - joint: exo_shoulder_rotation
    bus: arm
    node_id: 3
    gear_ratio: 100
    encoder_counts_per_rev: 4096
    direction: 1
    zero_offset_rad: 0.0
    torque_limit_nm: 5
    torque_rate_nm_s: 2000
  - joint: exo_elbow
    bus: arm
    node_id: 4
    gear_ratio: 100
    encoder_counts_per_rev: 4096
    direction: 1
    zero_offset_rad: 0.0
    torque_limit_nm: 5
    torque_rate_nm_s: 2000

# The CANopen watches: the drives' heartbeat every 50 ms, lost after 200 ms; the
# master's heartbeat (node 127) every 10 ms, and a drive that hears none for 50 ms
# quick-stops by itself (the master crashed, the host froze, a cable came off).
heartbeat_producer_ms: 50
heartbeat_timeout_ms: 200
max_feedback_age_periods: 3
master_node_id: 127
master_heartbeat_ms: 10
consumer_timeout_ms: 50
comm_error_reaction: quick_stop
