"""Carrying out a task policy without Drake: the scene's task state, the policy checked, the
λ of each action (imitation/policy_execution.py)."""

import dataclasses

import numpy as np
import pytest

from test_discretize import make_trials
from test_state_coder import descriptors, perceived

from baltazar_drake.affordances.discretize import Discretizer
from baltazar_drake.affordances.synthetic import GOOD_HEIGHTS, playground_network
from baltazar_drake.affordances.variables import ACTION_NAMES
from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.policy_execution import (POLICY_HEIGHTS, SceneReader,
                                                       action_heights, check_policy,
                                                       height_parameters, heights_from_model)
from baltazar_drake.imitation.taskspec import INVALID, load_task_spec

SLOTS = {"left": (0.40, 0.04), "right": (0.40, -0.15)}
KINDS = {"box": ("box", 0.040, "green1"), "small_ball": ("ball", 0.040, "yellow"),
         "big_ball": ("ball", 0.110, "blue")}


@pytest.fixture(scope="module")
def spec():
    return load_task_spec("recycling")


@pytest.fixture(scope="module")
def discretizer():
    return Discretizer.fit(make_trials(), seed=0)


@pytest.fixture(scope="module")
def reader(spec, discretizer):
    return SceneReader(spec, SLOTS, discretizer)


def sorting_policy(spec):
    """The recycling rule: act on the left slot first; box -> grasp, small ball -> tap,
    big ball -> touch (an empty left slot: act on the right)."""
    verb = {"box": "Gr", "small_ball": "Tp", "big_ball": "Tc"}
    policy = {}
    for state in spec.states:
        if state == INVALID:
            policy[state] = "TcL"
            continue
        left, right = state.split("|")
        policy[state] = verb[left] + "L" if left != "empty" else (
            verb[right] + "R" if right != "empty" else "TcL")
    return policy


def obj(track_id, kind, slot=None, xy=None, z=0.74, **kw):
    xy = SLOTS[slot] if slot is not None else xy
    values = descriptors(*KINDS[kind]) if isinstance(kind, str) else kind
    return perceived(track_id, values, (xy[0], xy[1], z), **kw)


def test_kinds(reader):
    for kind in KINDS:
        assert reader.kind(obj(1, kind, "left")) == kind
    assert reader.kind(perceived(1, descriptors("box", 0.070, "blue"))) == "box"  # medium box
    assert reader.kind(perceived(1, descriptors("box", 0.110, "blue"))) == "box"
    # A medium ball matches both ball kinds on Shape: the first in the spec's order.
    assert reader.kind(perceived(1, descriptors("ball", 0.070, "blue"))) == "big_ball"


def test_scene_to_task_state(reader, spec, discretizer):
    scene = reader.scene((obj(1, "box", "left"), obj(2, "small_ball", "right")))
    assert scene.state == "box|small_ball" and scene.contents == ("box", "small_ball")
    assert scene.objects[0].track_id == 1 and scene.objects[1].track_id == 2
    assert reader.scene(()).state == "empty|empty"
    assert reader.scene((obj(1, "big_ball", "right"),)).state == "empty|big_ball"
    # Outside every slot's radius, or without a 3-D position: not in a slot.
    far = obj(3, "box", xy=(0.60, 0.30))
    unseen = perceived(4, descriptors(*KINDS["box"]), (np.nan, np.nan, np.nan))
    assert reader.scene((far, unseen)).state == "empty|empty"
    # Two objects in a slot: the nearest is the slot's.
    x, y = SLOTS["left"]
    near, off = obj(5, "small_ball", xy=(x + 0.01, y)), obj(6, "box", xy=(x + 0.05, y))
    assert reader.scene((off, near)).state == "small_ball|empty"
    # An object that matches no kind's feature: the invalid state.
    strange = descriptors("ball", 0.070, "blue")        # a medium ball: no exact kind
    exact = SceneReader(spec, SLOTS, discretizer, match="exact")
    assert exact.scene((obj(7, strange, "left"),)).state == INVALID
    # Moving: a slot object faster in the image than still_speed.
    watchful = SceneReader(spec, SLOTS, discretizer, still_speed=5.0)
    fast = dataclasses.replace(obj(8, "box", "left"), velocity=np.array([6.0, 0.0]))
    assert watchful.scene((fast,)).moving and not watchful.scene((obj(9, "box", "left"),)).moving
    at_limit = dataclasses.replace(obj(10, "box", "left"), velocity=np.array([3.0, 4.0]))
    assert not watchful.scene((at_limit,)).moving           # faster than, not as fast as


def test_bad_readers(spec, discretizer):
    with pytest.raises(BaltazarError, match="right"):
        SceneReader(spec, {"left": (0.4, 0.0)}, discretizer)
    with pytest.raises(BaltazarError, match="discretizer"):
        SceneReader(spec, SLOTS, None)
    with pytest.raises(BaltazarError, match="match is one of"):
        SceneReader(spec, SLOTS, discretizer, match="closest")


def test_check_policy(spec):
    policy = sorting_policy(spec)
    assert check_policy({"policy": policy, "reward": {}}, spec) == policy   # BIRL's JSON
    with pytest.raises(BaltazarError, match="no action for state 'box|box'"):
        check_policy({k: v for k, v in policy.items() if k != "box|box"}, spec)
    with pytest.raises(BaltazarError, match="'Jump' in state 'box|box' is not an action"):
        check_policy(dict(policy, **{"box|box": "Jump"}), spec)
    with pytest.raises(BaltazarError, match="'full|full' is not a state"):
        check_policy(dict(policy, **{"full|full": "GrL"}), spec)


def test_action_heights(spec, discretizer):
    given = {"touch": 0.05, ("touch", "big_ball"): 0.01, ("grasp", "box"): 0.02}
    heights = action_heights(spec, given)
    assert set(heights) == {(a, k) for a in ACTION_NAMES for k in spec.objects}
    assert heights[("touch", "big_ball")] == 0.01 and heights[("touch", "box")] == 0.05
    assert heights[("grasp", "box")] == 0.02
    assert heights[("grasp", "small_ball")] == POLICY_HEIGHTS["grasp"]
    assert heights[("tap", "box")] == POLICY_HEIGHTS["tap"]
    # The task MDP's parameters: each pair at the Height bin of its λ.
    grid = discretizer.group("Height")
    parameters = height_parameters(spec, given, discretizer)
    assert parameters == {pair: {"Height": grid.state(lam)} for pair, lam in heights.items()}
    low, high = grid.edges[0], grid.edges[-1]
    ends = height_parameters(spec, {"grasp": low - 1.0, "tap": high + 1.0}, discretizer)
    assert ends[("grasp", "box")] == {"Height": grid.variable.states[0]}
    assert ends[("tap", "box")] == {"Height": grid.variable.states[-1]}


def test_heights_from_model(spec, discretizer):
    heights = heights_from_model(playground_network(), spec, discretizer)
    edges = discretizer.group("Height").edges
    good = (edges[GOOD_HEIGHTS[0]], edges[GOOD_HEIGHTS[-1] + 1])   # where grasps hold
    for kind in ("box", "small_ball"):
        assert good[0] <= heights[("grasp", kind)] <= good[1]
    without_grid = Discretizer(tuple(g for g in discretizer.groups
                                     if g.variable.name != "Height"))
    with pytest.raises(BaltazarError, match="no grid for 'Height'"):
        heights_from_model(playground_network(), spec, without_grid)
