"""How close each lateral path came to its threshold, from the lateral engine's trace (the
firmware's own integers): ``acu show --algorithms`` prints it, so that a side, door or rollover
case that did not fire says by how much (a must-not-fire case at 0.92 of the side threshold is
one a sensor tolerance can fire; the sweep's fragile cases are found that way).

Each ratio is a metric over its threshold, its largest over the run; 1.0 is where the metric
meets the threshold (the decision asks more: safing, trusted samples, the door's satellite
confirmation, the armed window):

* ``side_left`` / ``side_right``: the side path's window sum over ``side_thr``;
* ``door_left`` / ``door_right`` (a door sensor fitted): the door path's rise held for its
  hold, i.e. the smallest of min(rise over the window, level above ambient) over ``door_hold_n``
  samples on end, over ``door_rise_au`` (1.0: the path arms);
* ``rollover``: the roll rate over the critical rate at its roll angle (``roll_thr``, where the
  rate is above the floor and rolling away from level), the rate criterion alone.

Floats here are the report's, not the firmware's: the per-sample path stays integer-only.
"""

from __future__ import annotations

import numpy as np

from .engine import TRACE_COLUMNS
from .intcal import LateralIntCal


def _col(trace: np.ndarray, name: str) -> np.ndarray:
    return trace[:, TRACE_COLUMNS.index(name)].astype(np.int64)


def _held_rise(d: np.ndarray, window_n: int, hold_n: int) -> int:
    """The largest value the door path's qualifying quantity min(rise, level) keeps for
    ``hold_n`` samples on end (AU_d); 0 when the run is shorter than the window."""
    return held_rise_peak(d, window_n, hold_n)[0]


def held_rise_peak(d: np.ndarray, window_n: int, hold_n: int) -> tuple[int, int | None]:
    """``_held_rise`` and the trace row where that hold completes (None: no row qualifies)."""
    if d.size <= window_n:
        return 0, None
    rise = d[window_n:] - d[:-window_n]
    q = np.minimum(rise, d[window_n:])
    if q.size < hold_n:
        return 0, None
    held = np.lib.stride_tricks.sliding_window_view(q, hold_n).min(axis=1)
    j = int(np.argmax(held))
    # held[j] is min(q[j .. j + hold_n - 1]); q[i] is row i + window_n's quantity
    return int(max(held[j], 0)), j + hold_n - 1 + window_n


def door_peak(trace: np.ndarray, lic: LateralIntCal, side: str) -> tuple[float, int] | None:
    """The door path's ratio (module docstring) on ``side`` ("left", "right") and the sample
    ``k`` where it peaks; None where the run is too short for one hold."""
    held, row = held_rise_peak(_col(trace, f"d_{side[0]}"), lic.door_n, lic.door_hold_n)
    if row is None:
        return None
    return held / lic.door_rise_au, int(trace[row, TRACE_COLUMNS.index("k")])


def lateral_ratios(
    trace: np.ndarray, lic: LateralIntCal, fitted: dict[str, bool]
) -> dict[str, float | None]:
    """Each lateral path's largest metric over its threshold in the run (module docstring);
    None for a path that is off or a channel the module does not have."""
    out: dict[str, float | None] = {}
    for side, s in (("left", "l"), ("right", "r")):
        sat = fitted.get(f"sat_{side}") and lic.side_on
        total = _col(trace, f"sum_{s}")
        out[f"side_{side}"] = float(max(total.max(), 0) / lic.side_thr) if sat else None
        door = fitted.get(f"door_{side}") and lic.door_on
        held = _held_rise(_col(trace, f"d_{s}"), lic.door_n, lic.door_hold_n) if door else 0
        out[f"door_{side}"] = held / lic.door_rise_au if door else None
    if fitted.get("gyro") and lic.roll_on:
        p, thr = _col(trace, "p"), _col(trace, "roll_thr")
        looked = thr > 0  # the engine looks a threshold up only above the floor, rolling away
        out["rollover"] = float((np.abs(p[looked]) / thr[looked]).max()) if looked.any() else 0.0
    else:
        out["rollover"] = None
    return out
