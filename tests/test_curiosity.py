"""Curious exploration (baltazar_drake/affordances/curiosity.py, world.py): the measures on a
tiny network against brute force, the choice time on the chapter's network, and the
exploration of a world given as a network: determinism, resume, and the command's bad
inputs."""

import itertools
import json
import shutil
import statistics
import time

import numpy as np
import pytest
from scipy.stats import dirichlet

from baltazar_drake.affordances import curiosity
from baltazar_drake.affordances.curiosity import (Curiosity, CuriositySettings,
                                                  dirichlet_information)
from baltazar_drake.affordances.model import LearnSettings, learn, read_network
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.synthetic import TRUE_ROOTS, playground_network
from baltazar_drake.affordances.variables import Dataset, Role, Variable
from baltazar_drake.affordances import world as world_module
from baltazar_drake.affordances.world import World, explore_world, kl_to_world, world_trials
from baltazar_drake.errors import BaltazarError
from baltazar_drake.trials import sidecar_path

# A tiny network: a root A (2 states), B | A (2 states), C | A, B (3 states).
TINY = (Variable("A", ("a0", "a1"), Role.ACTION), Variable("B", ("b0", "b1")),
        Variable("C", ("c0", "c1", "c2")))
ROWS = [(0, 0, 0), (0, 0, 2), (0, 1, 1), (1, 1, 2), (1, 1, 1), (1, 0, 0), (0, 0, 0)]


def tiny(measure, structure, rows=ROWS):
    """A Curiosity on TINY with one given structure (parent tuples), the rows observed."""
    model = Curiosity(TINY, ["A"], CuriositySettings(measure=measure, relearn_every=1000))
    model.structures = [(tuple(sum(1 << p for p in ps) for ps in structure), 1.0)]
    model._refresh_families()
    for row in rows:
        model.observe(row)
    return model


def dirichlet_rows(structure, rows=ROWS):
    """Per variable: its Dirichlet posterior parameters (the rows' counts, counted here,
    + BDeu pseudo-counts)."""
    cards = [v.cardinality for v in TINY]
    out = []
    for i, ps in enumerate(structure):
        counts = np.zeros(tuple(cards[p] for p in ps) + (cards[i],))
        for row in rows:
            counts[tuple(row[p] for p in ps) + (row[i],)] += 1
        out.append(counts + 1.0 / (counts[..., 0].size * counts.shape[-1]))
    return out


def predictive(alpha, x, structure):
    """P(B, C | A = x) of the posterior-mean network, over every (b, c)."""
    theta = [a / a.sum(-1, keepdims=True) for a in alpha]
    p = np.zeros((2, 3))
    for b, c in itertools.product(range(2), range(3)):
        cfg = {0: x, 1: b}
        p[b, c] = theta[1][tuple(cfg[q] for q in structure[1]) + (b,)] * \
            theta[2][tuple(cfg[q] for q in structure[2]) + (c,)]
    return p


def test_dirichlet_information_is_the_expected_decrease_of_the_entropy():
    for alpha in ([0.3, 2.0, 1.1], [0.01, 0.01], [5.0, 1.0, 7.0, 0.5]):
        alpha = np.array(alpha)
        mean = alpha / alpha.sum()
        decrease = dirichlet(alpha).entropy() - sum(
            m * dirichlet(alpha + np.eye(len(alpha))[k]).entropy() for k, m in enumerate(mean))
        assert dirichlet_information(alpha) == pytest.approx(decrease, rel=1e-9, abs=1e-12)
    assert dirichlet_information(np.full(3, 1e-9)) == pytest.approx(np.log(3), rel=1e-6)


@pytest.mark.parametrize("structure", [((), (0,), (0, 1)), ((), (), (1,)), ((), (0,), (0,))])
def test_the_parameter_measure_is_the_expected_entropy_decrease(structure):
    """Brute force: every outcome (b, c) by its predictive probability, the entropy of
    every family's Dirichlet before and after it."""
    model = tiny("parameters", structure)
    alpha = dirichlet_rows(structure)
    for x in range(2):
        expected = 0.0
        for (b, c), p in np.ndenumerate(predictive(alpha, x, structure)):
            cfg = {0: x, 1: b, 2: c}
            for i in (1, 2):
                row = alpha[i][tuple(cfg[q] for q in structure[i])]
                expected += p * (dirichlet(row).entropy() - dirichlet(
                    row + np.eye(len(row))[cfg[i]]).entropy())
        assert model.information_gain([[x]])[0] == pytest.approx(expected, rel=1e-9)


