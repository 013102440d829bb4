"""The firmware trace in physical units: every internal signal's integer, its unit and the factor
that turns one into the other (the Q formats of ``intcal``), and the trace files written from it.

``physical = raw * scale``; a column without a scale is a count, a flag or a fault code and is
written as it is. The core columns' units are stated here, each path's in its registry entry
(``firmware_model.paths.registry``), so the two cannot drift apart from the trace's columns.

Files: CSV in physical units with a units row (``write_trace_csv``), CSV of the integers
(``raw=True``), and MDF4 (``write_trace_mf4``, the ``mf4`` extra): one channel group, each signal
as a physical channel with its unit and a linear conversion from the stored integer (so a tool
that shows raw values shows the firmware's integers), and the time in s.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .engine import TRACE_FIELDS
from .intcal import IntCalibration
from .paths.registry import CORE_COLUMNS, registered

# the core columns (``registry.CORE_COLUMNS``): unit, integer -> unit (None: count/flag/code)
_CORE: dict[str, tuple[str, Callable[[IntCalibration], float] | None]] = {
    "k": ("sample", None),
    "raw_x": ("g", lambda ic: ic.lsb_g),  # the ADC code, offset included
    "a": ("g", lambda ic: ic.au_g),
    "valid": ("", None),
    "awake": ("", None),
    "dv": ("km/h", lambda ic: ic.u_dv_mps * 3.6),
    "d": ("mm", lambda ic: ic.u_d_m * 1000.0),
    "guard_excess": ("g", lambda ic: ic.au_g),
    "guard_limit": ("g", lambda ic: ic.au_g),
    "safe_s": ("km/h", lambda ic: ic.u_dv_mps * 3.6),
    "armed": ("", None),
    "blocked": ("", None),
    "first": ("", None),
    "second": ("", None),
    "pretensioner": ("", None),
    "off_q16": ("g", lambda ic: ic.lsb_g / 65536.0),
    "fault_x": ("code", None),
    "fault_y": ("code", None),
    "a_y": ("g", lambda ic: ic.au_g),
    "raw_u": ("g", lambda ic: ic.u_lsb_g),  # the satellite's code, offset included
    "a_u": ("g", lambda ic: ic.u_au_g),
    "u_valid": ("", None),
    "fault_u": ("code", None),
    "u_judges": ("", None),
}
assert tuple(_CORE) == CORE_COLUMNS, "a core trace column without its unit"


@dataclass(frozen=True)
class TraceColumn:
    name: str
    unit: str
    scale: float | None  # physical = raw * scale; None: written as the integer


def trace_columns(ic: IntCalibration) -> tuple[TraceColumn, ...]:
    """Every trace column, in the trace's order, with its unit for this calibration."""
    out = [TraceColumn(n, u, None if f is None else f(ic)) for n, (u, f) in _CORE.items()]
    for e in registered():
        for c in e.columns:
            out.append(TraceColumn(c.name, c.unit, None if c.scale is None else c.scale(ic)))
        out.append(TraceColumn(f"c_{e.name}", "", None))
    names = tuple(c.name for c in out)
    if names != TRACE_FIELDS:  # a path that adds a column must say its unit
        raise AssertionError(f"trace columns {names} differ from the engine's {TRACE_FIELDS}")
    return tuple(out)


# the lateral module's trace columns (``lateral.engine.TRACE_COLUMNS``, ``k`` apart: the same
# samples as the frontal trace), each with its unit from ``lateral.intcal``; in the files their
# names take ``lat_``. Counters are the dwell and rest runs, in samples.
_LATERAL: dict[str, tuple[str, Callable | None]] = {
    "a_y": ("g", lambda lic: lic.c_au_g),
    "a_z": ("g", lambda lic: lic.c_au_g),
    "s_l": ("g", lambda lic: lic.s_au_g),  # inboard-positive (the left one: -Y)
    "s_r": ("g", lambda lic: lic.s_au_g),
    "sum_l": ("km/h", lambda lic: lic.side_dv_unit_kmh),  # the side window's delta-V
    "sum_r": ("km/h", lambda lic: lic.side_dv_unit_kmh),
    "safe_l": ("samples", None),  # the side safing's dwell left
    "safe_r": ("samples", None),
    "p": ("deg/s", lambda lic: lic.p_au_dps),
    "phi": ("deg", lambda lic: lic.phi_unit_deg),
    "roll_thr": ("deg/s", lambda lic: lic.p_au_dps),  # 0 where the rate is below the floor
    "roll_safe": ("samples", None),
    "rest_run": ("samples", None),
    "d_l": ("kPa", lambda lic: lic.d_au_kpa),
    "d_r": ("kPa", lambda lic: lic.d_au_kpa),
    "door_arm_l": ("samples", None),
    "door_arm_r": ("samples", None),
    "fired_bits": ("bits", None),  # bit i: LATERAL_OUTPUTS[i] fired
}


