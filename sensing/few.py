"""Fourier Equivalent Wave (FEW): a pulse as a sum of half-range sines.

On a window of length T::

    a(t) = sum_{n=1..N} a_n sin(n pi t / T),   a_n = (2/T) integral_0^T a(t) sin(n pi t / T) dt

Only odd n contribute to the total velocity change: ``dv(T) = sum_{n odd} 2 a_n T / (n pi)``.
The wave's velocity, displacement and power rate density are closed form in the coefficients.

Sliding window (convention, the firmware's form): keep the last W samples (T = W / fs), take the
coefficients by the midpoint rule ``a_n = (2/W) sum_j x_j sin(n pi (j + 1/2) / W)``, and evaluate
the power rate density at the **window centre** t = T/2, where the sine basis is not pinned to
zero as it is at both ends::

    a(T/2)   = sum a_n sin(n pi / 2)
    a'(T/2)  = sum a_n (n pi / T) cos(n pi / 2)
    dv(T/2)  = dv_now - sum a_n T / (n pi) (cos(n pi / 2) - cos(n pi))

``dv_now`` is the integrator's velocity change since wake-up at the window end, so the result is
PRD = a^2 + dv a' at a fixed delay of T/2.
"""

from __future__ import annotations

import numpy as np

from .kinematics import G0


def few_coefficients(
    a_g: np.ndarray, fs_hz: float, n_terms: int, duration_s: float | None = None
) -> np.ndarray:
    """Coefficients a_1..a_n (g) of the pulse ``a_g`` (first sample at t = 0) over [0, T].

    ``duration_s`` defaults to the length of the data, ``(len - 1) / fs``; data beyond T are
    ignored. Integrated with the trapezoidal rule.
    """
    a = np.asarray(a_g, dtype=float)
    t = np.arange(a.size) / fs_hz
    T = duration_s if duration_s is not None else t[-1]
    if T <= 0:
        raise ValueError("duration must be positive")
    keep = t <= T + 1e-12
    t, a = t[keep], a[keep]
    n = np.arange(1, n_terms + 1)[:, np.newaxis]
    return (2.0 / T) * np.trapezoid(a * np.sin(n * np.pi * t / T), t, axis=1)


def few_wave(coeffs: np.ndarray, duration_s: float, t_s: np.ndarray) -> dict[str, np.ndarray]:
    """The wave and its closed-form kinematics at times ``t_s``.

    Returns ``accel_g``, ``jerk_g_per_s``, ``delta_v_mps`` (from t = 0) and ``displacement_m``.
    """
    T = duration_s
    c = np.asarray(coeffs, dtype=float)[:, np.newaxis]
    n = np.arange(1, c.shape[0] + 1)[:, np.newaxis]
    w = n * np.pi / T
    t = np.asarray(t_s, dtype=float)[np.newaxis, :]
    accel = (c * np.sin(w * t)).sum(axis=0)
    jerk = (c * w * np.cos(w * t)).sum(axis=0)
    dv = (c * G0 / w * (1.0 - np.cos(w * t))).sum(axis=0)
    disp = (c * G0 / w * (t - np.sin(w * t) / w)).sum(axis=0)
    return {"accel_g": accel, "jerk_g_per_s": jerk, "delta_v_mps": dv, "displacement_m": disp}


def few_delta_v_total(coeffs: np.ndarray, duration_s: float) -> float:
    """Velocity change of the wave over [0, T], m/s: only odd terms contribute."""
    n = np.arange(1, len(coeffs) + 1)
    odd = n % 2 == 1
    return float(np.sum(2.0 * np.asarray(coeffs)[odd] * G0 * duration_s / (n[odd] * np.pi)))


def few_prd(
    coeffs: np.ndarray, duration_s: float, t_s: np.ndarray, dv0_mps: float = 0.0
) -> np.ndarray:
    """Power rate density of the wave, m^2/s^4: ``a^2 + (dv0 + dv(t)) a'(t)``."""
    w = few_wave(coeffs, duration_s, t_s)
    a = w["accel_g"] * G0
    return a * a + (dv0_mps + w["delta_v_mps"]) * w["jerk_g_per_s"] * G0


def sine_table(window_n: int, n_terms: int) -> np.ndarray:
    """``sin(n pi (j + 1/2) / W)`` for n = 1..N (rows) and j = 0..W-1: the midpoint-rule basis."""
    n = np.arange(1, n_terms + 1)[:, np.newaxis]
    j = np.arange(window_n)[np.newaxis, :]
    return np.sin(n * np.pi * (j + 0.5) / window_n)


def centre_weights(window_n: int, n_terms: int, fs_hz: float) -> dict[str, np.ndarray]:
    """Per-coefficient weights that evaluate the wave at the window centre (module docstring)."""
    T = window_n / fs_hz
    n = np.arange(1, n_terms + 1)
    return {
        "accel": np.sin(n * np.pi / 2),
        "jerk_per_s": n * np.pi / T * np.cos(n * np.pi / 2),
        "dv_second_half_s": T / (n * np.pi) * (np.cos(n * np.pi / 2) - np.cos(n * np.pi)),
    }


def sliding_few(a_g: np.ndarray, fs_hz: float, window_n: int, n_terms: int) -> np.ndarray:
    """Coefficients (g) of the window ending at every sample: shape (len, n_terms).

    Samples before the first are taken as zero (the firmware's buffer starts empty).
    """
    a = np.asarray(a_g, dtype=float)
    padded = np.concatenate([np.zeros(window_n - 1), a])
    windows = np.lib.stride_tricks.sliding_window_view(padded, window_n)
    return (2.0 / window_n) * windows @ sine_table(window_n, n_terms).T


def sliding_prd(
    coeffs: np.ndarray, dv_now_mps: np.ndarray, window_n: int, fs_hz: float
) -> np.ndarray:
    """PRD (m^2/s^4) at each window's centre, from sliding coefficients (g) and the integrator's
    delta-V at the window end."""
    w = centre_weights(window_n, coeffs.shape[1], fs_hz)
    a_mid = coeffs @ w["accel"] * G0
    jerk_mid = coeffs @ w["jerk_per_s"] * G0
    dv_mid = dv_now_mps - coeffs @ w["dv_second_half_s"] * G0
    return a_mid * a_mid + dv_mid * jerk_mid
