"""Fault injection on a prepared frame schedule: ``drop=N,dup=N,crc=N,counter_freeze=MS,
stuck=MS,delay=N:MS,ufs_drop=N,lat_drop=N,door_drop=N,at=MS,every=MS``.

Each fault starts at the crash's time zero plus ``at`` (default 0 ms) and is applied once (or
every ``every`` ms when given):

* ``drop=N``: N consecutive sample frames are not sent;
* ``dup=N``: N consecutive frames are sent twice (the copy right after the original);
* ``crc=N``: N consecutive frames carry a corrupted CRC byte;
* ``counter_freeze=MS``: the E2E alive counter stops for MS (CRC recomputed: a stale sender);
* ``stuck=MS``: the accelerations repeat the value at the start for MS (valid CRC: a stuck sensor);
* ``delay=N:MS``: N consecutive frames are sent MS late (they arrive out of order);
* ``ufs_drop=N``: N consecutive upfront satellite frames (UFS_SAMPLE) are not sent;
* ``lat_drop=N``: N consecutive lateral sensor frames (LAT_SAMPLE: central Z, gyro, B-pillar
  satellites) are not sent; with ``--secoc-key``, the LAT_SAMPLES_FD_AUTH frames holding those
  N samples (6 a frame);
* ``door_drop=N``: N consecutive door pressure frames (DOOR_SAMPLE) are not sent; with
  ``--secoc-key``, the DOOR_SAMPLES_FD_AUTH frames holding those N samples (12 a frame).
The other faults hit the central sample frames only: the satellites are their own nodes.

Values are finite and non-negative (NaN and inf are errors), a delay is at most 1 s, and every
fault must fit inside the stream (``check_fits``). With ``--fd`` the faults act on the CAN FD
frames that carry the affected samples (a dropped frame loses its 14 samples).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .errors import InjectSpecError

KEYS = (
    "drop",
    "dup",
    "crc",
    "counter_freeze",
    "stuck",
    "delay",
    "ufs_drop",
    "lat_drop",
    "door_drop",
    "at",
    "every",
)


@dataclass
class InjectSpec:
    drop: int = 0
    dup: int = 0
    crc: int = 0
    counter_freeze_ms: float = 0.0
    stuck_ms: float = 0.0
    delay_n: int = 0
    delay_ms: float = 0.0
    at_ms: float = 0.0
    every_ms: float = 0.0
    ufs_drop: int = 0
    lat_drop: int = 0
    door_drop: int = 0
    text: str = field(default="", compare=False)


DELAY_MAX_MS = 1000.0  # a frame later than this is a lost frame, not a delayed one
WINDOW_MAX_MS = 3_600_000.0  # ``at``, ``every``, ``stuck``, ``counter_freeze``: an hour at most
COUNT_MAX = 10_000_000


def _number(part: str, value: str, integer: bool, hi: float) -> float:
    """A finite, non-negative number no larger than ``hi`` (NaN and inf are errors, not 0)."""
    try:
        v = int(value) if integer else float(value)
    except ValueError:
        raise InjectSpecError(
            f"--inject: {part!r}: {value!r} is not {'an integer' if integer else 'a number'}"
        ) from None
    if not math.isfinite(v) or v < 0 or v > hi:
        raise InjectSpecError(f"--inject: {part!r}: must be a finite value from 0 to {hi:g}")
    return v


def parse_inject(text: str | None) -> InjectSpec:
    spec = InjectSpec(text=text or "")
    if not text:
        return spec
    seen = set()
    for part in text.split(","):
        key, sep, value = part.strip().partition("=")
        if not sep or key not in KEYS:
            raise InjectSpecError(
                f"--inject: {part!r}: expected one of {', '.join(k + '=' for k in KEYS)}"
            )
        if key in seen:
            raise InjectSpecError(f"--inject: {key}= given twice")
        seen.add(key)
        if key == "delay":
            n, colon, ms = value.partition(":")
            if not colon:
                raise InjectSpecError(f"--inject: {part!r}: expected delay=N:MS")
            spec.delay_n = int(_number(part, n, True, COUNT_MAX))
            spec.delay_ms = _number(part, ms, False, DELAY_MAX_MS)
        elif key in ("drop", "dup", "crc", "ufs_drop", "lat_drop", "door_drop"):
            setattr(spec, key, int(_number(part, value, True, COUNT_MAX)))
        else:
            v = _number(part, value, False, WINDOW_MAX_MS)
            if key == "every" and 0 < v < 0.5:
                raise InjectSpecError(f"--inject: {part!r}: every= must be 0 or >= 0.5 ms")
            setattr(
                spec,
                {
                    "counter_freeze": "counter_freeze_ms",
                    "stuck": "stuck_ms",
                    "at": "at_ms",
                    "every": "every_ms",
                }[key],
                v,
            )
    return spec


def check_fits(spec: InjectSpec, n_samples: int, t0_index: int, fs_hz: float) -> None:
    """Every fault must start and end inside the stream: a loss at the very end has no frame
    after it to reveal it, so the module could never notice (the injection would be hidden).

    :raises InjectSpecError: naming the key and the stream's length
    """
    if not spec.text:
        return
    n_ms = 1000.0 * n_samples / fs_hz
    start = t0_index + int(round(spec.at_ms * fs_hz / 1000))
    if start >= n_samples:
        raise InjectSpecError(
            f"--inject at={spec.at_ms:g}: starts after the stream ends ({n_ms:.1f} ms)"
        )
    for key, count in (
        ("drop", spec.drop),
        ("dup", spec.dup),
        ("crc", spec.crc),
        ("delay", spec.delay_n),
        ("ufs_drop", spec.ufs_drop),
        ("lat_drop", spec.lat_drop),
        ("door_drop", spec.door_drop),
    ):
        if count and start + count >= n_samples:
            raise InjectSpecError(
                f"--inject {key}={count}: runs past the end of the stream ({n_samples} frames "
                f"from sample {start}); a loss at the end would be hidden"
            )
    for key, ms in (("stuck", spec.stuck_ms), ("counter_freeze", spec.counter_freeze_ms)):
        if ms and start + int(round(ms * fs_hz / 1000)) > n_samples:
            raise InjectSpecError(
                f"--inject {key}={ms:g}: runs past the end of the stream ({n_ms:.1f} ms)"
            )
