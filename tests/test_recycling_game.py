"""The recycling game (§5.5.3): the external agent alone (inputs fixed), one whole game in
the simulation (systems/recycling.py, experiments/recycling.py), and `baltazar play`'s
errors for bad input.

The policy is the optimal one of the task MDP built from the known playground network
(affordances/synthetic.py); the discretizer is the synthetic one of tests/test_discretize.py:
its Shape tells the simulated boxes from the balls (its Size does not match the
simulation's scales, so only a game without a big ball is played here)."""

import json

import numpy as np
import pytest

from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity

from test_discretize import make_trials

from baltazar_drake.affordances.discretize import Discretizer
from baltazar_drake.affordances.synthetic import playground_network
from baltazar_drake.cli import main
from baltazar_drake.errors import BaltazarError
from baltazar_drake.experiments import recycling as rc
from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec
from systems.external_agent import CARRYING, NOTED, WAITING, AgentParams, Ball, \
    BigBallRemover
from systems.primitives import ACT, GRASP, OBSERVE, RETURN, TOUCH

GRAVITY = np.array([0.0, 0.0, -9.81])
BALL = Ball(body_index=2, radius=0.05, mass=0.13)
P_BALL = np.array([0.40, 0.04, 0.75])


@pytest.fixture(scope="module")
def spec():
    return load_task_spec("recycling")


@pytest.fixture(scope="module")
def policy(spec):
    return rc.optimal_policy(build_task_mdp(spec, playground_network()), spec)


# ---------------------------------------------------------------- the external agent
def agent_inputs(agent, context, action=TOUCH, phase=ACT, tactile=1.0, hand=P_BALL + [0, 0,
                 0.07], p_ball=P_BALL, v_ball=np.zeros(3), t=None):
    agent.GetInputPort("command").FixValue(context, [action, 0.02, 1.0])
    agent.GetInputPort("phase").FixValue(context, [phase])
    agent.GetInputPort("tactile").FixValue(context, [tactile])
    agent.GetInputPort("hand_position").FixValue(context, np.asarray(hand, float))
    poses = [RigidTransform()] * 2 + [RigidTransform(np.asarray(p_ball, float))]
    agent.GetInputPort("body_poses").FixValue(context, poses)
    velocities = [SpatialVelocity.Zero()] * 2 + [SpatialVelocity(np.zeros(3), v_ball)]
    agent.GetInputPort("body_spatial_velocities").FixValue(context, velocities)
    if t is not None:
        context.SetTime(t)
    agent.ExecuteForcedEvents(context)


def out(agent, context, name):
    return agent.GetOutputPort(name).Eval(context)


def test_agent_takes_a_touched_ball_away():
    agent = BigBallRemover([BALL], GRAVITY, params=AgentParams())
    inputs = {agent.get_input_port(i).get_name() for i in range(agent.num_input_ports())}
    assert inputs == {"command", "phase", "tactile", "hand_position", "body_poses",
                      "body_spatial_velocities"}
    context = agent.CreateDefaultContext()
    assert out(agent, context, "mode")[0] == WAITING and out(agent, context, "ball")[0] == -1
    assert out(agent, context, "spatial_forces") == []
    # Not a touch, no contact, or the hand far from the ball: nothing.
    for kw in ({"action": GRASP}, {"tactile": 0.0}, {"hand": P_BALL + [0.3, 0, 0]},
               {"phase": RETURN}):
        agent_inputs(agent, context, t=1.0, **kw)
        assert agent.mode(context) == WAITING
    # The touch registers: the ball is noted, and waits while the hand is on it.
    agent_inputs(agent, context, t=1.0)
    assert agent.mode(context) == NOTED and out(agent, context, "ball")[0] == BALL.body_index
    agent_inputs(agent, context, phase=RETURN, tactile=0.0, t=1.5)
    assert agent.mode(context) == NOTED
    # The hand is home: the agent carries it, first holding it against gravity.
    home = P_BALL + [0.0, -0.3, 0.1]
    agent_inputs(agent, context, phase=OBSERVE, tactile=0.0, hand=home, t=2.0)
    assert agent.mode(context) == CARRYING
    (force,) = out(agent, context, "spatial_forces")
    assert int(force.body_index) == BALL.body_index
    np.testing.assert_allclose(force.F_Bq_W.translational(), -BALL.mass * GRAVITY, atol=1e-9)
    # Half way up, behind its reference: pushed up.
    p = agent.params
    context.SetTime(2.0 + p.lift_sec / 2)
    (force,) = out(agent, context, "spatial_forces")
    assert force.F_Bq_W.translational()[2] > -BALL.mass * GRAVITY[2]
    # The carry: up, across beyond the table, down to the floor, let go at rest.
    points = [w for w, _ in agent.waypoints(P_BALL, BALL.radius)]
    np.testing.assert_allclose(points[0], P_BALL + [0, 0, p.lift])
    np.testing.assert_allclose(points[-1], [p.away_x, P_BALL[1],
                                            BALL.radius + p.floor_clearance])
    agent_inputs(agent, context, phase=OBSERVE, tactile=0.0, hand=home, p_ball=points[-1],
                 t=2.0 + agent.carry_duration())
    assert agent.mode(context) == WAITING and agent.removed(context) == 1
    assert out(agent, context, "spatial_forces") == []
    # A fresh context: nothing removed.
    assert BigBallRemover([BALL], GRAVITY).removed(agent.CreateDefaultContext()) == 0


