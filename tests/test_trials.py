import csv
import math

import pytest

from baltazar_drake.errors import BaltazarError
from baltazar_drake.trials import (
    TRIAL_COLUMNS, TrialTableWriter, failed_row, sidecar_path, trial_seed)


def row(trial, status="ok"):
    r = {c: 0.5 for c in TRIAL_COLUMNS}
    r.update(trial=trial, seed=trial_seed(7, trial), status=status, action="tap",
             true_shape="ball", true_color="blue", true_size_m=0.05)
    return r


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_rows_appended_as_they_finish_then_sorted(tmp_path):
    path = tmp_path / "raw.csv"
    with TrialTableWriter(path, {"seed": 7, "scenario": "s"}) as w:
        for t in (2, 0, 1):
            w.append(row(t))
            assert len(read(path)) == len(w.done)      # on disk as soon as it finishes
    assert [r["trial"] for r in read(path)] == ["0", "1", "2"]
    assert sidecar_path(path).is_file()


def test_resume_skips_finished_trials_and_drops_a_cut_line(tmp_path):
    path = tmp_path / "raw.csv"
    w = TrialTableWriter(path, {"seed": 7, "scenario": "s"})
    w.append(row(0))
    w.append(row(1))
    w._file.write("2,123,ok,tap")          # a crash in the middle of a row
    w._file.close()
    with pytest.raises(BaltazarError, match="pass --resume"):
        TrialTableWriter(path, {"seed": 7, "scenario": "s"})
    with pytest.raises(BaltazarError, match="made with seed 7"):
        TrialTableWriter(path, {"seed": 8, "scenario": "s"}, resume=True)
    with TrialTableWriter(path, {"seed": 7, "scenario": "s"}, resume=True) as w:
        assert w.done == {0, 1}
        w.append(row(2))
    assert [r["trial"] for r in read(path)] == ["0", "1", "2"]


def test_resume_refuses_other_lambda_ranges(tmp_path):
    path = tmp_path / "raw.csv"
    made = {"seed": 7, "action_lambda_ranges_m": {"grasp": [0.0, 0.04]}}
    with TrialTableWriter(path, made) as w:
        w.append(row(0))
    with pytest.raises(BaltazarError, match="made with action_lambda_ranges_m"):
        TrialTableWriter(path, {"seed": 7, "action_lambda_ranges_m": {}}, resume=True)
    with TrialTableWriter(path, made, resume=True) as w:
        assert w.done == {0}


def test_failed_trial_row_keeps_reason_and_truth(tmp_path):
    r = failed_row(3, 11, "object fell off the table", "grasp", 0.02,
                   {"true_shape": "box", "true_color": "yellow", "true_size_m": 0.04})
    assert r["status"] == "object fell off the table" and math.isnan(r["obj_vel"])
    path = tmp_path / "raw.csv"
    with TrialTableWriter(path, {"seed": 1}) as w:
        w.append(r)
    line = read(path)[0]
    assert line["obj_vel"] == "" and line["true_shape"] == "box"


def test_trial_seeds_depend_on_run_seed_and_index_only():
    assert trial_seed(1, 5) == trial_seed(1, 5)
    assert len({trial_seed(1, t) for t in range(100)} | {trial_seed(2, 0)}) == 101
