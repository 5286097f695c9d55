#!/usr/bin/env python3
"""Writes `baltazar.urdf`, the simulated Baltazar humanoid torso (§5.4.1), from the
description below.

Run `python models/baltazar/make_baltazar.py` after editing a number here; the test
suite checks that the committed URDF is what this script writes. Standard library only.

The robot (14 actuated revolute joints, in this order everywhere in the project):

    head (4): neck_pan, neck_tilt, left_eye_vergence, right_eye_vergence
    arm  (6): shoulder_pitch, shoulder_roll, shoulder_yaw, elbow, wrist_roll, wrist_pitch
    hand (4): thumb_proximal, thumb_distal, fingers_proximal, fingers_distal

Frames and signs. The torso link's origin is on the floor under the robot: x points
to the table, y to the robot's left, z up. At q = 0 the (right) arm hangs down, the
head looks straight ahead and the fingers are straight. Positive angles:
    neck_pan      turns the head to the left        neck_tilt      looks down
    *_vergence    turns that eye towards the nose   shoulder_pitch raises the arm forward
    shoulder_roll abducts (arm out to the right)    shoulder_yaw   rotates the arm inwards
    elbow         flexes                           wrist_roll     pronates (about forearm)
    wrist_pitch   flexes the hand forward           thumb/fingers  close (flex) the hand

The hand is a thumb opposing a two-finger block, each with two phalanges, on either
side of the distal face of the palm: it closes like a pinch around objects below the
palm. The pads are the collision geometries named `*_pad` on the palm's distal face and
the phalanges' inner faces, compliant-hydroelastic so that grasps are stable (TACTILE_PADS).
The whole hand is tactile (TACTILE_SKIN: the palm and the phalanges with their pads): a tap
strikes with the outer edge of the fingers, and is felt.
Each eye carries a camera frame `<eye>_camera` in Drake's camera convention (+z along
the line of sight, +x right, +y down in the image), 1 mm in front of the eyeball.
"""

from __future__ import annotations

import colorsys
import math
from pathlib import Path

HEAD_JOINTS = ("neck_pan", "neck_tilt", "left_eye_vergence", "right_eye_vergence")
ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll",
              "wrist_pitch")
HAND_JOINTS = ("thumb_proximal", "thumb_distal", "fingers_proximal", "fingers_distal")
TACTILE_PADS = ("palm_pad", "thumb_proximal_pad", "thumb_distal_pad",
                "fingers_proximal_pad", "fingers_distal_pad")
# Every collision geometry of the hand's links: the palm, each phalanx (the finger block's
# two fingers are `_0` and `_1`) and the pads.
TACTILE_SKIN = ("palm", "thumb_proximal_0", "thumb_distal_0", "fingers_proximal_0",
                "fingers_proximal_1", "fingers_distal_0", "fingers_distal_1") + TACTILE_PADS

# Colours: greys and black, so that nothing on the robot has the hue of an object
# (yellow, greens, blue) nor the white of the table; but the palm is violet, HSV hue
# HAND_HUE_DEG (between the objects' blue and the demonstrator's magenta glove), so that
# Baltazar's eyes see its hand as they see the demonstrator's gloved one.
DARK = (0.18, 0.18, 0.19, 1.0)
GREY = (0.38, 0.38, 0.40, 1.0)
BLACK = (0.05, 0.05, 0.05, 1.0)
HAND_HUE_DEG = 285.0
VIOLET = (*colorsys.hsv_to_rgb(HAND_HUE_DEG / 360.0, 0.85, 0.9), 1.0)

# Dimensions (m).
SHOULDER_XYZ = (0.0, -0.20, 1.10)
NECK_XYZ = (0.0, 0.0, 1.16)
UPPER_ARM = 0.30   # shoulder to elbow
FOREARM = 0.27     # elbow to wrist
EYE_BASELINE = 0.07
EYE_RADIUS = 0.018
PALM = (0.030, 0.075, 0.070)           # thickness (x), width (y), length (z)
PALM_TOP = 0.010                       # gap between the wrist axis and the palm
JAW_X = 0.018                          # x of the thumb (-) and finger (+) hinges
THUMB = (0.035, 0.028)                 # proximal, distal phalanx lengths
FINGERS = (0.040, 0.030)
PHALANX = (0.014, 0.022)               # thickness (x), width (y) of one phalanx
FINGER_GAP = 0.010                     # between the two fingers of the finger block
PAD_THICKNESS = 0.003

# Hydroelastic / friction properties of the tactile pads (soft rubber).
PAD_MODULUS = 2.0e5
PAD_MU = 1.0
LINK_MU = 0.5


# ---------------------------------------------------------------- inertia helpers
def box_inertia(m, a, b, c):
    return (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)


