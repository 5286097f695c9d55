"""`baltazar reproduce`: stages reused when finished with the same settings and inputs, redone
with what reads them; the pure helpers that turn a stage's tables into its results, each on a
small hand-made input; the headline's keys; the report page (on a stored run's results); and
(slow) the whole chapter on a small configuration."""

import json
import time
from html.parser import HTMLParser
from pathlib import Path

import pytest

from baltazar_drake.affordances.discretize import FORMAT, VERSION, Discretizer
from baltazar_drake.errors import BaltazarError
from baltazar_drake.experiments.reproduce import (NEEDS, SIZES, STAGES, ReproduceSettings,
                                                  Stages, _learn, _relative, grasp_heights,
                                                  headline, learned_policies, reproduce,
                                                  state_counts)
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


class _Images(HTMLParser):
    """Each <img>'s src, with the href of the link it is in (None outside a link)."""

    def __init__(self):
        super().__init__()
        self.href, self.images = None, {}

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "a":
            self.href = attrs.get("href")
        elif tag == "img":
            self.images[attrs["src"]] = self.href

    def handle_endtag(self, tag):
        if tag == "a":
            self.href = None


def test_report_links_each_image_to_its_full_size(stored, tmp_path):
    """The eye views are thumbnails, three to a row: each opens its image at full size."""
    views = stored["results"]["explore"]["recording"]["camera_views"]
    for name in views + ["fig-5-9.png"]:
        (tmp_path / name).write_bytes(b"")          # the report shows the images it finds
    result = headline(stored["results"], stored["walls"], 300)
    parser = _Images()
    parser.feed(write_report(tmp_path, stored["results"], result, stored["walls"]).read_text())
    assert set(parser.images) == set(views) | {"fig-5-9.png"}
    assert all(href == src for src, href in parser.images.items()), parser.images


def test_report_shows_the_model_x_means_refused(stored, tmp_path):
    """A group that stopped below its bound says how decisively the next class was refused."""
    results = json.loads(json.dumps(stored["results"]))
    results["discretize"]["bic"]["Size"]["refused"] = {"4": -431.3}
    result = headline(results, stored["walls"], 300)
    page = write_report(tmp_path, results, result, stored["walls"]).read_text()
    assert "4: -431.3 (refused)" in page


# --------------------------------------------------------------------------- pure helpers
def height_discretizer(edges):
    """A discretizer with only a Height grid on `edges` (states h0, h1, ...)."""
    return Discretizer.from_json({"format": FORMAT, "version": VERSION, "seed": 0, "groups": [
        {"kind": "grid", "columns": ["height"], "edges": list(edges),
         "variable": {"name": "Height", "states": [f"h{k}" for k in range(len(edges) - 1)],
                      "role": "parameter"}}]})


def test_grasp_heights_are_the_centre_of_the_most_probable_bin():
    """Uneven bins, the best bin of one size the last: the centre of bin k is the mean of
    edges k and k + 1, for every kind of that size (the box and the small ball are small)."""
    discretizer = height_discretizer([0.0, 0.01, 0.03, 0.06, 0.10])
    controller = {"fig_5_8b": {"small": {"h0": 0.1, "h1": 0.2, "h2": 0.3, "h3": 0.4},
                               "big": {"h0": 0.3, "h1": 0.5, "h2": 0.1, "h3": 0.1}}}
    heights = grasp_heights(controller, discretizer)
    assert heights == {("grasp", "big_ball"): pytest.approx(0.02, abs=1e-12),
                       ("grasp", "small_ball"): pytest.approx(0.08, abs=1e-12),
                       ("grasp", "box"): pytest.approx(0.08, abs=1e-12)}
    # The first bin; a size the controller's balls never had (here big) gets no height.
    controller = {"fig_5_8b": {"small": {"h0": 0.7, "h1": 0.1, "h2": 0.1, "h3": 0.1},
                               "medium": {"h0": 0.0, "h1": 0.0, "h2": 1.0, "h3": 0.0}}}
    assert grasp_heights(controller, discretizer) == {
        ("grasp", "small_ball"): pytest.approx(0.005, abs=1e-12),
        ("grasp", "box"): pytest.approx(0.005, abs=1e-12)}
    assert grasp_heights({"fig_5_8b": {"small": {}}}, discretizer) == {}


