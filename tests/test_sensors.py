"""TactileSensor and HandTracker, each alone: inputs fixed with FixValue, contact results
from a small station scene (one box), kinematics checked against the station's plant."""

import copy

import numpy as np
import pytest

from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import ContactResults
from pydrake.systems.analysis import Simulator

from baltazar_drake.errors import BaltazarError
from systems.objects import object_extent
from systems.scenario import (ARM_JOINTS, EYES, ROBOT_DESCRIPTION, TACTILE_SKIN, ObjectPool,
                              ObjectSpec, Scenario)
from systems.sensors import (HAND_POINT, HandTracker, TactileSensor, make_robot_plant,
                             project_point)
from systems.station import MakeBaltazarStation


@pytest.fixture(scope="module")
def station():
    """The playground with one small box, parked."""
    scenario = Scenario(objects=[ObjectSpec(name="box", shape="box", color="blue",
                                            size="small")],
                        object_pool=ObjectPool())
    return MakeBaltazarStation(scenario)


def hand_pose(station, context, link: str = "hand") -> RigidTransform:
    plant = station.plant
    return RigidTransform(plant.EvalBodyPoseInWorld(
        plant.GetMyContextFromRoot(context), plant.GetBodyByName(link, station.robot)))


def contact_results_after_a_step(station, place, duration=0.004):
    """The station's contact results `duration` after `place(context)` (the
    port is sampled: empty before the first step)."""
    context = station.CreateDefaultContext()
    station.fix_commands(context)
    place(context)
    Simulator(station, context).AdvanceTo(duration)
    return copy.copy(station.GetOutputPort("contact_results").Eval(context))


def tactile_outputs(sensor, results):
    context = sensor.CreateDefaultContext()
    sensor.GetInputPort("contact_results").FixValue(context, results)
    return {name: sensor.GetOutputPort(name).Eval(context).copy()
            for name in ("tactile", "contact_force", "skin_forces")}


# ------------------------------------------------------------------ TactileSensor
def test_tactile_sensor_ports(station):
    sensor = TactileSensor.FromStation(station)
    assert sensor.geometry_names == TACTILE_SKIN
    assert [sensor.GetOutputPort(n).size() for n in ("tactile", "contact_force",
                                                      "skin_forces")] == [1, 1, 12]
    out = tactile_outputs(sensor, ContactResults())
    assert out["tactile"][0] == 0 and out["contact_force"][0] == 0
    assert not out["skin_forces"].any()


def test_box_between_the_jaws_is_felt_by_the_pads(station):
    def in_hand(context):
        X_WH = hand_pose(station, context)       # open hand, home posture
        station.set_object_pose(context, "box",
                                RigidTransform(X_WH.rotation(), X_WH @ HAND_POINT))
    results = contact_results_after_a_step(station, in_hand)
    out = tactile_outputs(TactileSensor.FromStation(station), results)
    assert out["tactile"][0] == 1.0
    forces = dict(zip(TACTILE_SKIN, out["skin_forces"]))
    assert forces["thumb_proximal_pad"] > 0.1 and forces["fingers_proximal_pad"] > 0.1
    assert out["contact_force"][0] == pytest.approx(out["skin_forces"].sum())
    # The same contacts do not count when the box is declared part of the robot.
    box = station.plant.GetCollisionGeometriesForBody(station.object_body("box"))
    ignoring = TactileSensor(station.tactile_geometry_ids(), box)
    assert tactile_outputs(ignoring, results)["contact_force"][0] == 0.0
    # Nor below the threshold.
    high = TactileSensor.FromStation(station, threshold=1e4)
    assert tactile_outputs(high, results)["tactile"][0] == 0.0


def test_a_box_against_the_outer_edge_of_the_fingers_is_felt(station):
    """A tap strikes with the finger block's side, where there is no pad: still felt."""
    half = object_extent("small") / 2
    _, width = ROBOT_DESCRIPTION.PHALANX
    edge = (width + ROBOT_DESCRIPTION.FINGER_GAP) / 2 + width / 2   # finger 1's outer face

    def against_the_edge(context):
        X_WF = hand_pose(station, context, "fingers_proximal")
        station.set_object_pose(context, "box", RigidTransform(
            X_WF.rotation(), X_WF @ np.array([0.0, edge + half - 0.0005, -0.045])))
    out = tactile_outputs(TactileSensor.FromStation(station),
                          contact_results_after_a_step(station, against_the_edge))
    forces = dict(zip(TACTILE_SKIN, out["skin_forces"]))
    assert out["tactile"][0] == 1.0
    assert forces["fingers_proximal_1"] + forces["fingers_distal_1"] > 0.1   # finger 1's side
    assert all(forces[name] == 0.0 for name in TACTILE_SKIN if name.endswith("_pad"))


def test_a_station_sensor_ignores_the_robot_and_the_fixed_scene(station):
    """The fingertips may graze the table in a low tap: the contact effect is the object's."""
    plant, inspector = station.plant, station.scene_graph.model_inspector()
    ignored = TactileSensor.FromStation(station).ignored_geometry_ids
    names = {inspector.GetName(gid) for gid in ignored}
    assert any(n.startswith("table::") for n in names)
    assert any(n.startswith("baltazar::") for n in names)
    box = plant.GetCollisionGeometriesForBody(station.object_body("box"))
    assert box and not ignored & set(box)


