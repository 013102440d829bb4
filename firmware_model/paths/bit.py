"""Electronic ball-in-tube: the heavily damped BIT as a biased integrator floored at zero."""

from __future__ import annotations

from ..fixedpoint import sat32
from ..intcal import IntCalibration


class BitPath:
    name = "bit"

    def __init__(self, ic: IntCalibration) -> None:
        self.bias = ic.bit_bias_au
        self.thr = ic.bit_dv_acc
        self.enabled = ic.bit_on
        self.value = 0

    def reset(self) -> None:
        self.value = 0

    def push(self, a: int) -> None:
        pass

    def step(self, a: int, dv: int, d: int) -> bool:
        s = sat32(self.value + a - self.bias)
        self.value = s if s > 0 else 0
        return self.enabled and self.value >= self.thr