def two_trials_information(alpha, x, structure):
    """Brute force I(Y_x; Y'_x') averaged over x': the joint of two outcomes, the second
    predicted by the network updated with the first."""
    total = 0.0
    for x2 in range(2):
        first = predictive(alpha, x, structure)
        second = predictive(alpha, x2, structure)
        joint = np.zeros((6, 6))
        for (b, c), p in np.ndenumerate(first):
            grown = [a.copy() for a in alpha]
            cfg = {0: x, 1: b, 2: c}
            for i in (1, 2):
                grown[i][tuple(cfg[q] for q in structure[i]) + (cfg[i],)] += 1
            joint[3 * b + c] = p * predictive(grown, x2, structure).ravel()
        total += (joint * np.log(joint / np.outer(first.ravel(), second.ravel()))).sum()
    return total / 2


@pytest.mark.parametrize("structure", [((), (0,), (0,)), ((), (), (0,))])
def test_the_predictive_measure_is_the_information_about_every_root_setting(structure):
    """With root parents only it is exactly the mutual information between the trial's
    outcome and the outcome at a root setting drawn uniformly."""
    model = tiny("predictive", structure)
    alpha = dirichlet_rows(structure)
    for x in range(2):
        assert model.information_gain([[x]])[0] == pytest.approx(
            two_trials_information(alpha, x, structure), rel=1e-9)


def test_the_predictive_measure_with_a_free_parent_is_its_first_order_term():
    """C's parent B is an outcome too: the measure holds P(B | A) at the current network's
    (first order); brute force of that definition, and within 15% of the exact information
    (10.5% under it here, with 7 rows: what the first trial's B teaches about the second
    trial's C through B's parameters is left out)."""
    structure = ((), (0,), (0, 1))
    model = tiny("predictive", structure)
    alpha = dirichlet_rows(structure)
    theta_b = alpha[1] / alpha[1].sum(-1, keepdims=True)

    def two_draws(row):
        mean = row / row.sum()
        pairs = np.array([[mean[i] * (row[j] + (i == j)) / (row.sum() + 1)
                           for j in range(len(row))] for i in range(len(row))])
        return (pairs * np.log(pairs / np.outer(pairs.sum(1), pairs.sum(0)))).sum()

    for x in range(2):       # P(pa | x) * P-bar(pa) * D(alpha_pa), P-bar over A uniform
        first_order = 0.5 * two_draws(alpha[1][x]) + sum(
            theta_b[x, b] * 0.5 * theta_b[x, b] * two_draws(alpha[2][x, b]) for b in range(2))
        gain = model.information_gain([[x]])[0]
        assert gain == pytest.approx(first_order, rel=1e-9)
        assert gain == pytest.approx(two_trials_information(alpha, x, structure), rel=0.15)


def test_a_row_of_another_length_or_outside_the_states_is_refused_and_not_counted():
    model = tiny("parameters", ((), (0,), (0, 1)))
    gains = model.information_gain([[0], [1]])
    for bad in ([0, 0], [0, 0, 0, 0], [0, 0, 3], [2, 0, 0], [0, -1, 0]):
        with pytest.raises(BaltazarError, match="a row has a state code for each of"):
            model.observe(bad)
    assert model.n_rows == len(ROWS)
    np.testing.assert_array_equal(model.information_gain([[0], [1]]), gains)


def test_the_grid_is_every_root_setting_up_to_target_settings_else_a_sample():
    """Pbar averages over `grid`: every root setting, in candidate order (the last root
    fastest) while there are at most target_settings of them; else that many distinct
    ones, seeded."""
    variables = (Variable("R0", ("a", "b", "c"), Role.ACTION), Variable("R1", ("x", "y")),
                 Variable("E", ("lo", "hi")))
    every = np.array(list(itertools.product(range(3), range(2))))
    for limit in (6, 7, 4096):
        model = Curiosity(variables, ["R0", "R1"], CuriositySettings(target_settings=limit))
        np.testing.assert_array_equal(model.grid, every)
    for seed in (0, 1):
        grid = Curiosity(variables, ["R0", "R1"], CuriositySettings(target_settings=4),
                         seed=seed).grid
        assert len({tuple(g) for g in grid}) == 4 and set(map(tuple, grid)) <= set(
            map(tuple, every))
        np.testing.assert_array_equal(grid, Curiosity(
            variables, ["R0", "R1"], CuriositySettings(target_settings=4), seed=seed).grid)


