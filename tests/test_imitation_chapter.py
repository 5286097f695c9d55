"""The chapter's imitation experiments (§5.5.3): Table 5.4 on both data sources, the noisy
demonstrations of Fig. 5.16, and a reduced Fig. 5.16 sweep (the full one is in
benchmarks/bench_birl.py)."""

import numpy as np
import pytest

from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.synthetic import playground_network
from baltazar_drake.experiments.figures import plot_figure_5_16
from baltazar_drake.imitation.chapter import (OPTIMAL_ACTIONS, TABLE_5_4, figure_5_16,
                                              format_figure_5_16, format_table_5_4,
                                              noisy_demonstration, table_5_4,
                                              wrong_action_share)
from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec
from test_taskspec import PUBLISHED_EDGES


@pytest.fixture(scope="module")
def playground_mdp():
    return build_task_mdp(load_task_spec("recycling"), playground_network())


@pytest.fixture(scope="module")
def real_mdp(real_trials):
    """From the real trials with the structure their authors report."""
    return build_task_mdp(load_task_spec("recycling"), BayesNet.from_edges(real_trials,
                                                                           PUBLISHED_EDGES))


@pytest.fixture(scope="module")
def learned_mdp(real_trials):
    """From the real trials with the structure `baltazar learn` finds (a different one)."""
    from baltazar_drake.affordances.model import LearnSettings, learn
    model = learn(real_trials, LearnSettings(roots=("Action", "Color", "Shape", "Size")))
    return build_task_mdp(load_task_spec("recycling"), model.network)


def test_table_rows_are_the_fifteen_states_with_an_object(playground_mdp):
    occupied = [s for s in playground_mdp.states if s not in ("empty|empty", "invalid")]
    assert sorted(r.state for r in TABLE_5_4) == sorted(occupied)
    # The row printed "(ball, ball) TpL, TcR" is (ball, Ball): a touch is for a big ball.
    assert OPTIMAL_ACTIONS["small_ball|big_ball"] == ("TpL", "TcR")
    assert OPTIMAL_ACTIONS["small_ball|small_ball"] == ("TpL",)


def _check_table(result):
    # Demo1: a demonstrated action in every state.
    assert result["demo1_takes_demonstrated_action"], format_table_5_4(result)
    # Demo2: the chapter's learned column -- TcR at (ϕ, Ball), never shown; TcL at
    # (Ball, Ball), shown as GrR.
    assert result["demo2_matches_chapter"], format_table_5_4(result)
    learned = {r["state"]: r["learned2"] for r in result["rows"]}
    assert learned["empty|big_ball"] == "TcR" and learned["big_ball|big_ball"] == "TcL"


@pytest.mark.parametrize("seed", [0, 1])
def test_table_5_4_on_the_real_trials(real_mdp, seed):
    _check_table(table_5_4(real_mdp, seed=seed))


def test_table_5_4_on_the_learned_structure(learned_mdp):
    result = table_5_4(learned_mdp)
    assert result["settings"]["seed"] == 0            # unseeded, as `--seed`'s default
    _check_table(result)


def test_table_5_4_on_the_simulated_playground(playground_mdp):
    _check_table(table_5_4(playground_mdp, seed=0))


def test_noisy_demonstrations(playground_mdp):
    mdp = playground_mdp
    clean = noisy_demonstration(mdp, 0.0, np.random.default_rng(0))
    assert len(clean) == 45
    names = [(mdp.states[x], mdp.actions[a]) for x, a in zip(clean.states, clean.actions)]
    assert all(a in OPTIMAL_ACTIONS[s] for s, a in names)
    wrong = noisy_demonstration(mdp, 1.0, np.random.default_rng(0))
    assert all(mdp.actions[a] not in OPTIMAL_ACTIONS[mdp.states[x]]
               for x, a in zip(wrong.states, wrong.actions))
    again = noisy_demonstration(mdp, 0.3, np.random.default_rng(4))
    np.testing.assert_array_equal(again.actions,
                                  noisy_demonstration(mdp, 0.3, np.random.default_rng(4)).actions)


def test_wrong_action_share(playground_mdp):
    mdp = playground_mdp
    optimal = np.array([mdp.action_index(OPTIMAL_ACTIONS[s][0]) if s in OPTIMAL_ACTIONS else 0
                        for s in mdp.states])
    assert wrong_action_share(mdp, optimal) == 0.0
    touch_left = np.zeros(mdp.n_states, dtype=np.int64)          # TcL everywhere
    expected = np.mean(["TcL" not in good for good in OPTIMAL_ACTIONS.values()])
    assert wrong_action_share(mdp, touch_left) == pytest.approx(expected)
    assert mdp.named_policy(touch_left)["box|box"] == "TcL"


def test_reduced_figure_5_16(real_mdp):
    result = figure_5_16(real_mdp, error_rates=(0.0, 0.15, 0.5), trials=20, steps=2500,
                         chains=2, workers=1)
    wrong = result["wrong_percent"]
    assert wrong[0] == 0.0
    assert wrong[1] <= 2.0 < wrong[2]
    assert "error %" in format_figure_5_16(result)
    # The figures are percentages of the per-trial shares of wrong actions (rate 50%'s
    # trials, each seeded by (seed, rate index, trial), rerun here as one job).
    from baltazar_drake.imitation.chapter import _run_sweep_job, _SweepJob
    shares = _run_sweep_job(_SweepJob(real_mdp, 2, 0.5, range(20), 0, result["settings"]["eta"],
                                      2500, 2))
    assert result["wrong_percent"][2] == pytest.approx(100 * shares[:, 0].mean())
    assert result["wrong_percent_std"][2] == pytest.approx(100 * shares[:, 0].std())
    assert result["wrong_percent_map"][2] == pytest.approx(100 * shares[:, 1].mean())


def test_figure_5_16_error_bars_stay_within_0_and_100(tmp_path):
    """A share of wrong actions lies in [0, 100]: mean ± std is cut there, as where the
    spread over trials exceeds the mean (the default run's 13.4 ± 19.6% at 50% error)."""
    result = {"error_rates": [0.0, 0.25, 0.5], "wrong_percent": [1.0, 50.0, 95.0],
              "wrong_percent_std": [3.0, 10.0, 10.0], "wrong_percent_map": [0.0, 40.0, 90.0],
              "trials": 5}
    fig = plot_figure_5_16(result, tmp_path / "fig-5-16.png")
    (bars,) = fig.axes[0].containers[0].lines[2]
    assert [(low, high) for (_, low), (_, high) in bars.get_segments()] == \
        [(0.0, 4.0), (40.0, 60.0), (85.0, 100.0)]


def test_figure_5_16_sweeps_the_chapters_error_rates():
    """Fig. 5.16's x axis: recognition errors from 0 to 50% in steps of 5%."""
    from baltazar_drake.imitation.chapter import ERROR_RATES
    assert ERROR_RATES == (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5)
