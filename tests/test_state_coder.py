"""StateCoder: one object's values coded as Discretizer.transform codes a table's rows."""

import numpy as np
import pandas as pd
import pytest

from test_discretize import HUE_PEAKS, SHAPE_MEANS, SIMULATED_TRIALS, make_trials

from baltazar_drake.affordances.discretize import Discretizer
from baltazar_drake.affordances.state_coder import StateCoder, object_values
from baltazar_drake.affordances.variables import HUE_BINS, SHAPE_COLUMNS
from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES
from baltazar_drake.perception.pipeline import PerceivedObject


def descriptors(shape, size_m, colour):
    """Noise-free descriptors of an object, in make_trials' units (pixel-count histogram)."""
    hist = np.full(HUE_BINS, 1.0)
    peak = HUE_PEAKS[colour]
    hist[peak] += 350
    hist[peak - 1] += 75
    hist[peak + 1] += 75
    out = {f"hue_{i}": float(h) for i, h in enumerate(hist)}
    out.update(dict(zip(SHAPE_COLUMNS, SHAPE_MEANS[shape])))
    out["size"] = 1000 * size_m
    return out


def perceived(track_id, values, p_W=(0.4, 0.0, 0.74)):
    return PerceivedObject(track_id, values, np.asarray(p_W, float), np.zeros(2), np.zeros(2),
                           np.zeros(2), 100, (0, 0, 10, 10), 0.0, False)


def scattered_rows(n, seed):
    """Raw rows spread far beyond make_trials' clusters (hue peaks anywhere, sizes and
    speeds over decades, λ beyond the grid at both ends): many lie near a boundary."""
    rng = np.random.default_rng(seed)
    frame = pd.DataFrame(rng.gamma(0.3, 50.0, (n, HUE_BINS)),
                         columns=[f"hue_{i}" for i in range(HUE_BINS)])
    frame[list(SHAPE_COLUMNS)] = rng.uniform(0.0, 1.2, (n, len(SHAPE_COLUMNS)))
    frame["size"] = rng.uniform(0.0, 150.0, n)
    for column in ("obj_vel", "hand_vel", "obj_hand_vel"):
        frame[column] = 10 ** rng.uniform(-3, 3, n) * rng.choice([-1, 1], n)
    frame["contact"] = rng.uniform(-0.5, 4.0, n)
    frame["height"] = rng.uniform(-0.1, 0.3, n)
    frame["status"], frame["action"] = "ok", rng.choice(["grasp", "tap", "touch"], n)
    return frame


@pytest.fixture(scope="module")
def discretizer():
    return Discretizer.fit(make_trials(), seed=0)


@pytest.mark.parametrize("table", ["synthetic", "simulated"])
def test_one_row_at_a_time_equals_transform(table):
    """On the trials it was fitted to and on rows scattered far beyond them."""
    trials = make_trials() if table == "synthetic" else pd.read_csv(SIMULATED_TRIALS)
    discretizer = Discretizer.fit(trials, seed=0)
    frame = pd.concat([trials, scattered_rows(3000, seed=6)], ignore_index=True)
    frame = frame[frame["status"] == "ok"].reset_index(drop=True)
    expected = discretizer.transform(frame).to_frame()
    names = [v.name for v in discretizer.variables if v.name != "Action"]
    coder = StateCoder(discretizer, names)
    columns = [c for g in discretizer.groups for c in g.columns if c != "action"]
    for i, row in enumerate(frame[columns].to_dict("records")):
        assert coder.code(row) == {n: expected.at[i, n] for n in names}, i
    # Every state of every variable was reached: the rows cross every boundary.
    for name in names:
        assert set(expected[name]) == set(discretizer.group(name).variable.states), name


def test_no_table_is_built_per_object(discretizer, monkeypatch):
    coder = StateCoder(discretizer, ["Color", "Shape", "Size", "Height"])
    row = {**descriptors("ball", 0.040, "yellow"), "height": 0.05}

    def refuse(*args, **kwargs):
        raise AssertionError("a DataFrame was built")
    monkeypatch.setattr(pd, "DataFrame", refuse)
    assert coder.code(row)["Shape"] == "ball"


def test_unobserved_and_given_states(discretizer):
    coder = StateCoder(discretizer, ["Action", "Color", "Size", "ObjVel"])
    ball = descriptors("ball", 0.040, "yellow")
    assert coder.code({**ball, "size": float("nan"), "obj_vel": None}) == {"Color": "yellow"}
    empty = {**ball, **{f"hue_{i}": 0.0 for i in range(HUE_BINS)}}
    assert "Color" not in coder.code(empty)               # a histogram with nothing in it
    assert coder.code({"Action": "tap", "Size": "big"}) == {"Action": "tap", "Size": "big"}
    with pytest.raises(BaltazarError, match="unknown state 'huge' for Size"):
        coder.code({"Size": "huge"})
    with pytest.raises(BaltazarError, match="'size' must be a number"):
        coder.code({"size": "big"})
    with pytest.raises(BaltazarError, match="Action is not coded from numbers"):
        coder.code({"action": 1.0})
    # A variable given a number is an error; given NaN, it is coded from its raw columns.
    with pytest.raises(BaltazarError, match=r"Size is given as 3; give a state name, or the "
                                            r"raw columns \['size'\]"):
        coder.code({"Size": 3})
    assert coder.code({**ball, "Size": float("nan")}) == coder.code(ball)


def test_object_values():
    ball = descriptors("ball", 0.040, "yellow")
    assert object_values(perceived(1, ball)) is ball
    assert object_values(ball) is ball and object_values(None) == {}
    vector = np.arange(len(DESCRIPTOR_NAMES), dtype=float)
    assert object_values(vector) == dict(zip(DESCRIPTOR_NAMES, vector.tolist()))
    with pytest.raises(BaltazarError, match="PerceivedObject"):
        object_values([1.0, 2.0])
