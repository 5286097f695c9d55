"""The playground's objects (§5.4.1): two shapes, four colours, five sizes, generated
from parameters as SDFormat strings.

This module is the one home of the object catalogue: what the shapes, colours and sizes
are, their RGB, extents, masses and contact properties. Everything else (the scenario
schema, the station, the tests, ground truth in the trial table) reads it from here.

- Colours are clearly distinct hues (HSV hue 55°, 100°, 150°, 220°, saturation 0.85,
  value 0.9) on a white table, with a grey and black robot.
- Sizes are the ball's diameter or the box's (cube's) side. The hand opens to about
  7.5 cm, so "big" (10 cm) objects are too big to grasp (§5.5.3: large balls are only
  touched) and "large" ones are hard.
- Balls are light, smooth spheres with point contact and no rolling resistance, so a
  tap sends them rolling (possibly off the table); boxes are denser, rougher cubes
  with compliant-hydroelastic contact, so they rest flat and slide less.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass

SHAPES = ("ball", "box")
COLOR_HUES_DEG = {"yellow": 55.0, "green1": 100.0, "green2": 150.0, "blue": 220.0}
COLOR_SATURATION = 0.85
COLOR_VALUE = 0.90
COLORS = tuple(COLOR_HUES_DEG)
SIZES_M = {"tiny": 0.040, "small": 0.050, "medium": 0.060, "large": 0.075, "big": 0.100}
SIZES = tuple(SIZES_M)


@dataclass(frozen=True)
class Material:
    density: float          # kg/m^3
    mu: float               # static = dynamic Coulomb friction
    hydroelastic: bool      # compliant hydroelastic (True) or point contact
    modulus: float = 0.0    # Pa, hydroelastic modulus
    stiffness: float = 0.0  # N/m, point contact stiffness


MATERIALS = {
    # A light plastic ball: rolls far when tapped.
    "ball": Material(density=250.0, mu=0.5, hydroelastic=False, stiffness=3.0e3),
    # A wooden/foam cube: heavier and rougher, slides a little and stops.
    "box": Material(density=500.0, mu=0.8, hydroelastic=True, modulus=2.0e6),
}


def check_object(shape: str, color: str, size: str) -> None:
    """Raises ValueError naming the valid choices if one of these is unknown."""
    for what, value, valid in (("shape", shape, SHAPES), ("color", color, COLORS),
                               ("size", size, SIZES)):
        if value not in valid:
            raise ValueError(f"unknown object {what} {value!r}: choose one of {list(valid)}")


def object_rgba(color: str) -> tuple[float, float, float, float]:
    """The object colour as RGBA in [0, 1]."""
    r, g, b = colorsys.hsv_to_rgb(COLOR_HUES_DEG[color] / 360.0, COLOR_SATURATION,
                                  COLOR_VALUE)
    return (r, g, b, 1.0)


def object_extent(size: str) -> float:
    """Diameter (ball) or side (box) in metres."""
    return SIZES_M[size]


def object_half_height(shape: str, size: str) -> float:
    """Height of the object's centre above the surface it rests on."""
    return SIZES_M[size] / 2


def object_mass(shape: str, size: str) -> float:
    d = SIZES_M[size]
    volume = math.pi * d ** 3 / 6 if shape == "ball" else d ** 3
    return MATERIALS[shape].density * volume


def default_object_name(shape: str, color: str, size: str) -> str:
    return f"{shape}_{color}_{size}"


def object_sdf(name: str, shape: str, color: str, size: str) -> str:
    """An SDFormat model (one free link named `body`) for this object."""
    check_object(shape, color, size)
    d = SIZES_M[size]
    m = object_mass(shape, size)
    mat = MATERIALS[shape]
    if shape == "ball":
        geometry = f"<sphere><radius>{d / 2:.6g}</radius></sphere>"
        i = 2.0 / 5.0 * m * (d / 2) ** 2
    else:
        geometry = f"<box><size>{d:.6g} {d:.6g} {d:.6g}</size></box>"
        i = m * d * d / 6.0
    if mat.hydroelastic:
        contact = (f"<drake:compliant_hydroelastic/>"
                   f"<drake:hydroelastic_modulus>{mat.modulus:.6g}</drake:hydroelastic_modulus>"
                   f"<drake:mesh_resolution_hint>{d / 2:.6g}</drake:mesh_resolution_hint>"
                   "<drake:hunt_crossley_dissipation>5</drake:hunt_crossley_dissipation>"
                   "<drake:relaxation_time>0.01</drake:relaxation_time>")
    else:
        contact = (f"<drake:point_contact_stiffness>{mat.stiffness:.6g}"
                   "</drake:point_contact_stiffness>"
                   "<drake:hunt_crossley_dissipation>5</drake:hunt_crossley_dissipation>"
                   "<drake:relaxation_time>0.01</drake:relaxation_time>")
    rgba = " ".join(f"{c:.4f}" for c in object_rgba(color))
    return f"""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{name}">
    <link name="body">
      <inertial>
        <mass>{m:.6g}</mass>
        <inertia><ixx>{i:.6g}</ixx><iyy>{i:.6g}</iyy><izz>{i:.6g}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
      <visual name="visual">
        <geometry>{geometry}</geometry>
        <material><diffuse>{rgba}</diffuse></material>
      </visual>
      <collision name="collision">
        <geometry>{geometry}</geometry>
        <drake:proximity_properties>
          {contact}
          <drake:mu_dynamic>{mat.mu}</drake:mu_dynamic>
          <drake:mu_static>{mat.mu}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
  </model>
</sdf>
"""
