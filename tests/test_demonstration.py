"""The demonstration scene (systems/demonstrator.py MakeDemonstrationDiagram) and its
experiments (baltazar_drake/experiments/demonstration.py): one demonstration of each
action on the whole diagram (the demonstrator's tap sends a small ball off fast, its
grasp lifts a small box, its touch barely moves one), Baltazar's vision finding the
demonstrator's hand by its glove, and a recognition run end to end.

The affordance model is a small synthetic one (the known playground network's data,
states from a synthetic discretizer): its states do not match the simulation's scales,
so only the plumbing of recognition is checked here, not its accuracy. One diagram for
the module (the executor's worker diagram, as demonstrator_recognition uses it), fresh
contexts."""

import math

import numpy as np
import pytest

from test_discretize import make_trials

from pydrake.systems.analysis import Simulator

from baltazar_drake.affordances.discretize import Discretizer
from baltazar_drake.affordances.model import LearnSettings, learn
from baltazar_drake.affordances.synthetic import TRUE_ROOTS, playground_trials
from baltazar_drake.affordances.variables import ACTION_NAMES
from baltazar_drake.errors import BaltazarError
from baltazar_drake.experiments import demonstration as dm
from baltazar_drake.experiments.workers import worker_scene
from systems.demonstrator import GRIP_POINT_H, TIP_BELOW_GRIP
from systems.objects import object_extent
from systems.primitives import ACT, ACTIONS, DONE
from systems.sensors import project_point

pytestmark = pytest.mark.slow          # whole-diagram tests

WHERE = dm.DEMO_REGION["center"]
TABLE_Z = 0.70
GLOVE_H = np.array([0.0, 0.0, 0.0145])       # the glove band's centre in the palm frame


@pytest.fixture(scope="module")
def model():
    discretizer = Discretizer.fit(make_trials(), seed=0)
    return learn(playground_trials(2000, seed=1), LearnSettings(roots=tuple(TRUE_ROOTS)),
                 discretizer=discretizer.to_json())


@pytest.fixture(scope="module")
def config(model):
    return dm.make_config(model)


@pytest.fixture(scope="module")
def diagram(config):
    return worker_scene(config)


def run(diagram, action, name, lam, yaw=20.0, step=0.05, until=15.0):
    """One demonstration with a log of the object, the hand and what Baltazar sees."""
    station = diagram.station
    context = diagram.CreateDefaultContext()
    diagram.set_up(context, {name: (WHERE, yaw)})
    diagram.GetInputPort("demonstrator.command").FixValue(context, [ACTIONS[action], lam, 1])
    diagram.GetInputPort("demonstrator.object").FixValue(
        context, [int(station.object_body(name).index())])
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    plant, body = station.plant, station.object_body(name)
    K = station.camera_info("left_eye").intrinsic_matrix()
    log = []
    while context.get_time() < until:
        simulator.AdvanceTo(context.get_time() + step)
        pc = plant.GetMyContextFromRoot(context)
        X_palm = diagram.hand_pose(context)
        log.append(dict(
            t=context.get_time(),
            phase=int(diagram.port_value(context, "demonstrator.phase")[0]),
            p=plant.EvalBodyPoseInWorld(pc, body).translation().copy(),
            speed=float(np.linalg.norm(plant.EvalBodySpatialVelocityInWorld(
                pc, body).translational())),
            G=X_palm @ GRIP_POINT_H,
            glove_uv=diagram.port_value(context, "hand_image_position"),
            true_glove_uv=project_point(station.camera_pose(context, "left_eye"), K,
                                        X_palm @ GLOVE_H)))
        if log[-1]["phase"] == DONE:
            break
    return log, context


@pytest.fixture(scope="module")
def runs(diagram):
    return {"tap": run(diagram, "tap", "ball_yellow_small", 0.01),
            "grasp": run(diagram, "grasp", "box_blue_small", 0.03),
            "touch": run(diagram, "touch", "box_green1_small", 0.04)}


