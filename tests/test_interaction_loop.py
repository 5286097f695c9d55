"""The whole loop on a model Baltazar learned from its own simulated exploration
(tests/data/simulated-model.json, the model of a default `baltazar reproduce` run): the
demonstrator acts on an object, Baltazar watches it through its eyes, recognises the action
through the affordance network, chooses what to do with the objects before it (Fig. 5.12),
does it with its own arm, and sees the effect it chose for."""

from pathlib import Path

import pytest

from baltazar_drake.affordances.model import AffordanceModel
from baltazar_drake.experiments import demonstration as dm
from baltazar_drake.experiments.workers import worker_scene

pytestmark = pytest.mark.slow          # whole-diagram tests
MODEL = Path(__file__).parent / "data" / "simulated-model.json"


@pytest.fixture(scope="module")
def diagram():
    config = dm.make_config(AffordanceModel.load(MODEL))
    return worker_scene(config)


def _played(diagram, name):
    game = next(g for g in dm.fig_5_12_games() if g.name == name)
    result = dm.play_game(diagram, game)
    assert result["status"] == "ok", result["status"]
    seen = result["demonstration"]
    assert seen["recognised"] == game.demo_action, seen
    # The goal is what Baltazar saw of the demonstration (§5.5.2).
    assert result["goal"] == {k: seen["states"][k] for k in dm.GOAL_EFFECTS}, result["goal"]
    return game, seen, result


def test_a_tap_seen_is_answered_by_a_tap_that_sends_the_ball_off_fast(diagram):
    """Fig. 5.12a. The high object velocity seen is reproduced. The object-hand velocity
    seen is medium (the chapter too has this demonstration give a "medium hand-object
    distance"), where Baltazar's own low taps on small balls give fast ones (23-80 px/s
    against the demonstrator's 18 in the default run), so the whole goal is not."""
    game, seen, result = _played(diagram, "a")
    assert result["choice"]["action"] == "tap"
    assert result["choice"]["object"] == game.candidates[0]
    assert result["own_states"]["ObjVel"] == seen["states"]["ObjVel"] == "fast", \
        (result["own_states"], seen)


def test_a_grasp_seen_is_answered_by_the_grasp_most_likely_to_give_its_effects(diagram):
    """Fig. 5.12c: of a big ball, a small ball and a small box, the small ball is the most
    likely to give the effects of the grasp seen on the box, and Baltazar's grasp gives
    them: the ball lifted in the hand (medium object and object-hand velocities)."""
    _, _, result = _played(diagram, "c")
    assert (result["choice"]["action"], result["choice"]["object"]) == \
        ("grasp", "ball_yellow_small"), result["table"]
    assert result["reproduced"], (result["goal"], result["own_states"])
