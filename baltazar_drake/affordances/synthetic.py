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
from baltazar_drake.affordances.variables import (CATALOGUE, HEIGHT_GRID, Dataset, Role,
                                                   Variable)

COLORS = ("blue", "green1", "green2", "yellow")
# The Height bins (codes) a grasp holds from: those in the middle of the λ range.
GOOD_HEIGHTS = tuple(k for k in range(HEIGHT_GRID) if 0.3 <= (k + 0.5) / HEIGHT_GRID <= 0.7)


def _variables() -> tuple[Variable, ...]:
    out = []
    for e in CATALOGUE:
        states = COLORS if e.name == "Color" else e.state_names
        out.append(Variable(e.name, tuple(states), e.role))
    return tuple(out)


def _contact(action, shape, size, height) -> list[float]:
    """P(Contact = none, short, long): a grasp holds when the object fits the hand and the
    hand comes in at a good height (GOOD_HEIGHTS); touches rest on the object; taps glance
    off."""
    if action == "grasp":
        fits = {"small": 0.95, "medium": 0.8, "big": 0.03}[size]
        if shape == "ball":
            fits *= 0.9
        at_height = 1.0 if height in GOOD_HEIGHTS else 0.35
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


def random_network(n_variables: int, seed: int, max_parents: int = 3, max_states: int = 4,
                   zero_fraction: float = 0.0, n_roots: int = 0) -> BayesNet:
    """A random network for tests and scaling studies: variables in a shuffled topological
    order, each with up to `max_parents` parents among earlier ones, except the first
    `n_roots` of the order, which are parentless interventional features. CPT rows are
    Dirichlet(1) draws with `zero_fraction` of the entries set to zero (each row keeps one
    positive entry)."""
    rng = np.random.default_rng(seed)
    cards = rng.integers(2, max_states + 1, size=n_variables)
    order = rng.permutation(n_variables)
    roots = set(order[:n_roots].tolist())
    variables = tuple(Variable(f"X{i}", tuple(f"s{k}" for k in range(card)),
                               Role.FEATURE if i in roots else Role.EFFECT)
                      for i, card in enumerate(cards))
    parents = [()] * n_variables
    for rank, v in enumerate(order):
        k = 0 if v in roots else min(rank, int(rng.integers(0, max_parents + 1)))
        parents[v] = tuple(sorted(int(p) for p in rng.choice(order[:rank], k, replace=False)))
    cpts = []
    for i, ps in enumerate(parents):
        shape = tuple(variables[p].cardinality for p in ps) + (variables[i].cardinality,)
        cpt = rng.dirichlet(np.ones(shape[-1]), size=shape[:-1])
        cpt[rng.random(shape) < zero_fraction] = 0.0
        keep = rng.integers(0, shape[-1], size=shape[:-1])[..., None]
        np.put_along_axis(cpt, keep, np.take_along_axis(cpt, keep, -1) + 0.1, -1)
        cpts.append(cpt / cpt.sum(axis=-1, keepdims=True))
    return BayesNet(variables, tuple(parents), tuple(cpts))
