# hc-couple --scene apps/hc_couple/scenes/couple-drill.yaml: the shipped
# couple.yaml with a drill in the manikin's right hand, held on an axis guide
# (the paper's Fig. 7): the hand may slide along world x through where it starts
# and roll about that line; off it, the operator holds the guide's spring, which
# pulls his hand back onto the line, while the manikin's hand stays on it. The
# numbers are the hand's at the start posture (right elbow at 1.0 rad; hc-model
# fk sim/models/humanoid.urdf --q '{"r_elbow": 1.0}' --frames r_hand): at
# [0.269271, -0.19, 0.042103] m, its frame's rotation [[0.540302, 0, -0.841471],
# [0, 1, 0], [0.841471, 0, 0.540302]], so the bit (tool_axis, in the hand's frame)
# is world x at the start. Format: apps/hc_couple/SCENE.md.
name: couple-drill
description: "couple.yaml with the right hand on an axis guide along world x: the operator feels the guide"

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

guides:
  - name: drill
    type: axis
    point: r_hand
    origin: [0.269271, -0.19, 0.042103]       # m, world: the hand's start position
    direction: [1.0, 0.0, 0.0]                 # the line: world x
    tool_axis: [0.540302, 0.0, -0.841471]      # the bit in r_hand's frame: world x at the start
    stiffness: {linear: 200, angular: 5}       # N/m, N·m/rad: the operator's hand → the drill
    damping: {linear: 10, angular: 0.3}        # N·s/m, N·m·s/rad
    mechanism_damping: {linear: 20, angular: 0.5}  # N·s/m, N·m·s/rad
    engage_at_s: 0.0                           # s: engaged from the start, the hand on the line
    ramp_s: 0.5                                # s
    tank: {initial_j: 0.5, max_j: 2.0}         # J

# the passivity controller at the device (SCENE.md, device_port): a tank of 50 mJ
device_port:
  controller: tank
