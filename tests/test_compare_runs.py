"""scripts/compare-runs.py: two runs' stage results compared, timings left out."""

import copy
import json

import pytest


@pytest.fixture()
def compare(script):
    return script("compare-runs")


def test_a_run_is_the_same_as_itself_whatever_its_timings(tmp_path, capsys, compare, stored_run):
    results = json.loads(stored_run.read_text())["results"]
    report = tmp_path / "report"
    (report / "stages").mkdir(parents=True)
    for stage, result in results.items():
        slower = copy.deepcopy(result)
        if isinstance(slower, dict):
            slower["wall_sec"] = 1e6
        (report / "stages" / f"{stage}.json").write_text(json.dumps({"result": slower}))
    assert compare.main([str(stored_run), str(report)]) == 0
    out = capsys.readouterr().out
    assert "explore: SAME" in out and "differences" not in out


def test_a_changed_number_is_named_with_its_path(tmp_path, capsys, compare, stored_run):
    stored = json.loads(stored_run.read_text())
    stored["results"]["evaluate"]["loo_with_contact"]["accuracy"] = 0.5
    stored["results"]["play"]["games"][0]["steps"] = float("nan")
    changed = tmp_path / "changed.json"
    changed.write_text(json.dumps(stored))
    assert compare.main([str(stored_run), str(changed)]) == 1
    out = capsys.readouterr().out
    assert "evaluate: 1 differences" in out
    assert "/loo_with_contact/accuracy: 0.9766666666666667 != 0.5" in out
    assert "/games[0]/steps: 1 != nan" in out
    assert compare.differences(float("nan"), float("nan")) == []


def test_a_run_that_cannot_be_read_is_named_in_one_line(tmp_path, capsys, compare, stored_run):
    bad = tmp_path / "bad.json"
    bad.write_text('{"x": 1}')
    assert compare.main([str(stored_run), str(tmp_path / "missing")]) == 2
    assert compare.main([str(bad), str(stored_run)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith(f"compare-runs: {tmp_path / 'missing'}: cannot read the run")
    assert err[1] == f"compare-runs: {bad}: cannot read the run (KeyError: 'results')"


def test_the_curiosity_stages_timings_are_left_out(compare):
    """Its worlds' choice and relearning times, its playground runs' perception."""
    a = {"timing": {"active": {"choice_ms_median": 1.5, "choice_ms_max": 52.0,
                               "relearn_sec_per_run": 1.9, "relearns_per_run": 20}},
         "summary": {"ok": 15, "perceive_ms_median": 566.0, "relearn_sec": 1.6}}
    b = copy.deepcopy(a)
    b["timing"]["active"].update(choice_ms_median=3.0, choice_ms_max=80.0,
                                 relearn_sec_per_run=4.0)
    b["summary"].update(perceive_ms_median=300.0, relearn_sec=0.9)
    assert compare.differences(a, b) == []
    b["summary"]["ok"] = 14
    assert compare.differences(a, b) == ["/summary/ok: 15 != 14"]
