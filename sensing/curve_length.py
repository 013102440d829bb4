"""Pulse curve length (convention): the arc length of the acceleration trace over a window.

``L = sum sqrt(dt^2 + (da / kappa)^2)`` with the scale ``kappa`` in g per ms (1 g per 1 ms by
default), so that L is in ms and a flat trace has L = window duration. The excess over the
window's duration, expressed in g (``excess_g = kappa * (L - T)``), is what the abuse guard uses:
rough road, hammer blows and door slams give long curves at small delta-V.

Pre-filter: none beyond what the sampled data carry (in the module, the sensor's 400 Hz
anti-alias low-pass); the sample rate sets dt, so compare lengths only at one rate.
"""

from __future__ import annotations

import numpy as np

from .filters import trailing_sum


def curve_length_segments_g(
    a_g: np.ndarray, fs_hz: float, kappa_g_per_ms: float = 1.0
) -> np.ndarray:
    """Excess arc length of each step, in g: ``sqrt(D^2 + da^2) - D`` with D = kappa dt."""
    a = np.asarray(a_g, dtype=float)
    d_g = kappa_g_per_ms * 1000.0 / fs_hz
    da = np.diff(a, prepend=a[:1])
    return np.sqrt(d_g * d_g + da * da) - d_g


def curve_length_ms(
    a_g: np.ndarray, fs_hz: float, window_n: int | None = None, kappa_g_per_ms: float = 1.0
):
    """Arc length in ms: of the whole trace (``window_n`` None) or of the trailing window ending
    at every sample (an array)."""
    seg = curve_length_segments_g(a_g, fs_hz, kappa_g_per_ms) / kappa_g_per_ms
    dt_ms = 1000.0 / fs_hz
    if window_n is None:
        return float(np.sum(seg[1:]) + (seg.size - 1) * dt_ms)
    return (
        sliding_excess_g(a_g, fs_hz, window_n, kappa_g_per_ms) / kappa_g_per_ms + window_n * dt_ms
    )


def sliding_excess_g(
    a_g: np.ndarray, fs_hz: float, window_n: int, kappa_g_per_ms: float = 1.0
) -> np.ndarray:
    """Excess curve length (g) of the trailing ``window_n`` steps ending at every sample."""
    return trailing_sum(curve_length_segments_g(a_g, fs_hz, kappa_g_per_ms), window_n)
