"""BIT: s = max(0, sat32(s + a - bias)) every awake sample (a Lindley recursion); fires at
s >= threshold."""

from __future__ import annotations

from firmware_model.paths import BitPath

from .contract import A_MAX, INT32_MAX, INT32_MIN, PathContract, intcal

BIAS, THR = 10, 100


def _ic(**over):
    return intcal(**{**TestBit.CAL, **over})


class TestBit(PathContract):
    PATH = BitPath
    NAME = "bit"
    CAL = dict(bit_on=True, bit_bias_au=BIAS, bit_dv_acc=THR)
    ENABLE = "bit_on"
    THRESHOLD = THR
    RESET_CLEARS = True

    def decide_at(self, p, metric: int) -> bool:
        return p.step(metric + BIAS, 0, 0)

    def saturation_cases(self):
        p = self.make()
        p.value = INT32_MAX - 1
        p.step(BIAS + 5, 0, 0)
        hi = p.value
        p.step(BIAS + A_MAX, 0, 0)
        hi2 = p.value
        q = self.make()
        q.step(INT32_MIN, 0, 0)
        return [
            ("s + a - bias above INT32_MAX", hi, INT32_MAX),
            ("stays at INT32_MAX", hi2, INT32_MAX),
            ("below INT32_MIN: floored at 0", q.value, 0),
        ]


def test_lindley_recursion_hand_computed():
    p = BitPath(_ic())
    got = []
    for a in (60, 60, 0, 0, 5, 20, 200):
        fired = p.step(a, 0, 0)
        got.append((p.value, fired))
    # 50, 100 (fires), 90, 80, 75, 85, 275
    assert got == [
        (50, False),
        (100, True),
        (90, False),
        (80, False),
        (75, False),
        (85, False),
        (275, True),
    ]


def test_floored_at_zero_not_below():
    p = BitPath(_ic())
    p.step(5, 0, 0)  # 0 + 5 - 10 = -5: floored
    assert p.value == 0
    p.step(20, 0, 0)  # 0 + 20 - 10 = 10 (a -5 kept would give 5)
    assert p.value == 10
    p.step(BIAS, 0, 0)  # exactly the bias: unchanged
    assert p.value == 10


def test_dv_and_d_are_not_read():
    p, q = BitPath(_ic()), BitPath(_ic())
    assert p.step(110, 0, 0) == q.step(110, INT32_MIN, INT32_MAX) is True
    assert p.value == q.value == 100


def test_one_lsb_above_the_floor_is_kept():
    p = BitPath(_ic())
    p.step(BIAS + 1, 0, 0)
    assert p.value == 1


def test_power_up_state():
    assert BitPath(_ic()).value == 0
