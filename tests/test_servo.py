"""VisualServoController alone: inputs fixed with FixValue, forced updates standing for
its periodic ones, the arm state fed back as a perfect joint tracker would."""

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator

from baltazar_drake.errors import BaltazarError
from systems.scenario import HEAD_JOINTS, RobotConfig
from systems.servo import HOLD, POSTURE, SERVO, ServoParams, VisualServoController

HOME = np.array(RobotConfig().initial_arm)
TARGET = np.array([0.40, -0.06, 0.725])       # a small object at the table region's centre


@pytest.fixture(scope="module")
def servo():
    return VisualServoController()


def fresh(servo, q=HOME, **inputs):
    context = servo.CreateDefaultContext()
    servo.GetInputPort("arm.state").FixValue(context, np.concatenate([q, np.zeros(6)]))
    for name, value in inputs.items():
        servo.GetInputPort(name).FixValue(context, np.atleast_1d(np.asarray(value, float)))
    return context


def step(servo, context, n=1, feed_back=True):
    """n forced updates; the measured arm follows the command exactly when feed_back."""
    for _ in range(n):
        servo.ExecuteForcedEvents(context)
        if feed_back:
            q = servo.GetOutputPort("arm.position").Eval(context)
            servo.GetInputPort("arm.state").FixValue(context, np.concatenate([q, np.zeros(6)]))
    return servo.GetOutputPort("arm.position").Eval(context).copy()


def hand(servo, context):
    return servo.hand_point(servo.GetOutputPort("arm.position").Eval(context))


def test_ports(servo):
    inputs = {"arm.state": 12, "target_position": 3, "servo_mode": 1,
              "hand_target_offset": 3, "hand_speed": 1, "arm_posture": 6,
              "track_target": 1}
    assert {servo.get_input_port(i).get_name(): servo.get_input_port(i).size()
            for i in range(servo.num_input_ports())} == inputs
    outputs = {"arm.position": 6, "head.position": 4, "hand_error": 1,
               "posture_error": 1, "target": 3}
    assert {servo.get_output_port(i).get_name(): servo.get_output_port(i).size()
            for i in range(servo.num_output_ports())} == outputs
    assert not servo.HasAnyDirectFeedthrough()     # outputs from the state only


def test_hold_without_commands(servo):
    context = fresh(servo)
    assert np.allclose(step(servo, context, 5), HOME)
    assert np.all(np.isnan(servo.GetOutputPort("target").Eval(context)))


def test_servo_moves_the_hand_towards_the_target_in_a_few_updates(servo):
    offset = np.array([0.0, 0.0, 0.05])
    speed = 0.15
    context = fresh(servo, target_position=TARGET, servo_mode=SERVO,
                    hand_target_offset=offset, hand_speed=speed)
    goal = TARGET + offset
    p = servo.hand_point(HOME)
    distances = [np.linalg.norm(goal - p)]
    for _ in range(10):
        step(servo, context)
        p_next = hand(servo, context)
        # At most the speed limit, towards the goal.
        assert np.linalg.norm(p_next - p) <= speed * servo.params.period * 1.05 + 1e-9
        distances.append(np.linalg.norm(goal - p_next))
        p = p_next
    assert np.all(np.diff(distances) < 0)
    assert distances[0] - distances[-1] > 0.8 * speed * 10 * servo.params.period
    # ... and reaches it, the hand pointing down, hand_error reporting the gap.
    step(servo, context, 300)
    q = servo.GetOutputPort("arm.position").Eval(context)
    assert np.linalg.norm(servo.hand_point(q) - goal) < 1e-3
    assert servo.GetOutputPort("hand_error").Eval(context)[0] < 1e-3
    plant = servo.robot_plant
    plant_context = plant.CreateDefaultContext()
    for name, value in zip(("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow",
                            "wrist_roll", "wrist_pitch"), q):
        plant.GetJointByName(name).set_angle(plant_context, value)
    z_hand = plant.CalcRelativeTransform(plant_context, plant.world_frame(),
                                         plant.GetFrameByName("hand")).rotation().col(2)
    assert z_hand[2] > np.cos(np.radians(2))


def test_hand_error_is_measured_from_the_arm_state(servo):
    context = fresh(servo, target_position=TARGET, servo_mode=SERVO,
                    hand_target_offset=[0, 0, 0.05])
    step(servo, context, 3, feed_back=False)       # the arm does not move
    error = servo.GetOutputPort("hand_error").Eval(context)[0]
    assert error == pytest.approx(np.linalg.norm(TARGET + [0, 0, 0.05]
                                                 - servo.hand_point(HOME)), abs=1e-9)
    # The command is leashed to the measured posture.
    step(servo, context, 500, feed_back=False)
    q = servo.GetOutputPort("arm.position").Eval(context)
    assert np.max(np.abs(q - HOME)) <= servo.params.leash + 1e-9


def test_goal_height_is_clamped_above_the_table(servo):
    context = fresh(servo, target_position=TARGET, servo_mode=SERVO,
                    hand_target_offset=[0, 0, -0.2], hand_speed=0.3)
    step(servo, context, 400)
    p = hand(servo, context)
    assert p[2] == pytest.approx(servo.params.min_hand_z, abs=1e-3)
    assert np.allclose(p[:2], TARGET[:2], atol=1e-3)


