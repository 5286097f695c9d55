"""The Baltazar station: models, scenario, ports, control, contact and cameras.

One station is built for the module and reused with fresh contexts, as exploration
workers do.
"""

import base64
import colorsys
import re
import struct
import time

import numpy as np
import pytest

from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve
from pydrake.systems.analysis import Simulator

from baltazar_drake.errors import BaltazarError
from systems import objects as catalogue
from systems.scenario import (ARM_JOINTS, DEFAULT_SCENARIO, EYES, HAND_JOINTS,
                              HEAD_JOINTS, RECYCLING_SCENARIO, ROBOT_DESCRIPTION,
                              ROBOT_JOINTS, TACTILE_PADS, TACTILE_SKIN, Scenario, Visualization,
                              expand_objects, load_scenario, scenario_to_yaml)
from systems.station import MakeBaltazarStation, contact_visualizer_params

TABLE_TOP_Z = 0.70


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(DEFAULT_SCENARIO)


@pytest.fixture(scope="module")
def station(scenario):
    return MakeBaltazarStation(scenario, meshcat=None)


def fresh(station):
    context = station.CreateDefaultContext()
    station.fix_commands(context)
    return context


def hue_deg(rgb):
    h, s, v = colorsys.rgb_to_hsv(*(np.asarray(rgb[:3], float) / 255.0))
    return 360.0 * h, s, v


def project(station, context, eye, p_W):
    """Pixel (u, v) of world point p_W in camera `eye`."""
    X_WC = station.camera_pose(context, eye)
    p_C = X_WC.inverse() @ np.asarray(p_W)
    assert p_C[2] > 0, "point behind the camera"
    uv = station.camera_info(eye).intrinsic_matrix() @ (p_C / p_C[2])
    return int(round(uv[0])), int(round(uv[1]))


# ---------------------------------------------------------------- models
def test_urdf_is_what_the_generator_writes():
    assert ROBOT_DESCRIPTION.URDF_PATH.read_text() == ROBOT_DESCRIPTION.make_urdf(), (
        "models/baltazar/baltazar.urdf is stale: run python models/baltazar/make_baltazar.py")


def test_robot_has_14_position_controlled_dofs(station):
    plant, robot = station.plant, station.robot
    assert plant.num_positions(robot) == plant.num_velocities(robot) == 14
    assert plant.num_actuators(robot) == 14
    assert len(HEAD_JOINTS) == 4 and len(ARM_JOINTS) == 6 and len(HAND_JOINTS) == 4
    assert ROBOT_JOINTS == HEAD_JOINTS + ARM_JOINTS + HAND_JOINTS
    actuated = []
    for index in plant.GetJointActuatorIndices(robot):
        actuator = plant.get_joint_actuator(index)
        assert actuator.has_controller(), actuator.name()
        assert 0 < actuator.effort_limit() < np.inf
        actuated.append(actuator.joint().name())
    assert sorted(actuated) == sorted(ROBOT_JOINTS)
    for name in ROBOT_JOINTS:
        joint = plant.GetJointByName(name, robot)
        assert np.all(np.isfinite(joint.position_lower_limits()))
        assert np.all(np.isfinite(joint.position_upper_limits()))
        assert joint.position_lower_limits()[0] < joint.position_upper_limits()[0]
    context = plant.CreateDefaultContext()
    for index in plant.GetBodyIndices(robot):
        body = plant.get_body(index)
        assert body.default_mass() > 0
        assert body.CalcSpatialInertiaInBodyFrame(context).IsPhysicallyValid(), body.name()
    # Initial posture within the joint limits.
    for name, q in zip(ROBOT_JOINTS, station.initial_positions()):
        joint = plant.GetJointByName(name, robot)
        assert joint.position_lower_limits()[0] <= q <= joint.position_upper_limits()[0]


