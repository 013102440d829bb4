"""Moving-window-average path: trailing mean against a velocity-dependent threshold table."""

from __future__ import annotations

from ..fixedpoint import c_div
from ..intcal import IntCalibration


class MwaPath:
    name = "mwa"

    def __init__(self, ic: IntCalibration) -> None:
        self.n = ic.mwa_n
        self.bp = ic.mwa_bp_acc
        self.thr = ic.mwa_thr_au
        self.slope = ic.mwa_slope_q16
        self.enabled = ic.mwa_on
        self.ring = [0] * self.n
        self.idx = 0
        self.sum = 0
        self.value = 0
        self.threshold = 0

    def reset(self) -> None:  # the window runs continuously; nothing event-bound
        pass

    def push(self, a: int) -> None:
        self.sum += a - self.ring[self.idx]
        self.ring[self.idx] = a
        self.idx = self.idx + 1 if self.idx + 1 < self.n else 0

    def mean(self) -> int:
        return c_div(self.sum, self.n)

    def threshold_at(self, dv: int) -> int:
        bp = self.bp
        if dv <= bp[0]:
            return self.thr[0]
        for i in range(len(bp) - 1):
            if dv < bp[i + 1]:
                return self.thr[i] + (((dv - bp[i]) * self.slope[i]) >> 16)
        return self.thr[-1]

    def step(self, a: int, dv: int, d: int) -> bool:
        self.value = self.mean()
        self.threshold = self.threshold_at(dv)
        return self.enabled and self.value >= self.threshold
