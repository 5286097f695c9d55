"""The demonstrator's systems alone (systems/demonstrator.py), inputs fixed with FixValue:
the Demonstrator's script (phases, windows, references) and forces, the GloveTracker,
the WatchTarget; and the hand model's glove colour."""

import colorsys
import math
import re

import numpy as np
import pytest

from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialVelocity

from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.pipeline import HandMarker, PerceivedObject
from systems.demonstrator import (GLOVE, GLOVE_HUE_DEG, GRIP_POINT_H, TIP_BELOW_GRIP,
                                  DemonstratorParams, Demonstrator, GloveTracker,
                                  WatchTarget, hand_yaw_for)
from systems.objects import COLOR_HUES_DEG, object_extent
from systems.primitives import (ACT, APPROACH, DONE, GRASP, IDLE, INIT, OBSERVE, RETURN,
                                STOP, TAP, TOUCH)
from systems.scenario import HAND_HUE_DEG, MODELS_DIR, SCENARIOS_DIR, load_scenario
from systems.station import MakeBaltazarStation

OBJECT = "box_blue_small"
P_OBJECT = np.array([0.40, 0.0, 0.725])
YAW_OBJECT = math.radians(30.0)


@pytest.fixture(scope="module")
def station():
    return MakeBaltazarStation(load_scenario(SCENARIOS_DIR / "demonstration.yaml"))


@pytest.fixture(scope="module")
def demonstrator(station):
    return Demonstrator.FromStation(station)


def body_poses(station, palm_pose=None, obj=OBJECT, p_obj=P_OBJECT, yaw=YAW_OBJECT):
    """Poses of every body as the station's "body_poses": the default ones, the object
    at (p_obj, yaw) and the palm (with its fingers) at `palm_pose`."""
    plant = station.plant
    context = plant.CreateDefaultContext()
    plant.SetFreeBodyPose(context, station.object_body(obj),
                          RigidTransform(RollPitchYaw(0, 0, yaw), p_obj))
    if palm_pose is not None:
        palm = plant.GetBodyByName("palm", plant.GetModelInstanceByName("demonstrator"))
        plant.SetFreeBodyPose(context, palm, palm_pose)
    return [RigidTransform(plant.EvalBodyPoseInWorld(context, plant.get_body(i)))
            for i in _indices(plant)]


def _indices(plant):
    from pydrake.multibody.tree import BodyIndex
    return [BodyIndex(i) for i in range(plant.num_bodies())]


def fixed_context(station, demonstrator, command=None, palm_pose=None, obj=OBJECT):
    context = demonstrator.CreateDefaultContext()
    demonstrator.GetInputPort("body_poses").FixValue(context, body_poses(station,
                                                                        palm_pose, obj))
    demonstrator.GetInputPort("body_spatial_velocities").FixValue(
        context, [SpatialVelocity.Zero()] * station.plant.num_bodies())
    demonstrator.GetInputPort("object_index").FixValue(
        context, [int(station.object_body(obj).index())])
    if command is not None:
        demonstrator.GetInputPort("command").FixValue(context, command)
    return context


def out(system, context, name):
    return system.GetOutputPort(name).Eval(context).copy()


def palm_wrench(demonstrator, context):
    """Net force and torque (about the palm origin) applied to the palm."""
    palm = demonstrator.hand.palm
    forces = demonstrator.GetOutputPort("spatial_forces").Eval(context)
    f, tau = np.zeros(3), np.zeros(3)
    for F in forces:
        if int(F.body_index) == palm:
            f += F.F_Bq_W.translational()
            tau += F.F_Bq_W.rotational()
    return f, tau, forces


def test_ports(demonstrator):
    inputs = {demonstrator.get_input_port(i).get_name()
              for i in range(demonstrator.num_input_ports())}
    outputs = {demonstrator.get_output_port(i).get_name()
               for i in range(demonstrator.num_output_ports())}
    assert inputs == {"command", "object_index", "body_poses", "body_spatial_velocities"}
    assert outputs == {"spatial_forces", "phase", "stage", "window", "record_features",
                       "done", "sequence", "reference"}


def test_idle_holds_home_against_gravity(station, demonstrator):
    hand = demonstrator.hand
    context = fixed_context(station, demonstrator, palm_pose=hand.home)
    assert out(demonstrator, context, "phase")[0] == IDLE
    assert out(demonstrator, context, "window")[0] == 0
    ref = out(demonstrator, context, "reference")
    np.testing.assert_allclose(ref[:3], hand.home @ GRIP_POINT_H, atol=1e-12)
    # At rest at home: the forces are exactly the weight of the hand, upwards.
    forces = demonstrator.GetOutputPort("spatial_forces").Eval(context)
    total = sum((F.F_Bq_W.translational() for F in forces), np.zeros(3))
    weight = sum(hand.masses.values()) * 9.81
    np.testing.assert_allclose(total, [0, 0, weight], atol=1e-6)
    assert {int(F.body_index) for F in forces} == {hand.palm, *hand.fingers}


