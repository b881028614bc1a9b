# hc-couple --scene apps/hc_couple/scenes/couple-table.yaml: the shipped
# couple.yaml with a table under the manikin's right hand. The humanoid's right
# hand follows the operator's; pressed down, it stops on the table (a contact row
# of the controller's LCP) and the hand spring's stretch is the force the operator
# feels, pointing up. The table's top is 1 cm under the hand's lowest point (its
# skin box) at the start posture (right elbow at 1.0 rad). Format:
# apps/hc_couple/SCENE.md.
name: couple-table
description: "couple.yaml with a table 1 cm under the humanoid's right hand: the operator feels it"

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

environment:                    # what the manikin's skin touches (format: apps/hc_couple/SCENE.md)
  objects:
    - name: table               # a 30 x 20 x 4 cm box (full edge lengths), its top 1 cm under
      shape: {box: {size: [0.30, 0.20, 0.04]}}  # the right hand's lowest point at the start
      position: [0.31, -0.19, -0.0993]  # m, its centre (world: x forward, y left, z up)
      margin: 0.002             # m: contact rows from 2 mm apart
  skin_margin: 0.005            # m, the manikin's skin
  self_collision: false         # only the table here
  max_rows: 16
  bias_fraction: 0.2            # a step removes a fifth of a penetration (below)

coupling:
  feedback_gain: 1.0            # the whole hand force back to the operator
  max_operator_speed_m_s: 2.0   # faster is a sensor fault, not a person
  max_operator_rate_rad_s: 20.0
