"""ActionPrimitives alone: the Fig. 5.6 phase sequence under a fixed command with the
servo's errors and the tactile signal fixed, advancing time with a Simulator."""

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator

from baltazar_drake.errors import BaltazarError
from systems.primitives import (ACT, ACTIONS, APPROACH, DONE, GRASP, IDLE, INIT,
                                OBSERVE, PHASE_NAMES, RETURN, STOP, TAP, TOUCH,
                                ActionPrimitives, PrimitiveParams)
from systems.scenario import RobotConfig
from systems.servo import HOLD, POSTURE, SERVO

OUTPUTS = ("phase", "stage", "servo_mode", "hand_target_offset", "hand_speed",
           "track_target", "hand.position", "window", "looking", "record_features", "done",
           "sequence")


@pytest.fixture(scope="module")
def primitives():
    return ActionPrimitives()


def fresh(primitives, command=None, hand_error=0.0, posture_error=0.0, tactile=0.0):
    context = primitives.CreateDefaultContext()
    if command is not None:
        primitives.GetInputPort("command").FixValue(context, command)
    for name, value in (("hand_error", hand_error), ("posture_error", posture_error),
                        ("tactile", tactile)):
        if value is not None:
            primitives.GetInputPort(name).FixValue(context, [value])
    return context


def run(primitives, context, until, dt=0.01):
    """Samples every output each dt up to `until` (after the updates at that time)."""
    simulator = Simulator(primitives, context)
    log = []
    t = context.get_time()
    while t < until - 1e-9:
        t = round(t + dt, 9)
        simulator.AdvanceTo(t)
        log.append({"t": t, **{name: primitives.GetOutputPort(name).Eval(context).copy()
                               for name in OUTPUTS}})
    return log


def phases(log):
    """The phases in the order visited (consecutive repeats removed)."""
    seq = []
    for row in log:
        phase = int(row["phase"][0])
        if not seq or seq[-1] != phase:
            seq.append(phase)
    return seq


def test_ports(primitives):
    assert {primitives.get_input_port(i).get_name()
            for i in range(primitives.num_input_ports())} == {
        "command", "hand_error", "posture_error", "tactile"}
    sizes = {primitives.get_output_port(i).get_name(): primitives.get_output_port(i).size()
             for i in range(primitives.num_output_ports())}
    assert sizes == {"servo_mode": 1, "hand_target_offset": 3, "hand_speed": 1,
                     "arm_posture": 6, "track_target": 1, "hand.position": 4, "phase": 1,
                     "stage": 1, "window": 1, "looking": 1, "record_features": 1, "done": 1,
                     "sequence": 1}
    assert not primitives.HasAnyDirectFeedthrough()


def test_idle_without_a_command(primitives):
    context = fresh(primitives)
    log = run(primitives, context, 0.5)
    assert phases(log) == [IDLE]
    assert log[-1]["servo_mode"][0] == HOLD and log[-1]["done"][0] == 0
    assert np.isnan(log[-1]["sequence"][0])
    assert np.allclose(log[-1]["hand.position"], RobotConfig().initial_hand)


@pytest.mark.parametrize("action", [GRASP, TAP, TOUCH])
def test_phase_sequence_when_every_stage_converges(primitives, action):
    lam = 0.04
    context = fresh(primitives, command=[action, lam, 1])
    log = run(primitives, context, 8.0)
    assert phases(log) == [INIT, APPROACH, ACT, RETURN, OBSERVE, DONE], [
        PHASE_NAMES[p] for p in phases(log)]
    p = primitives.params
    by_phase = {}
    for row in log:
        by_phase.setdefault(int(row["phase"][0]), []).append(row)
    # Init: open loop to the home posture, then the record window.
    assert all(r["servo_mode"][0] == POSTURE for r in by_phase[INIT])
    record = [r["t"] for r in log if r["record_features"][0] == 1]
    assert record and all(int(r["phase"][0]) == INIT for r in log
                          if r["record_features"][0] == 1)
    assert record[-1] - record[0] == pytest.approx(p.record_sec - 0.01, abs=0.015)
    assert max(r["t"] for r in by_phase[INIT]) < record[-1] + 0.015   # Init ends there
    # Approach: visual servoing, via point above the pre-action pose, then to it.
    approach = by_phase[APPROACH]
    assert all(r["servo_mode"][0] == SERVO for r in approach)
    offsets = [r["hand_target_offset"] for r in approach]
    pre = [0.0, p.tap_start_y if action == TAP else 0.0, lam]
    assert np.allclose(offsets[0], np.add(pre, [0, 0, p.via_height]))
    assert np.allclose(offsets[-1], pre)
    assert approach[0]["track_target"][0] == 1 and approach[-1]["track_target"][0] == 0
    # Act: the effect window is open; Act .. Observe: the target latched.
    for phase in (ACT, RETURN, OBSERVE):
        assert all(r["window"][0] == (phase == ACT) and r["track_target"][0] == 0
                   for r in by_phase[phase])
    assert all(r["window"][0] == 0 for r in by_phase[INIT] + by_phase[APPROACH])
    # The eyes rest while the arm returns home, and only then.
    assert all(r["looking"][0] == (int(r["phase"][0]) != RETURN) for r in log)
    assert all(r["done"][0] == (int(r["phase"][0]) == DONE) for r in log)
    assert log[-1]["done"][0] == 1 and log[-1]["sequence"][0] == 1
    # Return and Observe at home with the hand open.
    assert by_phase[OBSERVE][0]["servo_mode"][0] == POSTURE
    observe = by_phase[OBSERVE][-1]["t"] - by_phase[OBSERVE][0]["t"]
    assert observe == pytest.approx(p.observe_sec - 0.01, abs=0.015)