def lateral_trace_columns(lic) -> tuple[TraceColumn, ...]:
    """The lateral trace's columns but ``k``, in its order, named ``lat_...`` with units."""
    from .lateral.engine import TRACE_COLUMNS

    if TRACE_COLUMNS[1:] != tuple(_LATERAL):  # a lateral column must say its unit
        raise AssertionError(f"lateral trace columns {TRACE_COLUMNS} differ from {tuple(_LATERAL)}")
    return tuple(
        TraceColumn(f"lat_{n}", u, None if f is None else f(lic)) for n, (u, f) in _LATERAL.items()
    )


def with_lateral(
    trace: np.ndarray, ic: IntCalibration, lateral_trace: np.ndarray, lic
) -> tuple[np.ndarray, tuple[TraceColumn, ...]]:
    """The frontal trace with the lateral module's columns beside it, row for row (both step
    on the same samples: a run with side or rollover sensors has both)."""
    lat = np.asarray(lateral_trace, dtype=np.int64)
    if lat.shape[0] != trace.shape[0] or not np.array_equal(lat[:, 0], trace[:, 0]):
        raise AssertionError("the lateral trace's samples differ from the frontal trace's")
    return np.hstack([trace, lat[:, 1:]]), trace_columns(ic) + lateral_trace_columns(lic)


def time_ms(trace: np.ndarray, t0_index: int, fs_hz: float) -> np.ndarray:
    """ms from the crash's time zero, per trace row (column ``k`` is the sample index)."""
    return 1000.0 * (trace[:, 0].astype(np.float64) - t0_index) / fs_hz


def physical(
    trace: np.ndarray, ic: IntCalibration, columns: tuple[TraceColumn, ...] | None = None
) -> tuple[tuple[TraceColumn, ...], np.ndarray]:
    """The trace with each scaled column in its unit (float64)."""
    cols = columns or trace_columns(ic)
    out = trace.astype(np.float64)
    for j, c in enumerate(cols):
        if c.scale is not None:
            out[:, j] *= c.scale
    return cols, out


# ---- how close each path came: metric / threshold per sample, 1 = the path's condition ----
# Computed from the trace's integers the way each path compares them (tests/test_reports.py
# checks that a ratio >= 1 holds exactly where the path's condition c_<path> holds). ``c(name)``
# is a trace column as floats. A path without an entry here shows "n/a" in the reports.


def _ratio_mwa(c, ic):
    return c("mwa") / np.maximum(c("mwa_thr"), 1.0)


def _ratio_red(c, ic):
    kd = np.floor(ic.red_k_q16 * c("d") / 65536.0)  # the path's (k_q16 * d) >> 16
    e = c("red") + kd  # the trace holds e - k d
    with np.errstate(divide="ignore", invalid="ignore"):
        r = e / (ic.red_e0 + kd)
    return np.where((c("dv") > 0) & (ic.red_e0 + kd > 0), r, 0.0)


def _ratio_few(c, ic):
    gate = np.clip(c("dv") / max(ic.few_min_dv_acc, 1), 0.0, 1.0)  # below min delta-V: scaled
    return c("prd") * gate / max(ic.few_prd_thr, 1)


def _ratio_bit(c, ic):
    return c("bit") / max(ic.bit_dv_acc, 1)


def _ratio_sts(c, ic):
    r = np.minimum(
        c("sts_short") / max(ic.sts_stiff_au, 1), c("sts_plateau") / max(ic.sts_plateau_au, 1)
    )
    # where the satellite judges, the rise is asked too
    r = np.where(c("u_judges") > 0, np.minimum(r, c("sts_rise") / max(ic.sts_rise_au, 1)), r)
    # where the rough-road gate holds the event (sts_held > 0) the path cannot decide
    return np.where((c("dv") < ic.sts_max_dv_acc) & (c("sts_held") == 0), r, 0.0)


def _ratio_ufs(c, ic):
    # below the central gate: scaled by it (as FEW's); an untrusted satellite sample: 0
    gate = np.clip(c("dv") / max(ic.ufs_min_dv_acc, 1), 0.0, 1.0)
    held = c("ufs_hold") > 0  # a latched hit counts as the threshold reached
    window = c("ufs") / max(ic.ufs_dv_thr, 1)
    r = np.where(held, np.maximum(window, 1.0), window) * gate
    # a ratio of 1 is the condition: at least 1 where it holds, below 1 anywhere else (a window
    # above threshold below the gate or without a held hit)
    met = held & (c("dv") >= ic.ufs_min_dv_acc)
    r = np.where(met, np.maximum(r, 1.0), np.minimum(r, 0.9999))
    return np.where(c("u_valid") > 0, r, 0.0)