def test_the_whole_hand_is_tactile_and_colours(station):
    skin = station.tactile_geometry_ids()
    assert list(skin) == list(TACTILE_SKIN) and set(TACTILE_PADS) < set(TACTILE_SKIN)
    # Every collision geometry of the hand's links, and nothing else.
    plant = station.plant
    links = [plant.GetBodyByName(name, station.robot) for name in ("hand",) + HAND_JOINTS]
    hand = {gid for link in links for gid in plant.GetCollisionGeometriesForBody(link)}
    assert set(skin.values()) == hand and len(hand) == len(TACTILE_SKIN)
    # Object hues are the catalogue's and clearly apart.
    hues = [hue_deg(np.array(catalogue.object_rgba(c)[:3]) * 255)[0]
            for c in catalogue.COLORS]
    assert np.allclose(hues, list(catalogue.COLOR_HUES_DEG.values()), atol=1.0)
    assert min(np.diff(sorted(hues))) >= 40


def test_objects_are_generated_from_parameters():
    sdf = catalogue.object_sdf("b", "box", "blue", "small")
    assert "<box><size>0.05 0.05 0.05</size></box>" in sdf
    assert catalogue.object_mass("ball", "big") > catalogue.object_mass("ball", "tiny")
    with pytest.raises(ValueError, match="unknown object color 'red'"):
        catalogue.object_sdf("b", "box", "red", "small")


# ---------------------------------------------------------------- ports
def test_ports_exist_by_name(station):
    inputs = {"head.position": 4, "arm.position": 6, "hand.position": 4}
    for name, size in inputs.items():
        assert station.GetInputPort(name).size() == size
    vectors = {"head.state": 8, "arm.state": 12, "hand.state": 8, "robot.state": 28}
    for name, size in vectors.items():
        assert station.GetOutputPort(name).size() == size
    for name in ["contact_results", "body_poses", "body_spatial_velocities",
                 "query_object", "plant.state"]:
        station.GetOutputPort(name)
    for eye in EYES:
        for suffix in ("rgb", "label", "X_WC"):
            station.GetOutputPort(f"{eye}.{suffix}")
    context = fresh(station)
    x = station.GetOutputPort("robot.state").Eval(context)
    assert np.allclose(x[:14], station.initial_positions())
    assert np.allclose(station.GetOutputPort("arm.state").Eval(context)[:6],
                       station.initial_positions("arm"))
    assert isinstance(station.GetOutputPort("left_eye.X_WC").Eval(context), RigidTransform)


# ---------------------------------------------------------------- control
def test_pd_holds_and_tracks_commanded_positions(station):
    context = fresh(station)
    simulator = Simulator(station, context)
    simulator.AdvanceTo(1.0)
    q = station.robot_positions(context)
    assert np.max(np.abs(q - station.initial_positions())) < 1e-3
    # A step to another posture is tracked within 0.01 rad after 1 s.
    head = station.initial_positions("head") + [0.2, -0.2, 0.05, 0.05]
    arm = station.initial_positions("arm") + [0.2, 0.1, -0.2, -0.3, 0.3, 0.3]
    hand = [0.5, 0.3, 0.5, 0.3]
    station.fix_commands(context, head=head, arm=arm, hand=hand)
    simulator.AdvanceTo(2.0)
    q = station.robot_positions(context)
    assert np.max(np.abs(q - np.concatenate([head, arm, hand]))) < 0.01
    v = station.GetOutputPort("robot.state").Eval(context)[14:]
    assert np.max(np.abs(v)) < 0.05


# ---------------------------------------------------------------- objects
def test_default_objects_and_pool(station, scenario):
    names = station.object_names()
    assert len(names) == len(expand_objects(scenario)) == 40
    assert names[0] == "ball_yellow_medium"
    context = fresh(station)
    assert station.objects_above_floor(context) == ["ball_yellow_medium"]
    assert station.find_objects(shape="box", color="blue", size="small") == [
        "box_blue_small"]
    station.park_all_objects(context)
    assert station.objects_above_floor(context) == []
    station.place_object_in_slot(context, "box_green2_large", "left")
    assert station.objects_above_floor(context) == ["box_green2_large"]
    p = station.object_pose(context, "box_green2_large").translation()
    assert np.allclose(p[:2], station.slot_position("left")[:2])
    assert p[2] == pytest.approx(TABLE_TOP_Z + 0.075 / 2, abs=1e-3)
    with pytest.raises(BaltazarError, match="no object 'ball_red_small'"):
        station.park_object(context, "ball_red_small")


