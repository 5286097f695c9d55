"""X-means and the discretization of raw trial tables (§5.4.4)."""

import copy
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings, strategies as st

from baltazar_drake.affordances.discretize import (
    Discretizer, colour_names, colour_word, discretize_file, magnitude_names,
    read_raw_table, xmeans)
from baltazar_drake.affordances.variables import (
    CATALOGUE, HEIGHT_GRID, HUE_BINS, SHAPE_COLUMNS, Role, load_table, order_states)
from baltazar_drake.errors import BaltazarError
from baltazar_drake.experiments.figures import plot_clusters

HUE_PEAKS = {"yellow": 2, "green1": 4, "green2": 6, "blue": 10}
SIZES_M = (0.040, 0.045, 0.070, 0.075, 0.110)     # five sizes, three size classes
SHAPE_MEANS = {"ball": [0.98, 0.10, 0.90, 0.92, 0.70], "box": [0.95, 0.45, 0.75, 0.70, 0.95]}


def make_trials(n=300, seed=0, failed=0.05):
    """A raw trial table as exploration writes it: balls and boxes in four colours and five
    sizes, three actions with their effects, and some failed trials with missing values."""
    rng = np.random.default_rng(seed)
    shape = rng.choice(list(SHAPE_MEANS), n)
    colour = rng.choice(list(HUE_PEAKS), n)
    size_m = rng.choice(SIZES_M, n)
    action = rng.choice(["grasp", "tap", "touch"], n)
    rows = np.arange(n)
    hist = np.abs(rng.normal(0, 0.01, (n, HUE_BINS)))
    peak = np.array([HUE_PEAKS[c] for c in colour])
    hist[rows, peak] += 0.7 + rng.normal(0, 0.03, n)
    hist[rows, peak - 1] += 0.15
    hist[rows, peak + 1] += 0.15
    hist *= 500 / hist.sum(1, keepdims=True)       # pixel counts, not fractions

    def effect(means, noise):
        return np.array([means[a] for a in action]) + rng.normal(0, noise, n)

    frame = pd.DataFrame({"trial": rows, "seed": seed, "status": "ok", "action": action,
                          "height": rng.uniform(0.02, 0.12, n)})
    frame[[f"hue_{i}" for i in range(HUE_BINS)]] = hist
    frame[list(SHAPE_COLUMNS)] = (np.array([SHAPE_MEANS[s] for s in shape])
                                  + rng.normal(0, 0.02, (n, 5)))
    frame["size"] = 1000 * size_m + rng.normal(0, 3, n)
    frame["obj_vel"] = effect({"touch": 0.2, "grasp": 1.0, "tap": 2.5}, 0.1)
    frame["hand_vel"] = effect({"touch": 0.5, "grasp": 1.0, "tap": 1.8}, 0.1)
    frame["obj_hand_vel"] = effect({"touch": 1.5, "grasp": 0.2, "tap": 3.0}, 0.1)
    frame["contact"] = np.where(action == "tap", 0.0,
                                effect({"tap": 0.0, "touch": 0.5, "grasp": 2.0}, 0.05))
    frame["true_shape"], frame["true_color"], frame["true_size_m"] = shape, colour, size_m
    bad = rng.random(n) < failed
    frame.loc[bad, "status"] = "failed: unreachable"
    frame.loc[bad, ["size", "roundness", "obj_vel", "hue_3"]] = np.nan
    return frame


def as_written(frame):
    """make_trials' table with the values exploration writes (trials.COLUMN_RANGES): hue
    fractions instead of pixel counts, velocities as norms, shape ratios in (0, 1]."""
    frame = frame.copy()
    hue = [f"hue_{i}" for i in range(HUE_BINS)]
    frame[hue] = frame[hue].div(frame[hue].sum(axis=1), axis=0)
    for column in ("obj_vel", "hand_vel", "obj_hand_vel"):
        frame[column] = frame[column].abs()
    frame[list(SHAPE_COLUMNS)] = frame[list(SHAPE_COLUMNS)].clip(1e-3, 1.0)
    return frame


@pytest.fixture(scope="module")
def trials():
    return make_trials()


@pytest.fixture(scope="module")
def fitted(trials):
    return Discretizer.fit(trials, seed=0)


def ok_rows(frame):
    return frame[frame.status == "ok"].reset_index(drop=True)


def states_by_truth(data, frame, variable, truth):
    """Crosstab of a discretized variable against a ground-truth column."""
    return pd.crosstab(data.to_frame()[variable], ok_rows(frame)[truth])


# --------------------------------------------------------------------------- X-means

def gaussian_blobs(means, n_per, noise, seed=0):
    rng = np.random.default_rng(seed)
    means = np.asarray(means, dtype=float)
    points = np.repeat(means, n_per, axis=0) + rng.normal(0, noise, (len(means) * n_per,
                                                                      means.shape[1]))
    return points, np.repeat(np.arange(len(means)), n_per)


def assert_recovers(result, truth):
    """Each true cluster maps to exactly one found cluster and vice versa."""
    table = pd.crosstab(result.labels, truth).to_numpy()
    assert ((table > 0).sum(0) == 1).all() and ((table > 0).sum(1) == 1).all(), table


@pytest.mark.parametrize("covariance", ["spherical", "full"])
def test_xmeans_finds_three_clusters_in_1d(covariance):
    points, truth = gaussian_blobs([[0.0], [5.0], [11.0]], 60, 1.0)
    result = xmeans(points, k_min=2, k_max=8, seed=0, covariance=covariance)
    assert result.k == 3
    assert_recovers(result, truth)
    assert set(result.bic) >= {2, 3} and max(result.bic, key=result.bic.get) == 3


