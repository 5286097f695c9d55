"""PolicySystem alone (inputs fixed, forced updates at chosen times), and in a small loop with
the ActionPrimitives."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource
from pydrake.common.value import Value

from test_affordance_block import descriptors, perceived
from test_discretize import make_trials

from baltazar_drake.affordances.discretize import Discretizer
from baltazar_drake.affordances.synthetic import GOOD_HEIGHTS, playground_network
from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.taskspec import INVALID, load_task_spec
from systems.policy_block import (DEFAULT_HEIGHTS, PolicySystem, action_heights,
                                  height_parameters, heights_from_model)
from systems.primitives import DONE, GRASP, TAP, TOUCH, ActionPrimitives

SLOTS = {"left": (0.40, 0.04), "right": (0.40, -0.15)}
KINDS = {"box": ("box", 0.040, "green1"), "small_ball": ("ball", 0.040, "yellow"),
         "big_ball": ("ball", 0.110, "blue")}
SETTLE = 0.5


@pytest.fixture(scope="module")
def spec():
    return load_task_spec("recycling")


@pytest.fixture(scope="module")
def discretizer():
    return Discretizer.fit(make_trials(), seed=0)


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


@pytest.fixture(scope="module")
def block(spec, discretizer):
    return PolicySystem(sorting_policy(spec), spec, SLOTS, discretizer, settle_sec=SETTLE)


def obj(track_id, kind, slot=None, xy=None, z=0.74, **kw):
    xy = SLOTS[slot] if slot is not None else xy
    values = descriptors(*KINDS[kind]) if isinstance(kind, str) else kind
    return perceived(track_id, values, (xy[0], xy[1], z), **kw)


def at(block, context, t, objects=None, done=None, sequence=None):
    """Fix the inputs given and run the forced update at time t."""
    if objects is not None:
        block.GetInputPort("objects").FixValue(context, tuple(objects))
    if done is not None:
        block.GetInputPort("done").FixValue(context, [done])
    if sequence is not None:
        block.GetInputPort("sequence").FixValue(context, [sequence])
    context.SetTime(t)
    block.ExecuteForcedEvents(context)
    return context


def out(block, context, name):
    value = block.GetOutputPort(name).Eval(context)
    return value.copy() if isinstance(value, np.ndarray) else value


def fresh(block):
    context = block.CreateDefaultContext()
    block.GetInputPort("done").FixValue(context, [0.0])
    block.GetInputPort("sequence").FixValue(context, [math.nan])
    return context


def test_ports(block):
    inputs = {block.get_input_port(i).get_name() for i in range(block.num_input_ports())}
    outputs = {block.get_output_port(i).get_name() for i in range(block.num_output_ports())}
    assert inputs == {"objects", "done", "sequence"}
    assert outputs == {"command", "target_position", "target_id", "task_state", "done",
                       "steps", "status"}
    context = block.CreateDefaultContext()
    command = out(block, context, "command")
    assert command[0] == 0 and math.isnan(command[2])       # no command yet
    assert out(block, context, "task_state") == "" and out(block, context, "done")[0] == 0
    assert out(block, context, "target_id")[0] == -1
    assert np.isnan(out(block, context, "target_position")).all()
    # Outputs come from the state only: no direct feedthrough (no algebraic loop with the
    # primitives or perception).
    for i in range(block.num_output_ports()):
        for j in range(block.num_input_ports()):
            assert not block.HasDirectFeedthrough(j, i)


def test_kinds(block):
    for kind in KINDS:
        assert block.kind(obj(1, kind, "left")) == kind
    assert block.kind(perceived(1, descriptors("box", 0.070, "blue"))) == "box"   # medium box
    assert block.kind(perceived(1, descriptors("box", 0.110, "blue"))) == "box"
    # A medium ball matches both ball kinds on Shape: the first in the spec's order.
    assert block.kind(perceived(1, descriptors("ball", 0.070, "blue"))) == "big_ball"


def test_scene_to_task_state(block, discretizer):
    scene = block.scene((obj(1, "box", "left"), obj(2, "small_ball", "right")))
    assert scene.state == "box|small_ball"
    assert scene.objects[0].track_id == 1 and scene.objects[1].track_id == 2
    assert block.scene(()).state == "empty|empty"
    assert block.scene((obj(1, "big_ball", "right"),)).state == "empty|big_ball"
    # Outside every slot's radius, or without a 3-D position: not in a slot.
    far = obj(3, "box", xy=(0.60, 0.30))
    unseen = perceived(4, descriptors(*KINDS["box"]), (np.nan, np.nan, np.nan))
    assert block.scene((far, unseen)).state == "empty|empty"
    # Two objects in a slot: the nearest is the slot's.
    x, y = SLOTS["left"]
    near, off = obj(5, "small_ball", xy=(x + 0.01, y)), obj(6, "box", xy=(x + 0.05, y))
    assert block.scene((off, near)).state == "small_ball|empty"
    # An object that matches no kind's feature: the invalid state.
    strange = descriptors("ball", 0.070, "blue")        # a medium ball: no exact kind
    exact = PolicySystem(sorting_policy(block.spec), block.spec, SLOTS, discretizer,
                         match="exact")
    assert exact.scene((obj(7, strange, "left"),)).state == INVALID


def test_command_after_the_scene_settles(block):
    context = fresh(block)
    scene = (obj(11, "box", "left"), obj(12, "small_ball", "right"))
    at(block, context, 0.0, scene)
    at(block, context, SETTLE / 2)
    assert math.isnan(out(block, context, "command")[2])    # not settled yet
    assert out(block, context, "status") == "observing"
    at(block, context, SETTLE)
    assert out(block, context, "task_state") == "box|small_ball"
    np.testing.assert_array_equal(out(block, context, "command"),
                                  [GRASP, DEFAULT_HEIGHTS["grasp"], 1])
    np.testing.assert_allclose(out(block, context, "target_position"), scene[0].p_W)
    assert out(block, context, "target_id")[0] == 11
    assert out(block, context, "steps")[0] == 1 and out(block, context, "status") == "acting"
    assert out(block, context, "done")[0] == 0


def test_scene_change_restarts_the_settle_timer(block):
    context = fresh(block)
    at(block, context, 0.0, (obj(1, "box", "left"),))
    at(block, context, 0.4, (obj(1, "box", "left"), obj(2, "big_ball", "right")))
    at(block, context, 0.6)
    assert math.isnan(out(block, context, "command")[2])
    at(block, context, 0.9)
    assert out(block, context, "task_state") == "box|big_ball"
    assert out(block, context, "command")[0] == GRASP


def test_done_gives_the_next_command(block):
    context = fresh(block)
    at(block, context, 0.0, (obj(1, "box", "left"), obj(2, "small_ball", "right")))
    at(block, context, SETTLE)
    assert out(block, context, "command")[2] == 1
    # The grasp took the box away; while the primitives run, nothing new is issued.
    after = (obj(2, "small_ball", "right"),)
    at(block, context, 1.0, after, done=0.0, sequence=1)
    at(block, context, 2.0)
    assert out(block, context, "command")[2] == 1
    # A "done" of an older command does not count.
    at(block, context, 2.5, done=1.0, sequence=0)
    at(block, context, 3.5)
    assert out(block, context, "command")[2] == 1
    # Done with this sequence: settle again, then the next command.
    at(block, context, 4.0, done=1.0, sequence=1)
    assert out(block, context, "status") == "observing"
    at(block, context, 4.0 + SETTLE)
    assert out(block, context, "task_state") == "empty|small_ball"
    np.testing.assert_array_equal(out(block, context, "command"),
                                  [TAP, DEFAULT_HEIGHTS["tap"], 2])
    assert out(block, context, "target_id")[0] == 2
    assert out(block, context, "steps")[0] == 2
    # The tap sent the ball off: the table is clear, the task is done.
    at(block, context, 5.0, (), done=1.0, sequence=2)
    at(block, context, 5.0 + SETTLE)
    assert out(block, context, "task_state") == "empty|empty"
    assert out(block, context, "done")[0] == 1 and out(block, context, "status") == "done"
    assert out(block, context, "steps")[0] == 2
    history = block.policy_state(context).history
    assert [(s, a) for _, s, a in history] == [("box|small_ball", "GrL"),
                                               ("empty|small_ball", "TpR"),
                                               ("empty|empty", None)]


def test_empty_table_is_done(block):
    context = fresh(block)
    at(block, context, 0.0, ())
    at(block, context, SETTLE)
    assert out(block, context, "done")[0] == 1
    assert out(block, context, "task_state") == "empty|empty"
    assert math.isnan(out(block, context, "command")[2]) and out(block, context, "steps")[0] == 0
    # Done is final for this context.
    at(block, context, 1.0, (obj(1, "box", "left"),))
    at(block, context, 2.0)
    assert out(block, context, "done")[0] == 1 and out(block, context, "steps")[0] == 0


def test_two_contexts_are_independent(block):
    a, b = fresh(block), fresh(block)
    at(block, a, 0.0, (obj(1, "big_ball", "left"),))
    at(block, a, SETTLE)
    at(block, b, 0.0, ())
    assert out(block, a, "command")[0] == TOUCH and out(block, a, "steps")[0] == 1
    assert math.isnan(out(block, b, "command")[2]) and out(block, b, "steps")[0] == 0
    assert out(block, b, "status") == "observing"
    c = block.CreateDefaultContext()
    assert block.policy_state(c).steps == 0 and block.policy_state(c).task_state == ""


def test_heights_and_limits(spec, discretizer):
    policy = sorting_policy(spec)
    block = PolicySystem(policy, spec, SLOTS, discretizer, settle_sec=0.0, max_steps=1,
                         heights={"touch": 0.05, ("touch", "big_ball"): 0.01})
    context = fresh(block)
    at(block, context, 0.0, (obj(1, "big_ball", "left"), obj(2, "big_ball", "right")))
    np.testing.assert_array_equal(out(block, context, "command"), [TOUCH, 0.01, 1])
    at(block, context, 1.0, done=1.0, sequence=1)
    assert out(block, context, "status") == "max_steps"
    assert out(block, context, "steps")[0] == 1 and out(block, context, "done")[0] == 0
    # A policy acting on an empty slot would change nothing: the block stops.
    lazy = dict(policy, **{"empty|box": "GrL"})
    stalled = PolicySystem(lazy, spec, SLOTS, discretizer, settle_sec=0.0)
    context = fresh(stalled)
    at(stalled, context, 0.0, (obj(1, "box", "right"),))
    assert out(stalled, context, "status") == "stalled"
    assert math.isnan(out(stalled, context, "command")[2])
    # A BIRL result's JSON is accepted as the policy.
    wrapped = PolicySystem({"policy": policy, "reward": {}}, spec, SLOTS, discretizer)
    assert wrapped.policy == policy


def test_action_heights_are_the_ones_the_block_acts_with(spec, discretizer):
    given = {"touch": 0.05, ("touch", "big_ball"): 0.01, ("grasp", "box"): 0.02}
    heights = action_heights(spec, given)
    assert set(heights) == {(a, k) for a in ("grasp", "tap", "touch") for k in spec.objects}
    assert heights[("touch", "big_ball")] == 0.01 and heights[("touch", "box")] == 0.05
    assert heights[("grasp", "box")] == 0.02
    assert heights[("grasp", "small_ball")] == DEFAULT_HEIGHTS["grasp"]
    block = PolicySystem(sorting_policy(spec), spec, SLOTS, discretizer, heights=given)
    assert all(block.height(a, k) == value for (a, k), value in heights.items())
    # The task MDP's parameters: each pair at the Height bin of its λ.
    grid = discretizer.group("Height")
    parameters = height_parameters(spec, given, discretizer)
    assert parameters == {pair: {"Height": grid.state(lam)} for pair, lam in heights.items()}
    low, high = grid.edges[0], grid.edges[-1]
    ends = height_parameters(spec, {"grasp": low - 1.0, "tap": high + 1.0}, discretizer)
    assert ends[("grasp", "box")] == {"Height": grid.variable.states[0]}
    assert ends[("tap", "box")] == {"Height": grid.variable.states[-1]}


def test_bad_arguments(spec, discretizer):
    policy = sorting_policy(spec)
    with pytest.raises(BaltazarError, match="no action for state"):
        PolicySystem({k: v for k, v in policy.items() if k != "box|box"}, spec, SLOTS,
                     discretizer)
    with pytest.raises(BaltazarError, match="not an action"):
        PolicySystem(dict(policy, **{"box|box": "Jump"}), spec, SLOTS, discretizer)
    with pytest.raises(BaltazarError, match="right"):
        PolicySystem(policy, spec, {"left": (0.4, 0.0)}, discretizer)
    with pytest.raises(BaltazarError, match="discretizer"):
        PolicySystem(policy, spec, SLOTS, None)
    block = PolicySystem(policy, spec, SLOTS, discretizer)
    context = block.CreateDefaultContext()
    with pytest.raises(BaltazarError, match="objects"):
        at(block, context, 0.0)


def test_heights_from_model(spec, discretizer):
    heights = heights_from_model(playground_network(), spec, discretizer)
    edges = discretizer.group("Height").edges
    good = (edges[GOOD_HEIGHTS[0]], edges[GOOD_HEIGHTS[-1] + 1])   # where grasps hold
    for kind in ("box", "small_ball"):
        assert good[0] <= heights[("grasp", kind)] <= good[1]
    block = PolicySystem(sorting_policy(spec), spec, SLOTS, discretizer, heights=heights,
                         settle_sec=0.0)
    context = fresh(block)
    at(block, context, 0.0, (obj(1, "box", "left"),))
    assert out(block, context, "command")[1] == pytest.approx(heights[("grasp", "box")])


def test_loop_with_the_primitives(spec, discretizer):
    """Policy -> ActionPrimitives -> policy, objects fixed: the policy issues a command, waits
    for the primitives' done, issues the next; no algebraic loop."""
    builder = DiagramBuilder()
    policy = builder.AddNamedSystem("policy", PolicySystem(
        sorting_policy(spec), spec, SLOTS, discretizer, settle_sec=0.2, max_steps=2))
    primitives = builder.AddNamedSystem("primitives", ActionPrimitives())
    scene = (obj(1, "small_ball", "left"),)
    objects = builder.AddSystem(ConstantValueSource(Value[object](scene)))
    builder.Connect(objects.get_output_port(), policy.GetInputPort("objects"))
    builder.Connect(policy.GetOutputPort("command"), primitives.GetInputPort("command"))
    builder.Connect(primitives.GetOutputPort("done"), policy.GetInputPort("done"))
    builder.Connect(primitives.GetOutputPort("sequence"), policy.GetInputPort("sequence"))
    for name in ("hand_error", "posture_error"):
        builder.ExportInput(primitives.GetInputPort(name), name)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    for name in ("hand_error", "posture_error"):
        diagram.GetInputPort(name).FixValue(context, [0.0])
    simulator = Simulator(diagram, context)
    policy_context = policy.GetMyContextFromRoot(context)
    primitives_context = primitives.GetMyContextFromRoot(context)
    t = 0.0
    while t < 30.0 and policy.policy_state(policy_context).status != "max_steps":
        t += 0.5
        simulator.AdvanceTo(t)
    state = policy.policy_state(policy_context)
    assert state.status == "max_steps" and state.steps == 2
    assert state.sequence == 2 and state.action == TAP
    assert primitives.phase(primitives_context) == DONE
    assert primitives.GetOutputPort("sequence").Eval(primitives_context)[0] == 2
