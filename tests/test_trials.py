import csv
import io
import math
import os
import re

import pytest

from baltazar_drake.errors import BaltazarError
from baltazar_drake.trials import (
    TRIAL_COLUMNS, TrialTableWriter, failed_row, sidecar_path, trial_scenario, trial_seed)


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
    w._rows._file.write("2,123,ok,tap")    # a crash in the middle of a row
    w._rows.close()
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


SCENARIO = ("plant_config:\n  time_step: 0.004\ndirectives:\n- add_directives:\n"
            "    file: package://baltazar/playground/playground.dmd.yaml\n"
            "visualization:\n  publish_period: 0.03125\n  show_contacts: true\n"
            "table_frame: table::top\n")


def test_the_trial_scenario_is_the_scenario_without_its_viewing_settings():
    assert trial_scenario(SCENARIO) == (
        "plant_config:\n  time_step: 0.004\ndirectives:\n- add_directives:\n"
        "    file: package://baltazar/playground/playground.dmd.yaml\n"
        "table_frame: table::top\n")


def test_resume_ignores_viewing_settings_but_not_the_scene(tmp_path):
    path = tmp_path / "raw.csv"
    with TrialTableWriter(path, {"seed": 7, "scenario": "a", "scenario_yaml": SCENARIO}) as w:
        w.append(row(0))
    viewed = SCENARIO.replace("show_contacts: true\n",
                              "show_contacts: true\n  contact_force_threshold: 1.0\n")
    with TrialTableWriter(path, {"seed": 7, "scenario": "b", "scenario_yaml": viewed},
                          resume=True) as w:
        assert w.done == {0}
    stepped = SCENARIO.replace("0.004", "0.002")
    with pytest.raises(BaltazarError, match="cannot resume: the table was made with scenario"):
        TrialTableWriter(path, {"seed": 7, "scenario": "c", "scenario_yaml": stepped},
                         resume=True)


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


# --------------------------------------------------------------------------- resume faults

def csv_line(cells):
    """One row as csv.writer writes it (with its \\r\\n terminator)."""
    out = io.StringIO(newline="")
    csv.writer(out).writerow(cells)
    return out.getvalue()


def cells(n, **changes):
    r = {**row(n), **changes}
    return [str(r[c]) for c in TRIAL_COLUMNS]


def uninterrupted(path, trials=(0, 1, 2)):
    with TrialTableWriter(path, {"seed": 7}) as w:
        for t in trials:
            w.append(row(t))
    return path.read_bytes()


def test_a_crash_while_resume_rewrites_the_table_leaves_it_intact(tmp_path, monkeypatch):
    path = tmp_path / "raw.csv"
    path.write_text(csv_line(TRIAL_COLUMNS) + csv_line(cells(0)) + csv_line(cells(1))
                    + "2,123,ok,ta", newline="")          # a torn last line: a rewrite
    before = path.read_bytes()
    real_writer = csv.writer

    class DiesAfterOneRow:
        """A csv writer killed after writing the header and one row of the rewrite."""

        def __init__(self, f):
            self.f, self.w = f, real_writer(f)

        def writerow(self, r):
            self.w.writerow(r)

        def writerows(self, rows):
            for r in rows:
                self.w.writerow(r)
                self.f.flush()
                raise OSError("killed")

    monkeypatch.setattr(csv, "writer", DiesAfterOneRow)
    with pytest.raises(OSError, match="killed"):
        TrialTableWriter(path, {"seed": 7}, resume=True)
    assert path.read_bytes() == before
    monkeypatch.setattr(csv, "writer", real_writer)

    def no_rename(*_):
        raise OSError("killed before the rename")

    monkeypatch.setattr(os, "replace", no_rename)
    with pytest.raises(OSError, match="before the rename"):
        TrialTableWriter(path, {"seed": 7}, resume=True)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["raw.csv"]   # no temporary left
    monkeypatch.undo()
    with TrialTableWriter(path, {"seed": 7}, resume=True) as w:
        assert w.done == {0, 1}
        w.append(row(2))
    assert path.read_bytes() == uninterrupted(tmp_path / "whole.csv")


def test_resume_without_the_sidecar_refuses_rows_of_another_seed(tmp_path):
    path = tmp_path / "raw.csv"
    uninterrupted(path, (0, 1))
    sidecar_path(path).unlink()
    before = path.read_bytes()
    message = (f"{path}: cannot resume: the row at line 2 (trial 0) was drawn with seed "
               f"{trial_seed(7, 0)}, this run's seed 8 gives {trial_seed(8, 0)}")
    with pytest.raises(BaltazarError, match=re.escape(message)):
        TrialTableWriter(path, {"seed": 8}, resume=True)
    assert path.read_bytes() == before and not sidecar_path(path).exists()
    # one row of another seed among the right ones (the sidecar agrees) is refused too
    path.write_text(csv_line(TRIAL_COLUMNS) + csv_line(cells(0))
                    + csv_line(cells(1, seed=trial_seed(8, 1))), newline="")
    with pytest.raises(BaltazarError, match=r"line 3 \(trial 1\) was drawn with seed "):
        TrialTableWriter(path, {"seed": 7}, resume=True)
    path.write_bytes(before)
    with TrialTableWriter(path, {"seed": 7}, resume=True) as w:
        assert w.done == {0, 1}


@pytest.mark.parametrize("cut", [2, 0, -1], ids=["inside-last-field", "no-terminator",
                                                 "half-terminator"])
def test_a_torn_last_line_is_dropped_and_its_trial_run_again(tmp_path, cut):
    whole = uninterrupted(tmp_path / "whole.csv")
    header, first, second, third, _ = whole.split(b"\r\n")
    assert third.endswith(b",0.05")
    torn = {2: third[:-2], 0: third, -1: third + b"\r"}[cut]    # 0.05 -> "0.", ...
    path = tmp_path / "raw.csv"
    path.write_bytes(b"\r\n".join([header, second, first]) + b"\r\n" + torn)
    with TrialTableWriter(path, {"seed": 7}, resume=True) as w:
        assert w.done == {0, 1}
        assert path.read_bytes().endswith(first + b"\r\n")   # appends go on a clean line
        w.append(row(2))
    assert path.read_bytes() == whole


@pytest.mark.parametrize("fault, middle, message", [
    ("fields", cells(1)[:-3], r"line 3: it has 31 fields, a trial row has 34"),
    ("trial", cells(1, trial="1x"), r"line 3, column 'trial': '1x' is not an integer"),
    ("duplicate", cells(0), r"line 3, column 'trial': trial 0 is also the row at line 2"),
    ("numeric", cells(1, obj_vel="abc"), r"line 3, column 'obj_vel': non-numeric value 'abc'"),
    ("status", cells(1, status=""), r"line 3, column 'status': empty"),
])
def test_a_corrupt_row_is_refused_with_its_line_and_column(tmp_path, fault, middle, message):
    path = tmp_path / "raw.csv"
    path.write_text(csv_line(TRIAL_COLUMNS) + csv_line(cells(0)) + csv_line(middle)
                    + csv_line(cells(2)), newline="")
    before = path.read_bytes()
    prefix = re.escape(f"{path}: cannot resume: the row at ")
    with pytest.raises(BaltazarError, match=prefix + message):
        TrialTableWriter(path, {"seed": 7}, resume=True)
    assert path.read_bytes() == before