def cylinder_inertia(m, r, h):  # axis along z
    t = m * (3 * r * r + h * h) / 12
    return (t, t, m * r * r / 2)


def sphere_inertia(m, r):
    t = 2 * m * r * r / 5
    return (t, t, t)


def capsule_inertia(m, r, h):
    """Solid capsule along z: cylinder of length h plus two hemispherical caps."""
    v_cyl = math.pi * r * r * h
    v_caps = 4.0 / 3.0 * math.pi * r ** 3
    m_cyl = m * v_cyl / (v_cyl + v_caps)
    m_caps = m - m_cyl
    izz = m_cyl * r * r / 2 + 2 * m_caps * r * r / 5
    ixx = (m_cyl * (3 * r * r + h * h) / 12
           + m_caps * (2 * r * r / 5 + h * h / 4 + 3 * h * r / 8))
    return (ixx, ixx, izz)


# ---------------------------------------------------------------- XML helpers
def _v(values):
    return " ".join(f"{x:.6g}" for x in values)


def _geometry(shape, dims):
    if shape == "box":
        return f'<box size="{_v(dims)}"/>'
    if shape == "sphere":
        return f'<sphere radius="{dims[0]:.6g}"/>'
    if shape == "cylinder":
        return f'<cylinder radius="{dims[0]:.6g}" length="{dims[1]:.6g}"/>'
    if shape == "capsule":
        return f'<capsule radius="{dims[0]:.6g}" length="{dims[1]:.6g}"/>'
    raise ValueError(shape)


def _origin(xyz=(0, 0, 0), rpy=(0, 0, 0)):
    return f'<origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>'


def visual(shape, dims, xyz=(0, 0, 0), rpy=(0, 0, 0), rgba=GREY):
    return (f"    <visual>\n      {_origin(xyz, rpy)}\n"
            f"      <geometry>{_geometry(shape, dims)}</geometry>\n"
            f'      <material><color rgba="{_v(rgba)}"/></material>\n    </visual>\n')


def collision(name, shape, dims, xyz=(0, 0, 0), rpy=(0, 0, 0), pad=False):
    if pad:
        props = (
            "        <drake:compliant_hydroelastic/>\n"
            f'        <drake:hydroelastic_modulus value="{PAD_MODULUS:.6g}"/>\n'
            '        <drake:hunt_crossley_dissipation value="5"/>\n'
            '        <drake:relaxation_time value="0.01"/>\n'
            f'        <drake:mu_dynamic value="{PAD_MU}"/>\n'
            f'        <drake:mu_static value="{PAD_MU}"/>\n')
    else:
        props = (f'        <drake:mu_dynamic value="{LINK_MU}"/>\n'
                 f'        <drake:mu_static value="{LINK_MU}"/>\n')
    return (f'    <collision name="{name}">\n      {_origin(xyz, rpy)}\n'
            f"      <geometry>{_geometry(shape, dims)}</geometry>\n"
            f"      <drake:proximity_properties>\n{props}"
            f"      </drake:proximity_properties>\n    </collision>\n")


def link(name, mass, inertia, com=(0, 0, 0), body=""):
    ixx, iyy, izz = inertia
    return (f'  <link name="{name}">\n    <inertial>\n      {_origin(com)}\n'
            f'      <mass value="{mass:.6g}"/>\n'
            f'      <inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0"'
            f' izz="{izz:.6g}"/>\n    </inertial>\n{body}  </link>\n')


def joint(name, parent, child, xyz, axis, lower, upper, effort, velocity, damping):
    return (f'  <joint name="{name}" type="revolute">\n'
            f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
            f"    {_origin(xyz)}\n"
            f'    <axis xyz="{_v(axis)}"/>\n'
            f'    <limit lower="{lower:.6g}" upper="{upper:.6g}" effort="{effort:.6g}"'
            f' velocity="{velocity:.6g}"/>\n'
            f'    <dynamics damping="{damping:.6g}"/>\n  </joint>\n')


def transmission(joint_name):
    return (f'  <transmission name="{joint_name}_transmission">\n'
            "    <type>transmission_interface/SimpleTransmission</type>\n"
            f'    <joint name="{joint_name}">\n'
            "      <hardwareInterface>PositionJointInterface</hardwareInterface>\n"
            "    </joint>\n"
            f'    <actuator name="{joint_name}"/>\n  </transmission>\n')


