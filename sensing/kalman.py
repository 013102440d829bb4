"""Optimal-estimation reference (filterpy): delta-V and occupant displacement from noisy,
redundant accelerometers, and the design of the firmware's fixed-gain offset tracker.

State ``x = [d (m), v (m/s), a (m/s^2)]``: occupant free-flight displacement, velocity change and
deceleration, with white jerk of spectral density ``q`` (m^2/s^5) as the process model (the
discrete Wiener-process-acceleration model). Every channel measures ``a`` with its own noise.
The forward filter is followed by the Rauch-Tung-Striebel smoother: the offline truth that EDR
and firmware accuracy tests compare against.

Inputs should be conditioned for integration (SAE J211: CFC180); raw channels ring at hundreds
of Hz, which no smooth process model explains.

Innovation test: the normalised innovation of each channel against the fused prediction,
``nu_i / sqrt(S_ii)``, averaged over ``window_ms`` and scaled by sqrt(window) (a persistent
disagreement grows with the window, white noise does not); a channel whose share of samples
beyond ``gate`` exceeds ``max_fraction`` is flagged. A persistent bias is absorbed into the fused
state, so single-sample innovations miss it; the window average does not. With two channels a
disagreement shows on both (a pair cannot say which is wrong); with three or more the outlier
stands out alone. Detection limit on NHTSA 10146 (CFC180, 3 g noise): a +15 g offset or a stuck
channel is flagged, a +5 g offset is not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from .kinematics import G0


@dataclass(frozen=True)
class KalmanEstimate:
    delta_v_mps: np.ndarray  # RTS-smoothed velocity change
    displacement_m: np.ndarray
    accel_g: np.ndarray
    delta_v_filtered_mps: np.ndarray  # forward filter only (causal)
    normalised_innovation: np.ndarray  # (n, channels), window-averaged (see the module docstring)
    flagged_channels: tuple[int, ...]


def _model(fs_hz: float, jerk_psd: float, noise_g: np.ndarray) -> KalmanFilter:
    dt = 1.0 / fs_hz
    m = noise_g.size
    kf = KalmanFilter(dim_x=3, dim_z=m)
    kf.F = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    kf.H = np.tile([[0.0, 0.0, 1.0]], (m, 1))
    kf.R = np.diag((noise_g * G0) ** 2)
    q = jerk_psd
    kf.Q = q * np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )
    kf.x = np.zeros((3, 1))
    kf.P = np.diag([1e-8, 1e-8, (noise_g.min() * G0) ** 2])  # at rest at time zero
    return kf


def estimate_kinematics(
    accel_g: np.ndarray,
    fs_hz: float,
    noise_g: float | np.ndarray = 3.0,
    jerk_psd: float = 1e8,
    gate: float = 3.5,
    max_fraction: float = 0.25,
    window_ms: float = 5.0,
) -> KalmanEstimate:
    """Fuse channels ``accel_g`` ((n,) or (channels, n), g, first sample at time zero).

    ``noise_g``: each channel's measurement noise (rms g) including what the process model does
    not explain. ``jerk_psd``: the white-jerk spectral density, m^2/s^5.
    """
    z_g = np.atleast_2d(np.asarray(accel_g, dtype=float))
    m, n = z_g.shape
    noise = np.broadcast_to(np.asarray(noise_g, dtype=float), (m,)).copy()
    kf = _model(fs_hz, jerk_psd, noise)
    zs = (z_g.T * G0)[:, :, np.newaxis]  # filterpy 2.0 wants (n, dim_z, 1)
    means, covs, means_p, covs_p = kf.batch_filter(zs)
    xs, _, _, _ = kf.rts_smoother(means, covs)
    # innovations against the fused prediction
    pred_a = means_p[:, 2, 0]
    s_ii = covs_p[:, 2, 2][:, np.newaxis] + (noise * G0) ** 2
    nu = (z_g.T * G0 - pred_a[:, np.newaxis]) / np.sqrt(s_ii)
    w = max(1, int(round(window_ms * fs_hz / 1000.0)))
    c = np.vstack([np.zeros((1, m)), np.cumsum(nu, axis=0)])
    hi = np.arange(1, n + 1)
    lo = np.maximum(hi - w, 0)
    nu_w = (c[hi] - c[lo]) / (hi - lo)[:, np.newaxis] * np.sqrt(np.minimum(hi, w))[:, np.newaxis]
    frac = np.mean(np.abs(nu_w) > gate, axis=0)
    flagged = tuple(int(i) for i in np.flatnonzero(frac > max_fraction))
    return KalmanEstimate(
        delta_v_mps=xs[:, 1, 0],
        displacement_m=xs[:, 0, 0],
        accel_g=xs[:, 2, 0] / G0,
        delta_v_filtered_mps=means[:, 1, 0],
        normalised_innovation=nu_w,
        flagged_channels=flagged,
    )


def steady_state_gain(noise_g: float, drift_g_per_sqrt_s: float, fs_hz: float) -> float:
    """Steady-state Kalman gain of a random-walk offset measured in white noise.

    Offset model ``b[k+1] = b[k] + w`` with ``var(w) = drift^2 / fs``; measurement
    ``z = b + v`` with ``var(v) = noise^2``. Iterates filterpy's predict/update to convergence.
    """
    kf = KalmanFilter(dim_x=1, dim_z=1)
    kf.F = np.array([[1.0]])
    kf.H = np.array([[1.0]])
    kf.R = np.array([[noise_g**2]])
    kf.Q = np.array([[drift_g_per_sqrt_s**2 / fs_hz]])
    kf.P = np.array([[noise_g**2]])
    k_prev = -1.0
    for _ in range(100_000):
        kf.predict()
        kf.update(np.array([[0.0]]))
        k = float(kf.K[0, 0])
        if abs(k - k_prev) < 1e-12:
            break
        k_prev = k
    return k


def offset_tracker_shift(
    noise_g: float = 0.1, drift_g_per_sqrt_s: float = 0.0175, fs_hz: float = 2000.0
) -> int:
    """The firmware's tracker ``off += (raw - off) >> shift``: the shift whose gain 2**-shift is
    nearest (in log) the steady-state Kalman gain. Defaults: 0.1 g of road/engine noise at rest
    and an offset drifting 17.5 mg per sqrt(s) give K = 1/256, shift 8 (the default calibration).
    The tracker has no rate term (beta = 0): offset drift within one event is below an LSB."""
    k = steady_state_gain(noise_g, drift_g_per_sqrt_s, fs_hz)
    return int(round(-math.log2(k)))
