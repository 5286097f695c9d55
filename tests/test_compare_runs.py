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