@pytest.mark.parametrize("name", ["ball_green1_small", "box_yellow_medium"])
def test_object_placed_on_the_table_stays_on_it(station, name):
    context = fresh(station)
    station.park_all_objects(context)
    xy, yaw = station.place_object_randomly(context, name, np.random.default_rng(1))
    p0 = station.object_pose(context, name).translation()
    Simulator(station, context).AdvanceTo(1.0)
    p = station.object_pose(context, name).translation()
    assert np.linalg.norm(p[:2] - p0[:2]) < 2e-3
    assert p[2] == pytest.approx(TABLE_TOP_Z + catalogue.object_half_height(
        *name.split("_")[0::2]), abs=2e-3)
    V = station.plant.EvalBodySpatialVelocityInWorld(
        station.plant.GetMyContextFromRoot(context), station.object_body(name))
    assert np.linalg.norm(V.translational()) < 1e-2


def test_balls_roll_and_boxes_slide_less(station):
    """Knocked at 0.4 m/s, a ball rolls on; a box stops within a centimetre or two."""
    moved = {}
    for name in ("ball_blue_small", "box_blue_small"):
        context = fresh(station)
        station.park_all_objects(context)
        station.place_object_on_table(context, name, station.scenario.slots["left"])
        p0 = station.object_pose(context, name).translation()
        plant_context = station.plant.GetMyMutableContextFromRoot(context)
        station.plant.SetFreeBodySpatialVelocity(
            plant_context, station.object_body(name),
            SpatialVelocity(w=[0, 0, 0], v=[0.4, 0, 0]))
        Simulator(station, context).AdvanceTo(1.0)
        moved[name] = station.object_pose(context, name).translation()[0] - p0[0]
    assert moved["ball_blue_small"] > 0.2
    assert 0 < moved["box_blue_small"] < 0.03


def _solve_hand_ik(station, p_W, q_arm_guess):
    """Arm posture putting the point between the jaws at p_W, hand pointing down."""
    plant, robot = station.plant, station.robot
    plant_context = plant.CreateDefaultContext()
    ik = InverseKinematics(plant, plant_context)
    hand = plant.GetFrameByName("hand", robot)
    ik.AddPositionConstraint(hand, [0, 0, -0.115], plant.world_frame(), p_W, p_W)
    ik.AddAngleBetweenVectorsConstraint(hand, [0, 0, 1], plant.world_frame(), [0, 0, 1],
                                        0, 0.02)
    ik.AddAngleBetweenVectorsConstraint(hand, [0, 1, 0], plant.world_frame(), [0, 1, 0],
                                        0, 0.3)
    prog = ik.get_mutable_prog()
    q0 = plant.GetPositions(plant_context)
    arm = [plant.GetJointByName(n, robot).position_start() for n in ARM_JOINTS]
    guess = q0.copy()
    guess[arm] = q_arm_guess
    prog.AddQuadraticErrorCost(0.01 * np.eye(len(q0)), guess, ik.q())
    for i in set(range(len(q0))) - set(arm):
        prog.AddBoundingBoxConstraint(q0[i], q0[i], ik.q()[i])
    result = Solve(prog, guess)
    assert result.is_success()
    return result.GetSolution(ik.q())[arm]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["box_blue_small", "ball_green2_medium"])
