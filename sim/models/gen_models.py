#!/usr/bin/env python3
"""Writes humanoid.urdf and exo4.urdf next to this script.

Run by hand after changing a number here (the build never runs Python; the generated
files are committed):

    python3 sim/models/gen_models.py            # rewrites sim/models/*.urdf
    python3 sim/models/gen_models.py --compat D # URDF 1.0 copies in D for older tools:
                                                # capsules -> cylinders of the same
                                                # overall length (viewing only)

Conventions: x forward, y left, z up; neutral pose (q = 0) standing straight, arms
hanging at the sides, palms facing the thighs, thumbs forward. See README.md.
"""

import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))

# ---------------------------------------------------------------------------
# Anthropometry
#
# Segment masses, centre-of-mass positions and radii of gyration: de Leva P.,
# "Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters",
# J. Biomech. 29(9):1223-1230, 1996, Table 4 (males). Per segment:
#   mass fraction of the body mass, CoM from the proximal end as a fraction of the
#   segment length, radii of gyration (sagittal = about the antero-posterior axis x,
#   transverse = about the medio-lateral axis y, longitudinal = about the long axis)
#   as fractions of the segment length.
# Segment lengths: de Leva's means (stature 1.741 m) adjusted to a consistent
# 1.75 m standing chain (ankle 0.07, knee 0.505, hip 0.925, navel 1.07, C7 1.51,
# vertex 1.75 m) and arm lengths that match exo4 (upper arm 0.30, forearm 0.27).
# ---------------------------------------------------------------------------

BODY_MASS = 75.0
DE_LEVA = {
    #               mass    CoM     r_sag  r_trans r_long
    "head":        (0.0694, 0.5002, 0.303, 0.315, 0.261),  # vertex -> C7 (head + neck)
    "upper_trunk": (0.1596, 0.5066, 0.505, 0.320, 0.465),  # C7 -> xiphoid
    "mid_trunk":   (0.1633, 0.4502, 0.482, 0.383, 0.468),  # xiphoid -> navel
    "lower_trunk": (0.1117, 0.6115, 0.615, 0.551, 0.587),  # navel -> hip centres
    "upper_arm":   (0.0271, 0.5772, 0.285, 0.269, 0.158),  # shoulder -> elbow
    "forearm":     (0.0162, 0.4574, 0.276, 0.265, 0.121),  # elbow -> wrist
    "hand":        (0.0061, 0.7900, 0.628, 0.513, 0.401),  # wrist -> 3rd knuckle
    "thigh":       (0.1416, 0.4095, 0.329, 0.329, 0.149),  # hip -> knee
    "shank":       (0.0433, 0.4459, 0.255, 0.249, 0.103),  # knee -> ankle
    "foot":        (0.0137, 0.4415, 0.257, 0.245, 0.124),  # heel -> toe tip
}

L_PELVIS = 0.145     # hip centres -> lumbar joint (navel level)
L_MID_TRUNK = 0.207  # lumbar joint -> xiphoid
L_UP_TRUNK = 0.233   # xiphoid -> C7 (neck joint)
L_HEAD = 0.24        # C7 -> vertex
L_UPPER_ARM = 0.30
L_FOREARM = 0.27
L_HAND = 0.087       # wrist -> 3rd knuckle (de Leva's hand length)
L_THIGH = 0.42
L_SHANK = 0.435
ANKLE_HEIGHT = 0.07
FOOT_LENGTH = 0.26   # heel -> toe tip
HEEL_BEHIND_ANKLE = 0.05
SHOULDER = (0.0, 0.19, 0.37)  # in the torso frame (lumbar joint), +y for the left side
HIP_Y = 0.09
PALM_CENTRE = -0.05           # l_hand / r_hand frame below the wrist
TORSO_LEN = L_MID_TRUNK + L_UP_TRUNK

# Human joint ranges [rad], adult male, rounded from the AAOS normal values
# (American Academy of Orthopaedic Surgeons, "Joint motion: method of measuring and
# recording", 1965).
# Spherical joints get one cone |log R| <= max_angle (the largest one-plane range);
# the three revolute joints each stands for keep per-axis ranges for other tools.
D = math.radians

# Rough peak voluntary joint torques [N m] and speeds [rad/s] of an adult male
# (orders of magnitude for the URDF <limit>; the controller does not rely on them).
SPEED = 10.0


def fmt(v, digits=6):
    if abs(v) < 5e-10:
        v = 0.0
    s = "%.*g" % (digits, v)
    return "0" if s in ("-0", "0") else s


