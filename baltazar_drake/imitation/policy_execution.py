"""Carrying out a task policy, without Drake: the task state of a perceived scene, the
policy checked against the task, the height λ each action is performed with (§5.3.3,
§5.5.3). `systems.policy_block.PolicySystem` runs these in the loop; the demonstrations of
`experiments/recycling_demos.py` name their states with `SceneReader`.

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
object is the task's `invalid` state. The state's name joins the slots' contents in the
spec's slot order (`box|small_ball`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Mapping, Sequence

import numpy as np

from baltazar_drake.affordances.discretize import as_discretizer
from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.model import AffordanceModel
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.queries import controller_optimisation
from baltazar_drake.affordances.state_coder import StateCoder, object_values
from baltazar_drake.affordances.variables import catalogue_entry
from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.taskspec import EMPTY, INVALID, SLOT_SEPARATOR, TaskSpec

# λ (m) a task policy performs each network action with when neither the caller nor a model
# gives one (`action_heights`).
POLICY_HEIGHTS = {"grasp": 0.03, "tap": 0.0, "touch": 0.02}
# Effects that make each action succeed, for `heights_from_model` (Fig. 5.8b: a long contact
# is a successful grasp).
DEFAULT_WANTED = {"grasp": {"Contact": "long"}, "tap": {"ObjVel": "fast"},
                  "touch": {"Contact": "long"}}
UNKNOWN = "?"
MATCHES = ("best", "exact")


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
    POLICY_HEIGHTS. What the task MDP conditions its actions on (`build_task_mdp`)."""
    given = {**POLICY_HEIGHTS, **dict(heights or {})}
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
