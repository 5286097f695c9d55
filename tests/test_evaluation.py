import numpy as np
import pytest

from baltazar_drake.affordances.evaluation import convergence, leave_one_out
from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.model import learn
from baltazar_drake.affordances.synthetic import playground_trials
from baltazar_drake.affordances.variables import Dataset, Role, Variable
from baltazar_drake.errors import BaltazarError


def test_real_trials_leave_one_out_meets_the_chapter(real_trials):
    """The chapter: 98% with contact, > 85% without (the real data's README: 83.1% with the
    published structure). Relearning the structure in every fold, exact posterior."""
    full = leave_one_out(real_trials, "Action", progress=False)
    no_contact = leave_one_out(real_trials, "Action", ["Contact"], progress=False)
    assert full["n"] == 254
    assert full["accuracy"] >= 0.98
    assert no_contact["accuracy"] >= 0.83
    assert np.array(full["confusion"]).sum() == 254


def test_leave_one_out_never_trains_on_the_held_out_row():
    """Balanced actions, an evidence variable independent of them: without its row, a fold's
    training data has one trial fewer of the held-out action, in total and with its value of
    E, so whatever structure the fold learns it predicts the other action; every row is
    misrecognised (accuracy exactly 0). Trained on all rows, every fold sees a tie and gives
    the same answer for the same E, right for half of the rows."""
    codes = np.array([[a, e] for a in (0, 1) for e in (0, 1)] * 3)
    data = Dataset((Variable("Action", ("a", "b"), Role.ACTION), Variable("E", ("e0", "e1"))),
                   codes)
    r = leave_one_out(data, "Action", progress=False)
    assert r["accuracy"] == 0.0
    assert r["confusion"] == [[0, 6], [6, 0]]
    assert r["per_state_accuracy"] == {"a": 0.0, "b": 0.0}


def test_leave_one_out_equals_learning_on_the_other_rows():
    """Each fold's prediction is the argmax of P(Action | unhidden variables) under the model
    learned on the other n - 1 rows (on these 30 rows: 17/30; trained on all rows, 25/30)."""
    data = playground_trials(30, seed=2).select(
        ["Action", "Shape", "Size", "ObjVel", "HandVel", "Contact"])
    actions = data.variable("Action").states
    confusion = np.zeros((3, 3), dtype=int)
    for row in range(data.n_rows):
        network = learn(data.rows([k for k in range(data.n_rows) if k != row])).network
        trial = data.states_of(row)
        evidence = {n: s for n, s in trial.items() if n not in ("Action", "Contact")}
        predicted = InferenceEngine(network).query(["Action"], evidence=evidence).argmax()[0]
        confusion[actions.index(trial["Action"]), actions.index(predicted)] += 1
    r = leave_one_out(data, "Action", ["Contact"], progress=False)
    assert r["confusion"] == confusion.tolist()
    assert r["accuracy"] == pytest.approx(np.trace(confusion) / 30) == 17 / 30
    assert r["per_state_accuracy"] == pytest.approx(
        {s: confusion[k, k] / confusion[k].sum() for k, s in enumerate(actions)})
    assert r["hidden"] == ["Contact"] and r["states"] == list(actions)


def test_parallel_folds_equal_serial_ones():
    data = playground_trials(60, seed=3)
    serial = leave_one_out(data, "Action", ["Contact"], progress=False)
    parallel = leave_one_out(data, "Action", ["Contact"], workers=2, progress=False)
    assert serial == parallel


def test_convergence_likelihood_grows_with_data():
    data = playground_trials(300, seed=5)
    r = convergence(data, [10, 50, 300], repeats=8, seed=1, progress=False)
    means = r["mean_log_likelihood"]
    assert means[0] < means[1] <= means[2] + 1e-9
    assert r["variance_log_likelihood"][2] == pytest.approx(0, abs=1e-9)  # one subset: all rows
    scores = np.array(r["log_likelihoods"])
    assert scores.shape == (3, 8)
    assert r["mean_log_likelihood"] == pytest.approx(scores.mean(axis=1).tolist())
    assert r["variance_log_likelihood"] == pytest.approx(scores.var(axis=1).tolist())
    assert r["variance_log_likelihood"][0] > 0
    again = convergence(data, [10, 50, 300], repeats=8, seed=1, progress=False)
    assert again == r


def test_convergence_defaults_are_fig_5_10s():
    """By default ten lengths from 10 rows up to the whole table (every 10% of it, at least
    10 rows apart) and 100 random subsets of each, as the chapter draws Fig. 5.10."""
    import inspect
    assert inspect.signature(convergence).parameters["repeats"].default == 100
    r = convergence(playground_trials(100, seed=2), repeats=1, progress=False)
    assert r["lengths"] == list(range(10, 101, 10))
    # Seed 0 by default: the subsets drawn are seed 0's, not another seed's.
    data = playground_trials(60, seed=4)
    default = convergence(data, [10, 30], repeats=3, progress=False)
    assert default == convergence(data, [10, 30], repeats=3, seed=0, progress=False)
    assert default != convergence(data, [10, 30], repeats=3, seed=1, progress=False)


def test_bad_evaluation_requests():
    data = playground_trials(30)
    with pytest.raises(BaltazarError, match="cannot also be hidden"):
        leave_one_out(data, "Action", ["Action"], progress=False)
    with pytest.raises(BaltazarError, match="at least 3 rows"):
        leave_one_out(data.rows([0, 1]), "Action", progress=False)
    assert leave_one_out(data.rows([0, 1, 2]), "Action", progress=False)["n"] == 3
    with pytest.raises(BaltazarError, match="outside 2..30"):
        convergence(data, [10, 40], repeats=2, progress=False)
    with pytest.raises(BaltazarError, match=r"lengths \[1\] are outside 2..30"):
        convergence(data, [1, 2], repeats=1, progress=False)
    with pytest.raises(BaltazarError, match="no variable 'Nope'"):
        leave_one_out(data, "Nope", progress=False)
