"""Fault injection on a prepared frame schedule: ``drop=N,dup=N,crc=N,counter_freeze=MS,
stuck=MS,delay=N:MS,at=MS,every=MS``.

Each fault starts at the crash's time zero plus ``at`` (default 0 ms) and is applied once (or
every ``every`` ms when given):

* ``drop=N``: N consecutive sample frames are not sent;
* ``dup=N``: N consecutive frames are sent twice (the copy right after the original);
* ``crc=N``: N consecutive frames carry a corrupted CRC byte;
* ``counter_freeze=MS``: the E2E alive counter stops for MS (CRC recomputed: a stale sender);
* ``stuck=MS``: the accelerations repeat the value at the start for MS (valid CRC: a stuck sensor);
* ``delay=N:MS``: N consecutive frames are sent MS late (they arrive out of order).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .errors import InjectSpecError

KEYS = ("drop", "dup", "crc", "counter_freeze", "stuck", "delay", "at", "every")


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
    text: str = field(default="", compare=False)


def parse_inject(text: str | None) -> InjectSpec:
    spec = InjectSpec(text=text or "")
    if not text:
        return spec
    for part in text.split(","):
        key, sep, value = part.strip().partition("=")
        if not sep or key not in KEYS:
            raise InjectSpecError(
                f"--inject: {part!r}: expected one of {', '.join(k + '=' for k in KEYS)}"
            )
        try:
            if key == "delay":
                n, _, ms = value.partition(":")
                spec.delay_n, spec.delay_ms = int(n), float(ms)
                if spec.delay_n < 0 or spec.delay_ms < 0 or not ms:
                    raise ValueError
            elif key in ("drop", "dup", "crc"):
                setattr(spec, key, int(value))
                if int(value) < 0:
                    raise ValueError
            else:
                v = float(value)
                if v < 0:
                    raise ValueError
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
        except ValueError:
            raise InjectSpecError(
                f"--inject: {part!r}: bad value (delay=N:MS, counts and ms >= 0)"
            ) from None
    return spec