def test_learned_policies_are_demo1s_and_demo2s_columns():
    imitation = {"table54": {"rows": [
        {"state": "box|empty", "demo1": ["GrL"], "learned1": "GrL", "learned2": "TcL"},
        {"state": "empty|small_ball", "demo1": ["TpR"], "learned1": "TpR", "learned2": "TpR"},
        {"state": "big_ball|box", "demo1": ["TcL", "GrR"], "learned1": "GrR",
         "learned2": "TcL"}]}}
    assert learned_policies(imitation) == (
        {"box|empty": "GrL", "empty|small_ball": "TpR", "big_ball|box": "GrR"},
        {"box|empty": "TcL", "empty|small_ball": "TpR", "big_ball|box": "TcL"})


def test_headline_takes_each_figure_from_its_stage():
    results = {
        "evaluate": {"loo_with_contact": {"accuracy": 0.95, "n": 30},
                     "loo_without_contact": {"accuracy": 0.8, "n": 30}},
        "learn": {"color_edge_probability": 0.012},
        "imitation": {"table54": {"rows": [
            {"state": "box|empty", "learned1": "GrL", "learned2": "TcL"},
            {"state": "empty|box", "learned1": "GrR", "learned2": "GrR"}]}},
        "fig516": {"error_rates": [0.0, 0.05, 0.15], "wrong_percent": [0.0, 1.25, 6.5],
                   "wrong_percent_std": [0.0, 9.0, 9.0]},
        "play": {"recycling_cleared": 12, "n": 15},
        "demonstrator": {"demonstrator_recognition": {"grasp": 0.9, "tap": 1.0,
                                                      "touch": 0.8}, "accuracy": 0.9}}
    assert headline(results, {"explore": 250.5, "learn": 1.25, "play": 60.0}, 300) == {
        "loo_accuracy_with_contact": 0.95,
        "loo_accuracy_without_contact": 0.8,
        "color_edge_probability": 0.012,
        "table54_demo1_policy": {"box|empty": "GrL", "empty|box": "GrR"},
        "table54_demo2_policy": {"box|empty": "TcL", "empty|box": "GrR"},
        "fig516": {"0": 0.0, "0.05": 1.25, "0.15": 6.5},
        "recycling_cleared": 12,
        "demonstrator_recognition": {"grasp": 0.9, "tap": 1.0, "touch": 0.8},
        "trials": 300,
        "wall_seconds": 311.75}


def test_relative_writes_the_paths_under_the_report_directory_relative_to_it(tmp_path):
    out = tmp_path / "run"
    value = {"html": out / "exploration.html",
             "csv": [str(out / "demos" / "demo1.csv"), 3],
             "others": (str(out) + "2/raw.csv", Path("/elsewhere/raw.csv"), None),
             "text": "grasp", "nested": {"dir": out, "rate": 0.5}}
    assert _relative(out, value) == {
        "html": "exploration.html", "csv": [str(Path("demos") / "demo1.csv"), 3],
        "others": [str(out) + "2/raw.csv", str(Path("/elsewhere/raw.csv")), None],
        "text": "grasp", "nested": {"dir": ".", "rate": 0.5}}


def test_state_counts_pair_the_discrete_rows_with_the_ok_trials():
    """The discrete table has a row per ok trial: a failed trial in the middle of the raw
    table is skipped, not paired with the next discrete row."""
    import pandas as pd
    raw = pd.DataFrame({"status": ["ok", "failed", "ok", "ok", "ok"],
                        "true_shape": ["ball", "box", "box", "ball", "box"],
                        "true_size_m": [0.05, 0.08, 0.05, 0.08, 0.05]})
    discrete = pd.DataFrame({"Shape": ["s0", "s1", "s0", "s1"],
                             "Size": ["small", "small", "big", "small"]})
    assert state_counts(discrete, raw, "Shape", "true_shape") == {
        "s0": {"ball": 2, "box": 0}, "s1": {"ball": 0, "box": 2}}
    assert state_counts(discrete, raw, "Size", "true_size_m") == {
        "big": {"0.05": 0, "0.08": 1}, "small": {"0.05": 3, "0.08": 0}}