def test_draws_stand_in_for_the_exact_sum_of_a_large_structure(monkeypatch):
    for measure in ("parameters", "predictive"):
        model = tiny(measure, ((), (0,), (0, 1)))
        model.settings.particles = 20000
        exact = model.information_gain([[0], [1]])
        monkeypatch.setattr(curiosity, "DENSE_LIMIT", 0)
        assert model.information_gain([[0], [1]]) == pytest.approx(exact, rel=0.02)
        monkeypatch.undo()


def test_choosing_a_trial_takes_under_50_ms_on_the_chapters_network():
    """All 720 settings of the chapter's five roots, after 100 trials (structure relearned
    every 10): CPU time of a choice, median of 9 (wall time on a shared machine varies)."""
    net = playground_network()
    model = Curiosity(net.variables, TRUE_ROOTS)
    for row in net.sample(100, seed=2).codes:
        model.observe(row)
    candidates = World(net, TRUE_ROOTS).candidates()
    times = []
    for k in range(9):
        start = time.process_time()
        model.choose(candidates, np.random.default_rng(k))
        times.append(time.process_time() - start)
    assert statistics.median(times) < 0.050


def test_kl_to_the_world_is_zero_for_the_world_and_exact_or_drawn(monkeypatch):
    net = playground_network()
    world = World(net, TRUE_ROOTS)
    assert kl_to_world(world, net) == pytest.approx(0.0, abs=1e-12)
    learned = learn(Dataset(world.variables, net.sample(80, seed=4).codes),
                    LearnSettings(roots=TRUE_ROOTS)).network
    exact = kl_to_world(world, learned)
    monkeypatch.setattr(world_module, "KL_DENSE_LIMIT", 0)
    assert kl_to_world(world, learned, samples=40000, seed=1) == pytest.approx(exact, rel=0.05)
    with pytest.raises(BaltazarError, match="world's variables"):
        kl_to_world(world, BayesNet(TINY, ((), (0,), (0, 1)), (
            np.full(2, 0.5), np.full((2, 2), 0.5), np.full((2, 2, 3), 1 / 3))))


def test_kl_to_a_world_beyond_the_exact_sum_is_a_seeded_estimate():
    """22 binary variables (2^22 joint states, more than KL_DENSE_LIMIT): a root and 21
    independent effects, P(hi) 0.5 in the world and 0.6 learned, so KL is 21 times
    KL(Bernoulli(0.5) || Bernoulli(0.6)); the estimate's standard error is 0.0066."""
    variables = tuple(Variable(f"V{k}", ("lo", "hi")) for k in range(22))
    world = World(BayesNet(variables, ((),) * 22, (np.array([0.5, 0.5]),) * 22), ("V0",))
    learned = BayesNet(variables, ((),) * 22, (np.array([0.4, 0.6]),) * 22)
    exact = 21 * (0.5 * np.log(0.5 / 0.4) + 0.5 * np.log(0.5 / 0.6))
    estimates = [kl_to_world(world, learned, seed=s) for s in (0, 0, 1)]
    assert estimates[0] == estimates[1] != estimates[2]
    assert estimates == pytest.approx([exact] * 3, abs=0.03)