def test_xmeans_reports_the_model_it_refused_below_k_max():
    """Stopping below k_max, X-means says how much worse the best model with one cluster more
    was; stopping at k_max, there is nothing refused to report."""
    points, _ = gaussian_blobs([[0.0], [8.0]], 80, 1.0)
    below = xmeans(points, k_min=2, k_max=5, seed=0)
    assert below.k == 2 and list(below.refused) == [3]
    assert below.refused[3] < below.bic[2]
    assert xmeans(points, k_min=2, k_max=2, seed=0).refused == {}


def test_xmeans_makes_no_category_of_one_outlying_trial():
    """Contact times of none (0) and long (~1.3 s) and one touch whose lift was blocked
    (4.3 s): splitting the outlier off raises the BIC, but one trial is not a category. Two
    such trials are not either; M + 2 = 3 are."""
    rng = np.random.default_rng(1)
    base = np.concatenate([np.zeros(120), rng.normal(1.3, 0.15, 180)])
    for outliers, k in ((1, 2), (2, 2), (3, 3)):
        points = np.concatenate([base, 4.3 + 0.01 * np.arange(outliers)])[:, None]
        result = xmeans(points, k_min=2, k_max=3, seed=0, covariance="full")
        assert result.k == k and np.bincount(result.labels).min() >= 3, outliers


@pytest.mark.parametrize("seed", [0, 2, 3, 5])
def test_xmeans_finds_a_sparse_cluster_between_two_modes(seed):
    """Two wide modes and a few values between them: at k = 2 the boundary cuts the middle
    group in half and neither region's local 2-split improves its BIC (for these seeds), so
    only the globally refined split finds the third cluster (as a medium object-hand
    velocity would lie between the held and the tapped objects)."""
    rng = np.random.default_rng(seed)
    truth = np.repeat([0, 1, 2], [120, 20, 120])
    points = np.concatenate([rng.normal(-3, 0.8, 120), rng.normal(0, 0.5, 20),
                             rng.normal(3, 0.8, 120)])[:, None]
    result = xmeans(points, k_min=2, k_max=3, seed=0, covariance="full")
    assert result.k == 3 and result.bic[3] > result.bic[2]
    table = pd.crosstab(result.labels, truth)
    middle = table[1].idxmax()
    assert table.loc[middle, 1] >= 19 and table.loc[middle].sum() <= 30, table
    assert abs(np.sort(result.centres[:, 0])[1]) < 0.5


@pytest.mark.parametrize("covariance", ["spherical", "full"])
def test_xmeans_finds_two_clusters_in_5d(covariance):
    rng = np.random.default_rng(1)
    points, truth = gaussian_blobs(rng.normal(0, 3, (2, 5)) + [[0, 0, 0, 0, 0], [6, 0, 0, 0, 0]],
                                   80, 0.5)
    result = xmeans(points, k_min=1, k_max=8, seed=0, covariance=covariance)
    assert result.k == 2
    assert_recovers(result, truth)


@pytest.mark.parametrize("covariance", ["spherical", "full"])
def test_xmeans_finds_four_histogram_clusters_in_16d(covariance):
    profiles = np.zeros((4, HUE_BINS))
    for row, peak in enumerate([2, 5, 9, 13]):
        profiles[row, peak - 1:peak + 2] = [0.2, 0.6, 0.2]
    points, truth = gaussian_blobs(profiles, 50, 0.02)
    result = xmeans(points, k_min=2, k_max=8, seed=3, covariance=covariance)
    assert result.k == 4
    assert_recovers(result, truth)


def test_xmeans_is_deterministic_for_a_seed():
    points, _ = gaussian_blobs(np.random.default_rng(2).normal(0, 4, (5, 3)), 40, 1.0)
    a, b = xmeans(points, seed=7), xmeans(points, seed=7)
    assert a.bic == b.bic
    np.testing.assert_array_equal(a.centres, b.centres)
    np.testing.assert_array_equal(a.labels, b.labels)


def test_xmeans_keeps_one_gaussian_whole_with_k_min_1():
    points, _ = gaussian_blobs([[0.0, 0.0, 0.0]], 200, 1.0)
    assert xmeans(points, k_min=1, seed=0).k == 1


def test_spherical_bic_splits_an_elongated_gaussian_and_full_does_not():
    """Why the Discretizer scores with a full covariance: one Gaussian, one long axis."""
    rng = np.random.default_rng(4)
    points = rng.normal(0, 1, (300, 5)) * [3.0, 0.3, 0.3, 0.3, 0.3]
    assert xmeans(points, k_min=1, seed=0, covariance="spherical").k > 1
    assert xmeans(points, k_min=1, seed=0, covariance="full").k == 1


def test_xmeans_refuses_too_few_distinct_points_and_bad_arguments():
    with pytest.raises(BaltazarError, match="distinct"):
        xmeans(np.ones((20, 2)), k_min=2)
    with pytest.raises(BaltazarError, match="k_min"):
        xmeans(np.random.default_rng(0).normal(size=(20, 2)), k_min=3, k_max=2)
    with pytest.raises(BaltazarError, match="covariance"):
        xmeans(np.random.default_rng(0).normal(size=(20, 2)), covariance="diagonal")


# --------------------------------------------------------------------------- names

