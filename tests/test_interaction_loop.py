"""The whole loop on a model Baltazar learned from its own simulated exploration
(tests/data/simulated-model.json, the model of a default `baltazar reproduce` run): the
demonstrator taps a small ball, Baltazar watches it through its eyes, recognises the action
through the affordance network, chooses what to do with the object before it (Fig. 5.12a),
does it with its own arm, and sees the object sent off fast as it was."""

from pathlib import Path

import pytest

from baltazar_drake.affordances.model import AffordanceModel
from baltazar_drake.experiments import demonstration as dm

pytestmark = pytest.mark.slow          # a whole-diagram test
MODEL = Path(__file__).parent / "data" / "simulated-model.json"


def test_a_demonstration_recognised_then_an_action_chosen_and_done():
    config = dm.make_config(AffordanceModel.load(MODEL))
    dm.init_worker(config)
    game = dm.fig_5_12_games()[0]              # (a): a tap on a small ball, one object
    result = dm.play_game(dm.worker_diagram(config), game)
    assert result["status"] == "ok", result["status"]
    seen = result["demonstration"]
    assert seen["recognised"] == "tap", seen
    assert result["choice"]["action"] == "tap"
    assert result["choice"]["object"] == game.candidates[0]
    # Baltazar's own tap sends the ball off fast: the high velocity it saw (§5.5.2), and the
    # whole goal (the object and object-hand velocities) is what it saw.
    assert result["own_states"]["ObjVel"] == seen["states"]["ObjVel"] == "fast", \
        (result["own_states"], seen)
    assert result["reproduced"], (result["goal"], result["own_states"])