def test_ports_and_wiring(diagram):
    inputs = {diagram.get_input_port(i).get_name() for i in range(diagram.num_input_ports())}
    assert inputs == {"command", "demonstrator.command", "demonstrator.object",
                      "requested_target", "goal_effects"}
    outputs = {diagram.get_output_port(i).get_name()
               for i in range(diagram.num_output_ports())}
    assert {"objects", "target_id", "hand_image_position", "demo_effects", "own_effects",
            "features", "action_posterior", "recognised_action", "best_choice",
            "demonstrator.window", "demonstrator.done", "phase", "done"} <= outputs
    wires = {(dst.get_name(), dst.get_input_port(i).get_name()):
             (src.get_name(), src.get_output_port(j).get_name())
             for (dst, i), (src, j) in diagram.connection_map().items()}
    assert wires[("station", "applied_spatial_force")] == ("demonstrator", "spatial_forces")
    # What Baltazar sees of the demonstration: its own vision, no touch.
    assert wires[("demo_effects", "hand_image_position")] == ("glove", "hand_image_position")
    assert wires[("glove", "objects")] == ("perception", "objects")
    assert wires[("demo_effects", "object_image_position")] == ("perception",
                                                                "target_image_position")
    assert wires[("demo_effects", "contact")] == ("no_contact", "y0")
    assert wires[("demo_effects", "window")] == ("demonstrator", "window")
    assert wires[("affordances", "effects")] == ("demo_effects", "effects")
    assert wires[("perception", "target_id")] == ("watch", "target_id")
    # Baltazar's gaze holds still in the demonstrator's window; its features are recorded
    # in the demonstrator's settle stage; its own effects are its loop's.
    assert wires[("gaze", "hold")] == ("demonstrator", "window")
    assert wires[("servo", "track_target")] == ("gaze", "track_target")
    assert wires[("features", "record_features")] == ("demonstrator", "record_features")
    assert wires[("effects", "contact")] == ("tactile", "tactile")


def test_tap_sends_a_small_ball_off_fast(runs):
    log, _ = runs["tap"]
    assert log[-1]["phase"] == DONE
    p0 = log[0]["p"]
    act = [r for r in log if r["phase"] == ACT]
    assert max(r["speed"] for r in act) > 0.5                          # m/s
    assert max(np.linalg.norm(r["p"][:2] - p0[:2]) for r in log) > 0.15
    assert max(r["p"][1] for r in log) > p0[1] + 0.15                  # along +y


def test_grasp_lifts_a_small_box_and_lets_it_go(runs):
    log, _ = runs["grasp"]
    assert log[-1]["phase"] == DONE
    z0 = log[0]["p"][2]
    assert max(r["p"][2] for r in log) > z0 + 0.07
    assert log[-1]["p"][2] == pytest.approx(z0, abs=0.01)              # back on the table
    assert np.linalg.norm(log[-1]["p"][:2] - log[0]["p"][:2]) < 0.03


def test_touch_rests_on_a_box_and_barely_moves_it(runs):
    log, _ = runs["touch"]
    assert log[-1]["phase"] == DONE
    p0 = log[0]["p"]
    assert max(np.linalg.norm(r["p"] - p0) for r in log) < 0.01
    assert max(r["speed"] for r in log) < 0.1
    # The fingertips came down onto the top (within a few mm of it).
    top = p0[2] + object_extent("small") / 2
    lowest_tips = min(r["G"][2] for r in log) - TIP_BELOW_GRIP
    assert top - 0.005 < lowest_tips < top + 0.004


def test_baltazar_sees_the_demonstrators_hand_by_its_glove(runs):
    for action, (log, _) in runs.items():
        window = [r for r in log if r["phase"] == ACT]
        seen = [r for r in window if np.all(np.isfinite(r["glove_uv"]))]
        assert len(seen) >= 0.8 * len(window), action
        # The glove's blob is where the glove really is (perception lags a frame).
        errors = [np.linalg.norm(r["glove_uv"] - r["true_glove_uv"]) for r in seen]
        assert np.median(errors) < 10.0, (action, np.median(errors))
        # At home, out of the view: no hand.
        assert np.all(np.isnan(log[0]["glove_uv"]))


