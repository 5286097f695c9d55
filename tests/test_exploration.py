"""Exploration trials and runs (baltazar_drake/experiments/exploration.py): one trial of
each action on the closed loop, a failed trial, and short runs: 1 worker = 2 workers =
a Dask cluster, and an interrupted run resumed; the eye views' labels, on drawn images.

Trials run on one diagram per process, reused with fresh contexts (the in-process runs
share the module's worker diagram)."""

import colorsys
import csv
import dataclasses
import json
import math
import shutil
from itertools import combinations

import numpy as np
import pytest
from matplotlib.transforms import Bbox

from baltazar_drake.errors import BaltazarError
from baltazar_drake.experiments import exploration
from baltazar_drake.experiments.exploration import (TrialSpec, draw_trial, explore,
                                                    make_config, run_trial)
from baltazar_drake.experiments.workers import worker_scene
from baltazar_drake.perception.descriptors import HUE_COLUMNS
from baltazar_drake.perception.pipeline import HandMarker, PerceptionParams
from baltazar_drake.trials import TRIAL_COLUMNS, sidecar_path, trial_seed
from systems.objects import COLOR_HUES_DEG, object_extent
from systems.primitives import OBSERVE, RETURN

SEED = 4            # trials 0, 1, 2 of run seed 4: a tap, a grasp and a touch
CENTRE = (-0.13, -0.16)
HAND_HUE = 280.0    # the hand's colour in the drawn eye views


@pytest.fixture(scope="module")
def config():
    return make_config()


@pytest.fixture(scope="module")
def playground(config):
    return worker_scene(config)      # the module's worker diagram (as workers=1)


def _spec(trial, name, action, height, xy=CENTRE, yaw=15.0):
    return TrialSpec(trial, trial_seed(99, trial), name, xy, yaw, action, height)


