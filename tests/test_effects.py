"""Effect regressions (§5.4.3): image velocities and contact duration."""

import numpy as np
import pytest

from baltazar_drake.affordances.variables import CATALOGUE, Role
from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.effects import (EFFECT_NAMES, contact_duration,
                                               effect_descriptors, fit_line, image_velocity)

DT = 1 / 30


def test_effect_names_are_the_trial_table_effect_columns():
    cols = {c for e in CATALOGUE if e.role is Role.EFFECT for c in e.raw_columns}
    assert set(EFFECT_NAMES) == cols and len(EFFECT_NAMES) == 4


def test_fit_line():
    t = np.linspace(0, 2, 41)
    slope, bias = fit_line(t, 3.0 * t - 1.5)
    assert slope == pytest.approx(3.0) and bias == pytest.approx(-1.5)
    y = 3.0 * t - 1.5 + np.random.default_rng(0).normal(0, 0.01, t.shape)
    y[5] = np.nan                                  # NaNs are skipped
    assert fit_line(t, y)[0] == pytest.approx(3.0, abs=0.05)
    assert all(np.isnan(fit_line([1.0], [2.0])))
    assert all(np.isnan(fit_line([1.0, 1.0], [2.0, 3.0])))
    with pytest.raises(BaltazarError):
        fit_line([1, 2, 3], [1, 2])


def test_image_velocity_is_the_fitted_line_inclination():
    t = np.arange(60) * DT
    # an object moving at 90 px/s along a direction, wherever it starts in the image
    direction = np.array([0.6, 0.8])
    for start in ([100.0, 80.0], [300.0, 10.0]):
        obj = np.array(start) + 90.0 * t[:, None] * direction
        assert image_velocity(t, obj) == pytest.approx(90.0, rel=1e-9)
    # at rest: zero, and frame-to-frame tracking noise stays small (finite differences of
    # the same noise would give |v| ~ 30 px/s)
    noise = np.random.default_rng(0).normal(0, 1.0, (60, 2))
    assert image_velocity(t, np.full((60, 2), 50.0)) == pytest.approx(0.0, abs=1e-9)
    assert image_velocity(t, 50.0 + noise) < 3.0
    # moved and then still (a lifted object held up): the mean velocity over the window
    lift = np.column_stack([np.full(60, 200.0), 150.0 - 60.0 * np.minimum(t, 1.0)])
    assert 20.0 < image_velocity(t, lift) < 60.0
    # lost samples (NaN) are skipped
    obj_lost = 90.0 * t[:, None] * direction
    obj_lost[10:14] = np.nan
    assert image_velocity(t, obj_lost) == pytest.approx(90.0, rel=1e-9)
    assert np.isnan(image_velocity(t[:1], obj_lost[:1]))          # one position only
    assert np.isnan(image_velocity(t[10:14], obj_lost[10:14]))    # never seen


def test_contact_bias_is_the_contact_duration():
    n = 90                                                     # 3 s window at 30 Hz
    t = np.arange(n) * DT
    none = np.zeros(n)
    tap = np.zeros(n)
    tap[20:26] = 1                                             # 0.2 s
    touch = np.zeros(n)
    touch[30:60] = 1                                           # 1 s
    grasp = np.zeros(n)
    grasp[25:] = 1                                             # held to the end
    values = [contact_duration(t, c) for c in (none, tap, touch, grasp)]
    assert values[0] == 0.0
    assert values == sorted(values) and len(set(values)) == 4  # longer contact, larger bias
    assert values[1] == pytest.approx(6 * DT)
    assert values[2] == pytest.approx(30 * DT)
    assert values[3] == pytest.approx(65 * DT)
    # independent of when the contact happens in the window
    early, late = np.zeros(n), np.zeros(n)
    early[:15] = 1
    late[-15:] = 1
    assert contact_duration(t, early) == pytest.approx(contact_duration(t, late))
    assert contact_duration(t, np.ones(n)) == pytest.approx(n * DT)
    assert np.isnan(contact_duration([], []))


def test_effect_descriptors_of_a_tap():
    n = 60
    t = np.arange(n) * DT
    hand = np.column_stack([100 + 150 * t, np.full(n, 120.0)])   # moving at 150 px/s
    obj = np.tile([130.0, 120.0], (n, 1))
    hit = 10
    # object pushed at the hit, then decelerating by friction: speed 120 - 60 (t - t_hit)
    th = t[hit:] - t[hit]
    obj[hit:, 0] += 120 * th - 30 * th ** 2
    contact = np.zeros(n)
    contact[hit:hit + 3] = 1
    eff = effect_descriptors(t, obj, hand, contact)
    assert set(eff) == set(EFFECT_NAMES)
    assert eff["hand_vel"] == pytest.approx(150.0)
    # the pushed object moves (on average over the window) slower than the hand
    assert 20.0 < eff["obj_vel"] < 150.0
    assert eff["contact"] == pytest.approx(3 * DT)
    # the pair's relative velocity: the inclination of obj - hand, per image axis
    du = fit_line(t, obj[:, 0] - hand[:, 0])[0]
    assert eff["obj_hand_vel"] == pytest.approx(abs(du))
