"""The crash-path registry, float layer: one entry per path, the one place a path is declared.

An entry gives the path's name (also its calibration section's name and the prefix of its
belt-dependent thresholds in ``Thresholds``), its section dataclass (fields with unit, range and
doc: ``sensing.calschema``), its float reference (the condition per awake sample and the traces
it explains itself with) and its algorithm version. The firmware layer adds the integer class,
trace columns and fault codes in ``firmware_model.paths.registry``, referring to these entries
by name (``sensing`` never imports ``firmware_model``).

Everything that lists paths reads ``registered()`` at call time (the discriminator, the
calibration loader, the engines, results and reports), so a path added here, with its firmware
entry, is everywhere; a test may add a toy one with ``extra_path``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d

from .calibration import Bit, Few, Mwa, Red, Sts, Ufs
from .few import sliding_few, sliding_prd
from .filters import lindley, moving_average, trailing_sum
from .kinematics import G0
from .stiffening import (
    HELD_ACTIVITY,
    HELD_SWUNG_BACK,
    ROUGH_LIMIT_G,
    one_sided,
    plateau_level,
    rough_activity,
    stiff_level,
)


class Awake:
    """What a float reference hook reads: one awake stretch from wake index ``w``. ``corr`` is
    the whole corrected signal (g), ``a`` its awake part; ``dv`` m/s, ``d`` m, ``dv_kmh``.
    ``corr_u``: the upfront satellite's corrected signal (g), None when none is fitted;
    ``u_valid``: where its samples are trusted."""

    def __init__(
        self,
        corr: np.ndarray,
        w: int,
        cal,
        th,
        fs: float,
        corr_u: np.ndarray | None = None,
        u_valid: np.ndarray | None = None,
    ) -> None:
        dt = 1.0 / fs
        self.corr, self.w, self.cal, self.th, self.fs = corr, w, cal, th, fs
        self.corr_u, self.u_valid = corr_u, u_valid
        self.a = corr[w:]
        self.dv = np.cumsum(self.a) * G0 * dt
        self.d = np.cumsum(self.dv) * dt
        self.dv_kmh = self.dv * 3.6


# A hook returns the path's condition per awake sample and its float traces (NaN outside).
Hook = Callable[[Awake], tuple[np.ndarray, dict[str, np.ndarray]]]


@dataclass(frozen=True)
class PathSpec:
    name: str
    section: type  # the calibration section (``enabled`` and the path's own fields)
    reference: Hook
    traces: tuple[str, ...]  # the float trace names ``reference`` returns
    version: str  # bump when the path's arithmetic or logic changes: reports quote it
    sensor: str = "central"  # what it reads: "central" (tunnel X) or "upfront" (satellite)


def satellite_judges(m: Awake) -> bool:
    """The upfront satellite judges (fitted and its path on; the float reference has no fault
    latch, so a fitted satellite judges throughout). There the MWA table is scaled and the STS
    asks its rise: the central-only calibration is the fallback's."""
    return m.corr_u is not None and m.cal.ufs.enabled


def _mwa(m: Awake):
    cal, th = m.cal, m.th
    mwa = moving_average(m.corr, cal.samples(cal.mwa.window_ms), causal=True)[m.w :]
    thr = np.interp(m.dv_kmh, cal.mwa.dv_breakpoints_kmh, th.mwa_table_g)
    if satellite_judges(m):
        thr = thr * th.mwa_sat_scale
    return mwa >= thr, {"mwa_g": mwa, "mwa_thr_g": thr}


def _red(m: Awake):
    th = m.th
    red = 0.5 * m.dv**2 - th.red_slope_g * G0 * m.d
    return (red >= th.red_e0_j_per_kg) & (m.dv > 0), {"red_j_per_kg": red}


def _few(m: Awake):
    cal, th = m.cal, m.th
    if not cal.few.enabled:  # the sine fit is the costly part: skipped when off
        return np.zeros(m.a.size, dtype=bool), {"prd_kw_per_kg_s": np.zeros_like(m.a)}
    n_few = cal.samples(cal.few.window_ms)
    coeffs = sliding_few(m.corr, m.fs, n_few, cal.few.n_terms)[m.w :]
    prd = sliding_prd(coeffs, m.dv, n_few, m.fs) / 1000.0
    cond = (prd >= th.few_prd_kw_per_kg_s) & (m.dv_kmh >= th.few_min_dv_kmh)
    if cal.few.require_soft_then_stiff and coeffs.shape[1] >= 2:
        cond &= (coeffs[:, 0] > 0) & (coeffs[:, 1] < 0)
    return cond, {"prd_kw_per_kg_s": prd}


def _bit(m: Awake):
    th = m.th
    bit = lindley((m.a - th.bit_bias_g) * G0 * (1.0 / m.fs)) * 3.6
    return bit >= th.bit_dv_kmh, {"bit_kmh": bit}


