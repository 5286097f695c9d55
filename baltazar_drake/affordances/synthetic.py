"""A known affordance network over the chapter's variables (Table 5.2), to sample from.

It is the ground truth for tests (recover a known structure from its own data) and the
bundled data set for users without a robot: its CPDs follow what the chapter reports of the
real playground -- grasps of small objects at good heights give long contact, taps send
small balls off fast, touches barely move anything, colour has no effect.
"""

from __future__ import annotations

import itertools

import numpy as np

from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.variables import CATALOGUE, Dataset, Role, Variable

COLORS = ("blue", "green1", "green2", "yellow")


def _variables() -> tuple[Variable, ...]:
    out = []
    for e in CATALOGUE:
        states = COLORS if e.name == "Color" else e.state_names
        out.append(Variable(e.name, tuple(states), e.role))
    return tuple(out)


def _contact(action, shape, size, height) -> list[float]:
    """P(Contact = none, short, long): a grasp holds when the object fits the hand and the
    hand comes in at a good height (h3-h6); touches rest on the object; taps glance off."""
    if action == "grasp":
        fits = {"small": 0.95, "medium": 0.8, "big": 0.03}[size]
        if shape == "ball":
            fits *= 0.9
        at_height = 1.0 if 3 <= height <= 6 else 0.35
        hold = fits * at_height
        return [0.05 * (1 - hold), 0.95 * (1 - hold), hold]
    if action == "tap":
        return [0.15, 0.8, 0.05]
    return [0.05, 0.3, 0.65] if shape == "box" else [0.1, 0.45, 0.45]


def _obj_vel(action, shape, size) -> list[float]:
    """P(ObjVel = slow, medium, fast): tapped small balls fly, big ones and boxes less."""
    if action == "tap":
        if shape == "ball":
            return {"small": [0.05, 0.15, 0.8], "medium": [0.15, 0.4, 0.45],
                    "big": [0.3, 0.55, 0.15]}[size]
        return {"small": [0.3, 0.55, 0.15], "medium": [0.45, 0.45, 0.1],
                "big": [0.7, 0.25, 0.05]}[size]
    if action == "grasp":
        return [0.25, 0.7, 0.05] if size != "big" else [0.8, 0.18, 0.02]
    return [0.9, 0.08, 0.02]


HAND_VEL = {"grasp": [0.3, 0.6, 0.1], "tap": [0.05, 0.25, 0.7], "touch": [0.75, 0.2, 0.05]}


def _obj_hand_vel(action, obj_vel) -> list[float]:
    """P(ObjHandVel = slow, medium, fast): a held object moves with the hand; a tapped one
    leaves it at the speed it was sent."""
    if action == "grasp":
        return [0.8, 0.15, 0.05]
    if action == "tap":
        return {"slow": [0.5, 0.4, 0.1], "medium": [0.1, 0.6, 0.3],
                "fast": [0.05, 0.2, 0.75]}[obj_vel]
    return [0.85, 0.12, 0.03]


def playground_network() -> BayesNet:
    """The known network: Action, Shape, Size, Height -> Contact; Action, Shape, Size ->
    ObjVel; Action -> HandVel; Action, ObjVel -> ObjHandVel; Color and the roots uniform."""
    variables = _variables()
    idx = {v.name: i for i, v in enumerate(variables)}
    states = {v.name: v.states for v in variables}
    parents = {name: () for name in idx}
    parents["Contact"] = ("Action", "Shape", "Size", "Height")
    parents["ObjVel"] = ("Action", "Shape", "Size")
    parents["HandVel"] = ("Action",)
    parents["ObjHandVel"] = ("Action", "ObjVel")

    def table(name, fn):
        ps = parents[name]
        shape = tuple(len(states[p]) for p in ps) + (len(states[name]),)
        cpt = np.empty(shape)
        for combo in itertools.product(*(range(len(states[p])) for p in ps)):
            labels = [states[p][k] if p != "Height" else k for p, k in zip(ps, combo)]
            cpt[combo] = fn(*labels)
        return cpt

    cpts = {name: np.full(len(states[name]), 1.0 / len(states[name])) for name in idx}
    cpts["Contact"] = table("Contact", _contact)
    cpts["ObjVel"] = table("ObjVel", _obj_vel)
    cpts["HandVel"] = table("HandVel", lambda a: HAND_VEL[a])
    cpts["ObjHandVel"] = table("ObjHandVel", _obj_hand_vel)
    names = [v.name for v in variables]
    return BayesNet(variables, tuple(tuple(idx[p] for p in parents[n]) for n in names),
                    tuple(cpts[n] for n in names))


def playground_trials(n: int = 300, seed: int = 0) -> Dataset:
    """`n` trials sampled from the known network."""
    data = playground_network().sample(n, seed)
    return Dataset(data.variables, data.codes, f"<synthetic playground, seed {seed}>")


TRUE_ROOTS = tuple(v.name for v in _variables() if v.role is not Role.EFFECT)


def random_network(n_variables: int, seed: int, n_roots: int | None = None,
                   max_parents: int = 3, max_states: int = 4,
                   concentration: float = 0.5) -> BayesNet:
    """A random network for scaling studies: the first `n_roots` variables are
    interventional roots, every other node draws up to `max_parents` parents among earlier
    nodes, CPT rows are Dirichlet(concentration) draws (small values: strong effects)."""
    rng = np.random.default_rng(seed)
    n_roots = max(1, n_variables // 3) if n_roots is None else n_roots
    cards = rng.integers(2, max_states + 1, size=n_variables)
    variables = tuple(Variable(f"X{i}", tuple(f"s{k}" for k in range(c)),
                               Role.FEATURE if i < n_roots else Role.EFFECT)
                      for i, c in enumerate(cards))
    parents, cpts = [], []
    for i in range(n_variables):
        ps = () if i < n_roots else tuple(sorted(rng.choice(
            i, size=int(rng.integers(1, min(max_parents, i) + 1)), replace=False).tolist()))
        shape = tuple(int(cards[p]) for p in ps) + (int(cards[i]),)
        parents.append(ps)
        cpts.append(rng.dirichlet(np.full(cards[i], concentration),
                                  size=shape[:-1] or None).reshape(shape))
    return BayesNet(variables, tuple(parents), tuple(cpts))