def test_pd_pulls_towards_the_reference_and_saturates(station, demonstrator):
    p = demonstrator.params
    hand = demonstrator.hand
    weight = sum(hand.masses.values()) * 9.81
    for dx, expected in ((0.01, p.kp * 0.01), (0.5, p.max_force)):
        X = RigidTransform(hand.home.rotation(), hand.home.translation() + [dx, 0, 0])
        context = fixed_context(station, demonstrator, palm_pose=X)
        f, tau, _ = palm_wrench(demonstrator, context)
        assert f[0] == pytest.approx(-expected, rel=1e-6)
        assert np.linalg.norm(tau) < 1e-9
    # An orientation error gives a restoring torque about the same axis.
    X = RigidTransform(hand.home.rotation().multiply(
        RollPitchYaw(0, 0, 0.1).ToRotationMatrix()), hand.home.translation())
    context = fixed_context(station, demonstrator, palm_pose=X)
    _, tau, _ = palm_wrench(demonstrator, context)
    assert tau[2] == pytest.approx(-p.kr * 0.1, rel=1e-6)
    assert weight > 0


def _phases_over_time(demonstrator, context, step=0.01):
    x = demonstrator.duration(context)
    log = []
    t = 0.0
    while t <= x + 0.5:
        context.SetTime(t)
        log.append((t, int(out(demonstrator, context, "phase")[0]),
                    int(out(demonstrator, context, "stage")[0]),
                    out(demonstrator, context, "window")[0],
                    out(demonstrator, context, "record_features")[0],
                    out(demonstrator, context, "done")[0],
                    out(demonstrator, context, "reference")))
        t += step
    return log


@pytest.mark.parametrize("action", [GRASP, TAP, TOUCH])
def test_command_runs_the_phases(station, demonstrator, action):
    hand = demonstrator.hand
    context = fixed_context(station, demonstrator, [action, 0.02, 7], hand.home)
    assert out(demonstrator, context, "sequence")[0] != 7        # not latched yet
    demonstrator.ExecuteForcedEvents(context)
    assert out(demonstrator, context, "sequence")[0] == 7
    log = _phases_over_time(demonstrator, context)
    phases = [r[1] for r in log]
    # Every phase in order, once.
    order = [ph for k, ph in enumerate(phases) if k == 0 or ph != phases[k - 1]]
    assert order == [INIT, APPROACH, ACT, RETURN, OBSERVE, DONE]
    for t, phase, stage, window, record, done, ref in log:
        assert window == (phase == ACT)
        assert done == (phase == DONE)
        if record:
            assert phase == INIT and stage == 1
    assert any(r[4] for r in log)
    # It acts at the object; it ends at home.
    act = [r for r in log if r[1] == ACT]
    G = np.array([r[6][:3] for r in act])
    assert np.min(np.linalg.norm(G[:, :2] - P_OBJECT[:2], axis=1)) < 0.01   # 10 ms samples
    np.testing.assert_allclose(log[-1][6][:3], hand.home @ GRIP_POINT_H, atol=1e-9)
    half = object_extent("small") / 2
    p = demonstrator.params
    if action == GRASP:
        closed = [r for r in act if r[2] == 1]
        assert closed and all(r[6][4] == p.grip_closed for r in closed)
        assert np.max(G[:, 2]) - np.min(G[:, 2]) == pytest.approx(p.lift_height, abs=1e-6)
        # The hand is turned to the box's faces: 30 deg off the home yaw (180 deg).
        assert _angle(act[0][6][3] - (math.pi + YAW_OBJECT)) < 1e-9
        assert np.min(G[:, 2]) - TIP_BELOW_GRIP >= 0.70 + p.tip_clearance - 1e-9
    elif action == TAP:
        swipe = [r for r in act if r[2] == 0]
        y = np.array([r[6][1] for r in swipe])
        assert y[0] < P_OBJECT[1] - 0.05 and y[-1] > P_OBJECT[1] + 0.05   # across it, +y
        speed = np.abs(np.diff(y)) / 0.01
        assert speed.max() > 1.0                                      # a fast swipe
    else:
        rest = [r for r in act if r[2] == 1]
        top = P_OBJECT[2] + half
        assert rest[0][6][2] == pytest.approx(top + TIP_BELOW_GRIP - p.touch_press)
        # It lifts off the way it came: the window ends where it began (as Baltazar's own
        # touch does), the lift as long as the descent.
        assert G[-1, 2] == pytest.approx(G[0, 2], abs=1e-3)
        descent, lift = (sum(1 for r in act if r[2] == s) for s in (0, 2))
        assert abs(descent - lift) <= 1