def test_optimal_policy_and_staging(spec, policy):
    assert policy["box|empty"] == "GrL" and policy["empty|small_ball"] == "TpR"
    assert policy["big_ball|empty"] == "TcL"
    assert len(rc.start_states(spec)) == 15
    kinds = {"big_ball": ["b1", "b2"], "small_ball": ["s1", "s2"], "box": ["x1", "x2"]}
    ranges = {"left": (-10.0, 10.0), "right": (-40.0, -20.0)}
    placed = rc.stage(spec, kinds, "box|box", np.random.default_rng(0), ranges)
    assert placed["x1"][0] == "left" and placed["x2"][0] == "right"
    assert -40.0 <= placed["x2"][1] <= -20.0
    with pytest.raises(BaltazarError, match="not a start state"):
        rc.stage(spec, kinds, "empty|empty", np.random.default_rng(0), ranges)
    assert rc.belongs("box", ["table", "air", "bin"])
    assert not rc.belongs("small_ball", ["table", "air", "bin"])
    assert rc.belongs("small_ball", ["table", "air", "floor", "lost"])
    assert not rc.belongs("big_ball", ["table", "air", "floor"])      # not the agent's
    assert rc.belongs("big_ball", ["table", "agent", "floor"])


# ---------------------------------------------------------------- one whole game
@pytest.mark.slow
def test_box_game_ends_cleared(spec, policy):
    """box|empty: Baltazar sees the box, grasps it, carries it over the bin and lets go;
    then it sees the table clear."""
    config = rc.make_config(policy, Discretizer.fit(make_trials(), seed=0))
    game = config.build()
    mdp = build_task_mdp(spec, playground_network())
    result = rc.annotate(rc.play_game(game, "box|empty", seed=3, timeout=30.0), mdp, spec)
    assert result["cleared"] and result["status"] == "done"
    assert result["steps"] == 1 and result["end_state"] == "empty|empty"
    assert [(s["state"], s["action"]) for s in result["trace"]] == [
        ("box|empty", "GrL"), ("empty|empty", None)]
    assert result["trace"][0]["true_state"] == "box|empty"
    assert result["trace"][0]["next_state"] == "empty|empty"
    assert result["trace"][0]["model_probability"] > 0.5 and result["departures"] == []
    (box,) = result["objects"].values()
    assert box["kind"] == "box" and box["places"][0] == "table" and box["places"][-1] == "bin"
    assert result["sim_time"] < 30.0


# ---------------------------------------------------------------- the command
@pytest.mark.parametrize("content, message", [
    (None, "no such file"),
    ("{not json", "not JSON"),
    ('{"policy": 3}', "must map task states to actions"),
    ('{"policy": {"box|box": "GrL"}}', "no action for state"),
    ('{"box|bag": "GrL"}', "'box|bag' is not a state"),
])
def test_play_rejects_a_bad_policy_file(tmp_path, capsys, content, message):
    path = tmp_path / "policy.json"
    if content is not None:
        path.write_text(content)
    assert main(["play", "--policy", str(path)]) == 2
    err = capsys.readouterr().err
    assert "baltazar play: error:" in err and message in err and str(path) in err


def test_play_rejects_a_bad_action_and_a_missing_discretizer(tmp_path, capsys, policy):
    path = tmp_path / "policy.json"
    path.write_text(json.dumps({"policy": dict(policy, **{"box|box": "Jump"})}))
    assert main(["play", "--policy", str(path)]) == 2
    assert "action 'Jump' in state 'box|box'" in capsys.readouterr().err
    path.write_text(json.dumps(policy))
    assert main(["play", "--policy", str(path)]) == 2
    assert "--discretizer" in capsys.readouterr().err