def test_hand_grasps_and_lifts_a_small_object(station, name):
    context = fresh(station)
    station.park_all_objects(context)
    station.place_object_on_table(context, name, station.scenario.table_region.center)
    p = station.object_pose(context, name).translation()
    home = station.initial_positions("arm")
    above = _solve_hand_ik(station, p + [0, 0, 0.10], home)
    at = _solve_hand_ik(station, p, above)
    lifted = _solve_hand_ik(station, p + [0, 0, 0.08], at)
    open_, closed = np.array([-0.5, 0, -0.5, 0]), np.array([0.9, 0.5, 0.9, 0.5])
    plan = [(1.0, above, open_), (1.0, at, open_), (0.6, at, closed), (1.2, lifted, closed),
            (0.8, lifted, closed)]
    simulator = Simulator(station, context)
    arm0, hand0 = home, station.initial_positions("hand")
    for duration, arm, hand in plan:  # joint-space ramps, 20 ms command updates
        start = context.get_time()
        while context.get_time() < start + duration - 1e-9:
            a = min(1.0, (context.get_time() + 0.02 - start) / (0.7 * duration))
            station.fix_commands(context, arm=arm0 + a * (arm - arm0),
                                 hand=hand0 + a * (hand - hand0))
            simulator.AdvanceTo(context.get_time() + 0.02)
        arm0, hand0 = arm, hand
    z = station.object_pose(context, name).translation()[2]
    assert z > p[2] + 0.04, "the object was not lifted"
    # The lifted object touches tactile pads on both sides of the hand.
    results = station.GetOutputPort("contact_results").Eval(context)
    pads = {gid: n for n, gid in station.tactile_geometry_ids().items()}
    touching = set()
    for i in range(results.num_point_pair_contacts()):
        pair = results.point_pair_contact_info(i).point_pair()
        touching |= {pads[g] for g in (pair.id_A, pair.id_B) if g in pads}
    for i in range(results.num_hydroelastic_contacts()):
        surface = results.hydroelastic_contact_info(i).contact_surface()
        touching |= {pads[g] for g in (surface.id_M(), surface.id_N()) if g in pads}
    assert any(n.startswith("thumb") for n in touching), touching
    assert any(n.startswith("fingers") for n in touching), touching


# ---------------------------------------------------------------- cameras
def test_eye_cameras_see_the_table_and_the_object(station):
    context = fresh(station)
    name = "ball_yellow_medium"
    body = int(station.object_body(name).index())
    table = int(station.plant.GetBodyByName("top").index())
    p_object = station.object_pose(context, name).translation()
    p_table = station.X_WT() @ np.array([0.0, 0.10, 0.0])   # bare table, left of the ball
    for eye in EYES:
        rgb = station.GetOutputPort(f"{eye}.rgb").Eval(context).data
        label = station.GetOutputPort(f"{eye}.label").Eval(context).data[:, :, 0]
        assert rgb.shape == (240, 320, 4) and rgb.dtype == np.uint8
        assert label.shape == (240, 320)
        info = station.camera_info(eye)
        assert (info.width(), info.height()) == (320, 240)
        assert info.fov_y() == pytest.approx(np.radians(50.0))
        u, v = project(station, context, eye, p_object)
        assert 0 <= u < 320 and 0 <= v < 240
        h, s, _ = hue_deg(rgb[v, u])
        assert abs(h - 55.0) < 10 and s > 0.5, (eye, rgb[v, u])
        assert label[v, u] == body
        assert np.count_nonzero(label == body) > 100
        u, v = project(station, context, eye, p_table)
        h, s, value = hue_deg(rgb[v, u])
        assert s < 0.08 and value > 0.8, (eye, rgb[v, u])
        assert label[v, u] == table