def _angle(a):
    return abs((a + math.pi) % (2 * math.pi) - math.pi)


def test_holding_a_command_does_nothing_more_and_a_new_one_restarts(station, demonstrator):
    hand = demonstrator.hand
    context = fixed_context(station, demonstrator, [TAP, 0.0, 1], hand.home)
    demonstrator.ExecuteForcedEvents(context)
    t0 = demonstrator.duration(context)
    context.SetTime(3.0)
    demonstrator.ExecuteForcedEvents(context)        # same sequence: no restart
    assert out(demonstrator, context, "phase")[0] == ACT
    demonstrator.GetInputPort("command").FixValue(context, [TOUCH, 0.0, 2])
    demonstrator.ExecuteForcedEvents(context)
    assert out(demonstrator, context, "phase")[0] == INIT
    assert demonstrator.duration(context) != t0
    demonstrator.GetInputPort("command").FixValue(context, [STOP, 0.0, 3])
    demonstrator.ExecuteForcedEvents(context)
    assert out(demonstrator, context, "phase")[0] == IDLE


def test_bad_commands_raise(station, demonstrator):
    context = fixed_context(station, demonstrator, [9, 0.0, 1])
    with pytest.raises(BaltazarError, match="bad command"):
        demonstrator.ExecuteForcedEvents(context)
    context = fixed_context(station, demonstrator, [GRASP, 0.0, 1])
    demonstrator.GetInputPort("object_index").FixValue(context, [-1])
    with pytest.raises(BaltazarError, match="needs an object"):
        demonstrator.ExecuteForcedEvents(context)


def test_fingers_close_with_a_bounded_force(station, demonstrator):
    p = demonstrator.params
    hand = demonstrator.hand
    context = fixed_context(station, demonstrator, [GRASP, 0.0, 1], hand.home)
    demonstrator.ExecuteForcedEvents(context)
    log = _phases_over_time(demonstrator, context, step=0.05)
    t_close = next(t for t, ph, st, *_ in log if ph == ACT and st == 1)
    context.SetTime(t_close + 0.01)
    forces = demonstrator.GetOutputPort("spatial_forces").Eval(context)
    for finger in hand.fingers:
        on_finger = [F for F in forces if int(F.body_index) == finger]
        actuator = [F for F in on_finger
                    if abs(F.F_Bq_W.translational()[2]) < 1e-12]   # not the gravity term
        assert len(actuator) == 1
        assert np.linalg.norm(actuator[0].F_Bq_W.translational()) == pytest.approx(
            p.grip_force)


def test_hand_yaw():
    assert hand_yaw_for("ball", 1.0, math.pi) == math.pi
    assert _angle(hand_yaw_for("box", math.radians(30), math.pi) - math.radians(210)) < 1e-12
    assert _angle(hand_yaw_for("box", math.radians(80), math.pi) - math.radians(170)) < 1e-12


# ------------------------------------------------------------------------- the glove
def test_glove_colour_of_the_model_is_glove_hue():
    sdf = (MODELS_DIR / "demonstrator" / "hand.sdf").read_text()
    block = re.search(r'<visual name="glove">.*?<diffuse>([^<]+)</diffuse>', sdf, re.S)
    r, g, b, _ = (float(v) for v in block.group(1).split())
    h, s, v = colorsys.rgb_to_hsv(r, g, b)
    assert h * 360 == pytest.approx(GLOVE_HUE_DEG, abs=1.0) and s > 0.5
    # ...and far from every object colour; the rest of the hand is grey.
    for hue in COLOR_HUES_DEG.values():
        assert min(abs(hue - GLOVE_HUE_DEG), 360 - abs(hue - GLOVE_HUE_DEG)) > 60
    for rgba in re.findall(r"<diffuse>([^<]+)</diffuse>", sdf):
        rgb = [float(v) for v in rgba.split()[:3]]
        if rgb != [r, g, b]:
            assert (max(rgb) - min(rgb)) * 255 < 12


