"""Effect descriptors from the time series recorded over an action window (§5.4.3).

"We fit a linear model to the recorded temporal information associated with each observed
effect and use the corresponding inclination and bias parameters as a compact
representation of this effect." Here, for samples at times t_k (seconds) of an action
window:

- Velocities. A line p(t) ~ a t + b is fitted by least squares to the image positions p_k
  (pixels; NaN where the thing was not seen, skipped) of the object, of the hand, and of the
  object-hand pair (the relative position p_object - p_hand). The bias b "only reflects the
  absolute position in the image", so only the inclination is kept: `obj_vel`, `hand_vel`
  and `obj_hand_vel` are the norms |a| of the fitted image velocities, in pixels/s (divide
  by the frame rate for the chapter's pixels/frame, §5.5.1). Where the chapter says the
  regression is "determined from a sequence of image velocity norms", this reading fits the
  positions whose velocities those are: the bias it discards is then the image position it
  names, and the inclination is a velocity in the units it reports. A fit over the window
  also averages out the frame-to-frame tracking noise that finite differences amplify.
- Contact. From the tactile signal c_k (1 when the hand touches, 0 otherwise, or a
  value in between), the line c(t) ~ a (t - t_mid) + b is fitted with time measured from
  the middle t_mid of the window (the mean sample time; the midpoint for even sampling).
  Its *bias* b is then the mean contact level over the window (the least-squares
  intercept at the centre of the regressor is the mean), and the descriptor `contact` =
  b T, with T = N dt the duration of the window (N samples of period dt), is the total
  contact time in seconds: 0 for no contact, T for contact throughout, and larger for
  longer contact wherever in the window it happens (the slope a only says whether contact
  came early or late and is not kept). The tactile signal may be sampled at its own,
  faster rate than the images (`contact_t`).

Undefined values are NaN: a velocity needs at least two valid positions at distinct times;
the contact needs at least one sample.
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
    window duration N dt, i.e. the total contact time. `dt` defaults to the median sample
    interval (1 for a single sample)."""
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
