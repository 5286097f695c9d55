"""EffectMonitor: records what happens during an action window and summarises it (§5.4.3).

The object's and the hand's image positions and the tactile signal are sampled while the
window is open, and summarised as the trial table's effect columns (`perception.effects`).
Touch is sampled at its own, faster rate, so that a brief contact (a ball struck by a
tap) is measured rather than caught or missed by a frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.effects import EFFECT_NAMES, effect_descriptors


@dataclass(frozen=True, eq=False)
class EffectRecord:
    """Samples of one action window: image samples at times t (N,) with positions (N, 2),
    and tactile samples at times contact_t (M,) with contact (M,)."""

    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    obj_uv: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    hand_uv: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    contact_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contact: np.ndarray = field(default_factory=lambda: np.zeros(0))
    open: bool = False
    windows: int = 0          # number of windows opened so far

    def __len__(self) -> int:
        return len(self.t)

    def with_images(self, t, obj_uv, hand_uv) -> "EffectRecord":
        return replace(self, t=np.append(self.t, t), obj_uv=np.vstack([self.obj_uv, obj_uv]),
                       hand_uv=np.vstack([self.hand_uv, hand_uv]))

    def with_contact(self, t, contact) -> "EffectRecord":
        return replace(self, contact_t=np.append(self.contact_t, t),
                       contact=np.append(self.contact, contact))


def whole_steps(period_sec: float, step_sec: float) -> int | None:
    """How many steps of `step_sec` make `period_sec`, or None when that is not a whole
    number (>= 1)."""
    steps = period_sec / step_sec if step_sec > 0 else 0.0
    return int(round(steps)) if round(steps) >= 1 and abs(steps - round(steps)) < 1e-6 else None


class EffectMonitor(LeafSystem):
    """Records object, hand and contact signals over the action window; outputs effects.

    Inputs   "object_image_position" 2  the target's (px), NaN when not seen (e.g.
                                      ObjectPerception's "target_image_position")
             "hand_image_position" 2  the hand's (px), NaN when not seen (ObjectPerception's
                                      for Baltazar's own, a GloveTracker's for another's)
             "contact" 1              the tactile signal, 1 touching, 0 not (in between used
                                      as it is; see `contact_threshold`)
             "window" 1               > 0.5 while the action window is open
    Output   "effects" 4              EFFECT_NAMES of the last (or current) window: image
                                      velocities in px/s, contact duration in s; NaN where
                                      undefined (no window yet, too few samples)
    State: one abstract `EffectRecord`. A periodic unrestricted update samples the contact
    every `contact_period_sec` and the image positions every `period_sec` (a whole multiple
    of it); a forced update samples everything. The record restarts when the window opens
    and is kept while it is closed, so "effects" describes the last window until the next.

    Args:
        period_sec: the image sampling period (s, > 0).
        contact_threshold: when given, a "contact" above it is sampled as 1, else 0;
            None: "contact" is sampled as it is.
        max_samples: the most tactile samples of one window; more is a BaltazarError.
        contact_period_sec: the tactile sampling period (s), which must divide
            `period_sec` into whole steps; None: `period_sec`.
    """

    def __init__(self, period_sec: float = 1.0 / 30.0, contact_threshold: float | None = None,
                 max_samples: int = 10_000, contact_period_sec: float | None = None):
        LeafSystem.__init__(self)
        if not period_sec > 0:
            raise BaltazarError(f"period_sec must be positive, got {period_sec}")
        self._period = float(period_sec)
        self._contact_period = (self._period if contact_period_sec is None
                                else float(contact_period_sec))
        self._steps = whole_steps(self._period, self._contact_period)
        if self._steps is None:
            raise BaltazarError(f"contact_period_sec must divide period_sec ({self._period} s) "
                                f"into whole steps, got {contact_period_sec}")
        self._threshold = contact_threshold
        self._max_samples = int(max_samples)
        self._obj_port = self.DeclareVectorInputPort("object_image_position", 2)
        self._hand_port = self.DeclareVectorInputPort("hand_image_position", 2)
        self._contact_port = self.DeclareVectorInputPort("contact", 1)
        self._window_port = self.DeclareVectorInputPort("window", 1)
        self._state_index = self.DeclareAbstractState(Value[object](EffectRecord()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._contact_period, 0.0, self._periodic)
        self.DeclareForcedUnrestrictedUpdateEvent(
            lambda context, state: self._sample(context, state, images=True))
        self.DeclareVectorOutputPort(
            "effects", len(EFFECT_NAMES), self._calc_effects,
            prerequisites_of_calc={self.abstract_state_ticket(self._state_index)})

    @property
    def effect_names(self) -> tuple[str, ...]:
        return EFFECT_NAMES

    @property
    def period_sec(self) -> float:
        return self._period

    @property
    def contact_period_sec(self) -> float:
        return self._contact_period

    def record(self, context) -> EffectRecord:
        """The samples of the current (or last) window.

        Args:
            context: a context of this system.

        Returns:
            Its EffectRecord.
        """
        return context.get_abstract_state(self._state_index).get_value()

    def _eval(self, port, context, size):
        if not port.HasValue(context):
            raise BaltazarError(f"EffectMonitor: input port {port.get_name()!r} is not connected")
        return np.asarray(port.Eval(context), float).reshape(size)

    def _periodic(self, context, state):
        tick = round(context.get_time() / self._contact_period)
        self._sample(context, state, images=tick % self._steps == 0)

    def _sample(self, context, state, images: bool):
        rec: EffectRecord = context.get_abstract_state(self._state_index).get_value()
        is_open = bool(self._eval(self._window_port, context, 1)[0] > 0.5)
        if not is_open:
            if rec.open:
                state.get_mutable_abstract_state(self._state_index).set_value(
                    replace(rec, open=False))
            return
        if not rec.open:
            rec = EffectRecord(open=True, windows=rec.windows + 1)
        if len(rec.contact_t) >= self._max_samples:
            raise BaltazarError(f"EffectMonitor: the action window exceeded {self._max_samples}"
                                " samples; close the window or raise max_samples")
        t = context.get_time()
        c = float(self._eval(self._contact_port, context, 1)[0])
        if self._threshold is not None:
            c = 1.0 if c > self._threshold else 0.0
        rec = rec.with_contact(t, c)
        if images:
            rec = rec.with_images(t, self._eval(self._obj_port, context, 2),
                                  self._eval(self._hand_port, context, 2))
        state.get_mutable_abstract_state(self._state_index).set_value(rec)

    def _calc_effects(self, context, output):
        rec = self.record(context)
        if len(rec.contact_t) == 0:
            output.SetFromVector(np.full(len(EFFECT_NAMES), np.nan))
            return
        eff = effect_descriptors(rec.t, rec.obj_uv, rec.hand_uv, rec.contact,
                                 dt=self._contact_period, contact_t=rec.contact_t)
        output.SetFromVector([eff[name] for name in EFFECT_NAMES])