def test_magnitude_ladders_keep_magnitude_order():
    assert magnitude_names(("small", "medium", "big"), 3) == ("small", "medium", "big")
    assert magnitude_names(("small", "medium", "big"), 2) == ("small", "big")
    assert magnitude_names(("slow", "medium", "fast"), 4) == (
        "very_slow", "slow", "fast", "very_fast")
    assert magnitude_names(("none", "short", "long"), 2) == ("none", "long")
    assert magnitude_names(("none", "short", "long"), 4) == ("none", "short", "medium", "long")
    assert magnitude_names(("small", "medium", "big"), 7) == tuple(f"level{i}" for i in range(1, 8))
    for entry in CATALOGUE:
        if entry.role is Role.EFFECT or entry.name == "Size":
            for k in range(2, 9):
                names = magnitude_names(entry.state_names, k)
                assert len(set(names)) == k and order_states(names) == names, (entry.name, k)


def test_colour_words_and_numbering():
    assert [colour_word(b) for b in (0, 2, 5, 10, 15)] == [
        "red", "yellow", "green", "blue", "red"]
    centres = np.zeros((3, HUE_BINS))
    centres[[0, 1, 2], [6, 4, 10]] = 1.0
    assert colour_names(centres) == ["green2", "green1", "blue"]


# --------------------------------------------------------------------------- Discretizer

def test_discretizer_finds_the_objects_categories(trials, fitted):
    data = fitted.transform(trials)
    assert data.names == ["Action", "Height", "Color", "Shape", "Size", "ObjVel", "HandVel",
                          "ObjHandVel", "Contact"]
    assert [v.role for v in data.variables[:3]] == [Role.ACTION, Role.PARAMETER, Role.FEATURE]
    shape = states_by_truth(data, trials, "Shape", "true_shape")
    assert shape.loc["ball", "ball"] + shape.loc["box", "box"] == data.n_rows
    colour = states_by_truth(data, trials, "Color", "true_color")
    assert sorted(colour.index) == sorted(HUE_PEAKS)
    assert all(colour.loc[name, name] == colour[name].sum() for name in HUE_PEAKS)
    size = states_by_truth(data, trials, "Size", "true_size_m")
    assert list(size.idxmax()) == ["small", "small", "medium", "medium", "big"]
    assert data.variable("Size").states == ("small", "medium", "big")


SIMULATED_TRIALS = Path(__file__).parent / "data" / "simulated-trials.csv"


def test_baltazars_own_exploration_gives_the_classes_of_table_5_2():
    """The 300-trial table of a default `baltazar reproduce` run (seed 0): Shape splits into
    ball and box, Color into the four colours, Size into three; every effect into three
    classes, each action falling where §5.4.4 and Table 5.2 put it."""
    trials = pd.read_csv(SIMULATED_TRIALS)
    data = Discretizer.fit(trials, seed=0).transform(trials)
    frame = data.to_frame()
    assert {v.name: len(v.states) for v in data.variables} == {
        "Action": 3, "Height": 10, "Color": 4, "Shape": 2, "Size": 3, "ObjVel": 3,
        "HandVel": 3, "ObjHandVel": 3, "Contact": 3}
    shape = states_by_truth(data, trials, "Shape", "true_shape")
    assert shape.loc["ball", "ball"] + shape.loc["box", "box"] == data.n_rows
    colour = states_by_truth(data, trials, "Color", "true_color")
    assert (colour.to_numpy() > 0).sum(0).tolist() == [1, 1, 1, 1]     # one state a colour

    def share(variable, action, state, rows=frame):
        rows = rows[rows["Action"] == action]
        return (rows[variable] == state).mean()

    assert share("ObjVel", "grasp", "medium") > 0.55 and share("ObjVel", "tap", "fast") > 0.7
    assert share("ObjVel", "touch", "slow") == 1.0
    assert share("HandVel", "grasp", "medium") > 0.9 and share("HandVel", "tap", "fast") > 0.9
    assert share("HandVel", "touch", "slow") == 1.0
    # Object-hand: a touched object and the hand resting on it are both still (slow); a
    # held object moves with the hand, up to the fingers' occlusion of it (medium); a
    # tapped object flies off, and a hand lifts away from an object it failed to hold
    # (fast).
    assert share("ObjHandVel", "touch", "slow") > 0.95
    assert share("ObjHandVel", "tap", "fast") > 0.9
    assert share("ObjHandVel", "grasp", "medium") > 0.6
    # Contact is "more pronounced for grasp and touch actions than for tap ones": a tap is
    # felt for a few tens of ms (a struck ball) or not at all (the hand passing over), both
    # "none", or while the hand pushes a box along (short), never long. Long contact is a
    # held grasp: none of the big boxes, which do not fit the hand, gives one.
    assert share("Contact", "touch", "long") > 0.7 and share("Contact", "tap", "long") == 0
    assert share("Contact", "tap", "short") > 0.35 and share("Contact", "touch", "none") < 0.3
    size = trials.loc[trials["status"] == "ok", "true_size_m"].to_numpy()
    assert share("Contact", "grasp", "long", frame[size == 0.1]) == 0
    assert share("Contact", "grasp", "long", frame[size <= 0.05]) > 0.8


