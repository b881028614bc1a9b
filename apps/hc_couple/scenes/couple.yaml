# hc-couple's set-up: the shipped humanoid follows the operator's hand. The
# exoskeleton's hand (the device file's hand_frame) drives the manikin's right
# hand by displacement from where both started; feet and pelvis hold stiffly where
# they start, the left hand softly. The manikin starts with its right elbow bent
# as the operator's (format: apps/hc_couple/SCENE.md).
name: couple
description: "The humanoid's right hand follows the operator's; feet, pelvis and left hand hold"

model:
  file: humanoid.urdf           # the shipped manikin, free-floating pelvis
  scale: 1.0

dynamics:
  gravity: false                # hc-couple --gravity turns the weight on

controller:
  integrator: lie_euler
  joint_limits: true            # dt and the target jump bounds: the loop's

control_points:                 # stiffness N/m, N*m/rad; damping N*s/m, N*m*s/rad
  - name: r_hand
    frame: r_hand
    stiffness: {linear: 600, angular: 10}
    damping: {linear: 30, angular: 1}
  - name: pelvis
    frame: pelvis
    stiffness: {linear: 3000, angular: 300}
    damping: {linear: 300, angular: 30}
  - name: l_foot
    frame: l_foot
    stiffness: {linear: 3000, angular: 300}
    damping: {linear: 300, angular: 30}
  - name: r_foot
    frame: r_foot
    stiffness: {linear: 3000, angular: 300}
    damping: {linear: 300, angular: 30}
  - name: l_hand
    frame: l_hand
    stiffness: {linear: 100, angular: 5}
    damping: {linear: 10, angular: 0.5}

hand: r_hand                    # the control point the operator's hand drives

initial:
  r_elbow: 1.0                  # rad

coupling:
  feedback_gain: 1.0            # the whole hand force back to the operator
  max_operator_speed_m_s: 2.0   # faster is a sensor fault, not a person
  max_operator_rate_rad_s: 20.0

# the passivity controller at the device (SCENE.md, device_port): a tank of 50 mJ
device_port:
  controller: tank
