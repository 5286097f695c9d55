"""Watching the demonstrator (`baltazar watch`, experiments/watching.py) and learning from
what it gives: rows without the action and the contact, discretized with those cells
unobserved, leave-one-out over own rows among watched ones, and the three learners of the
reproduce stage "observe"."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from baltazar_drake.affordances.discretize import Discretizer, read_raw_table
from baltazar_drake.affordances.evaluation import leave_one_out, leave_one_out_each
from baltazar_drake.affordances.model import LearnSettings
from baltazar_drake.affordances.synthetic import TRUE_ROOTS, playground_trials
from baltazar_drake.errors import BaltazarError
from baltazar_drake.trials import TRIAL_COLUMNS

SIMULATED_TRIALS = Path(__file__).parent / "data" / "simulated-trials.csv"


# --------------------------------------------------------------------------- watching
@pytest.fixture(scope="module")
def watched(tmp_path_factory):
    """Two demonstrations on two workers, and the same run killed after its first row and
    resumed on one worker."""
    from baltazar_drake.experiments.watching import watch
    folder = tmp_path_factory.mktemp("watch")
    whole = folder / "whole.csv"
    summary = watch(2, 5, 2, whole, progress=False)
    resumed = folder / "resumed.csv"
    lines = whole.read_text().splitlines(keepends=True)
    resumed.write_text("".join(lines[:2]))
    (folder / "resumed.csv.json").write_text((folder / "whole.csv.json").read_text())
    again = watch(2, 5, 1, resumed, resume=True, progress=False)
    return whole, summary, resumed, again


@pytest.mark.slow
def test_watched_rows_are_explorations_without_action_and_contact(watched):
    from baltazar_drake.experiments.watching import draw_watched, make_watch_config
    whole, summary, _, _ = watched
    rows = list(csv.DictReader(whole.open()))
    assert list(rows[0]) == list(TRIAL_COLUMNS) and [r["trial"] for r in rows] == ["0", "1"]
    config = make_watch_config()
    for r in rows:
        spec = draw_watched(config, 5, int(r["trial"]))
        assert r["status"] == "ok" and r["action"] == "" and r["contact"] == ""
        assert float(r["height"]) == spec.height and int(r["seed"]) == spec.seed
        assert all(r[c] != "" for c in ("size", "obj_vel", "hand_vel", "obj_hand_vel",
                                        "hue_0", "true_shape"))
        assert float(r["obj_vel"]) >= 0 and float(r["size"]) > 0
    assert summary["ok"] == 2 and sum(summary["ok_by_action"].values()) == 2
    sidecar = json.loads(Path(f"{whole}.json").read_text())
    assert sidecar["kind"] == "baltazar-drake/watching"
    assert sidecar["unseen_columns"] == ["action", "contact"]
    read_raw_table(whole)                                  # the range checks hold


@pytest.mark.slow
def test_a_resumed_watch_on_other_workers_writes_the_same_table(watched):
    whole, _, resumed, again = watched
    assert again["resumed"] == 1 and again["ran"] == 1
    assert resumed.read_bytes() == whole.read_bytes()


def test_the_demonstrators_choices_come_from_the_seed_and_the_trial_only():
    from baltazar_drake.experiments.watching import draw_watched, make_watch_config
    config = make_watch_config()
    first = [draw_watched(config, 3, t) for t in range(60)]
    assert [draw_watched(config, 3, t) for t in reversed(range(60))][::-1] == first
    assert first != [draw_watched(config, 4, t) for t in range(60)]
    assert {s.action for s in first} == set(config.settings.actions)
    for s in first:
        low, high = config.settings.action_lambda_ranges.get(s.action,
                                                             config.settings.lambda_range)
        assert low <= s.height <= high and s.object in config.names


def test_watch_refuses_bad_arguments(tmp_path):
    from baltazar_drake.experiments.watching import watch
    with pytest.raises(BaltazarError, match="--trials must be >= 1, got 0"):
        watch(0, 0, 1, tmp_path / "w.csv", progress=False)
    result = subprocess.run([sys.executable, "-m", "baltazar_drake.cli", "watch", "--trials",
                             "-3", "--out", str(tmp_path / "w.csv")],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "--trials" in result.stderr
    assert "Traceback" not in result.stderr


# --------------------------------------------------------------------------- discretizing
def _watched_frame():
    """The stored simulated trials with the action and the contact of rows 200.. emptied,
    as `baltazar watch` writes them."""
    frame = read_raw_table(SIMULATED_TRIALS)
    frame.loc[200:, ["action", "contact"]] = ""
    return frame


def test_watched_cells_are_unobserved_and_the_rest_discretized_as_before():
    full = read_raw_table(SIMULATED_TRIALS)
    discretizer = Discretizer.fit(full, seed=0)
    before = discretizer.transform(full)
    after = discretizer.transform(_watched_frame(), allow_missing=True)
    hidden = [after.index("Action"), after.index("Contact")]
    assert (after.codes[200:, hidden] == -1).all() and (after.codes[:200, hidden] >= 0).all()
    keep = [i for i in range(len(after.variables)) if i not in hidden]
    np.testing.assert_array_equal(after.codes[:, keep], before.codes[:, keep])
    np.testing.assert_array_equal(after.codes[:200], before.codes[:200])
    with pytest.raises(BaltazarError, match=r"column 'action', row 201 \(data row\): empty"):
        discretizer.transform(_watched_frame())


def test_a_group_is_fitted_on_the_rows_that_observe_it():
    frame = _watched_frame()
    fitted = Discretizer.fit(frame, seed=0, allow_missing=True)
    alone = Discretizer.fit(read_raw_table(SIMULATED_TRIALS).iloc[:200], seed=0)
    assert fitted.group("Contact").to_json() == alone.group("Contact").to_json()
    assert fitted.group("Size").to_json() != alone.group("Size").to_json()   # all 300 rows
    assert fitted.summary(fitted.transform(frame, allow_missing=True))["Contact"][
        "unobserved"] == 100


def test_a_half_empty_group_or_a_group_never_observed_is_an_error():
    frame = _watched_frame()
    frame.loc[7, "hue_3"] = ""
    with pytest.raises(BaltazarError, match=r"column 'hue_3', row 8 \(data row\): empty, "
                                            r"while the row's other cells of hue_0..hue_15"):
        Discretizer.fit(frame, allow_missing=True)
    frame = _watched_frame()
    frame["contact"] = ""
    with pytest.raises(BaltazarError, match=r"Contact \(columns contact\) is empty in every "
                                            "ok row"):
        Discretizer.fit(frame, allow_missing=True)


def test_discretize_allow_missing_writes_empty_cells(tmp_path):
    raw = tmp_path / "watched.csv"
    _watched_frame().to_csv(raw, index=False)
    result = subprocess.run([sys.executable, "-m", "baltazar_drake.cli", "discretize",
                             str(raw), "--out", str(tmp_path / "d.csv"), "--model",
                             str(tmp_path / "d.json"), "--allow-missing"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    discrete = pd.read_csv(tmp_path / "d.csv", keep_default_na=False)
    assert (discrete.loc[200:, ["Action", "Contact"]] == "").all().all()
    assert (discrete.loc[:199, ["Action", "Contact"]] != "").all().all()


# --------------------------------------------------------------------------- learning
def _playground(n: int, watched_from: int, seed: int = 0):
    data = playground_trials(n, seed)
    codes = data.codes.copy()
    codes[watched_from:, [data.index("Action"), data.index("Contact")]] = -1
    return data, type(data)(data.variables, codes, "watched")


def test_leave_one_out_holds_out_the_rows_asked_for():
    data, _ = _playground(40, 40)
    settings = LearnSettings(roots=TRUE_ROOTS)
    whole = leave_one_out(data, settings=settings, progress=False)
    some = leave_one_out(data, settings=settings, progress=False, rows=range(10))
    assert some["n"] == 10
    truth = data.codes[:10, data.index("Action")]
    right = np.trace(np.asarray(some["confusion"]))
    assert right == pytest.approx(some["accuracy"] * 10)
    assert np.asarray(some["confusion"]).sum(1).tolist() == \
        np.bincount(truth, minlength=3).tolist()
    both = leave_one_out_each(data, [(), ("Contact",)], settings=settings, progress=False)
    assert both[0] == whole
    assert both[1] == leave_one_out(data, hide=("Contact",), settings=settings,
                                    progress=False)


def test_leave_one_out_refuses_a_row_whose_target_is_unobserved():
    _, watched = _playground(40, 4)
    with pytest.raises(BaltazarError, match="row 35 is not one"):
        leave_one_out(watched, rows=[3, 35], progress=False)
    assert leave_one_out(watched, settings=LearnSettings(roots=TRUE_ROOTS),
                         progress=False)["n"] == 4       # by default, the labelled rows


def test_three_learners_by_observation():
    from baltazar_drake.experiments.watching import learning_by_observation
    own, _ = _playground(60, 60, seed=1)
    _, mixed = _playground(60, 0, seed=2)
    held_out = playground_trials(30, seed=3)
    truth = [own.variables[0].states[c] for c in playground_trials(60, 2).codes[:40, 0]]
    result = learning_by_observation(own, mixed.rows(np.arange(40)), held_out,
                                     LearnSettings(roots=TRUE_ROOTS), 6, truth,
                                     progress=False)
    assert list(result["learners"]) == ["own 6", "own 6 + watched 40", "own 46"]
    assert (result["n_own"], result["n_watched"], result["n_held_out"]) == (6, 40, 30)
    rows = {k: (v["rows"], v["watched_rows"]) for k, v in result["learners"].items()}
    assert rows == {"own 6": (6, 0), "own 6 + watched 40": (46, 40), "own 46": (46, 0)}
    for v in result["learners"].values():
        assert 0 <= v["loo_with_contact"] <= 1 and 0 <= v["loo_without_contact"] <= 1
        assert v["held_out_log_likelihood"] < 0
        assert 0 <= v["watched_recognition"] <= 1
        assert v["held_out_log_likelihood_per_row"] == pytest.approx(
            v["held_out_log_likelihood"] / 30)
    assert result["learners"]["own 46"]["watched_recognition"] > 0.5     # chance: 1/3
    assert result["learners"]["own 6"]["em"] is None
    assert result["learners"]["own 6 + watched 40"]["em"]["rows"] == 46
    # More own rows of the true network explain held-out rows of it better.
    assert result["learners"]["own 46"]["held_out_log_likelihood"] > \
        result["learners"]["own 6"]["held_out_log_likelihood"]
