"""`baltazar reproduce`: stages reused when finished with the same settings and inputs, redone
with what reads them; the headline's keys; the report page (on a stored run's results)."""

import json
from pathlib import Path

import pytest

from baltazar_drake.errors import BaltazarError
from baltazar_drake.experiments.reproduce import (NEEDS, STAGES, ReproduceSettings, Stages,
                                                  headline)
from baltazar_drake.experiments.report import write_report

RESULTS = Path(__file__).parent / "data" / "reproduce-results.json"
HEADLINE_KEYS = {"loo_accuracy_with_contact", "loo_accuracy_without_contact",
                 "color_edge_probability", "table54_demo1_policy", "table54_demo2_policy",
                 "fig516", "recycling_cleared", "demonstrator_recognition", "trials",
                 "wall_seconds"}


def counting(calls, name, value):
    def fn():
        calls.append(name)
        return {"value": value}
    return fn


def run_chain(out, calls, seed=0, **kwargs):
    stages = Stages(out, progress=False, **kwargs)
    stages.run("explore", {"seed": seed}, counting(calls, "explore", seed))
    stages.run("discretize", {}, counting(calls, "discretize", 1))
    stages.run("learn", {}, counting(calls, "learn", 2))
    return stages


def test_finished_stages_are_reused(tmp_path):
    calls = []
    run_chain(tmp_path, calls)
    assert calls == ["explore", "discretize", "learn"]
    again = run_chain(tmp_path, calls)
    assert calls == ["explore", "discretize", "learn"]          # nothing ran twice
    assert again.reused == ["explore", "discretize", "learn"]
    assert again.results["learn"] == {"value": 2}
    stored = json.loads((tmp_path / "stages" / "explore.json").read_text())
    assert stored["settings"] == {"seed": 0} and stored["wall_sec"] >= 0


def test_changed_settings_rerun_the_stage_and_what_reads_it(tmp_path):
    calls = []
    run_chain(tmp_path, calls)
    calls.clear()
    run_chain(tmp_path, calls, seed=1)
    assert calls == ["explore", "discretize", "learn"]


def test_a_stage_whose_stored_result_changed_makes_its_readers_stale(tmp_path):
    """E.g. a run that redid the exploration and was killed before the stages after it."""
    calls = []
    run_chain(tmp_path, calls)
    stored = tmp_path / "stages" / "explore.json"
    record = json.loads(stored.read_text())
    record["result"] = {"value": "another exploration"}
    stored.write_text(json.dumps(record))
    calls.clear()
    run_chain(tmp_path, calls)
    assert calls == ["discretize", "learn"]


def test_redo_reruns_a_stage_and_the_stages_after_it(tmp_path):
    calls = []
    run_chain(tmp_path, calls)
    calls.clear()
    run_chain(tmp_path, calls, redo=["discretize"])
    assert calls == ["discretize", "learn"]
    calls.clear()
    run_chain(tmp_path, calls, fresh=True)
    assert calls == ["explore", "discretize", "learn"]


def test_a_finished_stage_restarts_only_when_it_will_rerun(tmp_path):
    stages = Stages(tmp_path, progress=False)
    assert not stages.restarting("explore", {"seed": 0})        # never finished: resume
    stages.run("explore", {"seed": 0}, lambda: {})
    assert not stages.restarting("explore", {"seed": 0})        # reused as it is
    assert stages.restarting("explore", {"seed": 1})            # other settings
    assert Stages(tmp_path, redo=["explore"]).restarting("explore", {"seed": 0})
    assert Stages(tmp_path, fresh=True).restarting("explore", {"seed": 0})


def test_every_stage_reads_only_earlier_stages():
    for k, name in enumerate(STAGES):
        assert set(NEEDS[name]) <= set(STAGES[:k]), name


def test_bad_settings_and_stage_names(tmp_path):
    with pytest.raises(BaltazarError, match="unknown stage"):
        Stages(tmp_path, redo=["explor"])
    with pytest.raises(BaltazarError, match="--trials"):
        ReproduceSettings(tmp_path, trials=5)
    with pytest.raises(BaltazarError, match="--workers"):
        ReproduceSettings(tmp_path, workers=0)
    (tmp_path / "a_file").write_text("")
    with pytest.raises(BaltazarError, match="not a directory"):
        ReproduceSettings(tmp_path / "a_file")


@pytest.fixture(scope="module")
def stored():
    return json.loads(RESULTS.read_text())


def test_headline_has_the_issue_keys(stored):
    result = headline(stored["results"], stored["walls"], 300)
    assert set(result) == HEADLINE_KEYS
    assert result["wall_seconds"] == pytest.approx(sum(stored["walls"].values()))
    assert set(result["demonstrator_recognition"]) == {"grasp", "tap", "touch"}
    assert len(result["table54_demo1_policy"]) == 15      # the states with an object
    assert all(0 <= v <= 100 for v in result["fig516"].values())


def test_report_page_shows_every_experiment(stored, tmp_path):
    result = headline(stored["results"], stored["walls"], 300)
    path = write_report(tmp_path, stored["results"], result, stored["walls"])
    page = path.read_text()
    for anchor in ("Fig. 5.6", "Fig. 5.7", "Table 5.2", "Fig. 5.8b", "Fig. 5.9", "Fig. 5.10",
                   "Fig. 5.11", "Table 5.3", "Fig. 5.12", "Table 5.4", "Fig. 5.15",
                   "Fig. 5.16", "exploration.html", "recycling.html", "Chapter:"):
        assert anchor in page, anchor
    loo = 100 * result["loo_accuracy_with_contact"]
    assert f"{loo:.1f}%" in page
    assert f"{result['recycling_cleared']} of 15" in page
    bic = stored["results"]["discretize"]["bic"]["ObjHandVel"]["visited"]
    assert " · ".join(f"{k}: {v:.1f}" for k, v in bic.items()) in page   # why three classes


def test_report_shows_the_model_x_means_refused(stored, tmp_path):
    """A group that stopped below its bound says how decisively the next class was refused."""
    results = json.loads(json.dumps(stored["results"]))
    results["discretize"]["bic"]["Size"]["refused"] = {"4": -431.3}
    result = headline(results, stored["walls"], 300)
    page = write_report(tmp_path, results, result, stored["walls"]).read_text()
    assert "4: -431.3 (refused)" in page
