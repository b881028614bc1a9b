# table: the paper's Fig. 9. The humanoid's right forearm is forward (elbow bent
# 1.3 rad), the hand 5 cm above a table; the hand's target goes down 15 cm, 10 cm
# below the table's surface, holds, and comes back up. The hand stops on the
# table: its spring pulls (~100 N at the deepest target) and the contact rows of
# the constraint LCP hold it on the surface. Pelvis, feet and head are held.
# The format is documented in apps/hc_scenario/SCENES.md ("environment").
name: table
description: "Right hand's target goes 10 cm below a table's surface; the hand stops on it (Fig. 9)"
duration: 5.0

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
    target: {hold: true}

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

  - name: r_hand
    frame: r_hand
    stiffness: {linear: 1000, angular: 200}   # 0.1 m below the table: 100 N
    damping: {linear: 50, angular: 20}
    target:
      waypoints:
        - {t: 0.5, position: [0.0, 0.0, 0.0]}
        - {t: 2.0, position: [0.0, 0.0, -0.15]}   # 10 cm below the table's surface
        - {t: 3.0, position: [0.0, 0.0, -0.15]}
        - {t: 4.5, position: [0.0, 0.0, 0.0]}

environment:
  skin_margin: 0.005         # m: skin shapes closer than this (+ the object's margin) give rows
  max_rows: 16
  bias_fraction: 1.0
  objects:
    - name: table
      shape: {box: {size: [0.3, 0.3, 0.04]}}   # m, edge lengths
      position: [0.42, -0.19, -0.02]           # m: its top at z = 0, 5 cm under the hand
      rpy: [0.0, 0.0, 0.0]                     # rad
      margin: 0.002                            # m

initial:
  r_elbow: 1.3               # rad: the forearm forward, the hand over the table
