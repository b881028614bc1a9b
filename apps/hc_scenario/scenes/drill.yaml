# drill: the paper's Fig. 7. The humanoid holds a drill in its right hand and a
# spotlight in its left, both forearms forward (elbows bent 1.3 rad). The
# operator's right hand drills along the world's x axis through the hand's
# initial position (4 cm in and out every 4 s) with a person's drift, wobble and
# tremor; the left hand keeps the light on the drill's tip, with its own. The
# scenario (hc-scenario drill) generates those hand targets and runs the scene
# twice: without its guides ("free") and with them ("guided"): the drill on an
# axis guide, the spotlight on a point_at guide aimed at the drill's tip.
# Pelvis, feet and head are held. Numbers from the model at this initial pose
# (hc-model fk sim/models/humanoid.urdf --q '{"r_elbow": 1.3, "l_elbow": 1.3}'
# --frames r_hand,l_hand): both hands at x 0.308339 m, z 0.1294 m, y ∓0.19 m,
# their frames' rotation [[0.267499, 0, -0.963558], [0, 1, 0], [0.963558, 0,
# 0.267499]]. The format is documented in apps/hc_scenario/SCENES.md ("guides").
name: drill
description: "Drilling along an axis with a spotlight on the tip, free and guided (Fig. 7)"
duration: 8.0

model:
  file: humanoid.urdf
  scale: 1.0
  free_floating: true

dynamics:
  gravity: false
  revolute: 2.0              # N·m·s/rad
  spherical: 2.0             # N·m·s/rad
  free_linear: 200.0         # N·s/m
  free_angular: 20.0         # N·m·s/rad

controller:
  integrator: lie_euler
  dt: 0.001                  # s
  joint_limits: true
  limit_margin: 0.05         # rad

control_points:
  - name: pelvis
    frame: pelvis
    stiffness: {linear: 5000, angular: 500}   # N/m, N·m/rad
    damping: {linear: 500, angular: 50}       # N·s/m, N·m·s/rad
  - name: l_foot
    frame: l_foot
    stiffness: {linear: 1000, angular: 50}
    damping: {linear: 100, angular: 5}
  - name: r_foot
    frame: r_foot
    stiffness: {linear: 1000, angular: 50}
    damping: {linear: 100, angular: 5}
  - name: head
    frame: head
    stiffness: {linear: 2000, angular: 200}
    damping: {linear: 200, angular: 20}
  - name: r_hand             # the drill (its targets: the scenario's operator)
    frame: r_hand
    stiffness: {linear: 1000, angular: 100}
    damping: {linear: 50, angular: 5}
  - name: l_hand             # the spotlight
    frame: l_hand
    stiffness: {linear: 1000, angular: 100}
    damping: {linear: 50, angular: 5}

guides:
  - name: drill
    type: axis
    point: r_hand
    origin: [0.308339, -0.19, 0.1294]          # m: the hand's initial position
    direction: [1.0, 0.0, 0.0]                 # drill along world x
    tool_axis: [0.267499, 0.0, -0.963558]      # the bit in the hand's frame: world x at t = 0
    stiffness: {linear: 600, angular: 15}      # N/m, N·m/rad: operator's hand → drill
    damping: {linear: 30, angular: 0.8}        # N·s/m, N·m·s/rad
    mechanism_damping: {linear: 20, angular: 0.5}
    engage_at_s: 0.0
    ramp_s: 0.5
  - name: spotlight
    type: point_at
    point: l_hand
    aim_at: r_hand                             # the drill ...
    aim_offset: [0.0267499, 0.0, -0.0963558]   # m: ... 10 cm along its bit: its tip
    tool_axis: [0.0680767, -0.9670745, -0.2452191]  # the beam in the hand's frame: at the tip at t = 0
    stiffness: {linear: 600, angular: 15}
    damping: {linear: 30, angular: 0.8}
    mechanism_damping: {linear: 20, angular: 0.5}
    engage_at_s: 0.0
    ramp_s: 0.5

initial:
  r_elbow: 1.3               # rad
  l_elbow: 1.3               # rad
