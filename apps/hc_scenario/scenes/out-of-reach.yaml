# out-of-reach: the shipped humanoid, pelvis, feet and right hand held, moves its
# left hand's target 2 m to its left in 1 s, far beyond the arm's reach (about
# 0.6 m from the shoulder). The left hand's spring drags the whole body after it:
# the pelvis and the feet are pulled off their (reachable) targets too. The
# infeasibility monitor names the left hand infeasible and the points it pulls
# off displaced by it (hc-scenario reach --scene this file; the verdict fails, as
# it should, naming the left hand).
name: out-of-reach
description: "Left hand's target 2 m to the side (out of reach); pelvis, feet, right hand held"
duration: 4.0

model:
  file: humanoid.urdf
  scale: 1.0
  free_floating: true

dynamics:
  gravity: false

controller:
  integrator: lie_euler
  dt: 0.001                  # s
  joint_limits: true

control_points:
  - name: pelvis
    frame: pelvis
    stiffness: {linear: 2000, angular: 200}   # N/m, N·m/rad
    damping: {linear: 200, angular: 20}       # N·s/m, N·m·s/rad
    target: {hold: true}

  - name: l_foot
    frame: l_foot
    stiffness: {linear: 1000, angular: 50}
    damping: {linear: 100, angular: 5}

  - name: r_foot
    frame: r_foot
    stiffness: {linear: 1000, angular: 50}
    damping: {linear: 100, angular: 5}

  - name: l_hand
    frame: l_hand
    stiffness: {linear: 400, angular: 20}
    damping: {linear: 40, angular: 2}
    target:
      waypoints:
        - {t: 0.5, position: [0.0, 0.0, 0.0]}
        - {t: 1.5, position: [0.0, 2.0, 0.0]}    # 2 m to the left

  - name: r_hand
    frame: r_hand
    stiffness: {linear: 400, angular: 20}
    damping: {linear: 40, angular: 2}
    target: {hold: true}

infeasibility:
  position_tolerance_m: 0.02
  persist_s: 0.3
