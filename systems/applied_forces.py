"""What the scripted agents (the demonstrator, the external agent) move bodies with:
a minimum-jerk time profile, and the externally applied spatial force on one body."""

from __future__ import annotations

import numpy as np

from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import BodyIndex


def min_jerk(s: float) -> tuple[float, float, float]:
    """Position, velocity and acceleration profiles of a min-jerk move at s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return (10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4,
            60 * s - 180 * s**2 + 120 * s**3)


def spatial_force(body_index: int, p_BoBq_B, tau_W, f_W) -> ExternallyAppliedSpatialForce:
    """Torque `tau_W` and force `f_W` (world frame) on body `body_index`, applied at
    `p_BoBq_B` (the point, in the body's frame)."""
    force = ExternallyAppliedSpatialForce()
    force.body_index = BodyIndex(int(body_index))
    force.p_BoBq_B = np.asarray(p_BoBq_B, float)
    force.F_Bq_W = SpatialForce(np.asarray(tau_W, float), np.asarray(f_W, float))
    return force
