"""scripts/compare-runs.py: two runs' stage results compared, timings left out."""

import copy
import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STORED = ROOT / "tests" / "data" / "reproduce-results.json"


def load_script():
    spec = importlib.util.spec_from_file_location("compare_runs",
                                                  ROOT / "scripts" / "compare-runs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_run_is_the_same_as_itself_whatever_its_timings(tmp_path, capsys):
    script = load_script()
    results = json.loads(STORED.read_text())["results"]
    report = tmp_path / "report"
    (report / "stages").mkdir(parents=True)
    for stage, result in results.items():
        slower = copy.deepcopy(result)
        if isinstance(slower, dict):
            slower["wall_sec"] = 1e6
        (report / "stages" / f"{stage}.json").write_text(json.dumps({"result": slower}))
    assert script.main([str(STORED), str(report)]) == 0
    out = capsys.readouterr().out
    assert "explore: SAME" in out and "differences" not in out


def test_a_changed_number_is_named_with_its_path(tmp_path, capsys):
    script = load_script()
    stored = json.loads(STORED.read_text())
    stored["results"]["evaluate"]["loo_with_contact"]["accuracy"] = 0.5
    stored["results"]["play"]["games"][0]["steps"] = float("nan")
    changed = tmp_path / "changed.json"
    changed.write_text(json.dumps(stored))
    assert script.main([str(STORED), str(changed)]) == 1
    out = capsys.readouterr().out
    assert "evaluate: 1 differences" in out
    assert "/loo_with_contact/accuracy: 0.9766666666666667 != 0.5" in out
    assert "/games[0]/steps: 1 != nan" in out
    assert script.differences(float("nan"), float("nan")) == []
