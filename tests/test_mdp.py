"""Finite MDPs: dynamic programming against a hand-solved MDP, the MDP file, demonstrations."""

import json

import numpy as np
import pytest

from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.mdp import (MDP, Demonstration, load_demonstration,
                                          optimal_actions, policy_iteration, value_iteration)


def two_state_mdp(terminal=()):
    """s0 -stay-> s0; s0 -go-> s1 (0.8) or s0 (0.2); s1 -stay-> s1; s1 -go-> s0. γ = 0.5."""
    p = np.zeros((2, 2, 2))
    p[0, 0] = [1.0, 0.0]
    p[0, 1] = [0.2, 0.8]
    p[1, 0] = [0.0, 1.0]
    p[1, 1] = [1.0, 0.0]
    return MDP(("s0", "s1"), ("stay", "go"), p, 0.5, terminal)


REWARD = np.array([0.0, 1.0])


def test_hand_solved_values_q_and_policy():
    # V1 = 1 + V1/2 = 2 (stay); V0 = max(V0/2, (0.8 V1 + 0.2 V0)/2) -> V0 = 0.8 / 0.9.
    v0 = 0.8 / 0.9
    expected_q = np.array([[0.5 * v0, 0.5 * (0.8 * 2 + 0.2 * v0)],
                           [2.0, 1.0 + 0.5 * v0]])
    for solution in (value_iteration(two_state_mdp(), REWARD),
                     policy_iteration(two_state_mdp(), REWARD)):
        np.testing.assert_allclose(solution.values, [v0, 2.0], atol=1e-9)
        np.testing.assert_allclose(solution.q, expected_q, atol=1e-9)
        assert solution.policy.tolist() == [1, 0]


def test_terminal_state_ends_the_process():
    # s1 terminal: V1 = r1 = 1, whatever its row says; V0 = 0.8 * 0.5 / (1 - 0.1) = 0.4 / 0.9.
    solution = policy_iteration(two_state_mdp(terminal=("s1",)), REWARD)
    np.testing.assert_allclose(solution.values, [0.4 / 0.9, 1.0], atol=1e-12)
    np.testing.assert_allclose(solution.q[1], [1.0, 1.0])


def corridor():
    """far -step-> near (0.8) or far; near -step-> exit (0.9) or near; wait stays. exit is
    terminal (its row resets to far). Every reward is negative; γ = 0.9."""
    p = np.zeros((3, 2, 3))
    p[:, 0] = np.eye(3)                                 # wait
    p[0, 1] = [0.2, 0.8, 0.0]
    p[1, 1] = [0.0, 0.1, 0.9]
    p[2, :] = [1.0, 0.0, 0.0]                           # exit: reset (ignored: terminal)
    return MDP(("far", "near", "exit"), ("wait", "step"), p, 0.9, ("exit",))


def test_negative_rewards_and_a_terminal_state_by_hand():
    # V(exit) = -3. Waiting forever costs -1 / (1 - 0.9) = -10; stepping:
    # V(near) = -1 + 0.9 (0.9 (-3) + 0.1 V(near)) = -3.43 / 0.91,
    # V(far) = -1 + 0.9 (0.8 V(near) + 0.2 V(far)) = (-1 + 0.72 V(near)) / 0.82.
    reward = np.array([-1.0, -1.0, -3.0])
    near = -3.43 / 0.91
    far = (-1 + 0.72 * near) / 0.82
    expected_q = np.array([[-1 + 0.9 * far, far], [-1 + 0.9 * near, near], [-3.0, -3.0]])
    mdp = corridor()
    for solution in (value_iteration(mdp, reward), policy_iteration(mdp, reward)):
        np.testing.assert_allclose(solution.values, [far, near, -3.0], atol=1e-8)
        np.testing.assert_allclose(solution.q, expected_q, atol=1e-8)
        assert solution.policy[:2].tolist() == [1, 1]   # step, step