def test_act_stages_per_action(primitives):
    p = primitives.params
    closed = np.asarray(p.hand_closed)
    lam = 0.05
    # Grasp: descend with the hand open, close (hold), lift closed.
    log = run(primitives, fresh(primitives, command=[GRASP, lam, 1]), 6.0)
    act = [r for r in log if int(r["phase"][0]) == ACT]
    stages = sorted({int(r["stage"][0]) for r in act})
    assert stages == [0, 1, 2, 3]
    first = {s: next(r for r in act if int(r["stage"][0]) == s) for s in stages}
    assert np.allclose(first[0]["hand_target_offset"], [0, 0, lam + p.grasp_dz])
    assert np.allclose(first[0]["hand.position"], p.hand_grasp_open)
    assert first[1]["servo_mode"][0] == HOLD and np.allclose(first[1]["hand.position"], closed)
    assert np.allclose(first[2]["hand_target_offset"], [0, 0, lam + p.grasp_dz + p.lift_height])
    assert np.allclose(first[2]["hand.position"], closed)
    # Tap: the swipe through the object, fast.
    log = run(primitives, fresh(primitives, command=[TAP, lam, 1]), 4.0)
    swipe = next(r for r in log if int(r["phase"][0]) == ACT)
    assert np.allclose(swipe["hand_target_offset"], [0, p.tap_end_y, lam])
    assert swipe["hand_speed"][0] == p.tap_speed
    # Touch: down slowly; it rests on the first tactile contact.
    context = fresh(primitives, command=[TOUCH, lam, 1])
    while primitives.phase(context) != ACT:
        row = run(primitives, context, context.get_time() + 0.01)[-1]
    primitives.GetInputPort("hand_error").FixValue(context, [0.05])   # still above it
    assert int(row["stage"][0]) == 0
    assert np.allclose(row["hand_target_offset"], [0, 0, p.touch_bottom])
    assert row["hand_speed"][0] == p.touch_speed
    log = run(primitives, context, context.get_time() + 0.5)
    assert {int(r["stage"][0]) for r in log} == {0}
    primitives.GetInputPort("tactile").FixValue(context, [1.0])
    log = run(primitives, context, context.get_time() + 0.2)
    rest = [r for r in log if int(r["stage"][0]) == 1]
    assert rest and rest[0]["servo_mode"][0] == HOLD and int(rest[0]["phase"][0]) == ACT


def test_timeouts_carry_the_protocol_through_without_feedback(primitives):
    """No convergence signal (NaN errors, as with no target in view): every stage ends
    on its timeout, and the action is still Done in bounded time."""
    context = fresh(primitives, command=[GRASP, 0.05, 1], hand_error=np.nan,
                    posture_error=np.nan, tactile=None)
    log = run(primitives, context, 30.0, dt=0.05)
    assert phases(log) == [INIT, APPROACH, ACT, RETURN, OBSERVE, DONE]


def test_a_new_command_restarts_and_the_same_one_does_not(primitives):
    context = fresh(primitives, command=[TAP, 0.02, 7])
    log = run(primitives, context, 8.0)
    assert log[-1]["done"][0] == 1 and log[-1]["sequence"][0] == 7
    log = run(primitives, context, 8.5)                 # same command: stays Done
    assert phases(log) == [DONE]
    primitives.GetInputPort("command").FixValue(context, [GRASP, 0.05, 8])
    log = run(primitives, context, 9.0)
    assert phases(log)[0] == INIT and log[-1]["sequence"][0] == 8
    # A new command in the middle of an action aborts it and starts over.
    primitives.GetInputPort("command").FixValue(context, [TOUCH, 0.03, 9])
    log = run(primitives, context, 9.05)
    assert phases(log) == [INIT] and log[-1]["sequence"][0] == 9
    # Stop: idle, holding.
    primitives.GetInputPort("command").FixValue(context, [STOP, 0.0, 10])
    log = run(primitives, context, 9.2)
    assert phases(log) == [IDLE] and log[-1]["servo_mode"][0] == HOLD


def test_bad_command_is_reported(primitives):
    context = fresh(primitives, command=[5, 0.02, 1])
    with pytest.raises(BaltazarError, match="bad command"):
        primitives.ExecuteForcedEvents(context)
    context = fresh(primitives, command=[GRASP, np.nan, 1])
    with pytest.raises(BaltazarError, match="bad command"):
        primitives.ExecuteForcedEvents(context)
    # A NaN sequence is no command.
    context = fresh(primitives, command=[GRASP, 0.02, np.nan])
    primitives.ExecuteForcedEvents(context)
    assert primitives.phase(context) == IDLE


def test_contexts_are_independent(primitives):
    a = fresh(primitives, command=[GRASP, 0.05, 1])
    b = fresh(primitives)
    run(primitives, a, 1.0)
    assert primitives.phase(a) != IDLE and primitives.phase(b) == IDLE
    assert ACTIONS == {"stop": 0, "grasp": 1, "tap": 2, "touch": 3}


def test_params_are_copied():
    params = PrimitiveParams(observe_sec=0.2)
    primitives = ActionPrimitives(params)
    params.observe_sec = 5.0
    assert primitives.params.observe_sec == 0.2
    with pytest.raises(BaltazarError, match="period"):
        ActionPrimitives(PrimitiveParams(period=0.0))
