"""PolicySystem: a learned task policy in the loop (§5.3.3, §5.5.3).

The block holds a policy over a task's states (e.g. the one BIRL learned for the recycling
game) and carries it out: it reads the scene from perception, names the task state, and
commands the ActionPrimitives with the policy's action for it, one action at a time.

Scene -> task state. Each perceived object with a 3-D position belongs to the slot nearest to
it in the horizontal plane, if that slot's centre is within `radius`; a slot holds the nearest
of its objects (others are ignored) or nothing (`empty`). The object's kind comes from its
descriptors, discretized by the discretizer into the variables the task spec's object kinds
are defined by (Shape, Size), and matched against the kinds (the spec's state aliases count
as the same state): the first kind, in the spec's order, whose features all match; with
`match="best"` (the default) otherwise the kind with the most matching features, ties going
to the kind that matches the features listed first in its definition, then to the first kind
in the spec's order (recycling: a medium or big box is a box, Shape being listed before Size;
a medium ball is a big ball, the first ball kind); an object matching no feature of any kind
(or, with `match="exact"`, not all of some kind's) is unknown, and a scene with an unknown
object is the task's `invalid` state. The state's name joins the slots'
contents in the spec's slot order (`box|small_ball`). `SceneReader` is this mapping on its
own (the demonstrations of experiments/recycling_demos.py name their states with it).

Acting. The block waits until the scene has settled: the same task state for `settle_sec`
(and, with `still_speed`, no slot object moving faster in the image), counted from the end of
the previous action. Then the settled state is the task state: the task's cleared state
(`empty|empty`) or `invalid` ends the episode ("done" 1; the block does nothing more until a
fresh context); any other state gets the policy's action: a network action (grasp, tap,
touch) on one slot, sent as the command [action id, λ, sequence] with a new sequence number,
and the slot's object as the target ("target_position": its perceived p_W, "target_id": its
track id, both latched when the command is issued). The block then waits for the primitives'
"done" with that sequence before it looks at the scene again. λ per action: `heights` (action
-> m, or (action, kind) -> m), over the defaults DEFAULT_HEIGHTS; `heights_from_model` gives
the (action, kind) heights a learned model with Height prefers (Fig. 5.8b).
When the policy's action is on an empty slot (nothing would change: the task's outcome for an
empty slot), or `max_steps` actions were issued, the block stops ("status" says why).

Input ports
- "objects" (abstract): perception's tuple of `PerceivedObject` (track_id, descriptors, p_W,
  velocity).
- "done" (1), "sequence" (1): the ActionPrimitives outputs of the same names.
Output ports (all from the state: no direct feedthrough)
- "command" (3): [action id (systems.primitives.ACTIONS), λ (m), sequence] for the
  ActionPrimitives "command" input; [0, 0, NaN] (no command) before the first action.
- "target_position" (3): the commanded object's perceived world position (NaN before any).
- "target_id" (1): its track id (-1 before any), for ObjectPerception's "target_id".
- "task_state" (abstract str): the last settled task state ("" before the first).
- "done" (1): 1 when the settled task state is the cleared state or `invalid`.
- "steps" (1): the number of actions issued.
- "status" (abstract str): "observing" (waiting for the scene to settle), "acting"
  (waiting for the primitives), "done", "stalled" (policy acts on an empty slot),
  "max_steps".
State: one abstract `PolicyState`, updated by a periodic unrestricted update every
`period_sec` and by a forced update (`ExecuteForcedEvents`). Nothing on `self` but the
constructor's parameters.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Mapping, Sequence

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.model import AffordanceModel
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.queries import controller_optimisation
from baltazar_drake.affordances.variables import catalogue_entry
from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.taskspec import EMPTY, INVALID, SLOT_SEPARATOR, TaskSpec
from systems.affordance_block import StateCoder, as_discretizer, object_values
from systems.primitives import ACTIONS, STOP

DEFAULT_HEIGHTS = {"grasp": 0.03, "tap": 0.0, "touch": 0.02}
# Effects that make each action succeed, for `heights_from_model` (Fig. 5.8b: a long contact
# is a successful grasp).
DEFAULT_WANTED = {"grasp": {"Contact": "long"}, "tap": {"ObjVel": "fast"},
                  "touch": {"Contact": "long"}}
UNKNOWN = "?"
MATCHES = ("best", "exact")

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


@dataclasses.dataclass(frozen=True)
class Scene:
    """A perceived scene as the task sees it."""

    state: str                              # task state name
    contents: tuple[str, ...]               # per slot: kind, EMPTY or UNKNOWN
    objects: tuple                          # per slot: the PerceivedObject or None
    moving: bool


class SceneReader:
    """Perceived objects -> the task's state (module docstring, "Scene -> task state"): the
    one mapping from what Baltazar sees to a task state, for the PolicySystem and for
    naming the states of a demonstration Baltazar watches. Immutable."""

    def __init__(self, spec: TaskSpec, slots: Mapping[str, Sequence[float]], discretizer, *,
                 radius: float = 0.06, still_speed: float | None = None,
                 match: str = "best", owner: str = "SceneReader"):
        """`slots`: slot -> (x, y[, z]) of its centre in the world frame (the frame of the
        perceived p_W); `discretizer`: a Discretizer (or its JSON) with the variables the
        spec's object kinds use; `still_speed`: image speed above which a slot's object is
        "moving" (None: never)."""
        name = owner
        self._spec = spec
        missing = [s for s in spec.slots if s not in slots]
        if missing:
            raise BaltazarError(f"{name}: no position for slot(s) {missing}; slots given: "
                                f"{sorted(slots)}")
        self._slot_xy = np.array([np.asarray(slots[s], float)[:2] for s in spec.slots])
        if not np.all(np.isfinite(self._slot_xy)):
            raise BaltazarError(f"{name}: slot positions must be finite, got {dict(slots)}")
        if not radius > 0:
            raise BaltazarError(f"{name}: radius must be > 0, got {radius}")
        if match not in MATCHES:
            raise BaltazarError(f"{name}: match is one of {MATCHES}, not {match!r}")
        self._radius = float(radius)
        self._still_speed = None if still_speed is None else float(still_speed)
        self._match = match

        # The kinds as discretizer states: kind -> ((variable, accepted states), ...).
        discretizer = as_discretizer(discretizer)
        if discretizer is None:
            raise BaltazarError(f"{name}: a discretizer is needed to tell the object kinds "
                                f"from their descriptors")
        kinds = {}
        variables = []
        for kind, features in spec.objects.items():
            resolved = []
            for var, state in features.items():
                entry = catalogue_entry(var)
                vname = entry.name if entry is not None else var
                group = discretizer.group(vname)
                if group is None:
                    raise BaltazarError(f"{name}: object kind {kind!r} is defined by {var}, "
                                        "which the discretizer does not have (it has "
                                        f"{[v.name for v in discretizer.variables]})")
                accepted = tuple(s for s in (state, *spec.aliases.get(var, {}).get(state, ()))
                                 if s in group.variable.states)
                if not accepted:
                    raise BaltazarError(f"{name}: state {state!r} of {var} (object kind "
                                        f"{kind!r}) is not a state of the discretizer's {vname} "
                                        f"{list(group.variable.states)}; add an alias to the "
                                        "spec")
                resolved.append((vname, accepted))
                if vname not in variables:
                    variables.append(vname)
            kinds[kind] = tuple(resolved)
        self._kinds = kinds
        self._coder = StateCoder(discretizer, variables, owner=name)

    @property
    def spec(self) -> TaskSpec:
        return self._spec

    def kind(self, obj) -> str:
        """The object kind of a perceived object (UNKNOWN when it matches none)."""
        observed = self._coder.code(object_values(obj, "perceived object"))
        best, best_score = UNKNOWN, (0,)
        for kind, features in self._kinds.items():
            matches = tuple(int(observed.get(v) in accepted) for v, accepted in features)
            if all(matches):
                return kind
            score = (sum(matches), *matches)     # ties: the features listed first decide
            if self._match == "best" and score > best_score:
                best, best_score = kind, score
        return best

    def scene(self, objects) -> Scene:
        """The task state of a tuple of perceived objects (see the module docstring)."""
        n = len(self._spec.slots)
        nearest = [None] * n
        distance = [math.inf] * n
        for obj in objects or ():
            p = np.asarray(getattr(obj, "p_W", np.full(3, np.nan)), float).reshape(-1)
            if p.size < 2 or not np.all(np.isfinite(p[:2])):
                continue
            d = np.linalg.norm(self._slot_xy - p[:2], axis=1)
            k = int(np.argmin(d))
            if d[k] <= self._radius and d[k] < distance[k]:
                nearest[k], distance[k] = obj, float(d[k])
        contents = tuple(EMPTY if o is None else self.kind(o) for o in nearest)
        state = INVALID if UNKNOWN in contents else SLOT_SEPARATOR.join(contents)
        moving = False
        if self._still_speed is not None:
            for o in nearest:
                v = np.asarray(getattr(o, "velocity", np.zeros(2)), float) if o is not None \
                    else np.zeros(2)
                if np.all(np.isfinite(v)) and float(np.linalg.norm(v)) > self._still_speed:
                    moving = True
        return Scene(state, contents, tuple(nearest), moving)


def check_policy(policy: Mapping, spec: TaskSpec, owner: str = "policy") -> dict[str, str]:
    """The policy as {state: action} (a BIRL result's JSON gives its "policy"), checked
    against the task: every state is one of its states, every state but the cleared one and
    `invalid` has an action, every action is one of its actions."""
    if isinstance(policy, Mapping) and isinstance(policy.get("policy"), Mapping):
        policy = policy["policy"]
    if not isinstance(policy, Mapping):
        raise BaltazarError(f"{owner}: a policy maps task states to actions, not "
                            f"{type(policy).__name__}")
    policy = {str(k): str(v) for k, v in policy.items()}
    unknown = [s for s in policy if s not in spec.states]
    if unknown:
        raise BaltazarError(f"{owner}: {unknown[0]!r} is not a state of task {spec.name!r} "
                            f"(its states are {list(spec.states)})")
    for state in spec.states:
        if state in (spec.cleared_state, INVALID):
            continue
        if state not in policy:
            raise BaltazarError(f"{owner}: the policy has no action for state {state!r} of "
                                f"task {spec.name!r}")
        if policy[state] not in spec.actions:
            raise BaltazarError(f"{owner}: the policy's action {policy[state]!r} in "
                                f"state {state!r} is not an action of task {spec.name!r} "
                                f"({list(spec.actions)})")
    return policy


class PolicySystem(LeafSystem):
    """Carries out a task policy with the ActionPrimitives (see the module docstring)."""

    def __init__(self, policy: Mapping, spec: TaskSpec, slots: Mapping[str, Sequence[float]],
                 discretizer, *, heights: Mapping | None = None, radius: float = 0.06,
                 settle_sec: float = 0.5, period_sec: float = 0.1,
                 still_speed: float | None = None, max_steps: int | None = None,
                 match: str = "best", action_ids: Mapping[str, int] | None = None,
                 first_sequence: int = 1):
        """`policy`: task state -> MDP action (or a BIRL result's JSON with "policy");
        `slots`: slot -> (x, y[, z]) of its centre in the world frame, the frame of the
        perceived p_W (e.g. `station.slot_position(slot)`); `discretizer`: a Discretizer (or
        its JSON) with the variables the spec's object kinds use."""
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
        self._heights = {**DEFAULT_HEIGHTS, **dict(heights or {})}
        action_heights(spec, self._heights)      # a λ for every action on every kind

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
        """The PolicyState in a context of this system."""
        return context.get_abstract_state(self._state_index).get_value()

    def height(self, net_action: str, kind: str) -> float:
        """λ for a network action on an object kind."""
        return _height(self._heights, net_action, kind, "PolicySystem")

    # ------------------------------------------------------------------ the scene
    def kind(self, obj) -> str:
        """The object kind of a perceived object (SceneReader.kind)."""
        return self._reader.kind(obj)

    def scene(self, objects) -> Scene:
        """The task state of a tuple of perceived objects (SceneReader.scene)."""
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


def _height(heights: Mapping, net_action: str, kind: str, source: str) -> float:
    value = heights.get((net_action, kind), heights.get(net_action))
    if value is None:
        raise BaltazarError(f"{source}: no height (λ) for {net_action!r} on {kind!r}; pass "
                            "heights")
    return float(value)


def action_heights(spec: TaskSpec, heights: Mapping | None = None
                   ) -> dict[tuple[str, str], float]:
    """(network action, object kind) -> the λ (m) PolicySystem performs it with, for every
    action and kind of the task: `heights` per (action, kind), else per action, else
    DEFAULT_HEIGHTS. What the task MDP conditions its actions on (`build_task_mdp`)."""
    given = {**DEFAULT_HEIGHTS, **dict(heights or {})}
    return {(a, kind): _height(given, a, kind, spec.source)
            for a in sorted({a for a, _ in spec.actions.values()}) for kind in spec.objects}


def _height_grid(discretizer, parameter: str, owner: str):
    """The discretizer's grid group of `parameter` (its λ bins), or a clear error."""
    discretizer = as_discretizer(discretizer)
    group = discretizer.group(parameter) if discretizer is not None else None
    if getattr(group, "edges", None) is None:
        raise BaltazarError(f"{owner}: the discretizer has no grid for {parameter!r} (its λ "
                            "bins)")
    return group


def height_parameters(spec: TaskSpec, heights: Mapping | None, discretizer,
                      parameter: str = "Height") -> dict[tuple[str, str], dict[str, str]]:
    """`build_task_mdp`'s parameters for the actions as PolicySystem performs them: each
    (action, kind) at the `parameter` state (bin) of its λ (`action_heights`)."""
    group = _height_grid(discretizer, parameter, "height_parameters")
    return {pair: {parameter: group.state(lam)}
            for pair, lam in action_heights(spec, heights).items()}


def heights_from_model(model: AffordanceModel | BayesNet | InferenceEngine, spec: TaskSpec,
                       discretizer, wanted: Mapping[str, Mapping[str, str]] | None = None,
                       parameter: str = "Height", over: str = "Size"
                       ) -> dict[tuple[str, str], float]:
    """(network action, object kind) -> λ (m): the most probable state of `parameter` given
    the action, the effects wanted of it (DEFAULT_WANTED) and the kind's `over` feature
    (`controller_optimisation`, Fig. 5.8b), as the centre of that state's bin in the
    discretizer's grid. Pairs the model cannot answer (a kind without `over`, wanted effects
    impossible for it, every λ equally likely to give them, e.g. a network where Height has
    no edge) are left out, so PolicySystem falls back to the action's height."""
    if isinstance(model, AffordanceModel):
        model = model.network
    engine = model if isinstance(model, InferenceEngine) else InferenceEngine(model)
    net = engine.net
    group = _height_grid(discretizer, parameter, "heights_from_model")
    edges = group.edges
    wanted = DEFAULT_WANTED if wanted is None else wanted
    names = spec.names
    out = {}
    for net_action in sorted({a for a, _ in spec.actions.values()}):
        if net_action not in wanted:
            continue
        try:
            given = names.evidence(net, {spec.action_variable: net_action,
                                         **wanted[net_action]})
            table = controller_optimisation(engine, parameter, given, over)
        except BaltazarError:
            continue
        for kind, features in spec.objects.items():
            if over not in features:
                continue
            state = names.state(net, over, features[over])
            if state not in table or np.ptp(table[state].probabilities) <= 1e-9:
                continue     # impossible, or every λ alike: the model has no preference
            best = table[state].argmax()[0]
            if best not in group.variable.states:
                raise BaltazarError(f"heights_from_model: the network's {parameter} state "
                                    f"{best!r} is not one of the discretizer's "
                                    f"{list(group.variable.states)}")
            k = group.variable.code(best)
            out[(net_action, kind)] = float((edges[k] + edges[k + 1]) / 2)
    return out
