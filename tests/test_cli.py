import contextlib
import csv
import io
import json
import re
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest

from baltazar_drake.affordances.synthetic import playground_trials
from baltazar_drake.cli import build_parser, main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def synthetic_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "trials.csv"
    playground_trials(300, seed=1).save(path)
    return path


def test_learn_end_to_end_on_the_real_trials(capsys, tmp_path, real_trials_path):
    model = tmp_path / "model.json"
    code, out, _ = run(capsys, "learn", str(real_trials_path), "--roots",
                       "Action,Color,Shape,Size", "--out", str(model), "--json")
    assert code == 0
    r = json.loads(out)
    edges = {(e["from"], e["to"]): e["probability"] for e in r["edges"]}
    assert all(p > 0 for p in edges.values())
    assert max((p for (a, b), p in edges.items() if "Color" in (a, b)), default=0) < 0.05
    assert ["Action", "Contact"] in r["structure"] and model.is_file()

    code, out, _ = run(capsys, "query", str(model), "--target", "Action", "--evidence",
                       "ObjVel=fast,Shape=circle,Contact=short", "--json")
    dist = json.loads(out)["distribution"]
    assert code == 0 and max(dist, key=dist.get) == "tap"
    assert sum(dist.values()) == pytest.approx(1)

    code, out, _ = run(capsys, "query", str(model), "--target", "Action,Contact", "--json")
    assert "grasp,long" in json.loads(out)["distribution"]

    rows = tmp_path / "rows.csv"
    rows.write_text("Shape,ObjVel,Contact\ncircle,fast,short\n,slow,?\n")
    code, out, _ = run(capsys, "query", str(model), "--target", "Action", "--table",
                       str(rows), "--json")
    r = json.loads(out)
    assert code == 0 and r["target"] == "Action" and len(r["rows"]) == 2
    assert r["rows"][0]["distribution"] == pytest.approx(dist)        # the row above
    code, out, _ = run(capsys, "query", str(model), "--target", "Action", "--evidence",
                       "ObjVel=slow", "--json")
    assert r["rows"][1]["distribution"] == pytest.approx(json.loads(out)["distribution"])


def test_learn_defaults_the_roots_from_the_catalogue(capsys, synthetic_csv, tmp_path):
    code, out, _ = run(capsys, "learn", str(synthetic_csv), "--json")
    r = json.loads(out)
    assert code == 0 and r["method"] == "exact"
    assert set(r["roots"]) == {"Action", "Height", "Color", "Shape", "Size"}


def test_evaluate_loo_and_convergence(capsys, synthetic_csv, tmp_path):
    code, out, _ = run(capsys, "evaluate", "loo", str(synthetic_csv), "--hide", "Contact",
                       "--json")
    r = json.loads(out)
    # The synthetic table of seed 1: 224 of the 300 actions recognised without contact
    # (75 of 105 grasps, 80 of 97 taps, 69 of 98 touches), structure relearned per fold.
    assert code == 0 and r["n"] == 300
    assert r["accuracy"] == pytest.approx(224 / 300, abs=1e-12)          # 0.7467
    assert r["confusion"] == [[75, 15, 15], [14, 80, 3], [25, 4, 69]]
    assert r["per_state_accuracy"] == pytest.approx(
        {"grasp": 75 / 105, "tap": 80 / 97, "touch": 69 / 98}, abs=1e-12)
    plot = tmp_path / "conv.png"
    code, out, _ = run(capsys, "evaluate", "convergence", str(synthetic_csv), "--lengths",
                       "20,100", "--repeats", "3", "--plot", str(plot), "--json")
    r = json.loads(out)
    assert code == 0 and r["lengths"] == [20, 100] and plot.stat().st_size > 0