def test_a_box_seen_face_on_is_still_a_box():
    """The box in the right slot of the recycling game, turned 3.8 degrees: its outline is
    squarer (eccentricity 0.33, roundness 0.75) than any box of the exploration (0.48-0.67,
    0.64-0.72), and the Euclidean distance in standardised units puts it nearer the balls'
    centre. Weighed by how the shape descriptors vary together within a cluster (the pooled
    covariance the BIC fitted), it is far nearer the boxes."""
    trials = pd.read_csv(SIMULATED_TRIALS)
    shape = Discretizer.fit(trials, seed=0).group("Shape")
    view = pd.DataFrame([{"status": "ok", "convexity": 0.946, "eccentricity": 0.334,
                          "compactness": 0.914, "roundness": 0.753, "squareness": 0.856}])
    assert shape.variable.states[shape.encode(view, np.array([0]), "view")[0]] == "box"
    z = (view[list(shape.columns)].to_numpy(float)[0] - shape.offset) / shape.scale
    euclidean = ((shape.centres - z) ** 2).sum(1)
    assert shape.variable.states[shape.cluster_codes[euclidean.argmin()]] == "ball"


def test_rows_go_to_the_nearest_centre_under_the_pooled_covariance():
    """Two clusters (told apart by roundness) 2 apart along convexity, each long along the
    convexity-eccentricity diagonal: a point 2 out along the first cluster's long axis, its
    roundness half-way, is nearer the second centre in standardised Euclidean terms but lies
    within the spread of the first only."""
    rng = np.random.default_rng(0)
    along, across = rng.normal(0, 1.0, 400), rng.normal(0, 0.1, 400)
    diagonal = np.column_stack([along - across, along + across]) / np.sqrt(2)
    diagonal[200:, 0] += 2.0
    frame = pd.DataFrame({"status": "ok", "convexity": diagonal[:, 0],
                          "eccentricity": diagonal[:, 1],
                          "compactness": rng.normal(0.9, 0.01, 400),
                          "roundness": np.repeat([0.95, 0.7], 200) + rng.normal(0, 0.01, 400),
                          "squareness": rng.normal(0.9, 0.01, 400)})
    discretizer = Discretizer.fit(frame, seed=0)
    data = discretizer.transform(frame)
    assert (data.to_frame()["Shape"] == np.repeat(["ball", "box"], 200)).all()
    shape = discretizer.group("Shape")
    point = pd.DataFrame([{"status": "ok", "convexity": np.sqrt(2), "eccentricity": np.sqrt(2),
                           "compactness": 0.9, "roundness": 0.825, "squareness": 0.9}])
    assert shape.variable.states[shape.encode(point, np.array([0]), "p")[0]] == "ball"
    z = (point[list(shape.columns)].to_numpy(float)[0] - shape.offset) / shape.scale
    euclidean = ((shape.centres - z) ** 2).sum(1)
    assert shape.variable.states[shape.cluster_codes[euclidean.argmin()]] == "box"


def test_effects_are_named_by_magnitude(trials, fitted):
    frame = fitted.transform(trials).to_frame()
    by_action = pd.crosstab(frame["ObjVel"], frame["Action"]).idxmax()
    assert by_action.to_dict() == {"grasp": "medium", "tap": "fast", "touch": "slow"}
    contact = pd.crosstab(frame["Contact"], frame["Action"]).idxmax()
    assert contact.to_dict() == {"grasp": "long", "tap": "none", "touch": "short"}


def test_velocities_spanning_decades_are_told_apart_by_magnitude(trials):
    """As in simulation: a touched object's image velocity ~1, a lifted one's ~20, a tapped
    ball's ~130 px/s, spread by a factor: on a linear scale the tap's spread swallows the
    other two."""
    rng = np.random.default_rng(3)
    frame = trials.copy()
    typical = frame["action"].map({"touch": 1.0, "grasp": 20.0, "tap": 130.0}).to_numpy()
    frame["obj_vel"] = typical * np.exp(rng.normal(0, 0.4, len(frame)))
    data = Discretizer.fit(frame, seed=0).transform(frame).to_frame()
    table = pd.crosstab(data["ObjVel"], data["Action"])
    assert table.idxmax().to_dict() == {"grasp": "medium", "tap": "fast", "touch": "slow"}
    assert (table.max() / table.sum()).min() > 0.95, table


def test_height_on_a_fixed_grid(trials, fitted):
    data = fitted.transform(trials)
    height = ok_rows(trials)["height"].to_numpy()
    expected = np.minimum(((height - height.min()) / np.ptp(height) * HEIGHT_GRID).astype(int),
                          HEIGHT_GRID - 1)
    np.testing.assert_array_equal(data.codes[:, data.index("Height")], expected)
    assert data.variable("Height").states == tuple(f"h{i}" for i in range(HEIGHT_GRID))
    grid = fitted.group("Height")
    assert [grid.state(v) for v in height[:20]] == [data.variable("Height").states[c] for c in
                                                    expected[:20]]
    assert grid.state(-1.0) == "h0" and grid.state(1.0) == f"h{HEIGHT_GRID - 1}"


def test_failed_trials_are_ignored(trials, fitted):
    assert (trials.status != "ok").sum() > 0
    data = fitted.transform(trials)
    assert data.n_rows == (trials.status == "ok").sum()
    garbage = trials.copy()
    garbage.loc[garbage.status != "ok", "size"] = 1e9
    assert Discretizer.fit(garbage, seed=0).to_json() == fitted.to_json()