def test_box_on_the_table_away_from_the_hand_is_not_felt(station):
    def on_table(context):
        station.place_object_on_table(context, "box", [0.0, 0.3])
    results = contact_results_after_a_step(station, on_table, 0.1)
    assert results.num_hydroelastic_contacts() > 0        # box on the table
    out = tactile_outputs(TactileSensor.FromStation(station), results)
    assert out["tactile"][0] == 0.0 and out["contact_force"][0] == 0.0


def test_tactile_sensor_checks_its_arguments():
    with pytest.raises(BaltazarError, match="at least one tactile geometry"):
        TactileSensor({})
    with pytest.raises(BaltazarError, match="threshold"):
        TactileSensor({"palm_pad": object()}, threshold=-1.0)


# ------------------------------------------------------------------ HandTracker
def tracker_context(tracker, q_arm, v_arm=None):
    context = tracker.CreateDefaultContext()
    v_arm = np.zeros(6) if v_arm is None else v_arm
    tracker.GetInputPort("arm.state").FixValue(context, np.concatenate([q_arm, v_arm]))
    return context


def test_hand_position_is_the_stations_forward_kinematics(station):
    tracker = HandTracker.FromStation(station)
    rng = np.random.default_rng(0)
    context = station.CreateDefaultContext()
    for _ in range(3):
        q = station.initial_positions() + rng.uniform(-0.3, 0.3, 14)
        station.set_robot_positions(context, q)
        p_expected = hand_pose(station, context) @ HAND_POINT
        q_arm = q[4:10]
        p = tracker.GetOutputPort("hand_position").Eval(tracker_context(tracker, q_arm))
        assert np.allclose(p, p_expected, atol=1e-9)


def test_hand_velocity_matches_finite_differences():
    tracker = HandTracker()
    q = np.array([0.38, 0.15, 0.05, 1.44, 0.0, -1.71])
    v = np.array([0.3, -0.2, 0.1, 0.4, 0.5, -0.3])
    h = 1e-6
    position = tracker.GetOutputPort("hand_position")
    p0 = position.Eval(tracker_context(tracker, q - h * v))
    p1 = position.Eval(tracker_context(tracker, q + h * v))
    velocity = tracker.GetOutputPort("hand_velocity").Eval(tracker_context(tracker, q, v))
    assert np.allclose(velocity, (p1 - p0) / (2 * h), atol=1e-6)
    assert np.linalg.norm(velocity) > 0.05


def test_hand_image_position_in_each_eye(station):
    tracker = HandTracker.FromStation(station)
    context = station.CreateDefaultContext()
    q_arm = station.initial_positions("arm")
    tc = tracker_context(tracker, q_arm)
    # Not connected: NaN.
    for eye in EYES:
        assert np.all(np.isnan(tracker.GetOutputPort(f"{eye}.hand_image_position").Eval(tc)))
    p_W = hand_pose(station, context) @ HAND_POINT
    for eye in EYES:
        X_WC = station.camera_pose(context, eye)
        tracker.GetInputPort(f"{eye}.X_WC").FixValue(tc, X_WC)
        uv = tracker.GetOutputPort(f"{eye}.hand_image_position").Eval(tc)
        info = station.camera_info(eye)
        p_C = X_WC.inverse() @ p_W
        expected = [info.focal_x() * p_C[0] / p_C[2] + info.center_x(),
                    info.focal_y() * p_C[1] / p_C[2] + info.center_y()]
        assert np.allclose(uv, expected, atol=1e-9)
        assert 0 <= uv[0] < info.width() and 0 <= uv[1] < info.height()  # in view at home
    # A camera looking away from the hand: NaN.
    X_away = RigidTransform(RollPitchYaw(0, np.pi / 2, 0), [1.5, 0, 1.0])  # looks to +x
    assert np.all(np.isnan(project_point(X_away, np.eye(3), p_W)))
    tracker.GetInputPort("left_eye.X_WC").FixValue(tc, X_away)
    assert np.all(np.isnan(tracker.GetOutputPort("left_eye.hand_image_position").Eval(tc)))


def test_hand_tracker_keeps_nothing_between_contexts():
    tracker = HandTracker()
    a = tracker_context(tracker, np.zeros(6))
    b = tracker_context(tracker, np.array([0.38, 0.15, 0.05, 1.44, 0.0, -1.71]))
    pa = tracker.GetOutputPort("hand_position").Eval(a).copy()
    pb = tracker.GetOutputPort("hand_position").Eval(b).copy()
    assert not np.allclose(pa, pb)
    assert np.allclose(tracker.GetOutputPort("hand_position").Eval(a), pa)
    assert tracker.num_discrete_state_groups() == 0
    assert tracker.num_abstract_states() == 0


def test_robot_plant_is_the_robot_alone():
    plant = make_robot_plant()
    assert plant.num_positions() == 14
    assert {plant.GetJointByName(n).name() for n in ARM_JOINTS} == set(ARM_JOINTS)
    with pytest.raises(BaltazarError, match="unknown eyes"):
        HandTracker({"third_eye": None})