def test_cameras_move_with_the_head(station):
    context = fresh(station)
    X0 = {eye: station.camera_pose(context, eye) for eye in EYES}
    assert np.linalg.norm(X0["left_eye"].translation() - X0["right_eye"].translation()
                          ) == pytest.approx(0.07, abs=0.01)
    q = station.initial_positions().copy()
    q[ROBOT_JOINTS.index("left_eye_vergence")] += 0.1
    station.set_robot_positions(context, q)
    X1 = {eye: station.camera_pose(context, eye) for eye in EYES}
    assert not X1["left_eye"].IsNearlyEqualTo(X0["left_eye"], 1e-6)
    assert X1["right_eye"].IsNearlyEqualTo(X0["right_eye"], 1e-9)
    # Converging turns the left eye's line of sight (+z) to the right (-y, world).
    dz = X1["left_eye"].rotation().col(2) - X0["left_eye"].rotation().col(2)
    assert dz[1] < 0
    q[ROBOT_JOINTS.index("neck_pan")] += 0.3
    station.set_robot_positions(context, q)
    for eye in EYES:
        assert not station.camera_pose(context, eye).IsNearlyEqualTo(X1[eye], 1e-6)


def test_closed_loop_with_both_cameras_rendering(station):
    """2 s of simulation with both eyes rendered at 15 Hz (reports the realtime rate)."""
    context = fresh(station)
    simulator = Simulator(station, context)
    ports = [station.GetOutputPort(f"{eye}.rgb") for eye in EYES]
    start = time.perf_counter()
    for k in range(1, 31):
        simulator.AdvanceTo(k / 15.0)
        for port in ports:
            port.Eval(context)
    rate = 2.0 / (time.perf_counter() - start)
    print(f"\nrealtime rate, 2 s with both cameras at 15 Hz: {rate:.2f}x")
    assert context.get_time() == pytest.approx(2.0)


def test_meshcat_is_optional():
    from pydrake.geometry import Meshcat
    meshcat = Meshcat()
    station = MakeBaltazarStation(load_scenario(RECYCLING_SCENARIO), meshcat=meshcat)
    context = fresh(station)
    Simulator(station, context).AdvanceTo(0.05)
    assert meshcat.HasPath("/drake/visualizer")


def meshcat_vector(html: str, *markers: bytes) -> np.ndarray:
    """The 3-vector value of the one Meshcat command in `html` (Meshcat.StaticHtml: each
    command a base64 msgpack blob) that holds every one of `markers`."""
    found = []
    for blob in re.findall(r'base64,([A-Za-z0-9+/=]+)"', html):
        raw = base64.b64decode(blob)
        if all(m in raw for m in markers):
            at = raw.rindex(b"\xa5value\x93") + 7        # fixarray of 3 float64 (0xcb)
            found.append(struct.unpack(">xdxdxd", raw[at:at + 27]))
    assert len(found) == 1, (markers, found)
    return np.array(found[0])


def meshcat_camera(html: str):
    """Meshcat's camera (position, target) in Drake's world frame (three.js is y-up)."""
    position = meshcat_vector(html, b"/Cameras/default/rotated/<object>", b"position")
    target = meshcat_vector(html, b"set_target")
    to_world = lambda v: np.array([v[0], -v[2], v[1]])
    return to_world(position), to_world(target)


def test_meshcat_opens_on_the_table_and_draws_contact_forces_at_the_hands_scale():
    """The camera looks at the table region from 1.4 m; the big ball's weight (1.3 N) is
    drawn 400 N per metre (3 mm; Drake's default would draw a grasp's 60 N 6 m long) and
    the small box's (0.6 N) not at all (below the 1 N threshold)."""
    from pydrake.geometry import Meshcat
    meshcat = Meshcat()
    scenario = load_scenario(RECYCLING_SCENARIO)
    station = MakeBaltazarStation(scenario, meshcat=meshcat)
    camera, target = meshcat_camera(meshcat.StaticHtml())
    p_region = station.X_WT() @ np.r_[scenario.table_region.center, 0.0]
    assert np.linalg.norm(target - p_region) < 0.1
    assert 1.2 < np.linalg.norm(camera - target) < 1.6 and camera[2] > target[2] + 0.4

    context = fresh(station)
    station.park_all_objects(context)
    station.place_object_in_slot(context, "big_ball_1", "left")
    station.place_object_in_slot(context, "box_1", "right")
    Simulator(station, context).AdvanceTo(0.3)
    html = meshcat.StaticHtml()
    weight = 9.81 * station.object_body("big_ball_1").default_mass()
    arrow = meshcat_vector(html, b"point/top+big_ball_1.body/cylinder", b"scale")[2]
    assert arrow == pytest.approx(weight / 400.0, rel=0.05)
    box = b"hydroelastic/top+box_1.body"
    assert re.search(rb"\xa7visible\xa5value\xc2", next(
        raw for raw in map(base64.b64decode, re.findall(r'base64,([A-Za-z0-9+/=]+)"', html))
        if box in raw and b"visible" in raw))


