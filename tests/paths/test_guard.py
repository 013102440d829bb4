"""Curve-length guard: seg = isqrt(D**2 + da**2) - D per sample (da = 0 at the first sample after
power-up), summed over the last N samples; blocks when the sum is strictly above
limit = sat32(base + (dv * slope_q16 >> 16)): a sum equal to the limit does not block."""

from __future__ import annotations

from math import isqrt

import pytest

from firmware_model.paths import CurveLengthGuard

from .contract import A_MAX, INT32_MAX, INT32_MIN, PathContract, intcal

N, D, BASE, SLOPE = 4, 3, 2, 32768  # slope 0.5 AU of limit per dv count

# segments at D = 3, hand-computed: da 0, 1, 2 -> 0; 3 -> isqrt(18) - 3 = 1; 4 -> 5 - 3 = 2;
# 7 -> isqrt(58) - 3 = 4
VECTORS = {2: (0, 4), 3: (0, 4, 7)}  # sum -> pushes


def _ic(**over):
    return intcal(**{**TestGuard.CAL, **over})


def seg(da: int) -> int:
    return isqrt(D * D + da * da) - D


class TestGuard(PathContract):
    PATH = CurveLengthGuard
    NAME = "guard"
    CAL = dict(guard_on=True, guard_n=N, guard_d_au=D, guard_base_au=BASE, guard_slope_q16=SLOPE)
    ENABLE = "guard_on"
    THRESHOLD = BASE  # the limit at dv = 0
    STRICT = True
    WINDOW_N = N
    WINDOW_SEQ = (1000, 4, 11, 11, -20, 5, 5, 5, 5, 5, 100, 0, 3, 3, -A_MAX, A_MAX)

    def decide_at(self, p, metric: int) -> bool:
        for a in VECTORS[metric]:
            p.push(a)
        return p.blocked(0)

    def probe(self, p) -> int:
        return p.value

    def window_metric(self, history):
        segs = [0] + [seg(b - a) for a, b in zip(history, history[1:], strict=False)]
        return sum(segs[-N:])

    def saturation_cases(self):
        hi = CurveLengthGuard(_ic(guard_base_au=INT32_MAX - 1))
        hi_blocked = hi.blocked(INT32_MAX)
        lo = CurveLengthGuard(_ic(guard_base_au=INT32_MIN + 1, guard_slope_q16=1 << 16))
        lo_blocked = lo.blocked(INT32_MIN)
        big = self.make()
        for a in (-A_MAX, A_MAX, -A_MAX, A_MAX, -A_MAX):
            big.push(a)
        return [
            ("limit above INT32_MAX", hi.limit, INT32_MAX),
            ("nothing blocks at INT32_MAX", hi_blocked, False),
            ("limit below INT32_MIN", lo.limit, INT32_MIN),
            ("a zero sum is above INT32_MIN", lo_blocked, True),
            # isqrt(9 + 2**42) = 2**21 exactly: four segments of 2**21 - 3
            ("four full-scale swings", big.value, 4 * ((1 << 21) - 3)),
        ]


@pytest.mark.parametrize(
    "dv, limit",
    [(0, 2), (1, 2), (2, 3), (3, 3), (-1, 1), (-2, 1), (-3, 0), (100, 52)],  # floor(dv / 2)
)
def test_limit_hand_computed(dv, limit):
    g = CurveLengthGuard(_ic())
    g.blocked(dv)
    assert g.limit == limit


def test_the_limit_moves_with_dv():
    g = CurveLengthGuard(_ic())
    for a in (0, 4, 7):  # sum 3
        g.push(a)
    assert g.blocked(1) is True  # limit 2
    assert g.blocked(2) is False  # limit 3: equal, not above


@pytest.mark.parametrize("da, s", [(0, 0), (1, 0), (2, 0), (3, 1), (4, 2), (7, 4), (-4, 2), (8, 5)])
def test_segment_is_the_floor_of_the_exact_square_root(da, s):
    g = CurveLengthGuard(_ic())
    g.push(100)
    g.push(100 + da)
    assert g.value == s


def test_first_sample_after_power_up_has_no_predecessor():
    g = CurveLengthGuard(_ic())
    g.push(A_MAX)  # not a jump from 0
    assert g.value == 0 and g.prev == A_MAX


def test_power_up_state():
    g = CurveLengthGuard(_ic())
    assert (g.value, g.limit, g.idx, g.prev, g.ring) == (0, 0, 0, None, [0] * N)


def test_first_sample_has_no_segment_even_at_zero_kappa():
    # D = 0: seg = |da|, so a first da of anything but 0 would show
    g = CurveLengthGuard(_ic(guard_d_au=0))
    g.push(5)
    assert g.value == 0
    g.push(2)
    assert g.value == 3