def test_the_learn_stage_learns_from_what_the_discretize_stage_wrote(tmp_path):
    """No raw table in the report directory: the learn stage reads discrete.csv and
    discretizer.json, leaves them as they are, and writes the model learned from them."""
    from test_discretize import as_written, make_trials
    from baltazar_drake.affordances.discretize import discretize_file
    from baltazar_drake.affordances.exploration_model import learn_exploration_model
    from baltazar_drake.affordances.model import AffordanceModel
    out = tmp_path / "report"
    raw = tmp_path / "raw.csv"
    as_written(make_trials(200, seed=2)).to_csv(raw, index=False)
    discretize_file(raw, out / "discrete.csv", out / "discretizer.json")
    written = {n: ((out / n).read_bytes(), (out / n).stat().st_mtime_ns)
               for n in ("discrete.csv", "discretizer.json")}
    result = _learn(ReproduceSettings(out, trials=30))
    assert {n: ((out / n).read_bytes(), (out / n).stat().st_mtime_ns) for n in written} == \
        written
    model = AffordanceModel.load(out / "model.json")
    assert model.to_json() == learn_exploration_model(out / "discrete.csv",
                                                      out / "discretizer.json").to_json()
    assert model.discretizer == Discretizer.load(out / "discretizer.json").to_json()
    assert model.settings.roots == ("Action", "Height", "Color", "Shape", "Size")
    assert result["structure"] == model.structure_edges()


def test_only_the_sizes_a_run_changes_enter_the_stage_keys(tmp_path):
    """A default run's stage keys are those it had before the sizes were settings."""
    default = ReproduceSettings(tmp_path)
    assert all(default.sizes(stage) == {} for stage in STAGES)
    small = ReproduceSettings(tmp_path, controller_trials=6, games="a", demo_steps=1,
                              birl_steps=100, fig516_trials=2, play_starts=["box|small_ball"],
                              watched=9, curiosity_trials=2)
    assert small.games == ("a",) and small.play_starts == ("box|small_ball",)
    assert {stage: small.sizes(stage) for stage in SIZES} == {
        "controller": {"controller_trials": 6}, "evaluate": {}, "games": {"games": ["a"]},
        "imitation": {"demo_steps": 1, "birl_steps": 100},
        "fig516": {"fig516_trials": 2, "birl_steps": 100},
        "play": {"play_starts": ["box|small_ball"]}, "observe": {"watched": 9},
        "active": {"birl_steps": 100}, "curiosity": {"curiosity_trials": 2}}


def test_bad_sizes(tmp_path):
    for name in ("controller_trials", "convergence_repeats", "demo_steps", "birl_steps",
                 "fig516_trials"):
        with pytest.raises(BaltazarError, match=f"{name} must be >= 1"):
            ReproduceSettings(tmp_path, **{name: 0})
    with pytest.raises(BaltazarError, match=r"play_starts must be some of \['empty\|big_ball'"):
        ReproduceSettings(tmp_path, play_starts=("box|ball",))
    with pytest.raises(BaltazarError, match="watched must be >= 1, got 0"):
        ReproduceSettings(tmp_path, watched=0)
    for name in ("curiosity_seeds", "curiosity_trials"):
        with pytest.raises(BaltazarError, match=f"{name} must be >= 1, got 0"):
            ReproduceSettings(tmp_path, **{name: 0})
    with pytest.raises(BaltazarError, match=r"curiosity_world_trials must be >= 10 .*got 9"):
        ReproduceSettings(tmp_path, curiosity_world_trials=9)
    with pytest.raises(BaltazarError, match="play_starts"):
        ReproduceSettings(tmp_path, play_starts=())
    with pytest.raises(BaltazarError, match=r"games must be some of \['a', 'b', 'c', 'd'\]"):
        ReproduceSettings(tmp_path, games=("e",))


def test_the_curiosity_stage_never_explores_the_held_out_tables_seed(tmp_path):
    """The held-out table is the exploration of seed + 1: a random playground run of that
    seed would learn from the very trials it is scored on."""
    from baltazar_drake.experiments.reproduce import curiosity_seeds, curve_points
    worlds, playground = curiosity_seeds(ReproduceSettings(tmp_path, seed=4))
    assert list(worlds) == [4, 5, 6] and list(playground) == [6, 7, 8]
    assert curve_points(15) == [5, 10, 15] and curve_points(12) == [5, 10, 12]
    assert curve_points(2) == [2]