def test_json_round_trip_gives_the_same_transform(trials, fitted, tmp_path):
    restored = Discretizer.from_json(json.loads(json.dumps(fitted.to_json())))
    np.testing.assert_array_equal(restored.transform(trials).codes, fitted.transform(trials).codes)
    path = tmp_path / "disc.json"
    fitted.save(path)
    text = path.read_text()
    assert '"version": 1' in text and "NaN" not in text and "Infinity" not in text
    loaded = Discretizer.load(path)
    assert loaded.variables == fitted.variables
    np.testing.assert_array_equal(loaded.transform(trials).codes, fitted.transform(trials).codes)


def test_bad_model_files(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text("{not json")
    with pytest.raises(BaltazarError, match="not JSON"):
        Discretizer.load(path)
    with pytest.raises(BaltazarError, match="version"):
        Discretizer.from_json({"format": "baltazar-drake/discretizer", "version": 99})
    with pytest.raises(BaltazarError, match="<json>: group 1: missing field 'variable'"):
        Discretizer.from_json({"format": "baltazar-drake/discretizer", "version": 1,
                               "groups": [{"kind": "grid"}], "seed": 0})


# --------------------------------------------------------------------------- file checks
# A discretizer file edited by hand into nonsense is refused at loading, with one message
# naming the file, the group, the field and the value.

DELETE = object()      # an edit that removes the field


@pytest.fixture(scope="module")
def simulated():
    """The raw simulated table and the discretizer JSON `baltazar discretize` writes for it."""
    frame = read_raw_table(SIMULATED_TRIALS)
    return frame, Discretizer.fit(frame, seed=0).to_json()


def edited(doc, path, value):
    """A copy of a discretizer JSON with one field replaced (or removed: DELETE). `path`
    starts with a variable name for a field of its group, else it is a top-level field."""
    doc = copy.deepcopy(doc)
    names = [g["variable"]["name"] for g in doc["groups"]]
    node = doc["groups"][names.index(path[0])] if path[0] in names else doc
    path = path[1:] if path[0] in names else path
    for key in path[:-1]:
        node = node[key]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


def refused(tmp_path, doc, words):
    """Loading `doc` from a file fails with one line naming the file and every word."""
    path = tmp_path / "disc.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(BaltazarError) as e:
        Discretizer.load(path)
    message = str(e.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    for w in words:
        assert w in message, (w, message)
    return message


BIG = 10 ** 400        # an integer beyond the float range


@pytest.mark.parametrize("path, value, words", [
    (["Height", "edges"], [0.01, 0.02, 0.03],
     ["group 2 (Height)", "edges", "one more than the 10 states", "has 3 entries"]),
    (["Height", "edges", 3], 0.0, ["group 2 (Height)", "increase strictly", "edges[3] is 0.0"]),
    (["Height", "edges"], [0.0, 0.1, 0.1] + [0.1 * i for i in range(3, 11)],   # an empty bin
     ["edges[2] is 0.1, not above edges[1] = 0.1"]),
    (["Height", "edges", 5], math.nan, ["edges", "finite", "edges[5] is nan"]),
    (["Height", "edges", 5], math.inf, ["edges[5] is inf"]),
    (["Height", "edges", 5], BIG, ["edges[5] is 1000"]),
    (["Height", "edges", 5], "0.03", ["edges[5] is '0.03'"]),
    (["Height", "edges", 5], True, ["edges[5] is True"]),
    (["Height", "edges"], None, ["edges is None"]),
    (["Height", "edges"], DELETE, ["group 2 (Height)", "missing field 'edges'"]),
    (["Height", "columns"], "height", ["columns", "one column name", "'height'"]),
    (["Height", "columns"], ["height", "size"], ["columns", "['height', 'size']"]),
])
def test_a_bad_grid_is_refused(tmp_path, simulated, path, value, words):
    _, doc = simulated
    refused(tmp_path, edited(doc, path, value), words)


@pytest.mark.parametrize("path, value, words", [
    (["Size", "scale", 0], 0, ["group 5 (Size)", "scale must be > 0", "scale[0] is 0.0"]),
    (["Size", "scale", 0], -2.5, ["scale[0] is -2.5"]),
    (["Size", "scale"], [1.0, 2.0], ["scale", "one per column of size", "has 2 entries"]),
    (["Size", "offset", 0], math.nan, ["offset[0] is nan"]),
    (["ObjVel", "log_unit", 0], -1.0, ["group 6 (ObjVel)", "log_unit[0] is -1.0"]),
    (["ObjVel", "log_unit", 0], 0.0, ["log_unit must be > 0"]),
    (["ObjVel", "log_unit"], [1.0, 2.0], ["log_unit has 2 entries"]),
    (["Shape", "centres", 1, 2], math.inf, ["group 4 (Shape)", "centres[1][2] is inf"]),
    (["Size", "centres"], [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]],
     ["centres must be a k x 1 array", "centres[0] has 2 entries"]),
    (["Size", "centres"], [], ["centres has 0 entries"]),
    (["Size", "centres", 1], 2.0, ["centres[1] is 2.0"]),
    (["Size", "centres", 2, 0], 1e300, ["centres[2] is [1e+300]", "too large"]),
    (["Shape", "precision", 0, 1], 3.0,
     ["precision must be symmetric", "precision[0][1] is 3.0"]),
    (["Size", "precision"], [[-1.0]], ["precision", "positive definite", "eigenvalue is -1"]),
    (["Shape", "precision"], np.diag([1.0, 1, 1, 1, -2]).tolist(),
     ["positive definite", "eigenvalue is -2"]),
    (["Shape", "precision"], np.eye(4).tolist(), ["precision must be a 5 x 5 array",
                                                  "precision has 4 entries"]),
    (["Shape", "precision", 2, 2], BIG, ["precision[2][2] is 1000"]),
    (["Size", "cluster_codes"], [0, 1, 1],
     ["cluster_codes [0, 1, 1]", "no cluster to the state 'big'"]),
    (["Size", "cluster_codes"], [0, 1, 3], ["cluster_codes[2]", "in [0, 2]", "not 3"]),
    (["Size", "cluster_codes"], [0, 1.5, 2], ["cluster_codes[1]", "not 1.5"]),
    (["Size", "cluster_codes"], [0, 1, -1], ["cluster_codes[2]", "not -1"]),
    (["Size", "cluster_codes"], [0, 1], ["3 state indices", "not [0, 1]"]),
    (["Size", "cluster_codes"], "012", ["cluster_codes", "not '012'"]),
    (["Size", "covariance"], "diagonal", ["covariance", "spherical, full", "'diagonal'"]),
    (["Size", "covariance"], 5, ["covariance", "not 5"]),
    (["Size", "bic", 0, 1], math.inf, ["bic[0]", "finite number", "not inf"]),
    (["Size", "bic", 0, 0], 0, ["bic[0]: k", "not 0"]),
    (["Size", "bic", 0, 0], math.nan, ["bic[0]: k", "not nan"]),
    (["Size", "bic"], [[2, 1.0], [2, 3.0]], ["bic gives k=2 twice"]),
    (["Size", "bic"], {"2": 1.0}, ["bic must be a list of pairs", "{'2': 1.0}"]),
    (["Size", "bic_refused"], [[4, BIG]], ["bic_refused[0]", "not 1000"]),
    (["Size", "normalize_rows"], "false", ["normalize_rows", "'false'"]),
    (["Size", "log_unti"], [1.0], ["group 5 (Size)", "unknown field 'log_unti'"]),
    (["Size", "centres"], DELETE, ["missing field 'centres'"]),
    (["Size", "kind"], "xmeans", ["kind", "'xmeans'"]),
])
def test_bad_clusters_are_refused(tmp_path, simulated, path, value, words):
    _, doc = simulated
    refused(tmp_path, edited(doc, path, value), words)


@pytest.mark.parametrize("path, value, words", [
    (["seed"], math.inf, ["seed", "not inf"]),
    (["seed"], math.nan, ["seed", "not nan"]),
    (["seed"], BIG, ["seed", "not 1000"]),
    (["seed"], -1, ["seed", "not -1"]),
    (["seed"], 1.5, ["seed", "not 1.5"]),
    (["seed"], "0", ["seed", "not '0'"]),
    (["seed"], DELETE, ["missing field 'seed'"]),
    (["groups"], [], ["groups", "non-empty list", "not []"]),
    (["groups"], {"Size": 1}, ["groups", "{'Size': 1}"]),
    (["groups", 3], 7, ["group 4:", "must be an object, not 7"]),
    (["Size", "variable", "name"], "Shape", ["group 5 (Shape)", "'Shape'", "group 4"]),
    (["groups", 8, "kind"], DELETE, ["group 9 (Contact)", "missing field 'kind'"]),
    (["comment"], "edited", ["unknown field 'comment'"]),
])
def test_a_bad_discretizer_is_refused(tmp_path, simulated, path, value, words):
    _, doc = simulated
    refused(tmp_path, edited(doc, path, value), words)


@pytest.mark.parametrize("path, value, words", [
    (["Size", "variable", "states"], "ab", ["group 5 (Size)", "states", "'ab'"]),
    (["Size", "variable", "states"], ["small", "", "big"], ["states", "['small', '', 'big']"]),
    (["Size", "variable", "states"], ["small", 3, "big"], ["states", "['small', 3, 'big']"]),
    (["Size", "variable", "states"], ["small", "small", "big"], ["repeats a state"]),
    (["Size", "variable", "states"], ["small"], ["1 state(s)"]),
    (["Size", "variable", "states"], None, ["states", "not None"]),
    (["Size", "variable", "role"], "cause", ["variable 'Size'", "unknown role 'cause'"]),
    (["Size", "variable", "role"], None, ["unknown role None"]),
    (["Size", "variable", "name"], "", ["name", "non-empty string", "not ''"]),
    (["Size", "variable", "name"], 5, ["name", "not 5"]),
    (["Size", "variable", "role"], DELETE, ["group 5 (Size)", "a variable must be an object"]),
    (["Size", "variable"], "Size", ["group 5", "not 'Size'"]),
])
def test_a_bad_variable_is_refused(tmp_path, simulated, path, value, words):
    _, doc = simulated
    refused(tmp_path, edited(doc, path, value), words)


def test_a_bad_discretizer_in_a_model_file_is_refused(tmp_path):
    """The model file's discretizer goes through the same checks, the model's path first."""
    from baltazar_drake.affordances.model import AffordanceModel
    d = json.loads((Path(__file__).parent / "data" / "simulated-model.json").read_text())
    d["discretizer"] = edited(d["discretizer"], ["Size", "precision"], [[-1.0]])
    path = tmp_path / "m.json"
    path.write_text(json.dumps(d))
    with pytest.raises(BaltazarError, match=re.escape(f"{path}: discretizer: group ")
                       + r"\d+ \(Size\): precision .* positive definite"):
        AffordanceModel.load(path)


def test_a_valid_file_round_trips_unchanged(tmp_path, simulated):
    """Loading checks the file and changes nothing: saved again it is the same text, and it
    gives the same states; a file from before the precision was stored still loads."""
    frame, doc = simulated
    path = tmp_path / "disc.json"
    path.write_text(json.dumps(doc, indent=1))
    loaded = Discretizer.load(path)
    assert loaded.to_json() == doc
    again = tmp_path / "again.json"
    loaded.save(again)
    assert again.read_text() == path.read_text()
    expected = Discretizer.fit(frame, seed=0).transform(frame).codes
    np.testing.assert_array_equal(loaded.transform(frame).codes, expected)
    old = edited(edited(doc, ["Size", "precision"], DELETE), ["Size", "bic_refused"], DELETE)
    old_size = Discretizer.from_json(old).group("Size")
    np.testing.assert_array_equal(old_size.precision, np.eye(1))


def _subtrees(node):
    yield node
    children = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
    for child in children:
        yield from _subtrees(child)


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.just(BIG) | st.floats()
    | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=4),
    max_leaves=8)


