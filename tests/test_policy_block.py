"""PolicySystem alone (inputs fixed, forced updates at chosen times), and in a small loop with
the ActionPrimitives."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource
from pydrake.common.value import Value

from test_policy_execution import SLOTS, obj, sorting_policy
from test_policy_execution import discretizer, spec  # noqa: F401  (the module's fixtures)

from baltazar_drake.affordances.synthetic import playground_network
from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.policy_execution import (POLICY_HEIGHTS, action_heights,
                                                       heights_from_model)
from systems.policy_block import PolicySystem
from systems.primitives import DONE, GRASP, TAP, TOUCH, ActionPrimitives

SETTLE = 0.5


@pytest.fixture(scope="module")
def block(spec, discretizer):
    return PolicySystem(sorting_policy(spec), spec, SLOTS, discretizer, settle_sec=SETTLE)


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
                                  [GRASP, POLICY_HEIGHTS["grasp"], 1])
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
                                  [TAP, POLICY_HEIGHTS["tap"], 2])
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


def test_bad_arguments(spec, discretizer):
    policy = sorting_policy(spec)
    with pytest.raises(BaltazarError, match="PolicySystem: the policy has no action"):
        PolicySystem({k: v for k, v in policy.items() if k != "box|box"}, spec, SLOTS,
                     discretizer)
    with pytest.raises(BaltazarError, match="PolicySystem: no position for slot"):
        PolicySystem(policy, spec, {"left": (0.4, 0.0)}, discretizer)
    block = PolicySystem(policy, spec, SLOTS, discretizer)
    context = block.CreateDefaultContext()
    with pytest.raises(BaltazarError, match="objects"):
        at(block, context, 0.0)


def test_the_block_acts_with_the_action_heights(spec, discretizer):
    given = {"touch": 0.05, ("touch", "big_ball"): 0.01, ("grasp", "box"): 0.02}
    block = PolicySystem(sorting_policy(spec), spec, SLOTS, discretizer, heights=given)
    assert all(block.height(a, k) == value
               for (a, k), value in action_heights(spec, given).items())
    heights = heights_from_model(playground_network(), spec, discretizer)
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