def _read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _hue_bin(color):
    return int(COLOR_HUES_DEG[color] // (360 / len(HUE_COLUMNS)))


# ------------------------------------------------------------------------- one trial
@pytest.mark.parametrize("name, action, height", [
    ("box_blue_small", "grasp", 0.02),
    ("ball_yellow_small", "tap", 0.01),
    ("box_green2_medium", "touch", 0.05)])
def test_one_trial_of_each_action(playground, config, name, action, height):
    result = run_trial(playground, _spec(1, name, action, height), config.settings.timeout)
    row = result.row
    assert row["status"] == "ok", row["status"]
    assert set(row) == set(TRIAL_COLUMNS)
    assert row["action"] == action and row["height"] == height
    shape, color = name.split("_")[:2]
    assert (row["true_shape"], row["true_color"]) == (shape, color)
    assert row["true_size_m"] == object_extent(name.split("_")[2])
    # Object descriptors: the colour's hue bin, the shape, an image size.
    hues = np.array([row[c] for c in HUE_COLUMNS])
    assert hues.sum() == pytest.approx(1.0, abs=1e-6)
    assert int(np.argmax(hues)) == _hue_bin(color) and hues.max() > 0.8
    if shape == "ball":
        assert row["roundness"] > 0.85 and row["compactness"] > 0.95
    else:
        assert row["roundness"] < 0.8 and row["compactness"] < 0.95
    assert 15 < row["size"] < 60                               # px, equivalent diameter
    # Effects: finite; contact for a grasp / touch, none for a tap; a tapped ball moves.
    for column in ("obj_vel", "hand_vel", "obj_hand_vel", "contact"):
        assert math.isfinite(row[column]), column
    if action in ("grasp", "touch"):
        assert row["contact"] > 0.3
    else:
        assert row["contact"] < 0.2
        assert abs(row["obj_vel"]) > 20
    assert 3.0 < result.sim_time < 12.0
    resting = result.phases[OBSERVE] - result.phases[RETURN]     # the eyes rest meanwhile
    assert resting > 0.3
    assert result.frames == pytest.approx((result.sim_time - resting) * 10, abs=2)


def test_an_object_off_the_table_is_a_failed_trial(playground, config):
    spec = _spec(2, "ball_blue_medium", "touch", 0.03, xy=(-0.13, 0.45))   # beyond the edge
    result = run_trial(playground, spec, config.settings.timeout)
    row = result.row
    assert row["status"] in ("not_seen", "object_fell"), row["status"]
    assert row["action"] == "touch" and row["true_shape"] == "ball"
    assert all(math.isnan(row[c]) for c in ("size", "obj_vel", "contact"))
    assert result.sim_time < 4.0            # stopped early, not at the timeout


def test_draws_depend_only_on_the_seed_and_the_trial(playground, config):
    station = playground.station
    wide = dataclasses.replace(config.settings, action_lambda_ranges={})
    a = draw_trial(station, 7, 3, wide)
    assert a == draw_trial(station, 7, 3, wide)
    assert a != draw_trial(station, 7, 4, wide)
    assert a.seed == trial_seed(7, 3)
    heights = [draw_trial(station, 7, t, wide).height for t in range(200)]
    assert 0.0 <= min(heights) < 0.01 and 0.07 < max(heights) <= 0.08
    actions = [draw_trial(station, 7, t, wide).action for t in range(300)]
    assert all(60 < actions.count(a) < 140 for a in ("grasp", "tap", "touch"))
    names = {draw_trial(station, 7, t, wide).object for t in range(300)}
    assert len(names) > 30                  # any object of the pool


def test_each_action_draws_its_heights(playground, config):
    """Grasps keep to the heights that can hold an object; taps and touches take the whole
    range; the same seeds give the same actions and, for tap and touch, the same λ."""
    station = playground.station
    draws = [config.draw(station, 7, t) for t in range(300)]
    everywhere = dataclasses.replace(config.settings, action_lambda_ranges={})
    wide = [draw_trial(station, 7, t, everywhere) for t in range(300)]
    grasp_low, grasp_high = config.settings.action_lambda_ranges["grasp"]
    assert (grasp_low, grasp_high) == (0.0, 0.04)
    for d, w in zip(draws, wide):
        assert d.action == w.action and d.object == w.object
        if d.action == "grasp":
            assert grasp_low <= d.height <= grasp_high
        else:
            assert d.height == w.height
    assert max(d.height for d in draws if d.action != "grasp") > 0.07
    with pytest.raises(BaltazarError, match="'jump' is not an action"):
        exploration.make_config(action_lambda_ranges={"jump": (0.0, 0.01)})
    with pytest.raises(BaltazarError, match="action_lambda_ranges\\['grasp'\\]"):
        exploration.make_config(action_lambda_ranges={"grasp": (0.05, 0.01)})


# ------------------------------------------------------------------------- runs
@pytest.fixture(scope="module")
def serial_table(tmp_path_factory, playground):
    out = tmp_path_factory.mktemp("serial") / "raw.csv"
    summary = explore(3, SEED, 1, out, progress=False)
    return out, summary


def test_a_run_writes_the_table_and_its_provenance(serial_table):
    out, summary = serial_table
    rows = _read(out)
    assert [int(r["trial"]) for r in rows] == [0, 1, 2]
    assert list(rows[0]) == list(TRIAL_COLUMNS)
    assert [r["action"] for r in rows] == ["tap", "grasp", "touch"]
    assert [int(r["seed"]) for r in rows] == [trial_seed(SEED, t) for t in range(3)]
    assert summary["rows"] == 3 and summary["ran"] == 3
    assert summary["ok"] + summary["failed"] == 3
    assert summary["ok"] >= 2, summary["status"]
    side = json.loads(sidecar_path(out).read_text())
    assert side["seed"] == SEED and side["trials"] == 3
    assert side["scenario"].startswith("playground.yaml@sha256:")
    assert {"drake", "numpy"} <= set(side["versions"])
    assert summary["realtime_rate"] > 0    # how fast is benchmarks/bench_exploration.py's


def test_two_workers_give_the_same_table(serial_table, tmp_path):
    out, _ = serial_table
    parallel = tmp_path / "raw.csv"
    summary = explore(3, SEED, 2, parallel, progress=False)
    assert summary["workers"] == 2
    assert parallel.read_text() == out.read_text()


def test_resume_after_an_interruption_gives_the_same_table(serial_table, tmp_path):
    out, _ = serial_table
    partial = tmp_path / "raw.csv"
    lines = out.read_text().splitlines(keepends=True)
    # Trials 0 and 2 finished (in that order), trial 1 cut mid-line by a crash.
    partial.write_text(lines[0] + lines[1] + lines[3] + lines[2][:40])
    shutil.copy(sidecar_path(out), sidecar_path(partial))
    summary = explore(3, SEED, 1, partial, resume=True, progress=False)
    assert summary["resumed"] == 2 and summary["ran"] == 1
    assert partial.read_text() == out.read_text()


def test_a_table_is_not_overwritten_or_resumed_with_another_seed(serial_table, tmp_path):
    out, _ = serial_table
    with pytest.raises(BaltazarError, match="--resume"):
        explore(3, SEED, 1, out, progress=False)
    copy = tmp_path / "raw.csv"
    shutil.copy(out, copy)
    shutil.copy(sidecar_path(out), sidecar_path(copy))
    with pytest.raises(BaltazarError, match="seed"):
        explore(3, SEED + 1, 1, copy, resume=True, progress=False)


def test_a_failed_trial_is_recorded_and_the_run_goes_on(playground, tmp_path, monkeypatch):
    original = exploration.draw_trial

    def off_the_table_first(station, run_seed, trial, *args, **kwargs):
        spec = original(station, run_seed, trial, *args, **kwargs)
        if trial == 0:
            spec = TrialSpec(spec.trial, spec.seed, spec.object, (-0.13, 0.45), 0.0,
                             spec.action, spec.height)
        return spec

    monkeypatch.setattr(exploration, "draw_trial", off_the_table_first)
    out = tmp_path / "raw.csv"
    summary = explore(2, SEED, 1, out, progress=False)
    rows = _read(out)
    assert rows[0]["status"] in ("not_seen", "object_fell")
    assert rows[0]["size"] == "" and rows[0]["true_shape"] in ("ball", "box")
    assert rows[1]["status"] == "ok"
    assert summary["failed"] == 1 and summary["failure_rate"] == 0.5


def test_a_dask_cluster_gives_the_same_rows(serial_table, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    out, _ = serial_table
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    try:
        with distributed.Client(cluster) as client:
            dask_out = tmp_path / "raw.csv"
            summary = explore(2, SEED, 1, dask_out, scheduler=client, progress=False)
    finally:
        cluster.close()
    assert summary["workers"] == "dask"
    assert dask_out.read_text().splitlines() == out.read_text().splitlines()[:3]


# ------------------------------------------------------------------------- eye views
def _eye_view(*blobs):
    """A 240 x 320 grey table with the (rows, columns, RGB) rectangles `blobs` on it."""
    image = np.full((240, 320, 3), 200, np.uint8)
    for rows, cols, rgb in blobs:
        image[rows, cols] = rgb
    return image


def test_eye_view_labels_fit_their_panel_and_do_not_overlap(tmp_path):
    """An object in the top right corner, and the hand beside another object: every
    blob's label lies inside its panel, on no other label and no blob's bounding box."""
    violet = colorsys.hsv_to_rgb(HAND_HUE / 360, 1.0, 1.0)
    image = _eye_view((slice(2, 40), slice(282, 318), (30, 60, 220)),
                      (slice(60, 90), slice(150, 180), tuple(int(255 * c) for c in violet)),
                      (slice(60, 90), slice(190, 220), (230, 210, 20)))
    frames = {name: {"t": 0.5, "images": {"left_eye": image, "right_eye": image}}
              for name in ("features", "act")}
    perception = PerceptionParams(hand=HandMarker(HAND_HUE))
    fig = exploration.save_camera_views(perception, frames, _spec(0, "box_blue_small", "tap",
                                                                  0.03), tmp_path / "v.png")
    assert (tmp_path / "v.png").is_file()
    renderer = fig.canvas.get_renderer()
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 4
    for ax in panels:
        panel = ax.get_window_extent(renderer)
        texts = {t.get_text(): t for t in ax.texts}
        assert len(texts) == 3 and "Baltazar's hand" in texts
        boxes = {label: Bbox.union([t.get_window_extent(renderer),
                                    t.get_bbox_patch().get_window_extent(renderer)])
                 for label, t in texts.items()}
        outside = [label for label, b in boxes.items()
                   if not (panel.x0 - 0.5 <= b.x0 and b.x1 <= panel.x1 + 0.5
                           and panel.y0 - 0.5 <= b.y0 and b.y1 <= panel.y1 + 0.5)]
        assert not outside
        overlapping = [(a, b) for a, b in combinations(boxes, 2)
                       if boxes[a].overlaps(boxes[b])]
        assert not overlapping
        blobs = [p.get_window_extent(renderer) for p in ax.patches]
        assert len(blobs) == 3
        assert not [a for a in boxes if any(boxes[a].overlaps(b) for b in blobs)]


# ------------------------------------------------------------------------- active
@pytest.fixture(scope="module")
def shipped_discretizer():
    """The discretizer of the stored default run's model (tests/data/simulated-model.json)."""
    from pathlib import Path
    model = json.loads((Path(__file__).parent / "data" / "simulated-model.json").read_text())
    return model["discretizer"]


def test_an_active_scene_is_several_objects_of_the_pool_from_the_seed(playground, config):
    from baltazar_drake.experiments.active_exploration import draw_scene
    station = playground.station
    scene = draw_scene(station, 7, 3, config.settings)
    assert scene == draw_scene(station, 7, 3, config.settings)
    assert scene != draw_scene(station, 7, 4, config.settings)
    assert len({name for name, _, _ in scene}) == config.settings.table_objects == 3
    region = station.scenario.table_region
    for _, xy, _ in scene:
        assert np.all(np.abs(np.subtract(xy, region.center)) <= region.half_extents)


def test_active_exploration_chooses_among_the_scene_and_resumes(serial_table, playground,
                                                               config, shipped_discretizer,
                                                               tmp_path):
    """Two active trials (taps, the shortest, among two objects) on an object of their
    scenes, at a λ bin's centre; the table resumed after the first gives the same file. A
    random run's sidecar is today's."""
    from baltazar_drake.affordances.discretize import as_discretizer
    from baltazar_drake.experiments.active_exploration import draw_scene
    random_out, _ = serial_table
    assert "strategy" not in json.loads(sidecar_path(random_out).read_text())
    config = dataclasses.replace(config, settings=dataclasses.replace(
        config.settings, actions=["tap"], table_objects=2))
    out = tmp_path / "active.csv"
    summary = explore(2, SEED, 2, out, progress=False, strategy="active",
                      discretizer=shipped_discretizer, config=config)
    rows = _read(out)
    assert [int(r["trial"]) for r in rows] == [0, 1] and summary["workers"] == 1
    assert "one after the other" in summary["notes"][0]
    side = json.loads(sidecar_path(out).read_text())
    assert side["strategy"] == "active" and side["active"]["table_objects"] == 2
    edges = as_discretizer(shipped_discretizer).group("Height").edges
    for row in rows:
        scene = draw_scene(playground.station, SEED, int(row["trial"]), config.settings)
        truths = {(n.split("_")[0], n.split("_")[1]) for n, _, _ in scene}
        assert (row["true_shape"], row["true_color"]) in truths
        assert float(row["height"]) in ((edges[:-1] + edges[1:]) / 2).tolist()
    partial = tmp_path / "partial.csv"
    partial.write_text("".join(out.read_text().splitlines(keepends=True)[:2]))
    shutil.copy(sidecar_path(out), sidecar_path(partial))
    again = explore(2, SEED, 1, partial, resume=True, progress=False, strategy="active",
                    discretizer=shipped_discretizer, config=config)
    assert again["resumed"] == 1 and partial.read_text() == out.read_text()
    assert [r["action"] for r in rows] == ["tap", "tap"]
    with pytest.raises(BaltazarError, match="strategy 'active', this run has 'random'"):
        explore(2, SEED, 1, partial, resume=True, progress=False, config=config)
    with pytest.raises(BaltazarError, match="needs --discretizer"):
        explore(1, SEED, 1, tmp_path / "x.csv", progress=False, strategy="active")
