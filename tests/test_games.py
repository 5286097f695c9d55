"""Interaction games (§5.5.2): one-step emulation against direct queries, and the chapter's
four games (Fig. 5.12 a-d) on both data sources."""

import copy

import numpy as np
import pytest

from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.synthetic import playground_network
from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.games import (emulate, format_games, interaction_games,
                                            load_games_spec, parse_games_spec)
from baltazar_drake.imitation.taskspec import read_spec
from test_taskspec import PUBLISHED_EDGES, small_network


def test_emulation_table_and_choice():
    engine = InferenceEngine(small_network())
    objects = {"ball": {"Shape": "circle"}, "box": {"Shape": "box"}}
    result = emulate(engine, {"Moved": "yes"}, objects)
    # P(Moved = yes | action, shape), rows = objects, columns = actions.
    np.testing.assert_allclose(result.probabilities, [[0.7, 0.4], [0.2, 0.1]])
    assert (result.chosen_object, result.chosen_action) == ("ball", "push")
    assert result.table()["box"] == pytest.approx({"push": 0.2, "lift": 0.1})
    # Also matching a feature of the demonstrated object (Fig. 5.12d).
    matched = emulate(engine, {"Moved": "yes"}, objects, match={"Shape": "box"})
    assert matched.objects == ("box",) and matched.chosen_action == "push"


def _oracle(net, effects, evidence) -> float:
    from pgmpy.inference import VariableElimination
    factor = VariableElimination(net.to_pgmpy()).query(list(effects), evidence=evidence,
                                                       joint=True, show_progress=False)
    return float(factor.get_value(**effects))


def test_chapter_games_on_the_simulated_playground():
    net = playground_network()
    results = interaction_games(net)
    assert [r["name"] for r in results] == ["Fig. 5.12a", "Fig. 5.12b (Table 5.3)",
                                            "Fig. 5.12c", "Fig. 5.12d"]
    spec = load_games_spec()
    for r in results:
        assert "Contact" not in r["effects"]          # contact is not seen in others' actions
        obj, action = r["choice"]["object"], r["choice"]["action"]
        features = spec.objects[obj]
        direct = _oracle(net, r["effects"], {**features, "Action": action})
        assert r["choice"]["probability"] == pytest.approx(direct)
        assert r["table"][obj][action] == max(max(row.values()) for row in r["table"].values())
    # The demonstration's effects: the most likely visual effects of a tap on a small ball.
    tap = results[0]["effects"]
    assert tap == {"ObjVel": "fast", "ObjHandVel": "fast", "HandVel": "fast"}
    assert results[0]["choice"]["action"] == "tap"
    assert list(results[3]["table"]) == ["box_blue_small"]       # the shape must match
    text = format_games(results)
    assert "Fig. 5.12b (Table 5.3)" in text and "-> tap the ball_green1_small" in text


def test_chapter_games_on_the_real_trials(real_trials):
    results = interaction_games(BayesNet.from_edges(real_trials, PUBLISHED_EDGES))
    choices = [(r["choice"]["action"], r["choice"]["object"]) for r in results]
    assert choices[0] == ("tap", "ball_green1_small")
    # Fig. 5.12c: the small ball beats the demonstrated box on the grasp's effects; with the
    # shape matched (Fig. 5.12d) the robot grasps the box.
    assert choices[2] == ("grasp", "ball_yellow_small")
    assert choices[3] == ("grasp", "box_blue_small")


def test_effects_given_with_a_demonstration_are_used_as_seen():
    data, _ = read_spec("games")
    data = copy.deepcopy(data)
    data["demonstrations"]["tap_small_ball"]["effects"] = {"ObjVel": "slow"}
    results = interaction_games(playground_network(), parse_games_spec(data))
    assert results[0]["effects"] == {"ObjVel": "slow"}


@pytest.mark.parametrize("change, message", [
    (lambda d: d["games"][0].__setitem__("demonstration", "wave"), "demonstration 'wave'"),
    (lambda d: d["games"][0].__setitem__("objects", ["red_cube"]), r"unknown: \['red_cube'\]"),
    (lambda d: d["games"][3].__setitem__("match", ["Color"]), "match"),
    (lambda d: d.__setitem__("observe", []), "observe"),
    (lambda d: d["demonstrations"]["tap_small_ball"].pop("action"), "needs"),
    (lambda d: d.__setitem__("players", 2), "unknown key"),
])
def test_bad_games_specs(change, message):
    data, _ = read_spec("games")
    data = copy.deepcopy(data)
    change(data)
    with pytest.raises(BaltazarError, match=message):
        parse_games_spec(data, "games.yaml")


def test_games_must_be_a_non_empty_list_and_unnamed_games_are_numbered():
    data, _ = read_spec("games")
    for games in ([], {"a": 1}):
        with pytest.raises(BaltazarError, match="games: must be a non-empty list of games"):
            parse_games_spec({**copy.deepcopy(data), "games": games})
    unnamed = copy.deepcopy(data)
    for game in unnamed["games"]:
        del game["name"]
    names = [g.name for g in parse_games_spec(unnamed).games]
    assert names == [f"game {k}" for k in range(1, len(names) + 1)]