# ---------------------------------------------------------------- the robot
def phalanx_link(name, length, n_fingers, pad_side, mass):
    """One phalanx of the thumb (one finger) or of the finger block (two fingers).

    The link frame is on the hinge; the phalanx extends along -z; its pad is on the
    side facing the object, +x (pad_side=+1) for the thumb, -x for the fingers.
    """
    t, w = PHALANX
    body = ""
    ys = [0.0] if n_fingers == 1 else [-(w + FINGER_GAP) / 2, (w + FINGER_GAP) / 2]
    for i, y in enumerate(ys):
        body += visual("box", (t, w, length), (0, y, -length / 2), rgba=GREY)
        body += collision(f"{name}_{i}", "box", (t, w, length), (0, y, -length / 2))
    span = w * n_fingers + FINGER_GAP * (n_fingers - 1)
    pad_dims = (PAD_THICKNESS, span - 0.002, length - 0.004)
    pad_xyz = (pad_side * (t / 2 + PAD_THICKNESS / 2 - 0.0005), 0, -length / 2)
    body += visual("box", pad_dims, pad_xyz, rgba=BLACK)
    body += collision(f"{name}_pad", "box", pad_dims, pad_xyz, pad=True)
    inertia = box_inertia(mass, t, span, length)
    return link(name, mass, inertia, (0, 0, -length / 2), body)