def test_warm_start_and_ties():
    mdp = two_state_mdp()
    assert policy_iteration(mdp, REWARD, policy=np.array([1, 0])).policy.tolist() == [1, 0]
    # A zero reward makes every action optimal: ties keep the starting policy, and
    # optimal_actions lists them all.
    assert policy_iteration(mdp, np.zeros(2), policy=np.array([1, 1])).policy.tolist() == [1, 1]
    assert optimal_actions(policy_iteration(mdp, np.zeros(2)).q) == [[0, 1], [0, 1]]


def test_file_round_trip(tmp_path):
    mdp = two_state_mdp(terminal=("s1",))
    path = tmp_path / "mdp.json"
    mdp.save(path)
    data = json.loads(path.read_text())
    assert set(data) == {"states", "actions", "transitions", "gamma", "terminal"}
    assert data["transitions"]["go"] == [[0.2, 0.8], [1.0, 0.0]]
    back = MDP.load(path)
    assert back.states == mdp.states and back.actions == mdp.actions
    assert back.terminal == ("s1",) and back.gamma == 0.5
    np.testing.assert_array_equal(back.transitions, mdp.transitions)


def _write(tmp_path, data) -> str:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return str(path)


def _good() -> dict:
    return two_state_mdp().to_json()


@pytest.mark.parametrize("change, message", [
    (lambda d: d["transitions"]["go"][0].__setitem__(1, 0.7),
     r"'go', row 0 \(state 's0'\) sums to 0.9"),
    (lambda d: d["transitions"]["go"].__setitem__(0, [1.2, -0.2]), "negative"),
    (lambda d: d["transitions"]["go"].append([1.0, 0.0]), r"'go' has shape \(3, 2\)"),
    (lambda d: d["transitions"].pop("go"), "transitions are given for"),
    (lambda d: d["states"].append("s2"), "has shape"),
    (lambda d: d.__setitem__("gamma", 1.0), "gamma = 1.0"),
    (lambda d: d.__setitem__("gamma", -0.1), "gamma = -0.1"),
    (lambda d: d.__setitem__("gamma", "0.9"), "gamma = '0.9'"),
    (lambda d: d.pop("gamma"), r"missing key\(s\) \['gamma'\]"),
    (lambda d: d.__setitem__("reward", [0, 1]), r"unknown key\(s\) \['reward'\]"),
    (lambda d: d.__setitem__("terminal", ["s9"]), "terminal state"),
    (lambda d: d.__setitem__("states", ["s0", "s0"]), "appear more than once"),
])
def test_bad_mdp_files(tmp_path, change, message):
    data = _good()
    change(data)
    with pytest.raises(BaltazarError, match=message) as err:
        MDP.load(_write(tmp_path, data))
    assert "bad.json" in str(err.value)


def test_unreadable_mdp_files(tmp_path):
    with pytest.raises(BaltazarError, match="no such MDP file"):
        MDP.load(tmp_path / "missing.json")
    path = tmp_path / "broken.json"
    path.write_text("{not json")
    with pytest.raises(BaltazarError, match="not JSON"):
        MDP.load(path)
    with pytest.raises(BaltazarError, match="JSON object"):
        MDP.load(_write(tmp_path, [1, 2]))


def test_demonstration_csv(tmp_path):
    mdp = two_state_mdp()
    path = tmp_path / "demo.csv"
    path.write_text("state,action\ns0,go\ns0,stay\ns0,go\n")
    demo = load_demonstration(path, mdp)
    assert len(demo) == 3
    # A state may be shown with several actions; a state (s1) may be missing.
    np.testing.assert_array_equal(demo.counts(mdp), [[1, 2], [0, 0]])
    assert Demonstration.from_pairs(mdp, [("s0", "go")]).counts(mdp).sum() == 1


@pytest.mark.parametrize("text, message", [
    ("state,action\ns0,go\ns7,go\n", r"row 2: unknown state 's7'"),
    ("state,action\ns0,jump\n", r"row 1: unknown action 'jump'"),
    ("state,act\ns0,go\n", r"missing column\(s\) \['action'\]"),
    ("state,action\n", "no rows"),
])
def test_bad_demonstrations(tmp_path, text, message):
    path = tmp_path / "demo.csv"
    path.write_text(text)
    with pytest.raises(BaltazarError, match=message) as err:
        load_demonstration(path, two_state_mdp())
    assert "demo.csv" in str(err.value)