def vec(v):
    return " ".join(fmt(x) for x in v)


# ---- small linear algebra (3x3 as lists of rows) ----

def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def transpose(a):
    return [[a[j][i] for j in range(3)] for i in range(3)]


def rot_to_z(d):
    """A rotation matrix R with R * z = d (d unit)."""
    x, y, z = d
    if z > 1 - 1e-12:
        return [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    if z < -1 + 1e-12:
        return [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
    # axis k = z x d / |z x d|, angle acos(z . d)
    kx, ky = -y, x
    s = math.hypot(kx, ky)
    kx, ky = kx / s, ky / s
    c = z
    sn = s
    K = [[0, 0, ky], [0, 0, -kx], [-ky, kx, 0]]
    K2 = matmul(K, K)
    return [[(1 if i == j else 0) + sn * K[i][j] + (1 - c) * K2[i][j] for j in range(3)]
            for i in range(3)]


def rpy_of(R):
    """Fixed-axis roll, pitch, yaw with R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.asin(max(-1.0, min(1.0, -R[2][0])))
    roll = math.atan2(R[2][1], R[2][2])
    yaw = math.atan2(R[1][0], R[0][0])
    return (roll, pitch, yaw)


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def add(a, b):
    return tuple(x + y for x, y in zip(a, b))


def scale(a, s):
    return tuple(x * s for x in a)


def norm(a):
    return math.sqrt(sum(x * x for x in a))


# ---- URDF writer ----

class Urdf:
    def __init__(self, name, header):
        self.lines = ['<?xml version="1.0"?>']
        self.lines += ["<!--"] + ["  " + h if h else "" for h in header] + ["-->"]
        self.lines.append('<robot name="%s" version="1.1">' % name)
        self.compat = False

    def comment(self, text):
        self.lines.append("")
        self.lines.append("  <!-- %s -->" % text)

    def raw(self, text):
        self.lines.append(text)

    def link(self, name, inertial=None, collisions=()):
        """inertial: (mass, com, (ixx, iyy, izz) or 3x3); collisions: list of dicts."""
        if inertial is None and not collisions:
            self.lines.append('  <link name="%s"/>' % name)
            return
        self.lines.append('  <link name="%s">' % name)
        if inertial is not None:
            m, com, I = inertial
            if not isinstance(I[0], (list, tuple)):
                I = [[I[0], 0, 0], [0, I[1], 0], [0, 0, I[2]]]
            self.lines += [
                "    <inertial>",
                '      <origin xyz="%s"/>' % vec(com),
                '      <mass value="%s"/>' % fmt(m),
                '      <inertia ixx="%s" ixy="%s" ixz="%s" iyy="%s" iyz="%s" izz="%s"/>'
                % tuple(fmt(x) for x in (I[0][0], I[0][1], I[0][2], I[1][1], I[1][2], I[2][2])),
                "    </inertial>",
            ]
        for c in collisions:
            self.lines.append('    <collision name="%s">' % c["name"])
            origin = '      <origin xyz="%s"' % vec(c["xyz"])
            if any(abs(a) > 1e-12 for a in c.get("rpy", (0, 0, 0))):
                origin += ' rpy="%s"' % " ".join(fmt(a, 10) for a in c["rpy"])
            self.lines.append(origin + "/>")
            kind = c["type"]
            if kind == "capsule" and self.compat:
                geo = '<cylinder radius="%s" length="%s"/>' % (
                    fmt(c["radius"]), fmt(c["length"] + 2 * c["radius"]))
            elif kind == "capsule":
                geo = '<capsule radius="%s" length="%s"/>' % (fmt(c["radius"]), fmt(c["length"]))
            elif kind == "sphere":
                geo = '<sphere radius="%s"/>' % fmt(c["radius"])
            else:
                geo = '<box size="%s"/>' % vec(c["size"])
            self.lines.append("      <geometry>%s</geometry>" % geo)
            self.lines.append("    </collision>")
        self.lines.append("  </link>")

    def joint(self, name, jtype, parent, child, xyz=(0, 0, 0), axis=None, limit=None):
        self.lines.append('  <joint name="%s" type="%s">' % (name, jtype))
        self.lines.append('    <parent link="%s"/>' % parent)
        self.lines.append('    <child link="%s"/>' % child)
        self.lines.append('    <origin xyz="%s" rpy="0 0 0"/>' % vec(xyz))
        if axis is not None:
            self.lines.append('    <axis xyz="%s"/>' % vec(axis))
        if limit is not None:
            lo, hi, vel, eff = limit
            self.lines.append('    <limit lower="%s" upper="%s" velocity="%s" effort="%s"/>'
                              % (fmt(lo), fmt(hi), fmt(vel), fmt(eff)))
        self.lines.append("  </joint>")

    def spherical(self, name, parent, child, xyz, axes, max_angle):
        """Three revolute joints (other tools) + <hc_spherical> (this library).
        axes: [(suffix, axis, lo, hi, effort)] in chain order."""
        links = [parent, name + "_link1", name + "_link2", child]
        names = [name + "_" + a[0] for a in axes]
        self.lines.append('  <hc_spherical name="%s" joints="%s" max_angle="%s"/>'
                          % (name, " ".join(names), fmt(max_angle)))
        for k, (suffix, axis, lo, hi, eff) in enumerate(axes):
            if k < 2:
                self.link(links[k + 1])
            self.joint(names[k], "revolute", links[k], links[k + 1],
                       xyz if k == 0 else (0, 0, 0), axis, (lo, hi, SPEED, eff))

    def text(self):
        return "\n".join(self.lines + ["</robot>", ""])


def capsule(name, p0, p1, radius):
    """A capsule whose cap centres are p0 and p1."""
    d = sub(p1, p0)
    n = norm(d)
    if d[2] < 0 or (d[2] == 0 and (d[1] < 0 or (d[1] == 0 and d[0] < 0))):
        d = scale(d, -1.0)  # a capsule is symmetric: keep the rotation small
    R = rot_to_z(scale(d, 1.0 / n))
    return {"name": name, "type": "capsule", "xyz": scale(add(p0, p1), 0.5), "rpy": rpy_of(R),
            "radius": radius, "length": n}


def capsule_along(name, centre, axis, total_length, radius):
    """A capsule of overall length total_length (caps included) along x, y or z."""
    half = 0.5 * (total_length - 2 * radius)
    a = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}[axis]
    return capsule(name, sub(centre, scale(a, half)), add(centre, scale(a, half)), radius)


def segment(key, length, com, swap_xy=False):
    """(mass, com, principal inertia) from de Leva's table for a segment of `length`."""
    frac, _, r_sag, r_trans, r_long = DE_LEVA[key]
    m = frac * BODY_MASS
    rx, ry = (r_trans, r_sag) if swap_xy else (r_sag, r_trans)
    return (m, com, (m * (rx * length) ** 2, m * (ry * length) ** 2, m * (r_long * length) ** 2))


def com_along(key, length, origin_z, downward=True):
    """CoM z of a segment whose proximal end is at origin_z, running down (or up)."""
    f = DE_LEVA[key][1]
    return origin_z - f * length if downward else origin_z + f * length


# ---------------------------------------------------------------------------
# humanoid.urdf
# ---------------------------------------------------------------------------

def humanoid(compat=False):
    u = Urdf("humanoid", [
        "humanoid.urdf - GENERATED by gen_models.py; edit that script, not this file.",
        "",
        "The default manikin: adult male, 1.75 m, 75 kg. x forward, y left, z up; q = 0 is",
        "standing straight, arms hanging, palms facing the thighs, thumbs forward. With the",
        "free-floating root (UrdfOptions::free_floating_root) the pelvis frame (midpoint of",
        "the hip joint centres, 0.925 m above the soles) is at the world origin at q = 0.",
        "",
        "Segment masses, centres of mass and radii of gyration: de Leva 1996, J. Biomech.",
        "29(9):1223-1230, Table 4 (males); torso = de Leva's middle + upper trunk. Joint",
        "ranges: AAOS normal values (radians). Spherical joints are <hc_spherical> groups",
        "of three revolute joints (see README.md); capsules need a URDF 1.1 reader.",
        "",
        "Frames for control points: pelvis, torso, head, l_hand, r_hand (palm centre),",
        "l_foot, r_foot (centre of the sole).",
    ])
    u.compat = compat

    # ---- pelvis (root) ----
    u.comment("pelvis: de Leva's lower trunk, navel to hip joint centres; the root link")
    pel = segment("lower_trunk", L_PELVIS, (0, 0, com_along("lower_trunk", L_PELVIS, L_PELVIS)))
    u.link("pelvis", pel, [capsule_along("pelvis", (0, 0, 0.05), "y", 0.30, 0.10)])

    # ---- torso: middle + upper trunk, combined about their common CoM ----
    u.comment("torso: de Leva's middle + upper trunk, lumbar joint (navel level) to C7")
    m1, c1, i1 = segment("mid_trunk", L_MID_TRUNK, (0, 0, com_along("mid_trunk", L_MID_TRUNK,
                                                                    L_MID_TRUNK)))
    m2, c2, i2 = segment("upper_trunk", L_UP_TRUNK, (0, 0, com_along("upper_trunk", L_UP_TRUNK,
                                                                     TORSO_LEN)))
    m = m1 + m2
    zc = (m1 * c1[2] + m2 * c2[2]) / m
    d1, d2 = c1[2] - zc, c2[2] - zc
    it = (i1[0] + i2[0] + m1 * d1 * d1 + m2 * d2 * d2,
          i1[1] + i2[1] + m1 * d1 * d1 + m2 * d2 * d2,
          i1[2] + i2[2])
    u.spherical("lumbar", "pelvis", "torso", (0, 0, L_PELVIS), [
        ("flexion", (0, 1, 0), -D(25), D(80), 200.0),   # + = bend forward
        ("lateral", (-1, 0, 0), -D(35), D(35), 150.0),  # + = bend to the left
        ("rotation", (0, 0, 1), -D(45), D(45), 80.0),   # + = turn to the left
    ], D(80))
    u.link("torso", (m, (0, 0, zc), it), [
        capsule_along("torso_abdomen", (0, 0, 0.13), "z", 0.30, 0.12),
        capsule_along("torso_chest", (0, 0, 0.33), "y", 0.31, 0.115),
    ])

    # ---- head ----
    u.comment("head: de Leva's head + neck, C7 to vertex")
    u.spherical("neck", "torso", "head", (0, 0, TORSO_LEN), [
        ("flexion", (0, 1, 0), -D(60), D(50), 50.0),    # + = nod forward
        ("lateral", (-1, 0, 0), -D(45), D(45), 40.0),   # + = tilt to the left
        ("rotation", (0, 0, 1), -D(80), D(80), 20.0),   # + = turn to the left
    ], D(80))
    u.link("head", segment("head", L_HEAD, (0, 0, com_along("head", L_HEAD, L_HEAD))),
           [{"name": "head", "type": "sphere", "xyz": (0.01, 0, 0.13), "radius": 0.10}])

    # ---- arms ----
    for side, sy in (("l", 1), ("r", -1)):
        s = side + "_"
        u.comment("%s arm" % ("left" if sy > 0 else "right"))
        u.spherical(s + "shoulder", "torso", s + "upper_arm",
                    (SHOULDER[0], sy * SHOULDER[1], SHOULDER[2]), [
                        ("flexion", (0, -1, 0), -D(60), D(180), 80.0),     # + = arm forward
                        ("abduction", (sy, 0, 0), -D(30), D(180), 80.0),   # + = arm sideways up
                        ("rotation", (0, 0, -sy), -D(90), D(70), 40.0),    # + = internal
                    ], D(170))
        u.link(s + "upper_arm",
               segment("upper_arm", L_UPPER_ARM, (0, 0, com_along("upper_arm", L_UPPER_ARM, 0))),
               [capsule_along(s + "upper_arm", (0, 0, -L_UPPER_ARM / 2), "z", L_UPPER_ARM, 0.045)])
        u.joint(s + "elbow", "revolute", s + "upper_arm", s + "forearm", (0, 0, -L_UPPER_ARM),
                (0, -1, 0), (0.0, D(150), SPEED, 70.0))   # + = flexion
        u.link(s + "forearm",
               segment("forearm", L_FOREARM, (0, 0, com_along("forearm", L_FOREARM, 0)), True),
               [capsule_along(s + "forearm", (0, 0, -L_FOREARM / 2), "z", L_FOREARM, 0.035)])
        # wrist: flexion (palm side, toward the thigh), then radial (+) / ulnar deviation
        u.joint(s + "wrist_flexion", "revolute", s + "forearm", s + "carpus", (0, 0, -L_FOREARM),
                (-sy, 0, 0), (-D(70), D(80), SPEED, 15.0))
        u.link(s + "carpus")
        u.joint(s + "wrist_deviation", "revolute", s + "carpus", s + "hand_segment", (0, 0, 0),
                (0, -1, 0), (-D(30), D(20), SPEED, 15.0))
        u.link(s + "hand_segment",
               segment("hand", L_HAND, (0, 0, com_along("hand", L_HAND, 0)), True),
               [{"name": s + "hand", "type": "box", "xyz": (0, 0, -0.10),
                 "size": (0.085, 0.03, 0.18)}])
        u.joint(s + "hand_joint", "fixed", s + "hand_segment", s + "hand", (0, 0, PALM_CENTRE))
        u.link(s + "hand")

    # ---- legs ----
    for side, sy in (("l", 1), ("r", -1)):
        s = side + "_"
        u.comment("%s leg" % ("left" if sy > 0 else "right"))
        u.spherical(s + "hip", "pelvis", s + "thigh", (0, sy * HIP_Y, 0), [
            ("flexion", (0, -1, 0), -D(30), D(120), 200.0),  # + = thigh forward
            ("abduction", (sy, 0, 0), -D(30), D(45), 150.0),  # + = thigh sideways out
            ("rotation", (0, 0, -sy), -D(45), D(45), 60.0),   # + = internal
        ], D(120))
        u.link(s + "thigh",
               segment("thigh", L_THIGH, (0, 0, com_along("thigh", L_THIGH, 0))),
               [capsule_along(s + "thigh", (0, 0, -L_THIGH / 2), "z", L_THIGH, 0.075)])
        u.joint(s + "knee", "revolute", s + "thigh", s + "shank", (0, 0, -L_THIGH), (0, 1, 0),
                (0.0, 2.4, SPEED, 200.0))  # + = flexion
        u.link(s + "shank",
               segment("shank", L_SHANK, (0, 0, com_along("shank", L_SHANK, 0))),
               [capsule_along(s + "shank", (0, 0, -L_SHANK / 2), "z", L_SHANK, 0.05)])
        # ankle: dorsiflexion (+) / plantarflexion, then inversion (+) / eversion
        u.joint(s + "ankle_flexion", "revolute", s + "shank", s + "talus", (0, 0, -L_SHANK),
                (0, -1, 0), (-D(50), D(20), SPEED, 150.0))
        u.link(s + "talus")
        u.joint(s + "ankle_inversion", "revolute", s + "talus", s + "foot_segment", (0, 0, 0),
                (-sy, 0, 0), (-D(15), D(35), SPEED, 50.0))
        foot_x = -HEEL_BEHIND_ANKLE + FOOT_LENGTH / 2
        frac, fcom, r_sag, r_trans, r_long = DE_LEVA["foot"]
        mf = frac * BODY_MASS
        u.link(s + "foot_segment",
               (mf, (-HEEL_BEHIND_ANKLE + fcom * FOOT_LENGTH, 0, -0.035),
                (mf * (r_long * FOOT_LENGTH) ** 2, mf * (r_sag * FOOT_LENGTH) ** 2,
                 mf * (r_trans * FOOT_LENGTH) ** 2)),
               [{"name": s + "foot", "type": "box", "xyz": (foot_x, 0, -0.04),
                 "size": (FOOT_LENGTH, 0.10, 0.06)}])
        u.joint(s + "foot_joint", "fixed", s + "foot_segment", s + "foot",
                (foot_x, 0, -ANKLE_HEIGHT))
        u.link(s + "foot")
    return u.text()


# ---------------------------------------------------------------------------
# exo4.urdf
# ---------------------------------------------------------------------------

def rod_inertia(mass, pieces):
    """CoM and inertia of thin rods (p0, p1, radius), mass shared by length."""
    lengths = [norm(sub(p1, p0)) for p0, p1, _ in pieces]
    total = sum(lengths)
    com = (0.0, 0.0, 0.0)
    for (p0, p1, _), l in zip(pieces, lengths):
        com = add(com, scale(add(p0, p1), 0.5 * l / total))
    I = [[0.0] * 3 for _ in range(3)]
    for (p0, p1, r), l in zip(pieces, lengths):
        m = mass * l / total
        d = scale(sub(p1, p0), 1.0 / l)
        c = sub(scale(add(p0, p1), 0.5), com)
        a = m * r * r / 2                   # about the rod axis
        b = m * (3 * r * r + l * l) / 12    # about a perpendicular axis
        for i in range(3):
            for j in range(3):
                eye = 1.0 if i == j else 0.0
                I[i][j] += a * d[i] * d[j] + b * (eye - d[i] * d[j])
                I[i][j] += m * (sum(x * x for x in c) * eye - c[i] * c[j])
    return com, I


def exo4(compat=False):
    u = Urdf("exo4", [
        "exo4.urdf - GENERATED by gen_models.py; edit that script, not this file.",
        "",
        "A 4-DOF right-arm exoskeleton, the haptic device. Its world frame is the mount:",
        "origin at the user's right shoulder (glenohumeral joint centre), x forward,",
        "y left, z up. Three separate revolute shoulder joints whose axes intersect at",
        "the shoulder centre (abduction, flexion, humeral rotation), one revolute elbow;",
        "link lengths of a human arm (upper arm 0.30 m, forearm 0.27 m); q = 0 is the arm",
        "hanging down. exo_hand is the handle, at the user's palm centre (0.05 m past",
        "the wrist). Masses: a light aluminium/carbon exoskeleton, 1-2 kg per link.",
        "Capsules need a URDF 1.1 reader.",
    ])
    u.compat = compat

    def link(name, mass, pieces, names):
        com, I = rod_inertia(mass, pieces)
        u.link(name, (mass, com, I),
               [capsule(n, p0, p1, r) for n, (p0, p1, r) in zip(names, pieces)])

    abd = (-0.16, 0.0, 0.0)  # abduction joint, behind the shoulder, axis along x
    flex = (0.0, -0.14, 0.0)  # flexion joint, lateral of the shoulder, axis along y
    rot = (0.0, 0.0, -0.12)  # humeral rotation joint, on the upper arm's axis
    elbow = (0.0, 0.0, -L_UPPER_ARM)

    u.comment("base: the back-mounted frame (fixed to the world by root_joint)")
    link("exo_base", 4.0, [((-0.16, 0, -0.35), (-0.16, 0, 0.05), 0.04)], ["exo_base_column"])

    u.comment("shoulder abduction: + = arm sideways up (to -y)")
    u.joint("exo_shoulder_abduction", "revolute", "exo_base", "exo_abduction_link", abd,
            (-1, 0, 0), (D(-10), D(95), 3.0, 40.0))
    rel = sub(flex, abd)
    link("exo_abduction_link", 1.8,
         [((0, 0, 0), (0, rel[1], 0), 0.03), ((0, rel[1], 0), rel, 0.03)],
         ["exo_abduction_arc", "exo_abduction_arm"])

    u.comment("shoulder flexion: + = arm forward")
    u.joint("exo_shoulder_flexion", "revolute", "exo_abduction_link", "exo_flexion_link", rel,
            (0, -1, 0), (D(-35), D(115), 3.0, 40.0))
    rel2 = sub(rot, flex)
    link("exo_flexion_link", 1.5,
         [((0, 0, 0), (0, 0, rel2[2]), 0.03), ((0, 0, rel2[2]), (0, 0.07, rel2[2]), 0.025)],
         ["exo_flexion_bar", "exo_rotation_bearing"])

    u.comment("humeral rotation: + = internal (forearm toward the belly)")
    u.joint("exo_shoulder_rotation", "revolute", "exo_flexion_link", "exo_upper_arm", rel2,
            (0, 0, 1), (D(-50), D(50), 3.0, 15.0))
    rel3 = sub(elbow, rot)
    link("exo_upper_arm", 1.6,
         [((0, -0.07, 0), (0, -0.07, rel3[2]), 0.03)], ["exo_upper_arm_bar"])

    u.comment("elbow: + = flexion")
    u.joint("exo_elbow", "revolute", "exo_upper_arm", "exo_forearm", rel3, (0, -1, 0),
            (0.0, D(135), 3.0, 25.0))
    grip = -(L_FOREARM - PALM_CENTRE)
    link("exo_forearm", 1.0,
         [((0, -0.06, 0), (0, -0.06, -0.24), 0.025),
          ((0, -0.06, -0.24), (0.06, 0, grip), 0.015),
          ((-0.05, 0, grip), (0.06, 0, grip), 0.016)],
         ["exo_forearm_bar", "exo_handle_bracket", "exo_handle"])
    u.joint("exo_hand_joint", "fixed", "exo_forearm", "exo_hand", (0, 0, grip))
    u.link("exo_hand")
    return u.text()


def main(argv):
    out, compat = HERE, False
    if len(argv) == 3 and argv[1] == "--compat":
        out, compat = argv[2], True
        os.makedirs(out, exist_ok=True)
    elif len(argv) != 1:
        print(__doc__)
        return 2
    for name, text in (("humanoid.urdf", humanoid(compat)), ("exo4.urdf", exo4(compat))):
        if compat:
            text = text.replace(' version="1.1"', "")
        with open(os.path.join(out, name), "w") as f:
            f.write(text)
        print("wrote", os.path.join(out, name))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