# ------------------------------------------------------------------ --world
@pytest.fixture(scope="module")
def world_bif(tmp_path_factory):
    """A 5-variable network as XMLBIF (pgmpy reads it in ms, a BIF in seconds): roots R0,
    R1; effects E0 | R0; E1 | R0, E0; E2 | R1."""
    from pgmpy.readwrite import XMLBIFWriter
    rng = np.random.default_rng(0)
    variables = (Variable("R0", ("a", "b", "c"), Role.ACTION), Variable("R1", ("x", "y")),
                 Variable("E0", ("lo", "hi")), Variable("E1", ("u", "v", "w")),
                 Variable("E2", ("n", "m")))
    parents = ((), (), (0,), (0, 2), (1,))
    cpts = tuple(rng.dirichlet(np.ones(variables[i].cardinality),
                               size=tuple(variables[p].cardinality for p in ps))
                 for i, ps in enumerate(parents))
    path = tmp_path_factory.mktemp("world") / "world.xmlbif"
    XMLBIFWriter(BayesNet(variables, parents, cpts).to_pgmpy()).write(str(path))
    return path


@pytest.fixture(scope="module")
def explored(world_bif, tmp_path_factory):
    out = tmp_path_factory.mktemp("explored") / "active.csv"
    settings = CuriositySettings(relearn_every=5)
    summary = explore_world(world_bif, ["R0", "R1"], "active", 20, 3, out, settings=settings,
                            progress=False)
    return out, settings, summary


def test_a_world_exploration_is_its_seeds_and_the_rows_are_the_networks(explored, world_bif,
                                                                        tmp_path):
    out, settings, summary = explored
    lines = out.read_text().splitlines()
    assert lines[0] == "E0,E1,E2,R0,R1" and len(lines) == 21     # pgmpy writes names sorted
    assert summary["ran"] == 20 and summary["candidates"] == 6
    assert 0 <= summary["choice_ms_median"] <= summary["choice_ms_max"] \
        <= 1e3 * summary["wall_sec"]
    assert json.loads(sidecar_path(out).read_text())["curiosity"] == json.loads(
        json.dumps(settings.to_json()))
    again = tmp_path / "again.csv"
    explore_world(world_bif, ["R0", "R1"], "active", 20, 3, again, settings=settings,
                  progress=False)
    assert again.read_text() == out.read_text()
    other = tmp_path / "random.csv"
    explore_world(world_bif, ["R0", "R1"], "random", 20, 3, other, progress=False)
    assert other.read_text() != out.read_text()
    assert json.loads(sidecar_path(other).read_text())["curiosity"] is None


def test_a_world_trial_is_the_draws_its_seed_documents(world_bif):
    """Trial t of seed s chooses with seed [s, t, 0] and the world draws its outcome with
    [s, t, 1] (`world_trials`): a table made by another version still resumes."""
    world = World(read_network(world_bif, ["R0", "R1"]), ("R0", "R1"))
    candidates = world.candidates()
    for t, row, _ in world_trials(world, "random", 7, 6, None):
        k = np.random.default_rng([7, t, 0]).integers(len(candidates))
        np.testing.assert_array_equal(row, world.outcome(candidates[k], [7, t, 1]))
        np.testing.assert_array_equal(row[[3, 4]], candidates[k])    # R0, R1 (sorted)


def test_a_world_exploration_of_one_trial_and_of_none(world_bif, tmp_path):
    one = tmp_path / "one.csv"
    summary = explore_world(world_bif, ["R0", "R1"], "random", 1, 0, one, progress=False)
    assert summary["ran"] == 1 and len(one.read_text().splitlines()) == 2
    with pytest.raises(BaltazarError, match="--trials must be >= 1, got 0"):
        explore_world(world_bif, ["R0", "R1"], "random", 0, 0, tmp_path / "none.csv",
                      progress=False)