@pytest.mark.parametrize("argv, message", [
    (["learn", "/no/such.csv"], "no such file"),
    (["learn", "{csv}", "--roots", "Nope"], "no variable 'Nope'"),
    (["query", "{model}", "--target", "Action", "--evidence", "Contact=sideways"],
     "unknown state 'sideways'"),
    (["query", "{model}", "--target", "Action", "--evidence", "Contact"], "VARIABLE=state"),
    (["learn", "{csv}", "--forbid", "Action-Contact"], "FROM->TO"),
    (["query", "{model}", "--target", "Action", "--table", "{rows}"],
     "column 'Exp' is not a variable of the model"),
    (["query", "{model}", "--target", "Action", "--table", "{rows}", "--evidence", "Size=s0"],
     "drop --evidence"),
])
def test_bad_input_is_one_clear_line(capsys, synthetic_csv, tmp_path, argv, message):
    model = tmp_path / "m.json"
    assert main(["learn", str(synthetic_csv), "--out", str(model), "--json"]) == 0
    capsys.readouterr()
    rows = tmp_path / "rows.csv"
    rows.write_text("Exp,Shape\n1,s0\n")
    argv = [a.format(csv=synthetic_csv, model=model, rows=rows) for a in argv]
    code, out, err = run(capsys, *argv)
    assert code == 2 and message in err and "Traceback" not in err


