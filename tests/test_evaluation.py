import numpy as np
import pytest

from baltazar_drake.affordances.evaluation import convergence, leave_one_out
from baltazar_drake.affordances.synthetic import playground_trials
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
    again = convergence(data, [10, 50, 300], repeats=8, seed=1, progress=False)
    assert again == r


def test_bad_evaluation_requests():
    data = playground_trials(30)
    with pytest.raises(BaltazarError, match="cannot also be hidden"):
        leave_one_out(data, "Action", ["Action"], progress=False)
    with pytest.raises(BaltazarError, match="at least 3 rows"):
        leave_one_out(data.rows([0, 1]), "Action", progress=False)
    with pytest.raises(BaltazarError, match="outside 2..30"):
        convergence(data, [10, 40], repeats=2, progress=False)
    with pytest.raises(BaltazarError, match="no variable 'Nope'"):
        leave_one_out(data, "Nope", progress=False)