def test_unknown_target_holds(servo):
    context = fresh(servo, target_position=[np.nan] * 3, servo_mode=SERVO)
    assert np.allclose(step(servo, context, 5), HOME)
    assert np.isnan(servo.GetOutputPort("hand_error").Eval(context)[0])
    assert np.allclose(servo.GetOutputPort("head.position").Eval(context),
                       RobotConfig().initial_head)


def test_target_is_latched_when_tracking_stops(servo):
    context = fresh(servo, target_position=TARGET, servo_mode=HOLD)
    step(servo, context)
    assert np.allclose(servo.GetOutputPort("target").Eval(context), TARGET)
    servo.GetInputPort("track_target").FixValue(context, [0.0])
    servo.GetInputPort("target_position").FixValue(context, TARGET + 0.1)
    step(servo, context, 3)
    assert np.allclose(servo.GetOutputPort("target").Eval(context), TARGET)
    servo.GetInputPort("track_target").FixValue(context, [1.0])
    step(servo, context)
    assert np.allclose(servo.GetOutputPort("target").Eval(context), TARGET + 0.1)


def test_posture_mode_moves_in_joint_space_at_the_posture_speed(servo):
    goal = HOME + np.array([0.3, -0.1, 0.2, -0.4, 0.2, 0.1])
    context = fresh(servo, servo_mode=POSTURE, arm_posture=goal)
    q1 = step(servo, context)
    largest = servo.params.posture_speed * servo.params.period
    assert np.max(np.abs(q1 - HOME)) == pytest.approx(largest)
    assert np.allclose((q1 - HOME) / np.linalg.norm(q1 - HOME),
                       (goal - HOME) / np.linalg.norm(goal - HOME))  # a straight line
    step(servo, context, 100)
    assert np.allclose(servo.GetOutputPort("arm.position").Eval(context), goal)
    step(servo, context)
    assert servo.GetOutputPort("posture_error").Eval(context)[0] < 1e-9


@pytest.mark.parametrize("target", [TARGET, [0.55, 0.15, 0.75], [0.30, -0.25, 0.71],
                                    [0.70, 0.0, 0.80]])
def test_gaze_puts_both_optical_axes_on_the_target(servo, target):
    q_head = servo.gaze_angles(target)
    plant = servo.robot_plant
    context = plant.CreateDefaultContext()
    for name, value in zip(HEAD_JOINTS, q_head):
        plant.GetJointByName(name).set_angle(context, value)
    for eye in ("left_eye", "right_eye"):
        X_WC = plant.CalcRelativeTransform(context, plant.world_frame(),
                                           plant.GetFrameByName(f"{eye}_camera"))
        to_target = np.asarray(target) - X_WC.translation()
        to_target /= np.linalg.norm(to_target)
        assert X_WC.rotation().col(2) @ to_target > np.cos(np.radians(0.01)), eye


def test_head_command_turns_to_the_target_rate_limited(servo):
    target = np.array([0.55, 0.15, 0.75])
    context = fresh(servo, target_position=target)
    h0 = servo.GetOutputPort("head.position").Eval(context).copy()
    step(servo, context)
    h1 = servo.GetOutputPort("head.position").Eval(context).copy()
    assert np.max(np.abs(h1 - h0)) == pytest.approx(servo.params.head_speed
                                                     * servo.params.period)
    step(servo, context, 200)
    assert np.allclose(servo.GetOutputPort("head.position").Eval(context),
                       servo.gaze_angles(target))


def test_initialization_starts_from_the_measured_arm(servo):
    q = HOME + 0.1
    context = fresh(servo, q=q)
    assert np.allclose(servo.GetOutputPort("arm.position").Eval(context), HOME)
    simulator = Simulator(servo, context)
    simulator.Initialize()
    assert np.allclose(servo.GetOutputPort("arm.position").Eval(context), q)
    simulator.AdvanceTo(0.1)        # periodic updates at 100 Hz, HOLD
    assert np.allclose(servo.GetOutputPort("arm.position").Eval(context), q)


def test_contexts_are_independent(servo):
    a = fresh(servo, target_position=TARGET, servo_mode=SERVO)
    b = fresh(servo)
    step(servo, a, 20)
    assert np.allclose(servo.GetOutputPort("arm.position").Eval(b), HOME)
    assert not np.allclose(servo.GetOutputPort("arm.position").Eval(a), HOME)
    assert np.allclose(servo.GetOutputPort("arm.position").Eval(a.Clone()),
                       servo.GetOutputPort("arm.position").Eval(a))


def test_bad_inputs_are_reported():
    servo = VisualServoController(ServoParams(period=0.02))
    context = servo.CreateDefaultContext()
    with pytest.raises(BaltazarError, match="'arm.state' is not connected"):
        servo.ExecuteForcedEvents(context)
    context = fresh(servo, servo_mode=7)
    with pytest.raises(BaltazarError, match="unknown servo_mode 7"):
        servo.ExecuteForcedEvents(context)
    with pytest.raises(BaltazarError, match="period"):
        VisualServoController(ServoParams(period=0))
