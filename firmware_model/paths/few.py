"""Fourier-Equivalent-Wave path: power rate density at the sliding window's centre.

Coefficients by the midpoint rule from a Q14 sine table (64-bit MAC), C-divided to AU; the
centre values use exact sin(n pi/2) in {0, +1, -1} and Q12 weights (``sensing.few`` has the
formulas). PRD = a_mid^2 + ((dv_mid >> 6) * jerk_q12 >> 6), in (AU g0)^2.
"""

from __future__ import annotations

from operator import mul

import numpy as np

from ..intcal import SIN_HALF, IntCalibration


class FewPath:
    name = "few"

    def __init__(self, ic: IntCalibration) -> None:
        self.n = ic.few_n
        self.div = ic.few_div
        self.sin_half = tuple(SIN_HALF(k) for k in range(1, ic.few_k + 1))
        self.wj = ic.few_wj_q12
        self.wv = ic.few_wv_q12
        self.thr = ic.few_prd_thr
        self.min_dv = ic.few_min_dv_acc
        self.soft_then_stiff = ic.few_soft_then_stiff
        self.enabled = ic.few_on
        # The window twice over, so that the last n samples are always one contiguous slice
        # (oldest first) at [idx, idx + n). The MAC is numpy's int64 matrix product: exact
        # integer arithmetic, |sum| < 2**20 AU * 2**14 * 2**11 samples = 2**45, as the module's
        # 64-bit MAC; in pure Python it was two thirds of the engine's time per sample.
        self.buf2 = np.zeros(2 * self.n, dtype=np.int64)
        self.idx = 0
        self.table_i64 = np.array(ic.few_table, dtype=np.int64)
        self.coeffs = [0] * ic.few_k
        self.value = 0

    def reset(self) -> None:  # the window runs continuously
        pass

    def push(self, a: int) -> None:
        i, n = self.idx, self.n
        self.buf2[i] = a
        self.buf2[i + n] = a
        self.idx = i + 1 if i + 1 < n else 0

    def step(self, a: int, dv: int, d: int) -> bool:
        div, i = self.div, self.idx
        macs = (self.table_i64 @ self.buf2[i : i + self.n]).tolist()
        # c_div inlined (div > 0): truncation toward zero, in the engine's hot loop
        c = [s // div if s >= 0 else -(-s // div) for s in macs]
        self.coeffs = c
        a_mid = sum(map(mul, c, self.sin_half))
        jerk = sum(map(mul, c, self.wj))
        dv_mid = dv - (sum(map(mul, c, self.wv)) >> 12)
        self.value = a_mid * a_mid + (((dv_mid >> 6) * jerk) >> 6)
        ok = self.enabled and self.value >= self.thr and dv >= self.min_dv
        if ok and self.soft_then_stiff and len(c) >= 2:
            ok = c[0] > 0 and c[1] < 0
        return ok