def test_what_baltazar_recognises(diagram, runs):
    block = diagram.affordances
    for action, (log, context) in runs.items():
        effects = diagram.port_value(context, "demo_effects")
        assert np.all(np.isfinite(effects[:3])), action
        assert math.isnan(effects[3])                                  # contact unseen
        assert diagram.port_value(context, "feature_frames")[0] >= 2
        posterior = diagram.port_value(context, "action_posterior")
        assert posterior.shape == (3,) and posterior.sum() == pytest.approx(1.0)
        assert set(block.action_states) == set(ACTION_NAMES)
    # Object velocities apart by their magnitude: the tapped ball flies, the grasped box is
    # lifted, the touched object stays.
    speed = {a: diagram.port_value(context, "demo_effects")[0] for a, (_, context) in
             runs.items()}
    assert speed["tap"] > 4 * speed["grasp"] > 16 * speed["touch"], speed


def test_demonstrator_recognition_end_to_end(model, config):
    result = dm.demonstrator_recognition(model, None, 1, seed=3, workers=1, config=config,
                                         progress=False)
    assert result["n"] == 3
    assert set(result["demonstrator_recognition"]) == set(ACTION_NAMES)
    assert set(result["confusion"]) == set(ACTION_NAMES)
    assert sum(sum(row.values()) for row in result["confusion"].values()) == result["n_ok"]
    for row in result["demonstrations"]:
        assert row["status"] == "ok", row["status"]
        assert sum(row["posterior"].values()) == pytest.approx(1.0)
        assert row["recognised"] == max(row["posterior"], key=row["posterior"].get)
    assert result["wall_time_per_demonstration"] > 0


def test_summary_and_config_checks(model):
    rows = [dict(status="ok", action="tap", recognised="tap", wall_time=1.0, sim_time=5.0,
                 posterior={"grasp": 0.1, "tap": 0.8, "touch": 0.1}),
            dict(status="ok", action="touch", recognised="tap", wall_time=1.0, sim_time=5.0,
                 posterior={"grasp": 0.1, "tap": 0.5, "touch": 0.4}),
            dict(status="nan_effects", action="grasp", wall_time=1.0, sim_time=5.0)]
    s = dm.summarize_recognition(rows)
    assert s["demonstrator_recognition"]["tap"] == 1.0
    assert s["demonstrator_recognition"]["touch"] == 0.0
    assert math.isnan(s["demonstrator_recognition"]["grasp"])
    assert s["confusion"]["touch"]["tap"] == 1 and s["failed"] == {"nan_effects": 1}
    assert s["accuracy"] == 0.5
    with pytest.raises(BaltazarError, match="AffordanceModel"):
        dm.make_config({"not": "a model"})
    games = dm.fig_5_12_games()
    assert [g.name for g in games] == ["a", "b", "c", "d"]
    assert games[3].match_shape and len(games[2].candidates) == 3


def test_best_height(diagram):
    from baltazar_drake.affordances.synthetic import GOOD_HEIGHTS, playground_network
    from systems.affordance_block import AffordanceNetworkSystem
    features = {"Shape": "box", "Size": "small"}
    # HandVel depends on the action only: every height is as good, the default is used.
    block = diagram.affordances
    assert dm._best_height(block, "grasp", features, {"HandVel": "fast"}) == \
        dm.GAME_HEIGHTS["grasp"]
    # In the known network a grasp holds (long contact) when λ is in GOOD_HEIGHTS.
    known = AffordanceNetworkSystem(playground_network(),
                                    diagram.affordances.coder.discretizer)
    lam = dm._best_height(known, "grasp", features, {"Contact": "long"})
    grid = known.coder.groups["Height"]
    assert grid.variable.code(grid.state(lam)) in GOOD_HEIGHTS