def make_urdf() -> str:
    parts = ['<?xml version="1.0"?>\n',
             "<!-- Generated by make_baltazar.py: edit that script, not this file. -->\n",
             '<robot name="baltazar" xmlns:drake="http://drake.mit.edu">\n']
    add = parts.append

    # Torso on a pedestal; welded to the world by the scenario's directives.
    body = visual("box", (0.14, 0.14, 0.80), (0, 0, 0.40), rgba=DARK)
    body += visual("box", (0.16, 0.30, 0.36), (0, 0, 0.98), rgba=GREY)
    body += collision("torso", "box", (0.16, 0.30, 0.36), (0, 0, 0.98))
    add(link("torso", 20.0, box_inertia(20.0, 0.16, 0.30, 0.36), (0, 0, 0.98), body))

    # Head: neck pan, neck tilt, two verging eyes with cameras.
    body = visual("cylinder", (0.03, 0.06), (0, 0, 0.03), rgba=BLACK)
    add(link("neck", 0.3, cylinder_inertia(0.3, 0.03, 0.06), (0, 0, 0.03), body))
    add(joint("neck_pan", "torso", "neck", NECK_XYZ, (0, 0, 1), -1.3, 1.3, 10, 3, 0.2))
    body = visual("box", (0.12, 0.16, 0.11), (0, 0, 0.06), rgba=GREY)
    body += visual("box", (0.02, 0.14, 0.04), (0.06, 0, 0.07), rgba=BLACK)
    add(link("head", 1.5, box_inertia(1.5, 0.12, 0.16, 0.11), (0, 0, 0.06), body))
    add(joint("neck_tilt", "neck", "head", (0, 0, 0.06), (0, 1, 0), -0.5, 1.3, 10, 3,
              0.2))
    for side, sign in (("left", 1), ("right", -1)):
        name = f"{side}_eye"
        body = visual("sphere", (EYE_RADIUS,), rgba=DARK)
        body += visual("cylinder", (0.008, 0.004), (EYE_RADIUS - 0.001, 0, 0),
                       (0, math.pi / 2, 0), rgba=BLACK)
        add(link(name, 0.08, sphere_inertia(0.08, EYE_RADIUS), body=body))
        # Positive vergence turns the eye towards the nose: -z for the left eye.
        add(joint(f"{side}_eye_vergence", "head", name,
                  (0.075, sign * EYE_BASELINE / 2, 0.07), (0, 0, -sign), -0.3, 0.7, 1, 6,
                  0.002))
        add(f'  <frame name="{name}_camera" link="{name}" '
            f'xyz="{EYE_RADIUS + 0.001:.6g} 0 0" rpy="{-math.pi / 2:.9f} 0 '
            f'{-math.pi / 2:.9f}"/>\n')

    # Arm: a 3-DOF shoulder (pitch, roll, yaw about one point), elbow, 2-DOF wrist.
    body = visual("sphere", (0.045,), rgba=DARK)
    add(link("shoulder_link", 0.4, sphere_inertia(0.4, 0.045), body=body))
    add(joint("shoulder_pitch", "torso", "shoulder_link", SHOULDER_XYZ, (0, -1, 0),
              -1.0, 2.8, 40, 2, 0.5))
    body = visual("cylinder", (0.035, 0.05), (0, 0, -0.03), rgba=BLACK)
    add(link("shoulder_roll_link", 0.3, cylinder_inertia(0.3, 0.035, 0.05), (0, 0, -0.03),
             body))
    add(joint("shoulder_roll", "shoulder_link", "shoulder_roll_link", (0, 0, 0),
              (-1, 0, 0), -0.3, 1.6, 40, 2, 0.5))
    r, h = 0.04, UPPER_ARM - 0.08
    body = visual("capsule", (r, h), (0, 0, -UPPER_ARM / 2), rgba=GREY)
    body += collision("upper_arm", "capsule", (r, h), (0, 0, -UPPER_ARM / 2))
    add(link("upper_arm", 1.5, capsule_inertia(1.5, r, h), (0, 0, -UPPER_ARM / 2), body))
    add(joint("shoulder_yaw", "shoulder_roll_link", "upper_arm", (0, 0, 0), (0, 0, 1),
              -1.6, 1.6, 30, 2, 0.5))
    r, h = 0.035, FOREARM - 0.07
    body = visual("sphere", (0.042,), rgba=DARK)
    body += visual("capsule", (r, h), (0, 0, -FOREARM / 2), rgba=GREY)
    body += collision("forearm", "capsule", (r, h), (0, 0, -FOREARM / 2))
    add(link("forearm", 1.0, capsule_inertia(1.0, r, h), (0, 0, -FOREARM / 2), body))
    add(joint("elbow", "upper_arm", "forearm", (0, 0, -UPPER_ARM), (0, -1, 0), 0.0, 2.5,
              25, 2.5, 0.3))
    body = visual("cylinder", (0.03, 0.03), rgba=BLACK)
    add(link("wrist_link", 0.15, cylinder_inertia(0.15, 0.03, 0.03), body=body))
    add(joint("wrist_roll", "forearm", "wrist_link", (0, 0, -FOREARM), (0, 0, 1), -1.8,
              1.8, 8, 4, 0.05))

    # Hand: the palm, then thumb and finger block hinged at its distal face.
    px, py, pz = PALM
    palm_center = (0, 0, -PALM_TOP - pz / 2)
    palm_end = -PALM_TOP - pz
    body = visual("box", PALM, palm_center, rgba=VIOLET)
    body += collision("palm", "box", PALM, palm_center)
    pad = (px - 0.004, py - 0.012, PAD_THICKNESS)
    pad_xyz = (0, 0, palm_end - PAD_THICKNESS / 2 + 0.0005)
    body += visual("box", pad, pad_xyz, rgba=BLACK)
    body += collision("palm_pad", "box", pad, pad_xyz, pad=True)
    add(link("hand", 0.35, box_inertia(0.35, *PALM), palm_center, body))
    add(joint("wrist_pitch", "wrist_link", "hand", (0, 0, 0), (0, -1, 0), -2.0, 2.0, 8,
              4, 0.05))

    add(phalanx_link("thumb_proximal", THUMB[0], 1, +1, 0.03))
    add(joint("thumb_proximal", "hand", "thumb_proximal", (-JAW_X, 0, palm_end),
              (0, -1, 0), -0.5, 1.4, 0.8, 6, 0.01))
    add(phalanx_link("thumb_distal", THUMB[1], 1, +1, 0.02))
    add(joint("thumb_distal", "thumb_proximal", "thumb_distal", (0, 0, -THUMB[0]),
              (0, -1, 0), -0.3, 1.5, 0.5, 6, 0.01))
    add(phalanx_link("fingers_proximal", FINGERS[0], 2, -1, 0.05))
    add(joint("fingers_proximal", "hand", "fingers_proximal", (JAW_X, 0, palm_end),
              (0, 1, 0), -0.5, 1.4, 0.8, 6, 0.01))
    add(phalanx_link("fingers_distal", FINGERS[1], 2, -1, 0.03))
    add(joint("fingers_distal", "fingers_proximal", "fingers_distal", (0, 0, -FINGERS[0]),
              (0, 1, 0), -0.3, 1.5, 0.5, 6, 0.01))

    for name in HEAD_JOINTS + ARM_JOINTS + HAND_JOINTS:
        add(transmission(name))

    # No self-collisions: contact is between the robot and the world only.
    links = ("torso", "neck", "head", "left_eye", "right_eye", "shoulder_link",
             "shoulder_roll_link", "upper_arm", "forearm", "wrist_link", "hand",
             "thumb_proximal", "thumb_distal", "fingers_proximal", "fingers_distal")
    add('  <drake:collision_filter_group name="baltazar_self">\n')
    for name in links:
        add(f'    <drake:member link="{name}"/>\n')
    add('    <drake:ignored_collision_filter_group name="baltazar_self"/>\n')
    add("  </drake:collision_filter_group>\n")
    add("</robot>\n")
    return "".join(parts)


URDF_PATH = Path(__file__).with_name("baltazar.urdf")


def main():
    URDF_PATH.write_text(make_urdf())
    print(f"wrote {URDF_PATH}")


if __name__ == "__main__":
    main()
