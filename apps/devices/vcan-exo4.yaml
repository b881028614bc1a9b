# The shipped 4-joint arm exoskeleton (sim/models/exo4.urdf) on the virtual CAN
# interface vcan0, with hc-exo-sim playing the drives in another process:
#   hc-exo-sim --iface vcan0 --drives 4 --model exo4
# (what the SocketCAN tests run in the VM; format: apps/DEVICES.md).
name: vcan-exo4
urdf: exo4
hand_frame: exo_hand
rate_hz: 1000

buses:
  - name: arm
    interface: vcan0
    bitrate: 0                  # vcan has no bit rate: no budget to check

# hc-exo-sim's drives: node ids 1..4, a 4096-count encoder behind a 100:1 gear
# (they report both in 0x608F / 0x6091; the boot compares them with these), rated
# torque read from the drive (0x6076).
joints:
  - {joint: exo_shoulder_abduction, bus: arm, node_id: 1, gear_ratio: 100,
     encoder_counts_per_rev: 4096, torque_limit_nm: 8}
  - {joint: exo_shoulder_flexion, bus: arm, node_id: 2, gear_ratio: 100,
     encoder_counts_per_rev: 4096, torque_limit_nm: 8}
  - {joint: exo_shoulder_rotation, bus: arm, node_id: 3, gear_ratio: 100,
     encoder_counts_per_rev: 4096, torque_limit_nm: 8}
  - {joint: exo_elbow, bus: arm, node_id: 4, gear_ratio: 100,
     encoder_counts_per_rev: 4096, torque_limit_nm: 8}

# The watches: the defaults, with a heartbeat timeout of 600 ms, as generous as
# the SocketCAN tests' (a VM under load can hold a process back for a while).
heartbeat_producer_ms: 50
heartbeat_timeout_ms: 600
master_heartbeat_ms: 10
consumer_timeout_ms: 600
comm_error_reaction: quick_stop