@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_a_fuzzed_discretizer_loads_and_transforms_or_is_refused(simulated, data):
    """One field of a valid file, at any depth, replaced by any JSON value (or by another
    part of the file): loading then transforming the raw table works or raises BaltazarError
    naming the file, nothing else."""
    frame, doc = simulated
    doc = copy.deepcopy(doc)
    parent, key = doc, data.draw(st.sampled_from(list(doc)))
    while isinstance(parent[key], (dict, list)) and parent[key] and data.draw(st.integers(0, 3)):
        parent = parent[key]
        key = data.draw(st.sampled_from(list(parent) if isinstance(parent, dict)
                                        else range(len(parent))))
    parent[key] = data.draw(JSON_VALUES | st.sampled_from(list(_subtrees(simulated[1]))))
    text = json.dumps(doc)                       # NaN and Infinity as Python's json writes them
    try:
        discretizer = Discretizer.from_json(json.loads(text), "fuzzed.json")
    except BaltazarError as e:
        assert str(e).startswith("fuzzed.json: ") and "\n" not in str(e)
        return
    try:
        discretizer.transform(frame, "raw.csv")
    except BaltazarError:
        pass

def test_transform_of_new_trials(fitted):
    new = make_trials(120, seed=11)
    data = fitted.transform(new)
    shape = states_by_truth(data, new, "Shape", "true_shape")
    assert shape.loc["ball", "ball"] + shape.loc["box", "box"] >= 0.95 * data.n_rows
    colour = states_by_truth(data, new, "Color", "true_color")
    assert sum(colour.loc[name, name] for name in HUE_PEAKS) >= 0.95 * data.n_rows