def test_contact_arrows_come_from_the_scenario():
    vis = load_scenario(data="visualization: {contact_newtons_per_meter: 50.0, "
                        "contact_force_threshold: 0.2}").visualization
    params = contact_visualizer_params(vis)
    assert (params.newtons_per_meter, params.force_threshold) == (50.0, 0.2)
    assert params.newton_meters_per_meter == Visualization().contact_newton_meters_per_meter
    assert params.publish_period == vis.publish_period
    defaults = contact_visualizer_params(Scenario().visualization)
    assert (defaults.newtons_per_meter, defaults.force_threshold) == (400.0, 1.0)


# ---------------------------------------------------------------- scenario
def test_scenario_round_trips_from_yaml(scenario):
    text = scenario_to_yaml(scenario)
    again = load_scenario(data=text)
    assert scenario_to_yaml(again) == text
    assert again.plant_config.time_step == 0.004
    assert again.plant_config.contact_model == "hydroelastic_with_fallback"
    assert again.cameras["right_eye"].X_PB.base_frame == "baltazar::right_eye_camera"
    assert (again.cameras["left_eye"].width, again.cameras["left_eye"].height) == (320, 240)
    assert [o.resolved_name() for o in again.objects] == ["ball_yellow_medium"]
    # The default YAML file says what Scenario() says, plus its object and pool.
    assert text == scenario_to_yaml(Scenario(objects=scenario.objects,
                                             object_pool=scenario.object_pool))


def test_recycling_scenario_has_two_slots_with_objects():
    scenario = load_scenario(RECYCLING_SCENARIO)
    assert sorted(scenario.slots) == ["left", "right"]
    station = MakeBaltazarStation(scenario)
    context = station.CreateDefaultContext()
    assert sorted(station.objects_above_floor(context)) == ["big_ball_1", "small_ball_1"]
    for name, slot in (("big_ball_1", "left"), ("small_ball_1", "right")):
        p = station.object_pose(context, name).translation()
        assert np.allclose(p[:2], station.slot_position(slot)[:2])
    assert len(station.find_objects(shape="box")) == 2


@pytest.mark.parametrize("data, message", [
    ("objects: [{shape: ball, color: red}]", "unknown object color 'red'"),
    ("objects: [{shape: ball, slot: middle}]", "unknown slot 'middle'"),
    ("objects: [{name: a, slot: left, table_xy: [0, 0]}]", "gives slot and table_xy"),
    ("objects: [{name: a}, {name: a}]", "two objects are named 'a'"),
    ("robot: {initial_arm: [0, 0]}", "initial_arm needs 6 values"),
    ("plant_config: {time_step: 0}", "time_step must be > 0"),
    ("cameras: {left_eye: {}}", "cameras must include 'right_eye'"),
    ("visualization: {contact_newtons_per_meter: 0}", "contact_newtons_per_meter must be"),
    ("objcts: []", "objcts"),
])
def test_bad_scenarios_are_rejected_with_a_message(data, message):
    with pytest.raises(BaltazarError, match=message):
        load_scenario(data=data)


def test_missing_scenario_file():
    with pytest.raises(BaltazarError, match="does not exist"):
        load_scenario("/nonexistent/scenario.yaml")
