"""Safing: its own s = max(0, sat32(s + a - bias)) every sample from power-up; closes at
s >= threshold, and is armed for exactly DWELL samples from the closing one (re-closing restarts
the dwell). Never reset by the crash algorithm's wake-up."""

from __future__ import annotations

from firmware_model.paths import SafingPath

from .contract import INT32_MAX, INT32_MIN, PathContract, intcal

BIAS, THR, DWELL = 10, 100, 3


def _ic(**over):
    return intcal(**{**TestSafing.CAL, **over})


class TestSafing(PathContract):
    PATH = SafingPath
    NAME = "safing"
    CAL = dict(safe_bias_au=BIAS, safe_dv_acc=THR, safe_dwell_n=DWELL)
    THRESHOLD = THR

    def decide_at(self, p, metric: int) -> bool:
        return p.step(metric + BIAS)

    def saturation_cases(self):
        p = self.make()
        p.value = INT32_MAX - 1
        p.step(BIAS + 5)
        q = self.make()
        q.step(INT32_MIN)
        return [
            ("above INT32_MAX", p.value, INT32_MAX),
            ("armed at the limit", p.armed, True),
            ("below INT32_MIN: floored at 0", q.value, 0),
        ]


def test_armed_for_exactly_the_dwell_from_the_closing_sample():
    p = SafingPath(_ic())
    got = [p.step(a) for a in (110, 0, 0, 0, 0)]  # s = 100, 90, 80, 70, 60
    assert got == [True, True, True, False, False]
    assert p.armed is False and p.hold == 0


def test_closing_again_restarts_the_dwell():
    p = SafingPath(_ic())
    # s = 100 (closes), 90, 100 (closes again), 90, 80, 70
    got = [p.step(a) for a in (110, 0, 20, 0, 0, 0)]
    assert got == [True, True, True, True, True, False]


def test_one_lsb_below_never_arms():
    p = SafingPath(_ic())
    assert [p.step(a) for a in (109, 10, 10)] == [False, False, False]  # s stays 99
    assert p.value == 99 and p.hold == 0


def test_dwell_of_one_is_the_closing_sample_only():
    p = SafingPath(_ic(safe_dwell_n=1))
    assert [p.step(a) for a in (110, 0)] == [True, False]


def test_power_up_state():
    p = SafingPath(_ic())
    assert (p.value, p.hold, p.armed) == (0, 0, False)


def test_one_lsb_above_the_floor_is_kept():
    p = SafingPath(_ic())
    p.step(BIAS + 1)
    assert p.value == 1