def _sts(m: Awake):
    cal, th, sts = m.cal, m.th, m.cal.sts
    n_avg, n_pl = cal.samples(sts.window_ms), cal.samples(sts.plateau_ms)
    n_gap = cal.delay_samples(sts.gap_ms)
    plateau = plateau_level(m.corr, n_avg, n_pl, n_gap)[m.w :]
    short = stiff_level(m.corr, cal.samples(sts.short_ms))
    cond = (
        (plateau >= th.sts_plateau_g)
        & (short[m.w :] >= th.sts_stiff_g)
        & (m.dv_kmh < th.sts_max_dv_kmh)
    )
    # the rise over the plateau window's newest average (n_gap samples ago), asked only where the
    # satellite judges: fitted, healthy and its path on (see ``calibration.Sts``)
    newest = np.concatenate([np.zeros(n_gap), moving_average(m.corr, n_avg, causal=True)])
    rise = (short - newest[: short.size])[m.w :]
    if satellite_judges(m):
        cond &= rise >= th.sts_rise_g
    # the rough-road gate (``sensing.stiffening``): the activity that led to the wake-up, a
    # velocity that swung back since; the code says which (``HELD_*``), 0 where the gate is open
    held = np.where(one_sided(m.a), 0.0, float(HELD_SWUNG_BACK))
    if m.w > 0 and rough_activity(m.corr[: m.w], m.fs)[-1] >= ROUGH_LIMIT_G:
        held[:] = HELD_ACTIVITY  # the first that holds: it holds the whole event
    cond &= held == 0
    traces = {"sts_plateau_g": plateau, "sts_short_g": short[m.w :], "sts_rise_g": rise}
    return cond, {**traces, "sts_held": held}


def _ufs(m: Awake):
    cal, th = m.cal, m.th
    if m.corr_u is None:  # no satellite fitted: the path has nothing to judge
        nan = np.full(m.a.size, np.nan)
        return np.zeros(m.a.size, dtype=bool), {"ufs_dv_kmh": nan, "ufs_held_kmh": nan}
    # the window runs continuously, asleep too (as the firmware's ring buffer); a hit is a
    # window at the threshold whose every sample was trusted, latched for hold_ms (hold_n
    # samples including its own)
    n = cal.samples(cal.ufs.window_ms)
    wdv = trailing_sum(m.corr_u, n) * G0 / m.fs * 3.6
    whole = trailing_sum(m.u_valid.astype(float), n) >= n - 0.5
    hold_n = cal.samples(cal.ufs.hold_ms)
    # the latched window: its largest trusted value over the hold (what the search's closeness
    # reads, asleep hits included), -inf where none; a hit is held where it reaches the threshold
    held = maximum_filter1d(
        np.where(whole, wdv, -np.inf),
        hold_n,
        origin=(hold_n - 1) // 2,
        mode="constant",
        cval=-np.inf,
    )
    cond = (held[m.w :] >= th.ufs_dv_kmh) & (m.dv_kmh >= th.ufs_min_dv_kmh) & m.u_valid[m.w :]
    return cond, {"ufs_dv_kmh": wdv[m.w :], "ufs_held_kmh": held[m.w :]}


PATHS: tuple[PathSpec, ...] = (
    PathSpec("mwa", Mwa, _mwa, ("mwa_g", "mwa_thr_g"), "1.1"),
    PathSpec("red", Red, _red, ("red_j_per_kg",), "1.0"),
    PathSpec("few", Few, _few, ("prd_kw_per_kg_s",), "1.0"),
    PathSpec("bit", Bit, _bit, ("bit_kmh",), "1.0"),
    # sts 1.2: the rough-road gate (sensing.stiffening.ROUGH_MS); 1.3: its abrupt onset
    # (ONE_SIDED_SHIFT)
    PathSpec("sts", Sts, _sts, ("sts_plateau_g", "sts_short_g", "sts_rise_g", "sts_held"), "1.3"),
    PathSpec("ufs", Ufs, _ufs, ("ufs_dv_kmh", "ufs_held_kmh"), "1.1", sensor="upfront"),
)
_extra: list[PathSpec] = []


def registered() -> tuple[PathSpec, ...]:
    return PATHS + tuple(_extra)


def path_names() -> tuple[str, ...]:
    return tuple(p.name for p in registered())


def path(name: str) -> PathSpec:
    for p in registered():
        if p.name == name:
            return p
    raise KeyError(f"no crash path {name!r} (known: {', '.join(path_names())})")


@contextmanager
def extra_path(spec: PathSpec) -> Iterator[PathSpec]:
    """Register ``spec`` after the shipped paths for the duration of a ``with`` block (tests,
    studies of a candidate path). Not thread-safe: the registry is process state."""
    if spec.name in path_names():
        raise ValueError(f"path {spec.name!r} is already registered")
    _extra.append(spec)
    try:
        yield spec
    finally:
        _extra.remove(spec)
