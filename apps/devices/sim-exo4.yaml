# The shipped 4-joint arm exoskeleton (sim/models/exo4.urdf) as simulated drives:
# one simulated CiA 402 drive per joint on one in-process CAN bus, each joint moved
# by a scripted operator arm through a spring-damper. This is hc-couple's
# simulated exoskeleton (format: apps/DEVICES.md).
name: sim-exo4
urdf: exo4                      # the shipped model
hand_frame: exo_hand
rate_hz: 1000                   # Hz: cycle and SYNC

buses:
  - name: arm
    interface: virtual          # in-process: no bit rate, no budget to check
    bitrate: 0

# The drives: the simulated drive's defaults (a 4096-count encoder behind a 100:1
# gear, rated torque read from the drive: 1 N*m at the motor), 8 N*m at the joint.
joints:
  - {joint: exo_shoulder_abduction, bus: arm, node_id: 1, gear_ratio: 100,
     encoder_counts_per_rev: 4096, torque_limit_nm: 8, torque_rate_nm_s: 2000}
  - {joint: exo_shoulder_flexion, bus: arm, node_id: 2, gear_ratio: 100,
     encoder_counts_per_rev: 4096, torque_limit_nm: 8, torque_rate_nm_s: 2000}
  - {joint: exo_shoulder_rotation, bus: arm, node_id: 3, gear_ratio: 100,
     encoder_counts_per_rev: 4096, torque_limit_nm: 8, torque_rate_nm_s: 2000}
  - {joint: exo_elbow, bus: arm, node_id: 4, gear_ratio: 100,
     encoder_counts_per_rev: 4096, torque_limit_nm: 8, torque_rate_nm_s: 2000}

# The CANopen watches (the defaults, written out): the drives' heartbeat every
# 50 ms, lost after 200 ms; the master's heartbeat (node 127) every 10 ms, a drive
# that hears none for 50 ms quick-stops by itself.
heartbeat_producer_ms: 50
heartbeat_timeout_ms: 200
max_feedback_age_periods: 3
master_node_id: 127
master_heartbeat_ms: 10
consumer_timeout_ms: 50
comm_error_reaction: quick_stop

# The scripted operator per joint, theta(t) = offset + amplitude * sin(2 pi f t +
# phase) [rad], through 40 N*m/rad and 2 N*m*s/rad, inside exo4's joint limits;
# each joint starts where the operator's arm is at t = 0. Link + reflected rotor
# inertia 0.15 kg*m^2 (0.05 at the elbow), the simulated drive's friction.
simulation:
  - {joint: exo_shoulder_abduction, inertia_kg_m2: 0.15, viscous_nm_s_per_rad: 0.5,
     coulomb_nm: 0.2, operator_stiffness_nm_per_rad: 40, operator_damping_nm_s_per_rad: 2,
     offset_rad: 0.35, amplitude_rad: 0.20, frequency_hz: 0.21, phase_rad: 0.0}
  - {joint: exo_shoulder_flexion, inertia_kg_m2: 0.15, viscous_nm_s_per_rad: 0.5,
     coulomb_nm: 0.2, operator_stiffness_nm_per_rad: 40, operator_damping_nm_s_per_rad: 2,
     offset_rad: 0.50, amplitude_rad: 0.40, frequency_hz: 0.17, phase_rad: 1.0}
  - {joint: exo_shoulder_rotation, inertia_kg_m2: 0.15, viscous_nm_s_per_rad: 0.5,
     coulomb_nm: 0.2, operator_stiffness_nm_per_rad: 40, operator_damping_nm_s_per_rad: 2,
     offset_rad: 0.00, amplitude_rad: 0.30, frequency_hz: 0.29, phase_rad: 2.0}
  - {joint: exo_elbow, inertia_kg_m2: 0.05, viscous_nm_s_per_rad: 0.5,
     coulomb_nm: 0.2, operator_stiffness_nm_per_rad: 40, operator_damping_nm_s_per_rad: 2,
     offset_rad: 1.00, amplitude_rad: 0.45, frequency_hz: 0.23, phase_rad: 0.5}
