"""Kinematics of a crash pulse and the required time to fire (5 in - 30 ms rule).

All functions take the deceleration ``a_g`` in g (positive = slowing down) sampled at ``fs_hz``
with the first sample at time zero, and integrate with the trapezoidal rule.
"""

from __future__ import annotations

import numpy as np

G0 = 9.80665  # m/s^2 per g
MPH = 0.44704  # m/s per mph
KMH = 1.0 / 3.6  # m/s per km/h


def _check(a_g: np.ndarray, fs_hz: float) -> np.ndarray:
    a = np.asarray(a_g, dtype=float)
    if a.ndim != 1 or a.size < 2:
        raise ValueError("a_g must be a 1-D array of at least 2 samples")
    if fs_hz <= 0:
        raise ValueError("fs_hz must be positive")
    return a


def cumulative_integral(x: np.ndarray, fs_hz: float) -> np.ndarray:
    """``integral_0^t x dt`` by the trapezoid rule, from 0 at the first sample (x's unit times
    s: a roll rate in deg/s gives the angle in deg)."""
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    out[0] = 0.0
    np.cumsum((x[1:] + x[:-1]) * (0.5 / fs_hz), out=out[1:])
    return out


def delta_v(a_g: np.ndarray, fs_hz: float) -> np.ndarray:
    """Velocity change since the first sample, m/s: ``dv(t) = integral_0^t a dt``.

    This is also the unbelted occupant's free-flight velocity relative to the vehicle.
    """
    return cumulative_integral(_check(a_g, fs_hz) * G0, fs_hz)


def occupant_displacement(a_g: np.ndarray, fs_hz: float) -> np.ndarray:
    """Occupant free-flight displacement relative to the vehicle, m: ``integral_0^t dv dt``."""
    v = delta_v(a_g, fs_hz)
    out = np.empty_like(v)
    out[0] = 0.0
    np.cumsum((v[1:] + v[:-1]) * (0.5 / fs_hz), out=out[1:])
    return out


def value_at_ms(series: np.ndarray, fs_hz: float, ms: float) -> float | None:
    """``series`` (sampled at ``fs_hz`` from time zero) at ``ms``, the nearest sample; None
    past the record's last sample (a last value held is not what the crash did then)."""
    k = int(round(ms * fs_hz / 1000))
    return float(series[k]) if k < series.size else None


def time_to_displacement(a_g: np.ndarray, fs_hz: float, travel_mm: float) -> float | None:
    """Time (s from the first sample) at which the free-flight displacement reaches
    ``travel_mm``, interpolated linearly between samples; None if it never does."""
    d = occupant_displacement(a_g, fs_hz)
    target = travel_mm / 1000.0
    hit = np.flatnonzero(d >= target)
    if hit.size == 0:
        return None
    k = int(hit[0])
    if k == 0:
        return 0.0
    frac = (target - d[k - 1]) / (d[k] - d[k - 1])
    return (k - 1 + frac) / fs_hz


def required_time_to_fire(
    a_g: np.ndarray, fs_hz: float, travel_mm: float = 127.0, inflation_ms: float = 30.0
) -> float | None:
    """Required time to fire, s from time zero: ``t(d = travel) - inflation``.

    The 5 in - 30 ms rule: the bag needs ``inflation_ms`` to fill, and must be full before an
    unbelted occupant has moved ``travel_mm`` (127 mm = 5 in) toward it. None when the occupant
    never travels that far in the data (the event needs no deployment by this rule). The result
    can be negative for an extreme pulse: no sensor could be in time.
    """
    t = time_to_displacement(a_g, fs_hz, travel_mm)
    return None if t is None else t - inflation_ms / 1000.0


def dynamic_crush(a_g: np.ndarray, fs_hz: float, v0_mps: float) -> tuple[float, float] | None:
    """Maximum dynamic crush (m) and its time (s) for impact speed ``v0_mps``.

    The vehicle's displacement after contact is ``x(t) = v0 t - integral dv dt``; its maximum is
    reached where the velocity change equals v0 (the vehicle stops). None if it never stops.
    """
    v = delta_v(a_g, fs_hz)
    hit = np.flatnonzero(v >= v0_mps)
    if hit.size == 0:
        return None
    k = int(hit[0])
    if k > 0:
        frac = (v0_mps - v[k - 1]) / (v[k] - v[k - 1])
        t = (k - 1 + frac) / fs_hz
    else:
        t = 0.0
    t_grid = np.arange(v.size) / fs_hz
    x = v0_mps * t_grid - occupant_displacement(a_g, fs_hz)
    x_t = float(np.interp(t, t_grid, x))
    return x_t, t
