"""The recycling game's referee: where each object is and which task state the objects
make, from the simulator's ground truth. It reads a game's context from outside the
robot's diagram; nothing Baltazar perceives or decides goes through it."""

from __future__ import annotations

import typing

import numpy as np

from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.taskspec import EMPTY, SLOT_SEPARATOR, TaskSpec

BIN_MODEL, TABLE_MODEL = "bin", "table"
# Where an object is (Referee.object_place).
TABLE, AIR, BIN, FLOOR, LOST = "table", "air", "bin", "floor", "lost"
ON_TABLE_MARGIN = 0.02       # m: "on the table" = centre above the top minus this
ON_FLOOR_BELOW = 0.15        # m: "on the floor" = centre below this (the floor is z = 0)
LOST_BELOW = -0.05           # m: below the floor's surface (fell off its edge)


def body_box(station, model: str, body: str) -> tuple[np.ndarray, np.ndarray]:
    """World axis-aligned bounds (lo, hi) of a welded body's box collision geometries (the
    table's top, the bin's bottom and walls)."""
    from pydrake.geometry import Box
    plant = station.plant
    b = plant.GetBodyByName(body, plant.GetModelInstanceByName(model))
    X_WB = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), b)
    inspector = station.scene_graph.model_inspector()
    corners = []
    for gid in plant.GetCollisionGeometriesForBody(b):
        shape = inspector.GetShape(gid)
        if not isinstance(shape, Box):
            continue
        X_WG = X_WB @ inspector.GetPoseInFrame(gid)
        half = np.asarray(shape.size()) / 2
        for signs in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
            corners.append(X_WG @ (signs * half))
    if not corners:
        raise BaltazarError(f"the station's {model}::{body} has no box collision geometry")
    corners = np.array(corners)
    return corners.min(axis=0), corners.max(axis=0)


class Referee:
    """Judges a game from the simulator's ground truth.

    Args:
        station: the BaltazarStation the game is played on.
        spec: the game's task.
        kinds: each of the spec's object kinds -> the names of the station's objects of
            that kind.
        radius: an object counts for a slot within this of its centre (m).
    """

    def __init__(self, station, spec: TaskSpec, kinds: typing.Mapping, radius: float):
        self.station, self.spec, self.radius = station, spec, float(radius)
        self.kind_of = {n: k for k, names in kinds.items() for n in names}
        self.table_box = body_box(station, TABLE_MODEL, "top")
        self.bin_box = body_box(station, BIN_MODEL, BIN_MODEL)

    def object_place(self, context, name: str) -> str:
        """Where an object is in the (root) `context`.

        Args:
            context: a root context of the game's diagram.
            name: the object.

        Returns:
            TABLE: on (or above) the table, within its edges; BIN: within the bin's walls,
            below its rim; FLOOR: near the floor's surface; LOST: fallen below it (off the
            floor's edge); AIR otherwise (carried, falling).
        """
        p = self.station.object_pose(context, name).translation()
        lo, hi = self.table_box
        if (np.all(p[:2] >= lo[:2]) and np.all(p[:2] <= hi[:2])
                and p[2] > hi[2] - ON_TABLE_MARGIN):
            return TABLE
        lo, hi = self.bin_box
        if np.all(p[:2] >= lo[:2]) and np.all(p[:2] <= hi[:2]) and p[2] < hi[2]:
            return BIN
        if p[2] < LOST_BELOW:
            return LOST
        return FLOOR if p[2] < ON_FLOOR_BELOW else AIR

    def true_state(self, context, names: typing.Iterable[str]) -> str:
        """The task state some objects make.

        Args:
            context: a root context of the game's diagram.
            names: the objects to judge (each one of `kinds`' names).

        Returns:
            The task state's name: per slot, the kind of the nearest of the objects on
            the table within `radius` of its centre (EMPTY: none).
        """
        contents = []
        for slot in self.spec.slots:
            centre = self.station.slot_position(slot)[:2]
            best, best_d = EMPTY, self.radius
            for name in names:
                p = self.station.object_pose(context, name).translation()
                d = float(np.linalg.norm(p[:2] - centre))
                if self.object_place(context, name) == TABLE and d <= best_d:
                    best, best_d = self.kind_of[name], d
            contents.append(best)
        return SLOT_SEPARATOR.join(contents)