def test_groups_without_columns_are_skipped(trials):
    partial = trials.drop(columns=["height", "hand_vel"])
    assert "Height" not in Discretizer.fit(partial, seed=0).transform(partial).names
    assert "HandVel" not in Discretizer.fit(partial, seed=0).transform(partial).names


def test_two_clusters_get_ladder_names():
    frame = make_trials(200, seed=5)
    noise = np.random.default_rng(5).normal(0, 0.05, len(frame))
    frame["contact"] = np.where(frame.action == "tap", 0.0, 1.0) + noise
    frame["size"] = np.where(frame.true_size_m < 0.06, 40.0, 90.0) + 10 * noise
    data = Discretizer.fit(frame, seed=0).transform(frame)
    assert data.variable("Contact").states == ("none", "long")
    assert data.variable("Size").states == ("small", "big")


# --------------------------------------------------------------------------- bad input

def with_value(frame, column, row, value):
    frame = frame.copy().astype({column: object})
    frame.loc[row, column] = value
    return frame


@pytest.mark.parametrize("value, what", [("abc", "non-numeric value 'abc'"),
                                         (np.nan, "empty or NaN"), (np.inf, "non-finite")])
def test_bad_numeric_cells_name_column_and_row(trials, fitted, value, what):
    row = int(np.flatnonzero(trials.status == "ok")[4])
    bad = with_value(trials, "roundness", row, value)
    for call in (lambda: fitted.transform(bad), lambda: Discretizer.fit(bad)):
        with pytest.raises(BaltazarError, match=rf"'roundness', row {row + 1}\b.*{what}"):
            call()


def test_missing_column_at_transform(trials, fitted):
    with pytest.raises(BaltazarError, match="'eccentricity'.*Shape"):
        fitted.transform(trials.drop(columns=["eccentricity"]))


def test_partial_group_at_fit(trials):
    with pytest.raises(BaltazarError, match="Color needs columns \\['hue_15'\\]"):
        Discretizer.fit(trials.drop(columns=["hue_15"]))


def test_empty_table_and_no_ok_rows(trials):
    with pytest.raises(BaltazarError, match="no rows"):
        Discretizer.fit(trials.iloc[:0])
    with pytest.raises(BaltazarError, match=f"none of the {len(trials)} rows has status 'ok' "
                       r"\(statuses seen: \['failed: timeout'\]\)"):
        Discretizer.fit(trials.assign(status="failed: timeout"))
    with pytest.raises(BaltazarError, match="no columns of the variable catalogue"):
        Discretizer.fit(trials[["trial", "status"]])


def test_unknown_action_and_zero_histogram(trials, fitted):
    row = int(np.flatnonzero(trials.status == "ok")[0])
    with pytest.raises(BaltazarError, match=rf"'action', row {row + 1}.*'push'"):
        fitted.transform(with_value(trials, "action", row, "push"))
    zero = trials.copy()
    zero.loc[row, [f"hue_{i}" for i in range(HUE_BINS)]] = 0.0
    with pytest.raises(BaltazarError, match=rf"row {row + 1}.*sums to 0"):
        fitted.transform(zero)