# --------------------------------------------------------------------------- smoke run
# The smallest run in which every stage still writes its outputs: the fewest exploration
# trials the settings allow, two grasps for the controller, one demonstration of each
# action, one step of each of Demo1 and Demo2, short BIRL chains, one noisy demonstration
# per error rate of Fig. 5.16, Fig. 5.12's first game, the recycling game (and the
# tap-right probe) from one start state, two watched and two held-out trials (one per
# worker), and curious against random exploration in one run each of 20 trials in each
# benchmark world and of two trials in the playground (21 s of a 553 s run at load 4-5.4).
# Measured before the curiosity stage: 431 s on the project's 2-core machine shared with
# other jobs (load average 3.3-4.0); the 30 trials took 162 s of it and their recording
# 31 s (README, "Tests and CI": why it is not the 2 minutes aimed at). Every stage's cost
# is simulated time with the eyes rendering.
SMALL = dict(trials=30, controller_trials=2, convergence_repeats=2, games=("a",),
             demonstrations=1, demo_steps=1, birl_steps=50, fig516_trials=1,
             play_starts=("big_ball|small_ball",), observed_own=10, watched=2, held_out=2,
             active_runs=1, curiosity_seeds=1, curiosity_world_trials=20, curiosity_trials=2)
# What each stage writes into the report directory (besides stages/<stage>.json).
STAGE_FILES = {
    "explore": ("raw.csv", "raw.csv.json", "exploration.html"),
    "discretize": ("discrete.csv", "discretizer.json", "fig-5-7.png"),
    "learn": ("model.json", "model.bif", "fig-5-9.png", "fig-5-9-edges.png", "fig-5-11.png"),
    "controller": ("controller/raw.csv", "controller/raw.csv.json", "controller/model.json",
                   "fig-5-8b.png"),
    "evaluate": ("fig-5-10.png",), "games": (), "demonstrator": (),
    "imitation": ("demos/demo1.csv", "demos/demo2.csv"),
    "fig516": ("fig-5-16.png",), "play": ("recycling.html",),
    "observe": ("watched.csv", "held-out.csv", "fig-observation.png"),
    "active": ("fig-active.png",),
    "curiosity": ("curiosity/random-2.csv", "curiosity/active-2.csv", "fig-curiosity.png"),
    "report": ("index.html", "results.json")}
TASK_ACTIONS = {"TcL", "TcR", "TpL", "TpR", "GrL", "GrR"}


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    settings = ReproduceSettings(tmp_path_factory.mktemp("reproduce") / "report", **SMALL)
    start = time.perf_counter()
    result = reproduce(settings, progress=False)
    return settings.out, result, time.perf_counter() - start