def test_a_killed_world_exploration_resumes_to_the_same_file(explored, world_bif, tmp_path):
    out, settings, _ = explored
    partial = tmp_path / "partial.csv"
    lines = out.read_text().splitlines(keepends=True)
    partial.write_text("".join(lines[:13]) + lines[13][:3])     # 12 trials and a torn line
    shutil.copy(sidecar_path(out), sidecar_path(partial))
    summary = explore_world(world_bif, ["R0", "R1"], "active", 20, 3, partial, resume=True,
                            settings=settings, progress=False)
    assert summary["resumed"] == 12 and summary["ran"] == 8
    assert partial.read_text() == out.read_text()
    edited = tmp_path / "edited.csv"
    cells = lines[5].rstrip("\n").split(",")
    cells[0] = "hi" if cells[0] == "lo" else "lo"
    edited.write_text("".join(lines[:5]) + ",".join(cells) + "\n")
    with pytest.raises(BaltazarError, match="line 6 is not trial 4 of this run"):
        explore_world(world_bif, ["R0", "R1"], "active", 20, 3, edited, resume=True,
                      settings=settings, progress=False)
    with pytest.raises(BaltazarError, match="made with seed 3"):
        explore_world(world_bif, ["R0", "R1"], "active", 20, 4, partial, resume=True,
                      settings=settings, progress=False)
    with pytest.raises(BaltazarError, match="made with curiosity"):
        explore_world(world_bif, ["R0", "R1"], "active", 20, 3, partial, resume=True,
                      settings=CuriositySettings(relearn_every=4), progress=False)
    columns = tmp_path / "columns.csv"
    columns.write_text("R0,R1,E0,E1,E2\n" + lines[1])
    with pytest.raises(BaltazarError, match=r"its columns \['R0', 'R1', 'E0', 'E1', 'E2'\] "
                                            "are not the world's variables"):
        explore_world(world_bif, ["R0", "R1"], "random", 20, 3, columns, resume=True,
                      progress=False)


def one_line_error(capsys, argv, *expected):
    """The command ends with exit code 2 and one line on stderr holding `expected`."""
    from baltazar_drake.cli import main
    assert main([str(a) for a in argv]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and all(text in lines[0] for text in expected), lines


def test_the_world_options_and_their_bad_inputs(capsys, world_bif, tmp_path):
    from baltazar_drake.cli import main
    out = tmp_path / "t.csv"
    assert main(["explore", "--world", str(world_bif), "--roots", "R0,R1", "--strategy",
                 "active", "--trials", "12", "--seed", "1", "--out", str(out),
                 "--relearn-every", "4", "--json"]) == 0
    assert '"strategy": "active"' in capsys.readouterr().out
    assert len(out.read_text().splitlines()) == 13
    base = ["explore", "--world", world_bif, "--trials", "3", "--out", tmp_path / "u.csv"]
    one_line_error(capsys, base + ["--roots", "R0", "--strategy", "curious"],
                   "--strategy", "invalid choice: 'curious'")
    one_line_error(capsys, base + ["--roots", "R0,Nope"], "'Nope' is not a variable")
    one_line_error(capsys, base + ["--roots", "R0", "--meshcat"], "--meshcat")
    one_line_error(capsys, base, "--world needs --roots")
    one_line_error(capsys, ["explore", "--world", tmp_path / "none.bif", "--roots", "R0",
                            "--out", tmp_path / "v.csv"], "none.bif: no such file")
    one_line_error(capsys, ["explore", "--roots", "R0", "--out", tmp_path / "w.csv"],
                   "--roots names the variables a --world's strategy sets")
    one_line_error(capsys, ["explore", "--strategy", "active", "--out", tmp_path / "w.csv"],
                   "--strategy active in the playground needs --discretizer")
    one_line_error(capsys, ["explore", "--discretizer", world_bif, "--out", tmp_path / "w.csv"],
                   "--discretizer gives --strategy active its states")


def test_learning_curves_in_a_world_and_their_figure(world_bif, tmp_path):
    from baltazar_drake.affordances.model import read_network
    from baltazar_drake.experiments.curiosity import match_trials, world_learning_curves
    from baltazar_drake.experiments.figures import plot_curiosity
    world = World(read_network(world_bif, ["R0", "R1"]), ("R0", "R1"))
    curves = world_learning_curves(world, trials=20, seeds=(0, 1), step=10,
                                   settings=CuriositySettings(relearn_every=5), progress=False)
    assert curves["points"] == [10, 20] and len(curves["kl"]["active"]) == 2
    assert all(np.isfinite(curves["mean_kl"][s]).all() for s in ("random", "active"))
    assert [m["trials"] for m in curves["match"]] == [10, 20]
    plot_curiosity({"worlds": {"tiny": curves}, "playground": None}, tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 1000
    assert match_trials([10, 20, 30], [3.0, 2.0, 1.0], [2.5, 1.5, 0.5]) == [
        {"trials": 10, "needed": 10.0, "fraction": 1.0},
        {"trials": 20, "needed": 15.0, "fraction": 0.75},
        {"trials": 30, "needed": 25.0, "fraction": 25 / 30}]