def test_help_is_instant_and_imports_nothing_heavy():
    code = ("import sys, baltazar_drake.cli as c; c.build_parser(); "
            "print(any(m.split('.')[0] in ('pydrake', 'pgmpy', 'scipy', 'pandas') "
            "for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout
    assert out.strip() == "False"


def test_discretize_then_learn_keeps_the_discretizer(capsys, tmp_path):
    from test_discretize import as_written, make_trials
    raw = tmp_path / "raw.csv"
    as_written(make_trials(200, seed=2)).to_csv(raw, index=False)
    disc, table, model = tmp_path / "disc.json", tmp_path / "discrete.csv", tmp_path / "m.json"
    code, out, _ = run(capsys, "discretize", str(raw), "--out", str(table), "--model",
                       str(disc), "--json")
    assert code == 0 and json.loads(out)["ok_rows"] < 200
    code, out, _ = run(capsys, "learn", str(table), "--discretizer", str(disc), "--out",
                       str(model), "--json")
    assert code == 0
    saved = json.loads(model.read_text())
    assert saved["discretizer"]["format"] == json.loads(disc.read_text())["format"]
    shape = next(v for v in saved["variables"] if v["name"] == "Shape")
    assert sorted(shape["states"]) == ["ball", "box"] and shape["role"] == "feature"


def test_task_imitate_and_games_on_the_real_trials(capsys, tmp_path, real_trials_path):
    from baltazar_drake.imitation.chapter import demo2
    from baltazar_drake.imitation.mdp import MDP
    model, mdp_path, demo = tmp_path / "m.json", tmp_path / "mdp.json", tmp_path / "demo.csv"
    assert main(["learn", str(real_trials_path), "--roots", "Action,Color,Shape,Size",
                 "--out", str(model)]) == 0
    capsys.readouterr()
    code, out, _ = run(capsys, "task", "recycling", "--model", str(model), "--out",
                       str(mdp_path), "--json")
    assert code == 0 and len(json.loads(out)["states"]) == 17
    mdp = MDP.load(mdp_path)
    d = demo2(mdp)
    demo.write_text("state,action\n" + "".join(
        f"{mdp.states[x]},{mdp.actions[a]}\n" for x, a in zip(d.states, d.actions)))
    code, out, _ = run(capsys, "imitate", "--mdp", str(mdp_path), "--demo", str(demo), "--json")
    r = json.loads(out)
    assert code == 0 and set(r["policy"]) == set(mdp.states) and set(r["reward"]) == \
        set(mdp.states)
    assert r["policy"]["empty|big_ball"] == "TcR"           # never demonstrated (Table 5.4)
    assert r["policy"]["big_ball|big_ball"] == "TcL"        # despite the wrong GrR
    code, out, _ = run(capsys, "games", "--model", str(model), "--json")
    games = json.loads(out)["games"]
    assert code == 0 and len(games) == 4


def test_imitate_bad_demonstration(capsys, tmp_path, real_trials_path):
    model, mdp_path, demo = tmp_path / "m.json", tmp_path / "mdp.json", tmp_path / "demo.csv"
    main(["learn", str(real_trials_path), "--out", str(model)])
    main(["task", "recycling", "--model", str(model), "--out", str(mdp_path)])
    capsys.readouterr()
    demo.write_text("state,action\nempty|box,GrR\nempty|box,Jump\n")
    code, _, err = run(capsys, "imitate", "--mdp", str(mdp_path), "--demo", str(demo))
    assert code == 2 and "row 2: unknown action 'Jump'" in err


@pytest.fixture
def grid_files(tmp_path):
    """A 3 x 3 grid world's MDP file and a one-pair demonstration."""
    from baltazar_drake.imitation.mdp import grid_world
    mdp_path, demo = tmp_path / "grid.json", tmp_path / "demo.csv"
    grid_world().save(mdp_path)
    demo.write_text("state,action\n11,S\n")
    return mdp_path, demo


@pytest.mark.parametrize("measure", [None, "loss", "entropy"])
def test_imitate_ask_names_the_states_to_demonstrate_next(capsys, grid_files, tmp_path,
                                                          measure):
    mdp_path, demo = grid_files
    argv = ["imitate", "--mdp", str(mdp_path), "--demo", str(demo), "--steps", "400"]
    argv += ["--ask-measure", measure] if measure else []
    code, out, _ = run(capsys, *argv, "--ask", "3", "--json", "--out", str(tmp_path / "r.json"))
    r = json.loads(out)
    assert code == 0 and len(r["ask"]) == len(set(r["ask"])) == 3
    assert r["ask_measure"] == (measure or "loss")
    assert "11" not in r["ask"] and "22" not in r["ask"]    # demonstrated; certain (absorbing)
    value = [r["ask_value"][s] for s in r["ask"]]
    assert value == sorted(value, reverse=True) and value[-1] > 0
    assert max(v for s, v in r["ask_value"].items() if s not in r["ask"] + ["11"]) <= value[-1]
    assert r["ask_value"]["22"] == pytest.approx(0.0, abs=1e-12)
    if measure == "entropy":
        assert r["ask_value"] == r["entropy"]
    assert json.loads((tmp_path / "r.json").read_text())["ask"] == r["ask"]
    assert set(r["policy"]) == set(r["entropy"])
    code, text, _ = run(capsys, *argv, "--ask", "2")
    assert code == 0 and "ask next (2, most informative first" in text
    assert all(s in text for s in r["ask"][:2])
    code, out, _ = run(capsys, *argv, "--json")
    assert "ask" not in json.loads(out)


@pytest.mark.parametrize("k, expected", [("10", "cannot ask for 10 states (--ask): give 0 to 9"),
                                         ("-1", "--ask: -1 is below 0")])
def test_imitate_bad_ask(capsys, grid_files, k, expected):
    mdp_path, demo = grid_files
    code, out, err = run(capsys, "imitate", "--mdp", str(mdp_path), "--demo", str(demo),
                         "--ask", k)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert expected in err and "Traceback" not in err


def test_teach_passes_its_options_and_checks_the_teacher(capsys, tmp_path, monkeypatch,
                                                       real_trials_path):
    """`baltazar teach` on the real trials' model, the simulated loop stubbed (tests/
    test_teaching.py runs it): the options reach `teach`, its result is printed; a bad
    teacher or confidence is one line."""
    from baltazar_drake.experiments import teaching
    from baltazar_drake.imitation.chapter import OPTIMAL_ACTIONS
    model, teacher = tmp_path / "m.json", tmp_path / "teacher.json"
    assert main(["learn", str(real_trials_path), "--out", str(model)]) == 0
    teacher.write_text(json.dumps({s: good[0] for s, good in OPTIMAL_ACTIONS.items()}))
    capsys.readouterr()
    seen = {}

    def fake(model, teacher, out_dir, **options):
        seen.update(options, teacher=teacher, out_dir=out_dir)
        return {"steps": [], "policy": teacher, "stopped": "budget", "demonstrations": 0,
                "pairs": 0, "wrong_states": 0, "strategy": options["strategy"]}
    monkeypatch.setattr(teaching, "teach", fake)
    argv = ["teach", "--model", str(model), "--teacher", str(teacher), "--out",
            str(tmp_path / "t")]
    code, out, _ = run(capsys, *argv, "--budget", "3", "--strategy", "random", "--seed", "2",
                       "--json")
    assert code == 0 and json.loads(out)["strategy"] == "random"
    assert (seen["budget"], seen["strategy"], seen["seed"], seen["confidence"]) == \
        (3, "random", 2, 0.9)
    assert seen["teacher"]["box|small_ball"] == "GrL" and seen["out_dir"] == str(tmp_path / "t")
    code, text, _ = run(capsys, *argv)
    assert code == 0 and "active questions: stopped (budget)" in text
    monkeypatch.undo()
    code, _, err = run(capsys, *argv, "--confidence", "1.5")
    assert code == 2 and "--confidence: 1.5: give a number in (0, 1]" in err
    assert len(err.strip().splitlines()) == 1
    teacher.write_text(json.dumps({**{s: good[0] for s, good in OPTIMAL_ACTIONS.items()},
                                   "box|small_ball": "Jump"}))
    code, _, err = run(capsys, *argv)
    assert code == 2 and "action 'Jump' in state 'box|small_ball'" in err
    assert "Traceback" not in err


@pytest.fixture(scope="module")
def explored(tmp_path_factory):
    """A trial table of one trial, made by `baltazar explore --json`, and its output."""
    out = tmp_path_factory.mktemp("explore") / "raw.csv"
    capture = io.StringIO()
    with contextlib.redirect_stdout(capture):
        code = main(["explore", "--trials", "1", "--workers", "1", "--out", str(out),
                     "--json"])
    assert code == 0
    return out, json.loads(capture.getvalue())


def test_explore_writes_the_trial_table(capsys, explored):
    from baltazar_drake.trials import TRIAL_COLUMNS
    out, summary = explored
    assert summary["rows"] == 1
    assert out.read_text().splitlines()[0].split(",") == list(TRIAL_COLUMNS)
    code, _, err = run(capsys, "explore", "--trials", "1", "--out", str(out))
    assert code == 2 and "pass --resume" in err


def test_explore_prints_its_summary_as_text_without_json(capsys, explored):
    out, _ = explored
    code, text, _ = run(capsys, "explore", "--trials", "1", "--workers", "1", "--out",
                        str(out), "--resume")
    assert code == 0 and not text.lstrip().startswith("{")
    assert text.startswith(f"1 trials in {out} (0 run now, 1 kept from before")
    assert f"provenance: {out}.json" in text


def test_discretize_prints_its_summary_as_text_without_json(capsys, tmp_path):
    from test_discretize import as_written, make_trials
    raw = tmp_path / "raw.csv"
    as_written(make_trials(200, seed=2)).to_csv(raw, index=False)
    code, text, _ = run(capsys, "discretize", str(raw), "--out", str(tmp_path / "d.csv"),
                        "--model", str(tmp_path / "d.json"))
    lines = text.splitlines()
    assert code == 0 and lines[0] == f"192 of the 200 trials of {raw} discretized (seed 0):"
    assert lines[1].split() == ["Action", "categorical", "grasp", "53,", "tap", "60,",
                                "touch", "79"]
    assert lines[-1] == (f"discrete table written to {tmp_path / 'd.csv'}, discretizer to "
                         f"{tmp_path / 'd.json'}")


# ---------------------------------------------------------------- Meshcat and play
def test_keep_open_is_parsed_and_needs_meshcat(capsys, tmp_path):
    parser = build_parser()
    for argv in (["explore", "--out", str(tmp_path / "raw.csv")],
                 ["play", "--policy", __file__]):
        assert parser.parse_args(argv + ["--meshcat", "--keep-open"]).keep_open
        assert not parser.parse_args(argv).keep_open
        code, _, err = run(capsys, *argv, "--keep-open")
        assert code == 2 and err == (f"baltazar {argv[0]}: error: --keep-open keeps the "
                                     "--meshcat server up: give --meshcat too\n")


def test_keep_open_serves_meshcat_after_the_run_until_ctrl_c(capsys, explored,
                                                            monkeypatch):
    """`explore --meshcat --keep-open`: the summary is printed, then the server still
    answers at the URL said on stderr until Ctrl-C (KeyboardInterrupt), and the command
    ends normally."""
    out, _ = explored
    served = []

    def sleep(seconds):
        url = re.search(r"stays up at (http://\S+): press Ctrl-C", capsys.readouterr().err)
        served.append(urllib.request.urlopen(url.group(1), timeout=10).status)
        raise KeyboardInterrupt

    monkeypatch.setattr(time, "sleep", sleep)
    code = main(["explore", "--trials", "1", "--workers", "1", "--out", str(out), "--resume",
                 "--meshcat", "--keep-open"])
    assert code == 0 and served == [200]
    assert "Meshcat stopped" in capsys.readouterr().err


@pytest.mark.slow
def test_record_says_what_it_simulates_and_reuses_the_live_meshcat(capsys, explored,
                                                                  monkeypatch, tmp_path):
    """`explore --meshcat --record`: one Meshcat server, the live one; stderr names the
    trial simulated again and the recording's file; the recording opens on the live view's
    camera."""
    import systems.station
    from test_station import meshcat_camera
    out, _ = explored
    started = []
    start = systems.station.StartMeshcat
    monkeypatch.setattr(systems.station, "StartMeshcat",
                        lambda *a: started.append(start(*a)) or started[-1])
    html = tmp_path / "rec.html"
    code, text, err = run(capsys, "explore", "--trials", "1", "--workers", "1", "--out",
                          str(out), "--resume", "--meshcat", "--record", str(html))
    action = next(csv.DictReader(out.open()))["action"]
    assert code == 0 and len(started) == 1
    assert f"baltazar explore: simulating trials 0 ({action}) again to record them in " \
        f"{html}\n" in err
    assert f"recording: {html} (1 trials)" in text
    live = meshcat_camera(started[0].StaticHtml())
    assert np.allclose(meshcat_camera(html.read_text()), live)


def _fake_games(items):
    """parallel_map's stand-in for play_recycling's games: each cleared at once."""
    return [{"start": start, "seed": seed, "cleared": True, "steps": 0, "status": "done",
             "sim_time": 0.0, "wall_time": 0.0, "trace": [], "end_state": "empty|empty",
             "objects": {}} for start, seed, _ in items]


def test_play_starts_limits_the_games_and_refuses_a_bad_name(capsys, tmp_path, monkeypatch):
    from test_discretize import make_trials
    from baltazar_drake.affordances.discretize import Discretizer
    from baltazar_drake.affordances.synthetic import playground_network
    from baltazar_drake.experiments import recycling
    from baltazar_drake.imitation.taskspec import build_task_mdp, load_task_spec
    from baltazar_drake.trials import trial_seed
    spec = load_task_spec("recycling")
    policy, disc = tmp_path / "policy.json", tmp_path / "disc.json"
    policy.write_text(json.dumps(recycling.optimal_policy(
        build_task_mdp(spec, playground_network()), spec)))
    Discretizer.fit(make_trials(), seed=0).save(disc)
    monkeypatch.setattr(recycling, "parallel_map", lambda job, items, **kw: _fake_games(items))
    argv = ["play", "--policy", str(policy), "--discretizer", str(disc), "--seed", "4"]

    code, out, _ = run(capsys, *argv, "--starts", "box|small_ball,empty|box", "--json")
    games = json.loads(out)["games"]
    assert code == 0 and [g["start"] for g in games] == ["box|small_ball", "empty|box"]
    starts = recycling.start_states(spec)       # each game keeps its seed of the full run
    assert [g["seed"] for g in games] == [trial_seed(4, starts.index(g["start"]))
                                          for g in games]
    code, out, _ = run(capsys, *argv, "--starts", "empty|box")
    assert code == 0 and "cleared 1 of 1 start states" in out
    code, out, _ = run(capsys, *argv, "--json")
    assert [g["start"] for g in json.loads(out)["games"]] == starts

    code, _, err = run(capsys, *argv, "--starts", "box|small_ball,box|ball")
    assert code == 2 and len(err.splitlines()) == 1
    assert "argument --starts: box|ball: not a start state; the start states are " \
        "empty|big_ball, empty|small_ball" in err


def test_reproduce_sizes_default_to_the_default_runs(tmp_path):
    """`baltazar reproduce`'s size options default to ReproduceSettings' (a default run's
    finished stages stay reusable)."""
    from baltazar_drake.experiments.reproduce import ReproduceSettings
    args = build_parser().parse_args(["reproduce", "--out", str(tmp_path / "r")])
    default = ReproduceSettings(tmp_path)
    assert (args.watched, args.held_out, args.curiosity_trials) == \
        (default.watched, default.held_out, default.curiosity_trials)
    args = build_parser().parse_args(["reproduce", "--out", str(tmp_path / "r"),
                                      "--curiosity-trials", "4"])
    assert args.curiosity_trials == 4
