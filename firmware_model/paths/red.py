"""Residual-energy path, sensing form: ``dv^2/2 - k d >= e0`` in U_v^2 (U_v = 1024 U_dv)."""

from __future__ import annotations

from ..fixedpoint import sat32
from ..intcal import RED_SHIFT, IntCalibration


class RedPath:
    name = "red"

    def __init__(self, ic: IntCalibration) -> None:
        self.k_q16 = ic.red_k_q16
        self.e0 = ic.red_e0
        self.enabled = ic.red_on
        self.value = 0

    def reset(self) -> None:
        self.value = 0

    def push(self, a: int) -> None:
        pass

    def step(self, a: int, dv: int, d: int) -> bool:
        dv_s = dv >> RED_SHIFT
        e = sat32((dv_s * dv_s) >> 1)
        kd = sat32((self.k_q16 * d) >> 16)
        self.value = sat32(e - kd)
        return self.enabled and dv > 0 and self.value >= self.e0
