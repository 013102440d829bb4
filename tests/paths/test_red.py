"""RED, sensing form: e = (dv >> 10)**2 >> 1, kd = k_q16 * d >> 16, value = e - kd (each
saturated to 32 bits); fires at value >= e0 with dv > 0 (never on a non-positive dv)."""

from __future__ import annotations

import pytest

from firmware_model.paths import RedPath

from .contract import INT32_MAX, INT32_MIN, PathContract, intcal

K_Q16 = 98304  # 1.5 in Q16
E0 = 50
SHIFT = 10  # U_v = 1024 U_dv

# metric -> (dv, d), hand-computed: dv >> 10 = 10 -> e = 100 >> 1 = 50; 11 -> 121 >> 1 = 60;
# kd = floor(1.5 d): d = 1 -> 1, d = 6 -> 9
VECTORS = {
    49: (10 << SHIFT, 1),
    50: (10 << SHIFT, 0),
    51: ((11 << SHIFT) + 1023, 6),  # + 1023: the shift floors, dv >> 10 is still 11
}


def _ic(**over):
    return intcal(**{**TestRed.CAL, **over})


class TestRed(PathContract):
    PATH = RedPath
    NAME = "red"
    CAL = dict(red_on=True, red_k_q16=K_Q16, red_e0=E0)
    ENABLE = "red_on"
    THRESHOLD = E0
    RESET_CLEARS = True

    def decide_at(self, p, metric: int) -> bool:
        dv, d = VECTORS[metric]
        return p.step(0, dv, d)

    def saturation_cases(self):
        p = self.make()
        p.step(0, INT32_MAX, 0)  # (2**21 - 1)**2 >> 1 = 2199021158400: e saturates
        e_sat = p.value
        p.step(0, INT32_MAX, -1)  # kd = floor(-1.5) = -2: e - kd = INT32_MAX + 2 saturates
        diff_sat = p.value
        q = RedPath(_ic(red_k_q16=1 << 20))  # k = 16
        q.step(0, 0, INT32_MAX)  # kd = 16 (2**31 - 1) saturates to INT32_MAX: value -INT32_MAX
        kd_hi = q.value
        q.step(0, 0, INT32_MIN)  # kd saturates to INT32_MIN: 0 - INT32_MIN saturates
        kd_lo = q.value
        return [
            ("e at dv = INT32_MAX", e_sat, INT32_MAX),
            ("e - kd above INT32_MAX", diff_sat, INT32_MAX),
            ("kd at d = INT32_MAX, k = 16", kd_hi, -INT32_MAX),
            ("kd at d = INT32_MIN, k = 16", kd_lo, INT32_MAX),
        ]


@pytest.mark.parametrize(
    "dv, d, value",
    [
        (0, 0, 0),
        (1023, 0, 0),  # dv >> 10 = 0
        (1024, 0, 0),  # 1 >> 1 = 0
        (2048, 0, 2),  # 4 >> 1
        (3 << SHIFT, 0, 4),  # 9 >> 1 = 4 (floor)
        (-1, 0, 0),  # -1 >> 10 = -1 (floor), 1 >> 1 = 0
        (-(10 << SHIFT), 0, 50),  # symmetric in dv
        (10 << SHIFT, -1, 52),  # kd = floor(-1.5) = -2
        (10 << SHIFT, 3, 46),  # kd = floor(4.5) = 4
        (10 << SHIFT, 1 << 16, 50 - K_Q16),
    ],
)
def test_value_hand_computed(dv, d, value):
    p = RedPath(_ic())
    p.step(0, dv, d)
    assert p.value == value


def test_never_fires_on_a_non_positive_dv():
    p = RedPath(_ic(red_e0=0))
    assert p.step(0, 0, 0) is False  # value 0 >= e0 = 0, but dv = 0
    assert p.step(0, -(10 << SHIFT), 0) is False  # value 50 >= 0, dv < 0
    assert p.step(0, 1, 0) is True  # dv = 1: value 0 >= 0


def test_power_up_state():
    assert RedPath(_ic()).value == 0
