"""PolicySystem: a learned task policy in the loop (§5.3.3, §5.5.3).

The block holds a policy over a task's states (e.g. the one BIRL learned for the recycling
game) and carries it out: it reads the scene from perception (`SceneReader`), names the
task state once the scene has settled, and commands the ActionPrimitives with the policy's
action for it, one action at a time, until the task is cleared or the policy stalls.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Mapping, Sequence

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.policy_execution import (Scene, SceneReader, action_heights,
                                                       check_policy)
from baltazar_drake.imitation.taskspec import INVALID, TaskSpec
from systems.primitives import ACTIONS, STOP

OBSERVING, ACTING, DONE, STALLED, MAX_STEPS = "observing", "acting", "done", "stalled", \
    "max_steps"


@dataclasses.dataclass(frozen=True, eq=False)
class PolicyState:
    """Everything the PolicySystem remembers."""

    status: str = OBSERVING
    sequence: float = math.nan       # of the last command issued
    action: int = STOP
    height: float = 0.0
    target_slot: str = ""
    target_id: int = -1
    target_p_W: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))
    task_state: str = ""             # the last settled task state
    candidate: str = ""              # the scene's state being timed for settling
    candidate_since: float = math.nan
    steps: int = 0
    history: tuple = ()              # (time, settled state, MDP action) of every decision


class PolicySystem(LeafSystem):
    """Carries out a task policy with the ActionPrimitives.

    The scene has settled when its task state stays the same for `settle_sec` (and, with
    `still_speed`, no slot object moves faster in the image) after the last action. The
    cleared state or `invalid` ends the episode; any other gets the policy's action on a
    slot, with λ from `heights` over POLICY_HEIGHTS (`action_heights`) and the slot's
    object as the target, latched; the block then waits for the primitives' "done". An
    action on an empty slot (nothing would change) or `max_steps` actions stop it.

    Inputs   "objects"         (abstract) perception's tuple of PerceivedObject
             "done" 1, "sequence" 1  the ActionPrimitives' outputs of the same names
    Outputs  (all from the state)
             "command" 3       [action id (ACTIONS), λ (m), sequence]; [0, 0, NaN] before any
             "target_position" 3  the commanded object's perceived position (NaN before)
             "target_id" 1     its track id (-1 before), for ObjectPerception
             "task_state"      (abstract str) the last settled task state
             "done" 1          1 once the settled state is the cleared one or `invalid`
             "steps" 1         the number of actions issued
             "status"          (abstract str) observing, acting, done, stalled, max_steps
    State: one abstract `PolicyState`, a periodic (`period_sec`) and a forced
    unrestricted update.

    Args:
        policy: task state -> MDP action (or a BIRL result's JSON with "policy"), checked
            against `spec`.
        spec: the task: its slots, object kinds, states and actions.
        slots: slot -> (x, y[, z]) of its centre in the world frame, the frame of the
            perceived p_W (e.g. `station.slot_position(slot)`).
        discretizer: a Discretizer (or its JSON) with the variables the spec's object
            kinds use.
        heights: λ (m) per network action or per (action, kind); those not given:
            POLICY_HEIGHTS.
        radius: an object belongs to a slot within this of its centre (m).
        settle_sec: how long the scene's task state must stay the same (s).
        period_sec: the update period (s, > 0).
        still_speed: image speed (px/s) above which a slot's object is moving; None:
            motion is not checked.
        max_steps: the most actions of an episode; None: no limit.
        match: how an object's kind is told, "best" or "exact" (`SceneReader`).
        action_ids: network action -> primitives id; None: ACTIONS.
        first_sequence: the "sequence" of the first command.
    """

    def __init__(self, policy: Mapping, spec: TaskSpec, slots: Mapping[str, Sequence[float]],
                 discretizer, *, heights: Mapping | None = None, radius: float = 0.06,
                 settle_sec: float = 0.5, period_sec: float = 0.1,
                 still_speed: float | None = None, max_steps: int | None = None,
                 match: str = "best", action_ids: Mapping[str, int] | None = None,
                 first_sequence: int = 1):
        LeafSystem.__init__(self)
        name = "PolicySystem"
        self._policy = check_policy(policy, spec, name)
        self._spec = spec
        if not settle_sec >= 0 or not period_sec > 0:
            raise BaltazarError(f"{name}: period_sec must be > 0 and settle_sec >= 0 (got "
                                f"{period_sec}, {settle_sec})")
        self._reader = SceneReader(spec, slots, discretizer, radius=radius,
                                   still_speed=still_speed, match=match, owner=name)
        self._settle, self._period = float(settle_sec), float(period_sec)
        self._max_steps = max_steps
        self._first_sequence = int(first_sequence)
        ids = dict(ACTIONS if action_ids is None else action_ids)
        net_actions = sorted({a for a, _ in spec.actions.values()})
        unknown = [a for a in net_actions if a not in ids]
        if unknown:
            raise BaltazarError(f"{name}: no primitives id for action(s) {unknown}; pass "
                                f"action_ids (the ids are {ACTIONS})")
        self._action_ids = {a: int(ids[a]) for a in net_actions}
        self._heights = action_heights(spec, heights)   # (action, kind) -> λ

        # ---------------------------------------------------------------- ports
        self._objects_port = self.DeclareAbstractInputPort("objects", Value[object](()))
        self._done_port = self.DeclareVectorInputPort("done", 1)
        self._sequence_port = self.DeclareVectorInputPort("sequence", 1)
        self._state_index = self.DeclareAbstractState(Value[object](PolicyState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        self.DeclareForcedUnrestrictedUpdateEvent(self._update)

        state_only = {self.abstract_state_ticket(self._state_index)}

        def vector(port, size, fn):
            self.DeclareVectorOutputPort(
                port, size, lambda context, output: output.SetFromVector(
                    np.atleast_1d(np.asarray(fn(self.policy_state(context)), float))),
                prerequisites_of_calc=state_only)

        def abstract(port, default, fn):
            self.DeclareAbstractOutputPort(
                port, lambda: Value[object](default),
                lambda context, output: output.set_value(fn(self.policy_state(context))),
                prerequisites_of_calc=state_only)

        vector("command", 3, lambda s: [s.action, s.height, s.sequence])
        vector("target_position", 3, lambda s: s.target_p_W)
        vector("target_id", 1, lambda s: s.target_id)
        abstract("task_state", "", lambda s: s.task_state)
        vector("done", 1, lambda s: float(s.status == DONE))
        vector("steps", 1, lambda s: s.steps)
        abstract("status", OBSERVING, lambda s: s.status)

    # ------------------------------------------------------------------ properties
    @property
    def spec(self) -> TaskSpec:
        return self._spec

    @property
    def policy(self) -> dict[str, str]:
        return dict(self._policy)

    def policy_state(self, context) -> PolicyState:
        """What the system remembers.

        Args:
            context: a context of this system.

        Returns:
            Its PolicyState.
        """
        return context.get_abstract_state(self._state_index).get_value()

    def height(self, net_action: str, kind: str) -> float:
        """The height λ an action is performed with.

        Args:
            net_action: a network action of the task (e.g. "grasp").
            kind: one of the spec's object kinds.

        Returns:
            λ (m).
        """
        return self._heights[(net_action, kind)]

    def scene(self, objects) -> Scene:
        """The task state of a tuple of perceived objects (SceneReader.scene).

        Args:
            objects: perceived objects (perception's "objects").

        Returns:
            The Scene: the task state, each slot's contents and object, and whether one
            of them moves.
        """
        return self._reader.scene(objects)

    # ------------------------------------------------------------------ update
    def _update(self, context, state):
        s = self.policy_state(context)
        new = self._step(s, context)
        if new is not s:
            state.get_mutable_abstract_state(self._state_index).set_value(new)

    def _input(self, port, context):
        if not port.HasValue(context):
            raise BaltazarError(f"PolicySystem: input port {port.get_name()!r} is not connected")
        return port.Eval(context)

    def _step(self, s: PolicyState, context) -> PolicyState:
        if s.status in (DONE, STALLED, MAX_STEPS):
            return s
        t = context.get_time()
        if s.status == ACTING:
            done = float(self._input(self._done_port, context)[0]) > 0.5
            sequence = float(self._input(self._sequence_port, context)[0])
            if not (done and sequence == s.sequence):
                return s
            s = dataclasses.replace(s, status=OBSERVING, candidate="",
                                    candidate_since=math.nan)
        scene = self.scene(self._input(self._objects_port, context))
        if scene.state != s.candidate or scene.moving or not math.isfinite(s.candidate_since):
            s = dataclasses.replace(s, candidate=scene.state, candidate_since=t)
        if t - s.candidate_since < self._settle - 1e-9:
            return s
        settled = scene.state
        if settled in (self._spec.cleared_state, INVALID):
            return dataclasses.replace(s, task_state=settled, status=DONE,
                                       history=s.history + ((t, settled, None),))
        if self._max_steps is not None and s.steps >= self._max_steps:
            return dataclasses.replace(s, task_state=settled, status=MAX_STEPS)
        mdp_action = self._policy[settled]
        net_action, slot = self._spec.actions[mdp_action]
        k = self._spec.slots.index(slot)
        target = scene.objects[k]
        history = s.history + ((t, settled, mdp_action),)
        if target is None:
            return dataclasses.replace(s, task_state=settled, status=STALLED, history=history)
        sequence = (self._first_sequence if not math.isfinite(s.sequence)
                    else s.sequence + 1)
        return dataclasses.replace(
            s, status=ACTING, task_state=settled, sequence=float(sequence),
            action=self._action_ids[net_action],
            height=self.height(net_action, scene.contents[k]), target_slot=slot,
            target_id=int(getattr(target, "track_id", -1)),
            target_p_W=np.array(np.asarray(target.p_W, float).reshape(3)),
            candidate="", candidate_since=math.nan, steps=s.steps + 1, history=history)
