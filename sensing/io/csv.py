"""CSV pulses: ``time_s, accel_g[, accel_y_g]`` with an optional header line.

The file is in the project's sign convention (deceleration positive) unless
``polarity="acceleration-positive"`` says the longitudinal column reads negative when the
vehicle slows down (as NHTSA/J211 data does); units ``"g"`` (default) or ``"m/s^2"``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import PulseFormatError
from ..pulse import Pulse, PulseMeta
from .common import check_time_base, parse_float, t0_index, unit_scale_to_g

POLARITIES = ("deceleration-positive", "acceleration-positive")


def load_csv(
    path: str | Path,
    units: str = "g",
    polarity: str = "deceleration-positive",
    name: str | None = None,
) -> Pulse:
    path = Path(path)
    if polarity not in POLARITIES:
        raise ValueError(f"polarity must be one of {POLARITIES}")
    scale = unit_scale_to_g(units, path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise PulseFormatError(path, f"not a text file ({e.reason})") from None
    rows: list[list[float]] = []
    lines: list[int] = []
    ncols = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        cells = [c.strip() for c in s.replace(";", ",").split(",")]
        if not rows and ncols is None and _is_header(cells):
            ncols = len(cells)
            continue
        if ncols is None:
            ncols = len(cells)
        if ncols not in (2, 3):
            raise PulseFormatError(path, f"expected 2 or 3 columns, found {ncols}", lineno)
        if len(cells) != ncols:
            raise PulseFormatError(
                path, f"{len(cells)} column(s) where {ncols} expected (truncated line?)", lineno
            )
        rows.append([parse_float(c, path, lineno, f"column {i + 1}") for i, c in enumerate(cells)])
        lines.append(lineno)
    if not text.endswith("\n") and rows:
        raise PulseFormatError(path, "file does not end with a newline (truncated?)", lines[-1])
    if len(rows) < 2:
        raise PulseFormatError(path, "no data rows (need at least 2)")
    data = np.asarray(rows)
    t = data[:, 0]
    fs = check_time_base(t, lines, path)
    accel = data[:, 1:].T * scale
    inverted = polarity == "acceleration-positive"
    if inverted:
        accel[0] = -accel[0]
    names = ("x", "y")[: accel.shape[0]]
    meta = PulseMeta(
        name=name or path.stem,
        source=str(path),
        kind="file",
        axis="x",
        polarity_inverted=inverted,
        units_in=units,
    )
    return Pulse(accel, fs, meta, t0_index=t0_index(t, fs, path), channel_names=names)


def _is_header(cells: list[str]) -> bool:
    try:
        [float(c) for c in cells]
    except ValueError:
        return True
    return False