def _hist(hue_deg, mass=1.0):
    h = np.zeros(16)
    h[int(hue_deg // 22.5) % 16] = mass
    return h


def perceived(track_id, hue_deg, uv, area=100, p_W=(0.4, 0.0, 0.73)):
    descriptors = {f"hue_{i}": float(v) for i, v in enumerate(_hist(hue_deg))}
    descriptors.update(convexity=1.0, eccentricity=0.0, compactness=1.0, roundness=1.0,
                       squareness=0.8, size=20.0)
    return PerceivedObject(track_id, descriptors, np.asarray(p_W, float),
                           np.asarray(uv, float), np.asarray(uv, float), np.zeros(2), area,
                           (0, 0, 10, 10), 0.0, False)


def test_the_glove_marker():
    assert GLOVE.share(_hist(338)) == 1.0 and GLOVE.share(_hist(330)) == 1.0
    assert GLOVE.share(_hist(5)) == 1.0            # red wraps around
    for hue in (*COLOR_HUES_DEG.values(), HAND_HUE_DEG):   # objects, Baltazar's palm
        assert GLOVE.share(_hist(hue)) == 0.0
    assert GLOVE.share(np.zeros(16)) == 0.0
    assert GLOVE.marks(perceived(0, 340, (1, 1))) and not GLOVE.marks(perceived(0, 55, (1, 1)))
    assert HandMarker(HAND_HUE_DEG).share(_hist(GLOVE_HUE_DEG)) == 0.0


def test_baltazars_palm_has_the_hand_hue():
    """The palm's violet (the one chromatic part of the robot) is HAND_HUE_DEG, far from
    every object colour and from the glove."""
    urdf = (MODELS_DIR / "baltazar" / "baltazar.urdf").read_text()
    colours = {tuple(float(v) for v in c.split()[:3])
               for c in re.findall(r'<color rgba="([^"]+)"', urdf)}
    chromatic = [c for c in colours if (max(c) - min(c)) * 255 >= 12]
    assert len(chromatic) == 1
    h, s, _ = colorsys.rgb_to_hsv(*chromatic[0])
    assert h * 360 == pytest.approx(HAND_HUE_DEG, abs=1.0) and s > 0.5
    for hue in (*COLOR_HUES_DEG.values(), GLOVE_HUE_DEG):
        assert min(abs(hue - HAND_HUE_DEG), 360 - abs(hue - HAND_HUE_DEG)) > 50


def test_glove_tracker():
    tracker = GloveTracker()
    context = tracker.CreateDefaultContext()
    ball = perceived(3, COLOR_HUES_DEG["yellow"], (160, 120))
    glove = perceived(4, GLOVE_HUE_DEG, (200, 60), area=300, p_W=(0.5, 0.0, 0.8))
    small_glove = perceived(5, GLOVE_HUE_DEG, (10, 10), area=30)
    tracker.GetInputPort("objects").FixValue(context, (ball, small_glove, glove))
    np.testing.assert_allclose(out(tracker, context, "hand_image_position"), [200, 60])
    np.testing.assert_allclose(out(tracker, context, "hand_position"), [0.5, 0.0, 0.8])
    assert [o.track_id for o in tracker.GetOutputPort("scene_objects").Eval(context)] == [3]
    tracker.GetInputPort("objects").FixValue(context, (ball,))
    assert np.all(np.isnan(out(tracker, context, "hand_image_position")))


def test_watch_target_picks_keeps_reacquires_and_obeys():
    watch = WatchTarget(0.1, reacquire_after=2)
    context = watch.CreateDefaultContext()
    port = watch.GetInputPort("objects")
    assert out(watch, context, "target_id")[0] == -1
    big = perceived(1, 220, (100, 100), area=500)
    small = perceived(2, 55, (200, 100), area=100)
    port.FixValue(context, (small, big))
    watch.ExecuteForcedEvents(context)
    assert out(watch, context, "target_id")[0] == 1                  # the largest
    port.FixValue(context, (small,))
    watch.ExecuteForcedEvents(context)
    assert out(watch, context, "target_id")[0] == 1                  # kept one frame
    back = perceived(7, 220, (110, 104), area=500)                   # a new track id
    port.FixValue(context, (small, back))
    watch.ExecuteForcedEvents(context)
    assert out(watch, context, "target_id")[0] == 7                  # re-acquired nearby
    watch.GetInputPort("requested_id").FixValue(context, [2])
    watch.ExecuteForcedEvents(context)
    assert out(watch, context, "target_id")[0] == 2
    watch.GetInputPort("requested_id").FixValue(context, [-1])       # none: keep it
    watch.ExecuteForcedEvents(context)
    assert out(watch, context, "target_id")[0] == 2
    # A requested target whose track is lost is re-acquired too (the request is not
    # re-applied while it stays the same).
    watch.GetInputPort("requested_id").FixValue(context, [2])
    watch.ExecuteForcedEvents(context)
    assert out(watch, context, "target_id")[0] == 2
    far = perceived(9, 55, (280, 30), area=100)                      # the only one left
    port.FixValue(context, (far,))
    for _ in range(2):
        watch.ExecuteForcedEvents(context)
    assert out(watch, context, "target_id")[0] == 9
    watch.ExecuteForcedEvents(context)
    assert out(watch, context, "target_id")[0] == 9


def test_params_are_plain():
    import pickle
    p = pickle.loads(pickle.dumps(DemonstratorParams()))
    assert p == DemonstratorParams()
