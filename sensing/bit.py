"""The ball-in-tube (BIT) crash sensor and its damage boundary curve (DBC).

A ball held against a stop by a magnet moves in a tube with a tiny gap, so air flow damps it; the
contacts close when it has travelled D. Per unit mass::

    x'' = g0 (a(t) - a_b(x)) - (c/m) x',   x >= 0,   closure at x >= D
    a_b(x) = bias_g + bias_slope_g_per_mm * x_mm     (magnet: constant; spring: linear)

The ball stays seated while a < a_b(0). Heavily damped limit: closure when
``dv(t) - a_b g0 t >= dV_cal = (c/m) D``, a biased velocity-change integrator; for square pulses of
level A the boundary is ``dV = dV_cal A / (A - a_b)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .kinematics import G0


@dataclass(frozen=True)
class BitResult:
    closure_s: float | None
    travel_mm: np.ndarray  # ball position at every input sample
    velocity_mps: np.ndarray


@dataclass(frozen=True)
class BallInTubeSensor:
    bias_g: float
    damping_per_s: float
    travel_mm: float
    bias_slope_g_per_mm: float = 0.0
    substep_s: float = 5e-6

    def __post_init__(self) -> None:
        if self.bias_g < 0 or self.damping_per_s <= 0 or self.travel_mm <= 0:
            raise ValueError("bias_g >= 0, damping_per_s > 0 and travel_mm > 0 are required")

    @classmethod
    def from_calibration(
        cls, dv_cal_mps: float, bias_g: float, damping_per_s: float, **kw
    ) -> BallInTubeSensor:
        """A sensor with the given calibration velocity (e.g. a "10 mph sensor": 4.4704 m/s)."""
        return cls(bias_g, damping_per_s, 1000.0 * dv_cal_mps / damping_per_s, **kw)

    @property
    def dv_cal_mps(self) -> float:
        """Critical velocity change of the heavily damped limit, m/s: ``(c/m) D``."""
        return self.damping_per_s * self.travel_mm / 1000.0

    def simulate(self, a_g: np.ndarray, fs_hz: float) -> BitResult:
        """Ball motion under the deceleration ``a_g`` (g, first sample at t = 0).

        The input is held constant over each sample interval; each interval is split into
        substeps no longer than ``substep_s`` and the velocity is advanced exactly for a
        constant force (exponential integrator: stable for any damping). Closure time is
        interpolated within the substep where x crosses D.
        """
        a = np.asarray(a_g, dtype=float)
        dt = 1.0 / fs_hz
        sub = max(1, math.ceil(dt / self.substep_s))
        h = dt / sub
        c = self.damping_per_s
        decay = math.exp(-c * h)
        gain = (1.0 - decay) / c
        d_m = self.travel_mm / 1000.0
        x = v = 0.0
        xs = np.zeros(a.size)
        vs = np.zeros(a.size)
        closure = None
        for i in range(a.size):
            for s in range(sub):
                bias = self.bias_g + self.bias_slope_g_per_mm * x * 1000.0
                drive = G0 * (a[i] - bias)
                if x <= 0.0 and v <= 0.0 and drive <= 0.0:
                    x = v = 0.0  # seated against the stop
                    continue
                v_new = v * decay + drive * gain
                x_new = x + (drive / c) * h + (v - drive / c) * gain  # exact for constant drive
                if x_new < 0.0:
                    x_new, v_new = 0.0, 0.0
                if closure is None and x_new >= d_m:
                    frac = (d_m - x) / (x_new - x) if x_new != x else 1.0
                    closure = (i + (s + frac) / sub) * dt
                x, v = x_new, v_new
            xs[i] = x * 1000.0
            vs[i] = v
        return BitResult(closure, xs, vs)


def square_pulse(
    level_g: float, duration_s: float, fs_hz: float, tail_s: float = 0.05
) -> np.ndarray:
    """``level_g`` for ``duration_s`` then ``tail_s`` of rest, sampled at ``fs_hz``: the sample
    the pulse ends in holds the level times the fraction of it the pulse fills, so the pulse's
    impulse is ``level_g * duration_s`` exactly, on or off the grid."""
    n = int(math.ceil((duration_s + tail_s) * fs_hz))
    whole = int(math.floor(duration_s * fs_hz + 1e-9))
    a = np.zeros(n)
    a[:whole] = level_g
    part = duration_s * fs_hz - whole
    if part > 1e-9 and whole < n:
        a[whole] = level_g * part
    return a


def critical_delta_v(
    sensor: BallInTubeSensor,
    level_g: float,
    fs_hz: float = 20_000.0,
    rtol: float = 1e-3,
    tail_s: float = 0.05,
) -> float | None:
    """Smallest delta-V (m/s) of a square pulse of ``level_g`` that closes the sensor, found by
    bisection on the pulse duration to ``rtol`` of it; None when the level is at or below the
    bias (never closes).

    The pulse is simulated at the sensor's substep rate at least, its last sample holding the
    fraction of the level that makes the impulse exact: at 20 kHz a pulse is whole 50 us
    samples, and the safing sensor's critical pulses are 84-1900 us (the bisection's absolute
    20 us then put its boundary up to 29 % off the exact one, not even monotonic; helper 38)."""
    if level_g <= sensor.bias_g:
        return None
    fs = max(fs_hz, 1.0 / sensor.substep_s)
    # the heavily damped boundary's duration: the search starts there (doubled until it closes)
    hi = sensor.dv_cal_mps * level_g / (level_g - sensor.bias_g) / (level_g * G0)
    while sensor.simulate(square_pulse(level_g, hi, fs, tail_s), fs).closure_s is None:
        hi *= 2.0
        if hi > 10.0:
            return None
    lo = 0.0
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if sensor.simulate(square_pulse(level_g, mid, fs, tail_s), fs).closure_s is None:
            lo = mid
        else:
            hi = mid
    return level_g * G0 * hi


def damage_boundary_curve(
    sensor: BallInTubeSensor, levels_g, fs_hz: float = 20_000.0, tail_s: float = 0.05
) -> np.ndarray:
    """Critical delta-V (m/s) for each square-pulse level (NaN where it never closes).
    ``tail_s``: time simulated after the pulse (the ball may still close while it coasts)."""
    out = [critical_delta_v(sensor, float(A), fs_hz, tail_s=tail_s) for A in levels_g]
    return np.array([np.nan if v is None else v for v in out])


def dbc_closed_form(sensor: BallInTubeSensor, levels_g) -> np.ndarray:
    """Heavy-damping boundary ``dV = dV_cal A / (A - a_b)`` (m/s; NaN at or below the bias)."""
    A = np.asarray(levels_g, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(A > sensor.bias_g, sensor.dv_cal_mps * A / (A - sensor.bias_g), np.nan)