RATIOS: dict[str, Callable] = {
    "mwa": _ratio_mwa,
    "red": _ratio_red,
    "few": _ratio_few,
    "bit": _ratio_bit,
    "sts": _ratio_sts,
    "ufs": _ratio_ufs,
}


def path_ratios(
    trace: np.ndarray, ic: IntCalibration, fields: tuple[str, ...] = TRACE_FIELDS
) -> dict[str, np.ndarray]:
    """Each enabled path's metric over its threshold, per row of ``trace`` (columns ``fields``;
    1.0 = its condition holds): how close a crash came to firing each path, from the firmware's
    integers."""
    idx = {n: j for j, n in enumerate(fields)}

    def c(name: str) -> np.ndarray:
        return trace[:, idx[name]].astype(np.float64)

    return {
        e.name: RATIOS[e.name](c, ic)
        for e in registered()
        if e.name in RATIOS and getattr(ic, f"{e.name}_on", True)
    }


def exact_decimals(x: float, most: int) -> int:
    """The fewest decimals (at least 1) that print ``x`` exactly, ``most`` where none fewer
    does (a third of a ms)."""
    for d in range(1, most):
        scaled = abs(x) * 10**d
        if abs(scaled - round(scaled)) < 1e-9 * max(1.0, scaled):
            return d
    return most


def time_decimals(fs_hz: float, most: int = 6) -> int:
    """The decimals that print every sample time in ms of the rate exactly: 1 at 1 and 2 kHz,
    2 at 4 kHz (0.25 ms), ``most`` at 3 kHz (then within 5e-7 ms). One decimal wrote 4 kHz
    times as -19.8, -19.5, -19.2 (helper 40)."""
    return exact_decimals(1000.0 / fs_hz, most)


def write_trace_csv(
    trace: np.ndarray,
    ic: IntCalibration,
    t0_index: int,
    path: str | Path,
    raw: bool = False,
    columns: tuple[TraceColumn, ...] | None = None,
) -> None:
    """CSV: a header row, a units row, then a row per sample; ``raw``: the firmware's integers
    (the units row then gives what one integer step is, e.g. ``4.04e-06 km/h``). ``columns``:
    the trace's (``with_lateral``), default the frontal engine's."""
    cols = columns or trace_columns(ic)
    t = time_ms(trace, t0_index, ic.fs_hz)
    d = time_decimals(ic.fs_hz)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_ms", *(c.name for c in cols)])
        if raw:
            w.writerow(
                ["ms", *("integer" if c.scale is None else f"{c.scale:.6g} {c.unit}" for c in cols)]
            )
            for ti, row in zip(t, trace, strict=True):
                w.writerow([f"{ti:.{d}f}", *(int(v) for v in row)])
            return
        w.writerow(["ms", *(c.unit for c in cols)])
        _, phys = physical(trace, ic, cols)
        fmt = ["%d" if c.scale is None else "%.6g" for c in cols]
        for ti, row in zip(t, phys, strict=True):
            w.writerow([f"{ti:.{d}f}", *(fm % v for fm, v in zip(fmt, row, strict=True))])


def write_trace_mf4(
    trace: np.ndarray,
    ic: IntCalibration,
    t0_index: int,
    path: str | Path,
    comment: str = "",
    columns: tuple[TraceColumn, ...] | None = None,
) -> Path:
    """MDF4 with asammdf: each column a channel holding the firmware's integer with a linear
    conversion to its unit (raw values stay available in MDF tools), time in s from time zero.
    :raises ImportError: without asammdf (the ``mf4`` extra)."""
    from asammdf import MDF, Signal

    cols = columns or trace_columns(ic)
    t_s = time_ms(trace, t0_index, ic.fs_hz) / 1000.0
    mdf = MDF(version="4.10")
    sigs = []
    for j, c in enumerate(cols):
        raw = trace[:, j].astype(np.int64)
        conv = None if c.scale is None else {"a": float(c.scale), "b": 0.0}
        sigs.append(
            Signal(
                samples=raw,
                timestamps=t_s,
                name=c.name,
                unit=c.unit if c.scale is not None else "",
                conversion=conv,
                comment=f"firmware integer x {c.scale:.9g} = {c.unit}" if c.scale else "",
            )
        )
    mdf.append(sigs, comment=comment or "acu firmware trace")
    written = mdf.save(str(path), overwrite=True)
    mdf.close()
    return Path(written)
