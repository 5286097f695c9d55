"""Effect regressions (§5.4.3): velocity slopes and contact duration."""

import numpy as np
import pytest

from baltazar_drake.affordances.variables import CATALOGUE, Role
from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.effects import (EFFECT_NAMES, contact_duration,
                                               effect_descriptors, fit_line, velocity_norms,
                                               velocity_slope)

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


def test_velocity_slopes_recover_known_accelerations():
    t = np.arange(60) * DT
    # object accelerating along a direction at 90 px/s^2 from rest: |v| = 90 t
    direction = np.array([0.6, 0.8])
    obj = np.array([100.0, 80.0]) + 0.5 * 90.0 * t[:, None] ** 2 * direction
    assert velocity_slope(t, obj) == pytest.approx(90.0, rel=1e-6)
    # hand decelerating: speed 200 - 50 t px/s
    hand = np.array([300.0, 200.0]) - (200 * t - 25 * t ** 2)[:, None] * np.array([1.0, 0.0])
    assert velocity_slope(t, hand) == pytest.approx(-50.0, rel=1e-6)
    # a constant velocity has zero slope wherever it is in the image
    assert velocity_slope(t, 5.0 + 40.0 * t[:, None] * np.ones(2)) == pytest.approx(0, abs=1e-6)
    # lost samples (NaN) are skipped, the slope stays
    obj_lost = obj.copy()
    obj_lost[10:14] = np.nan
    assert velocity_slope(t, obj_lost) == pytest.approx(90.0, rel=1e-3)
    tm, v = velocity_norms(t, obj)
    assert len(tm) == len(t) - 1 and np.all(np.diff(tm) > 0)
    assert np.isnan(velocity_slope(t[:2], obj[:2]))          # one velocity sample only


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
    assert eff["hand_vel"] == pytest.approx(0.0, abs=1e-6)
    assert eff["obj_vel"] < 0 or eff["obj_vel"] > 0            # defined
    assert eff["contact"] == pytest.approx(3 * DT)
    # the pair's relative velocity: |v_obj - v_hand|
    tm, rel = velocity_norms(t, obj - hand)
    assert eff["obj_hand_vel"] == pytest.approx(fit_line(tm, rel)[0])
