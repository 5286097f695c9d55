"""Effect descriptors from the time series recorded over an action window (§5.4.3): "we fit
a linear model to the recorded temporal information associated with each observed effect
and use the corresponding inclination and bias parameters as a compact representation".

Velocities (`obj_vel`, `hand_vel`, `obj_hand_vel`): the inclination of a line fitted to
the image positions of the object, the hand and the object-hand pair, in px/s; the bias,
which "only reflects the absolute position in the image", is dropped. Fitting positions
rather than frame-to-frame velocities averages out tracking noise. Contact (`contact`):
the bias of a line fitted to the tactile signal with time centred on the window, times
the window's duration: the total contact time in seconds. Undefined values are NaN.
"""

from __future__ import annotations

import numpy as np

from baltazar_drake.errors import BaltazarError

# Order of the EffectMonitor's "effects" vector; names are the trial table's columns.
EFFECT_NAMES: tuple[str, ...] = ("obj_vel", "hand_vel", "obj_hand_vel", "contact")


def fit_line(t, y) -> tuple[float, float]:
    """Least-squares (slope, bias) of y ~ slope t + bias; NaNs with < 2 distinct times."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.shape != y.shape or t.ndim != 1:
        raise BaltazarError(f"fit_line needs two 1-D series of one length, got {t.shape}, {y.shape}")
    ok = np.isfinite(t) & np.isfinite(y)
    t, y = t[ok], y[ok]
    if len(t) < 2:
        return float("nan"), float("nan")
    tm, ym = t.mean(), y.mean()
    stt = float(((t - tm) ** 2).sum())
    if stt <= 1e-300:
        return float("nan"), float("nan")
    slope = float(((t - tm) * (y - ym)).sum() / stt)
    return slope, float(ym - slope * tm)


def image_velocity(t, p) -> float:
    """Norm of the inclination of the least-squares line fitted to positions p (N, d) over
    times t (N,), rows with a NaN skipped: the mean image velocity over the window."""
    t = np.asarray(t, float)
    p = np.asarray(p, float).reshape(len(t), -1)
    ok = np.isfinite(t) & np.all(np.isfinite(p), axis=1)
    slopes = [fit_line(t[ok], column)[0] for column in p[ok].T]
    return float(np.linalg.norm(slopes))


def contact_duration(t, c, dt: float | None = None) -> float:
    """`contact`: bias of the contact signal's line (time centred on the window) times the
    window duration N dt, i.e. the total contact time (the centred intercept is the mean
    level; the slope, only whether contact came early or late, is not kept). `dt`
    defaults to the median sample interval (1 for a single sample); NaN without samples."""
    t = np.asarray(t, float)
    c = np.asarray(c, float)
    ok = np.isfinite(t) & np.isfinite(c)
    t, c = t[ok], c[ok]
    if len(c) == 0:
        return float("nan")
    if dt is None:
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    if len(t) >= 2 and np.ptp(t) > 0:
        _, bias = fit_line(t - t.mean(), c)
    else:
        bias = float(c.mean())
    return float(bias * len(c) * dt)


def effect_descriptors(t, obj_uv, hand_uv, contact, dt: float | None = None,
                       contact_t=None) -> dict[str, float]:
    """The four effect descriptors (EFFECT_NAMES) of one recorded window: positions at times
    t, contact at times `contact_t` (default t: sampled together) with sample period dt."""
    t = np.asarray(t, float)
    obj = np.asarray(obj_uv, float).reshape(len(t), 2)
    hand = np.asarray(hand_uv, float).reshape(len(t), 2)
    return {
        "obj_vel": image_velocity(t, obj),
        "hand_vel": image_velocity(t, hand),
        "obj_hand_vel": image_velocity(t, obj - hand),
        "contact": contact_duration(t if contact_t is None else contact_t, contact, dt),
    }
