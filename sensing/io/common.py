"""Checks shared by the importers: numbers, time base, polarity and units."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import PulseFormatError
from ..kinematics import G0

# Relative tolerance on the sample interval: files store time with few digits (e.g. 0.000080).
DT_RTOL = 0.02

UNIT_SCALE_TO_G = {
    "g": 1.0,
    "g's": 1.0,
    "gs": 1.0,
    "m/s^2": 1.0 / G0,
    "m/s**2": 1.0 / G0,
    "m/s2": 1.0 / G0,
    "m/(s*s)": 1.0 / G0,
}


def unit_scale_to_g(unit: str, path: Path, line: int | None = None) -> float:
    key = unit.strip().lower().replace(" ", "")
    if key not in UNIT_SCALE_TO_G:
        raise PulseFormatError(
            path, f"unit {unit!r} is not an acceleration unit ({sorted(UNIT_SCALE_TO_G)})", line
        )
    return UNIT_SCALE_TO_G[key]


def parse_float(text: str, path: Path, line: int, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise PulseFormatError(path, f"{what}: not a number: {text.strip()!r}", line) from None
    if not math.isfinite(v):
        raise PulseFormatError(path, f"{what}: {text.strip()!r} is not finite", line)
    return v


def check_time_base(t: np.ndarray, lines: list[int], path: Path) -> float:
    """Check that time increases uniformly; return the sample rate in Hz."""
    if t.size < 2:
        raise PulseFormatError(path, f"only {t.size} sample(s): at least 2 are needed")
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise PulseFormatError(
            path, f"time does not increase ({t[k - 1]!r} then {t[k]!r})", lines[k]
        )
    dt = float(np.median(d))
    off = np.flatnonzero(np.abs(d - dt) > DT_RTOL * dt)
    if off.size:
        k = int(off[0]) + 1
        raise PulseFormatError(
            path,
            f"non-uniform time base: step {d[k - 1]:.9g} s where {dt:.9g} s expected",
            lines[k],
        )
    # the rate from the whole span is more exact than one rounded step
    return (t.size - 1) / float(t[-1] - t[0])


def t0_index(t: np.ndarray, fs_hz: float, path: Path) -> int:
    """Index of the sample nearest time zero (first contact)."""
    if t[0] > 0.5 / fs_hz or t[-1] < 0:
        raise PulseFormatError(path, f"time zero is outside the data ({t[0]:.6g} .. {t[-1]:.6g} s)")
    return int(np.clip(round(-t[0] * fs_hz), 0, t.size - 1))