@pytest.mark.slow
def test_a_small_run_writes_every_stages_outputs(small_run):
    out, result, wall = small_run
    print(f"\nsmall reproduce run: {wall:.0f} s")
    assert set(STAGE_FILES) == set(STAGES)
    for stage, files in STAGE_FILES.items():
        stored = json.loads((out / "stages" / f"{stage}.json").read_text())
        assert stored["stage"] == stage and stored["wall_sec"] >= 0
        for name in files:
            assert (out / name).is_file() and (out / name).stat().st_size > 0, (stage, name)
    stages = {s: json.loads((out / "stages" / f"{s}.json").read_text())["result"]
              for s in STAGES}
    explore = stages["explore"]
    assert explore["trials"] == 30 and explore["ok"] + explore["failed"] == 30
    assert explore["ok"] >= 27
    views = explore["recording"]["camera_views"]
    assert len(views) == 3 and all((out / v).is_file() for v in views)    # one per action
    assert stages["controller"]["trials"] == 2 and stages["controller"]["fig_5_8b"]
    assert len(stages["evaluate"]["convergence"]["lengths"]) >= 2
    assert stages["evaluate"]["convergence"]["repeats"] == 2
    assert len(stages["games"]["network"]) == 4
    assert [g["game"] for g in stages["games"]["simulation"]["games"]] == ["a"]
    assert stages["demonstrator"]["n"] == 3
    imitation = stages["imitation"]
    assert imitation["demo1"]["n_steps"] == imitation["demo2"]["n_steps"] == 1
    assert imitation["settings"]["birl_steps"] == 50
    assert stages["fig516"]["trials"] == 1 and stages["fig516"]["settings"]["steps"] == 50
    assert [g["start"] for g in stages["play"]["games"]] == ["big_ball|small_ball"]
    assert [g["start"] for g in stages["play"]["tap_right_probe"]["games"]] == \
        ["big_ball|small_ball"]
    import pandas as pd
    observe = stages["observe"]
    assert (observe["n_own"], observe["n_watched"], observe["n_held_out"]) == (10, 2, 2)
    assert observe["watch"]["trials"] == 2 and observe["watch"]["out"] == "watched.csv"
    assert observe["held_out_table"]["trials"] == 2
    assert list(observe["learners"]) == ["own 10", "own 10 + watched 2", "own 12"]
    assert observe["learners"]["own 10 + watched 2"]["watched_rows"] == 2
    watched_rows = pd.read_csv(out / "watched.csv", keep_default_na=False)
    assert (watched_rows["action"] == "").all() and (watched_rows["contact"] == "").all()
    active = stages["active"]
    assert set(active) == {"recycling", "grid"}
    for case in (c for rates in active.values() for c in rates.values()):
        assert len(case["active"]["demonstrations_to_optimal"]["values"]) == 1
        assert case["settings"]["steps"] == 50
    curiosity = stages["curiosity"]
    assert set(curiosity["worlds"]) == {"chapter network", "10-variable network"}
    for world in curiosity["worlds"].values():
        assert world["points"] == [10, 20] and world["seeds"] == [0]
        for strategy in ("random", "active"):
            assert len(world["kl"][strategy]) == 1 and len(world["kl"][strategy][0]) == 2
            assert len(world["mean_kl"][strategy]) == 2
    playground = curiosity["playground"]
    assert playground["points"] == [2] and playground["seeds"] == [2]
    assert playground["held_out"] == "held-out.csv"
    for strategy in ("random", "active"):          # really simulated: two trials each
        (run,) = playground["runs"][strategy]
        assert run["summary"]["ok"] + run["summary"]["failed"] == 2
        assert len(run["held_out_log_likelihood"]) == 1
    page = (out / "index.html").read_text()
    assert "Fig. 5.16" in page and "recycling.html" in page
    assert "Learning by observation" in page and "fig-observation.png" in page
    assert "active BIRL" in page and "fig-active.png" in page
    assert "Curious against random exploration" in page and "fig-curiosity.png" in page


@pytest.mark.slow
def test_a_small_runs_headline_figures_are_sane(small_run):
    import pandas as pd
    out, result, _ = small_run
    assert json.loads((out / "results.json").read_text()) == result
    assert set(result) == HEADLINE_KEYS
    # Above chance: always naming the exploration's most frequent action.
    chance = pd.read_csv(out / "discrete.csv")["Action"].value_counts(normalize=True).max()
    for key in ("loo_accuracy_with_contact", "loo_accuracy_without_contact"):
        assert chance < result[key] <= 1, (key, result[key], chance)
    assert 0 <= result["color_edge_probability"] <= 1
    for key in ("table54_demo1_policy", "table54_demo2_policy"):
        assert len(result[key]) == 15 and set(result[key].values()) <= TASK_ACTIONS
    assert list(result["fig516"]) == ["0", "0.05", "0.1", "0.15", "0.2", "0.25", "0.3", "0.35",
                                      "0.4", "0.45", "0.5"]
    assert all(0 <= v <= 100 for v in result["fig516"].values())
    cleared = result["recycling_cleared"]
    assert isinstance(cleared, int) and not isinstance(cleared, bool) and 0 <= cleared <= 1
    assert 0 <= cleared <= 15
    recognition = result["demonstrator_recognition"]
    assert set(recognition) == {"grasp", "tap", "touch"}
    assert all(0 <= v <= 1 for v in recognition.values()), recognition      # none NaN
    assert result["trials"] == 30 and result["wall_seconds"] > 0


@pytest.mark.slow
def test_a_small_run_again_reuses_every_stage(small_run, capsys):
    out, result, _ = small_run
    again = reproduce(ReproduceSettings(out, **SMALL), progress=True)
    err = capsys.readouterr().err
    assert [s for s in STAGES[:-1] if f"[{s}] reused" not in err] == []
    assert again == {**result, "wall_seconds": again["wall_seconds"]}
