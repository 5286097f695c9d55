"""What Baltazar records of the object it is about to act on: the mean of its target's
descriptors over the primitives' "record_features" window (Fig. 5.6: the Init -> Approach
transition, the hand away from the object)."""

from __future__ import annotations

import dataclasses

import numpy as np

from pydrake.common.value import AbstractValue, Value
from pydrake.systems.framework import LeafSystem

from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES


@dataclasses.dataclass(frozen=True, eq=False)
class FeatureSums:
    """Running sum of the target's descriptors over the record window."""

    total: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros(len(DESCRIPTOR_NAMES)))
    frames: int = 0           # frames averaged
    missed: int = 0           # frames of the window without a usable view of the target
    open: bool = False        # the window was open at the last sample


def target_object(objects, target_uv):
    """The PerceivedObject that perception chose as its target: the one whose left-eye
    centroid is the target's image position; None when the target is not in view."""
    target_uv = np.asarray(target_uv, float)
    if not objects or not np.all(np.isfinite(target_uv)):
        return None
    distances = [float(np.linalg.norm(o.uv_left - target_uv)) for o in objects]
    k = int(np.argmin(distances))
    return objects[k] if distances[k] < 1e-6 else None


class FeatureRecorder(LeafSystem):
    """Averages the target's descriptors over the "record_features" window.

    Inputs  "objects" (abstract PerceivedObject tuple), "target_image_position" 2,
            "record_features" 1 (> 0.5 while features are recorded)
    Outputs "features" 22 (DESCRIPTOR_NAMES; NaN before the first frame),
            "feature_frames" 1, "missed_frames" 1
    State: one abstract FeatureSums, updated periodically at the perception period
    (one sample per perception frame) and by a forced update. A frame counts when the
    target is in view and does not touch the image border (its shape would be cut);
    the sums restart when a window opens after a closed one (a new trial on a reused
    context is still expected to start from a fresh context).

    Args:
        period_sec: the update period (s, > 0): the perception period.
    """

    def __init__(self, period_sec: float):
        LeafSystem.__init__(self)
        if not period_sec > 0:
            raise BaltazarError(f"FeatureRecorder: period_sec must be > 0, got {period_sec}")
        self._period = float(period_sec)
        self._objects = self.DeclareAbstractInputPort("objects", AbstractValue.Make(()))
        self._target_uv = self.DeclareVectorInputPort("target_image_position", 2)
        self._record = self.DeclareVectorInputPort("record_features", 1)
        self._state = self.DeclareAbstractState(Value[object](FeatureSums()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        self.DeclareForcedUnrestrictedUpdateEvent(self._update)
        ticket = {self.abstract_state_ticket(self._state)}
        n = len(DESCRIPTOR_NAMES)
        self.DeclareVectorOutputPort("features", n, self._calc_features,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "feature_frames", 1, lambda context, output: output.SetAtIndex(
                0, float(self.sums(context).frames)), prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "missed_frames", 1, lambda context, output: output.SetAtIndex(
                0, float(self.sums(context).missed)), prerequisites_of_calc=ticket)

    def sums(self, context) -> FeatureSums:
        """The running sums of the current (or last) window.

        Args:
            context: a context of this system.

        Returns:
            Its FeatureSums.
        """
        return context.get_abstract_state(self._state).get_value()

    def _update(self, context, state):
        sums = self.sums(context)
        is_open = (self._record.HasValue(context)
                   and float(self._record.Eval(context)[0]) > 0.5)
        if not is_open:
            if sums.open:
                state.get_mutable_abstract_state(self._state).set_value(
                    dataclasses.replace(sums, open=False))
            return
        if not sums.open:
            sums = FeatureSums(open=True)
        target = target_object(self._objects.Eval(context),
                               self._target_uv.Eval(context))
        if target is None or target.touches_border:
            sums = dataclasses.replace(sums, missed=sums.missed + 1)
        else:
            x = np.array([target.descriptors[name] for name in DESCRIPTOR_NAMES])
            sums = dataclasses.replace(sums, total=sums.total + x, frames=sums.frames + 1)
        state.get_mutable_abstract_state(self._state).set_value(sums)

    def _calc_features(self, context, output):
        sums = self.sums(context)
        if sums.frames == 0:
            output.SetFromVector(np.full(len(DESCRIPTOR_NAMES), np.nan))
        else:
            output.SetFromVector(sums.total / sums.frames)