def test_degenerate_groups_name_the_variable(trials):
    with pytest.raises(BaltazarError, match="Size.*distinct"):
        Discretizer.fit(trials.assign(size=50.0))
    with pytest.raises(BaltazarError, match="'height' has the single value"):
        Discretizer.fit(trials.assign(height=0.05))
    one_blob = trials.assign(size=np.random.default_rng(0).normal(50, 3, len(trials)))
    with pytest.raises(BaltazarError, match="Size.*single cluster"):
        Discretizer.fit(one_blob, k_min=1)


@pytest.mark.parametrize("column, value, meaning, valid", [
    ("contact", "-0.5", "a total contact time (s)", "[0, inf)"),
    ("contact", "inf", "a total contact time (s)", "[0, inf)"),
    ("size", "-20.0", "a blob's equivalent diameter (px)", "(0, inf)"),
    ("size", "0.0", "a blob's equivalent diameter (px)", "(0, inf)"),
    ("obj_vel", "-1.5", "the norm of an image velocity (px/s)", "[0, inf)"),
    ("obj_hand_vel", "-0.2", "the norm of an image velocity (px/s)", "[0, inf)"),
    ("hue_4", "1.5", "a hue histogram entry", "[0, 1]"),
    ("hue_7", "-0.1", "a hue histogram entry", "[0, 1]"),
    ("convexity", "1.2", "a shape ratio of a blob", "(0, 1]"),
    ("roundness", "0.0", "a shape ratio of a blob", "(0, 1]"),
    ("eccentricity", "-0.1", "an eccentricity", "[0, 1]"),
    ("true_size_m", "-0.05", "an object's size (m)", "(0, inf)"),
])
def test_an_impossible_value_in_an_ok_row_is_refused(tmp_path, column, value, meaning, valid):
    """Raw tables are read with their physical ranges (trials.COLUMN_RANGES): the error names
    the file, the column, the row, the trial and the value."""
    frame = pd.read_csv(SIMULATED_TRIALS, dtype=str)
    row = 7
    frame.loc[row, column] = value
    raw = tmp_path / "raw.csv"
    frame.to_csv(raw, index=False)
    message = (f"{raw}: column '{column}', row {row + 1} (data row, trial "
               f"{frame.loc[row, 'trial']}): value {value} is impossible for {meaning}")
    with pytest.raises(BaltazarError, match=re.escape(message) + ".*valid values are "
                       + re.escape(valid)):
        discretize_file(raw, tmp_path / "discrete.csv", tmp_path / "disc.json")
    assert not (tmp_path / "discrete.csv").exists()


def test_impossible_values_in_a_failed_row_are_not_looked_at(tmp_path):
    """Failed rows have empty measurements: only ok rows are held to the ranges."""
    frame = pd.read_csv(SIMULATED_TRIALS, dtype=str)
    frame.loc[7, ["status", "size", "contact", "hue_4"]] = ["timeout", "-1", "-1", "7"]
    frame.loc[9, "size"] = "-2"
    raw = tmp_path / "raw.csv"
    frame.to_csv(raw, index=False)
    with pytest.raises(BaltazarError, match=r"column 'size', row 10 \(data row, trial 9\): "
                                            r"value -2 is impossible"):
        discretize_file(raw, tmp_path / "discrete.csv", tmp_path / "disc.json")
    frame.loc[9, "status"] = "object_fell"
    frame.to_csv(raw, index=False)
    summary = discretize_file(raw, tmp_path / "discrete.csv", tmp_path / "disc.json")
    assert summary["rows"] == 300 and summary["ok_rows"] == 298


# --------------------------------------------------------------------------- file job, figure

def test_discretize_file_writes_table_and_model(trials, tmp_path):
    trials = as_written(trials)
    raw = tmp_path / "raw.csv"
    trials.to_csv(raw, index=False)
    summary = discretize_file(raw, tmp_path / "out" / "discrete.csv", tmp_path / "disc.json")
    json.dumps(summary)
    assert summary["ok_rows"] == (trials.status == "ok").sum()
    shape = summary["variables"]["Shape"]
    assert shape["states"] == ["ball", "box"] and shape["k"] == 2 and 2 in shape["bic"]
    assert sum(shape["counts"].values()) == summary["ok_rows"]
    expected = Discretizer.load(tmp_path / "disc.json").transform(trials)
    assert all(len(np.unique(column)) == card    # every state is seen, so the table reloads
               for column, card in zip(expected.codes.T, expected.cardinalities))
    reloaded = load_table(tmp_path / "out" / "discrete.csv")
    assert [(v.name, v.states) for v in reloaded.variables] == [
        (v.name, v.states) for v in expected.variables]
    np.testing.assert_array_equal(reloaded.codes, expected.codes)
    parquet = tmp_path / "raw.parquet"
    trials.to_parquet(parquet)
    again = discretize_file(parquet, tmp_path / "d2.csv", tmp_path / "m2.json")
    assert again["variables"] == summary["variables"]


def test_plot_clusters_writes_a_figure(trials, fitted, tmp_path):
    path = plot_clusters(trials, fitted, tmp_path / "fig" / "clusters.png")
    assert path.stat().st_size > 10_000
    partial = trials.drop(columns=list(SHAPE_COLUMNS))
    plot_clusters(partial, Discretizer.fit(partial), tmp_path / "partial.png")
