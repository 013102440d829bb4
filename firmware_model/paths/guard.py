"""Pulse-curve-length abuse guard: excess arc length over a window against a dv-dependent limit.

Segment = isqrt(D^2 + da^2) - D with D = kappa dt in AU (exact integer square root).
"""

from __future__ import annotations

from math import isqrt

from ..fixedpoint import sat32
from ..intcal import IntCalibration


class CurveLengthGuard:
    name = "guard"

    def __init__(self, ic: IntCalibration) -> None:
        self.n = ic.guard_n
        self.d = ic.guard_d_au
        self.d2 = ic.guard_d_au * ic.guard_d_au
        self.base = ic.guard_base_au
        self.slope = ic.guard_slope_q16
        self.enabled = ic.guard_on
        self.ring = [0] * self.n
        self.idx = 0
        self.sum = 0
        self.prev: int | None = None
        self.limit = 0

    def reset(self) -> None:
        pass

    def push(self, a: int) -> None:
        da = 0 if self.prev is None else a - self.prev
        self.prev = a
        seg = isqrt(self.d2 + da * da) - self.d
        self.sum += seg - self.ring[self.idx]
        self.ring[self.idx] = seg
        self.idx = self.idx + 1 if self.idx + 1 < self.n else 0

    @property
    def value(self) -> int:
        return self.sum

    def blocked(self, dv: int) -> bool:
        self.limit = sat32(self.base + ((dv * self.slope) >> 16))
        return self.enabled and self.sum > self.limit
