"""The lateral module's algorithms in floating point: the reference the integer firmware
(``firmware_model.lateral``) is checked against, on the sampled signals in physical units.

Side path, per side (``Side``): the satellite's acceleration read inboard (left: -Y), its
delta-V over the trailing ``window_ms`` (a running sum of samples / fs), reaching ``dv_kmh``
while the central Y has read ``safing_g`` inboard within ``safing_dwell_ms``.

Door path (``Door``), per side: the door's pressure (off its first sample: the module's
ambient at power-up) rising by ``rise_kpa`` over the trailing ``window_ms`` (p[k] - p[k - n],
from sample n on) and itself that far above ambient, for ``hold_ms`` on end, arms it for
``dwell_ms``; armed, it fires when that side's satellite window delta-V (the side path's)
reaches ``sat_dv_kmh``.

Rollover path (``Rollover``): the roll angle, a leaky integral of the roll rate (time constant
``angle_leak_s``, leaking only while the rate is below ``leak_below_dps``), against the critical roll rate of the rigid vehicle ``sensing.rollover``:
fire when, rolling in the angle's direction and past ``min_angle_deg``, the rate reaches ``rate_margin * p_c(phi)``
(at least ``rate_floor_dps``), or the angle reaches ``angle_fire_deg`` while still rolling at
the floor rate, with safing (|Y| >= safing_y_g or |Z - rest| >= safing_z_g within the dwell).

No offsets, faults or rest detection: those belong to the firmware's front end; the reference
takes offset-free signals. Units: g, deg/s, s; indices are samples.
"""

from __future__ import annotations

import math

import numpy as np

from .calibration import Door, Rollover, Side
from .kinematics import G0
from .rollover import RigidVehicle


def _armed(level: np.ndarray, dwell_n: int) -> np.ndarray:
    """True where ``level`` was True within the last ``dwell_n`` samples (this one included)."""
    out = np.zeros(level.size, bool)
    last = -(10**9)
    for i, v in enumerate(level):
        if v:
            last = i
        out[i] = i - last < dwell_n
    return out


def side_fire_index(
    sat_g: np.ndarray, y_g: np.ndarray, fs_hz: float, side: Side, struck: str
) -> int | None:
    """The sample at which the side path of ``struck`` ("left"/"right") fires, or None."""
    sign = -1.0 if struck == "left" else 1.0
    dv_kmh = _window_dv_kmh(sat_g, fs_hz, side, struck)
    dwell = max(1, int(round(side.safing_dwell_ms * fs_hz / 1000.0)))
    safe = _armed(sign * np.asarray(y_g, float) >= side.safing_g, dwell)
    hit = np.flatnonzero((dv_kmh >= side.dv_kmh) & safe)
    return None if hit.size == 0 else int(hit[0])


def _window_dv_kmh(sat_g: np.ndarray, fs_hz: float, side: Side, struck: str) -> np.ndarray:
    sign = -1.0 if struck == "left" else 1.0
    s = sign * np.asarray(sat_g, float)
    n = max(1, int(round(side.window_ms * fs_hz / 1000.0)))
    c = np.concatenate([[0.0], np.cumsum(s)])
    window = c[1:] - c[np.maximum(np.arange(1, s.size + 1) - n, 0)]
    return window / fs_hz * G0 * 3.6


def door_fire_index(
    door_kpa: np.ndarray, sat_g: np.ndarray, fs_hz: float, door: Door, side: Side, struck: str
) -> int | None:
    """The sample at which the door path of ``struck`` fires, or None (``door_kpa``: that
    side's door pressure above its ambient)."""
    p = np.asarray(door_kpa, float)
    p = p - p[0] if p.size else p
    n = max(1, int(round(door.window_ms * fs_hz / 1000.0)))
    before = np.concatenate([np.zeros(n), p])[: p.size]
    ok = (np.arange(p.size) >= n) & (p - before >= door.rise_kpa) & (p >= door.rise_kpa)
    hold_n = max(1, int(round(door.hold_ms * fs_hz / 1000.0)))
    run = np.zeros(p.size, int)
    for i in range(p.size):  # qualifying samples on end
        run[i] = (run[i - 1] + 1 if i else 1) if ok[i] else 0
    dwell = max(1, int(round(door.dwell_ms * fs_hz / 1000.0)))
    armed = _armed(run >= hold_n, dwell)
    hit = np.flatnonzero(armed & (_window_dv_kmh(sat_g, fs_hz, side, struck) >= door.sat_dv_kmh))
    return None if hit.size == 0 else int(hit[0])


def roll_angle_deg(
    p_dps: np.ndarray, fs_hz: float, leak_s: float, leak_below_dps: float = math.inf
) -> np.ndarray:
    """phi[k] = (phi[k-1] + p[k] / fs) (1 - 1 / (leak_s fs)) while |p[k]| < leak_below_dps,
    phi[k-1] + p[k] / fs otherwise: the leaky integral, deg."""
    a = 1.0 - 1.0 / (leak_s * fs_hz)
    out = np.empty(len(p_dps))
    phi = 0.0
    for i, p in enumerate(np.asarray(p_dps, float)):
        phi = phi + p / fs_hz
        if abs(p) < leak_below_dps:
            phi *= a
        out[i] = phi
    return out


def critical_rate_dps(ro: Rollover, phi_deg: np.ndarray) -> np.ndarray:
    """rate_margin * p_c(phi) of the calibration's vehicle, at least the floor, deg/s."""
    v = RigidVehicle(ro.track_m, ro.cg_height_m, 1.0, ro.roll_gyration_m)
    pc = np.degrees(v.critical_roll_rate(np.radians(np.asarray(phi_deg, float))))
    return np.maximum(ro.rate_margin * np.atleast_1d(pc), ro.rate_floor_dps)


def rollover_fire_index(
    p_dps: np.ndarray, y_g: np.ndarray, dz_g: np.ndarray, fs_hz: float, ro: Rollover
) -> int | None:
    """The sample at which the rollover path fires, or None (``dz_g``: Z off its rest)."""
    leak_s = (1 << max(1, int(round(math.log2(ro.angle_leak_s * fs_hz))))) / fs_hz
    p = np.asarray(p_dps, float)
    phi = roll_angle_deg(p, fs_hz, leak_s, ro.leak_below_dps)
    d = np.sign(p)
    phid = d * phi
    pd = d * p
    thr = critical_rate_dps(ro, np.clip(phid, 0.0, None))
    crit = (pd >= thr) | ((phid >= ro.angle_fire_deg) & (pd >= ro.rate_floor_dps))
    dwell = max(1, int(round(ro.safing_dwell_ms * fs_hz / 1000.0)))
    level = (np.abs(np.asarray(y_g, float)) >= ro.safing_y_g) | (
        np.abs(np.asarray(dz_g, float)) >= ro.safing_z_g
    )
    ok = crit & (d != 0) & (phid >= ro.min_angle_deg) & _armed(level, dwell)
    hit = np.flatnonzero(ok)
    return None if hit.size == 0 else int(hit[0])
