"""Soft-then-stiff: m = trunc(sum of the last AVG_N samples / AVG_N) every sample; the plateau
level is the minimum of m over the samples aged GAP_N .. GAP_N + PLATEAU_N - 1 (age 0 = the
newest); s = trunc(mean of the last SHORT_N samples). Fires at s >= stiff and plateau >=
plateau level with dv < max_dv (strict). With a healthy satellite (``satellite_ok``, the
engine's) it also asks s - newest >= rise, newest = the m of age GAP_N (the plateau window's
newest entry). It does not decide an event that began on a rough road: the activity at the
wake-up at or above the limit, or dv < (sum of |a| since the wake-up) >> 1."""

from __future__ import annotations

import random

import pytest

from firmware_model.paths import StsPath
from sensing.stiffening import HELD_ACTIVITY, HELD_SWUNG_BACK

from .contract import A_MAX, INT32_MAX, INT32_MIN, PathContract, intcal, snapshot, trunc_div

AVG_N, PLATEAU_N, GAP_N, SHORT_N = 2, 3, 1, 2
PLATEAU, STIFF, MAX_DV, RISE = 500, 2000, 1000, 800
# the rough-road gate: slow mean and activity EMAs (alpha 2**-shift, Q8 AU), the limit at reset
SLOW_SHIFT, ACT_SHIFT, ROUGH_LIMIT_Q8 = 2, 3, 1000 << 8


def _ic(**over):
    return intcal(**{**TestSts.CAL, **over})


def window_mean(history: list[int], n: int) -> int:
    return trunc_div(sum(([0] * n + history)[-n:]), n)


def plateau_rule(history: list[int], avg_n: int, plateau_n: int, gap_n: int) -> int:
    """The rule restated: m after every sample since power-up, zeros before."""
    ms = [0] * (gap_n + plateau_n) + [
        window_mean(history[: i + 1], avg_n) for i in range(len(history))
    ]
    aged = ms[::-1]  # aged[j] = m of age j
    return min(aged[gap_n : gap_n + plateau_n])


class TestSts(PathContract):
    PATH = StsPath
    NAME = "sts"
    CAL = dict(
        sts_on=True,
        sts_avg_n=AVG_N,
        sts_plateau_n=PLATEAU_N,
        sts_gap_n=GAP_N,
        sts_short_n=SHORT_N,
        sts_plateau_au=PLATEAU,
        sts_stiff_au=STIFF,
        sts_max_dv_acc=MAX_DV,
        sts_rise_au=RISE,
        sts_rough_slow_shift=SLOW_SHIFT,
        sts_rough_shift=ACT_SHIFT,
        sts_rough_limit_q8=ROUGH_LIMIT_Q8,
    )
    ENABLE = "sts_on"
    THRESHOLD = STIFF
    WINDOW_N = SHORT_N
    WINDOW_SEQ = (3, -3, 7, 2001, 1999, -5, 0, 1, 1, 8)

    def decide_at(self, p, metric: int, plateau: int = 600, dv: int = MAX_DV - 1) -> bool:
        # m = plateau, plateau, ..., then trunc((plateau + metric) / 2), then metric:
        # aged 1..3: (plateau + metric) // 2, plateau, plateau -> the plateau level is `plateau`
        for a in (plateau, plateau, plateau, plateau, metric, metric + 1):
            p.push(a)
        assert p.plateau_level() == plateau
        return p.step(0, dv, 0)

    def window_metric(self, history):
        return window_mean(history, SHORT_N)

    def test_reset(self):
        """The wake-up leaves the windows alone, takes the rough-road activity that led to it,
        and starts the absolute integral (the event-bound values)."""
        p = self.make()
        self.excite(p)
        p.step(-7, 0, 0)
        before = snapshot(p)
        p.reset()
        after = snapshot(p)
        for k in ("activity_at_wake", "held_at_wake", "abs_sum"):
            before.pop(k)
        assert after.pop("activity_at_wake") == p.activity_q8
        expected = HELD_ACTIVITY if p.activity_q8 >= ROUGH_LIMIT_Q8 else 0
        assert after.pop("held_at_wake") == expected
        assert after.pop("abs_sum") == 0
        assert after == before

    def saturation_cases(self):
        p, q = self.make(), self.make()
        fired_lo = self.decide_at(p, STIFF, dv=INT32_MIN)
        fired_hi = self.decide_at(q, STIFF, dv=INT32_MAX)
        r = self.make()
        for _ in range(GAP_N + PLATEAU_N + AVG_N):
            r.push(A_MAX)
        s = self.make()
        s.reset()
        s.abs_sum = INT32_MAX - 1
        s.step(A_MAX, 0, 0)
        return [
            # a velocity that went the other way is no crash (dv < abs_sum >> 1), and no overflow
            ("not at dv = INT32_MIN", fired_lo, False),
            ("not at dv = INT32_MAX", fired_hi, False),
            ("s at full scale", r.value, A_MAX),
            ("plateau at full scale", r.plateau_level(), A_MAX),
            ("abs_sum saturates", s.abs_sum, INT32_MAX),
        ]


def test_plateau_one_lsb_below_does_not_fire():
    assert TestSts().decide_at(StsPath(_ic()), STIFF, plateau=PLATEAU - 1) is False
    assert TestSts().decide_at(StsPath(_ic()), STIFF, plateau=PLATEAU) is True


def test_dv_at_the_limit_does_not_fire():
    assert TestSts().decide_at(StsPath(_ic()), STIFF, dv=MAX_DV) is False
    assert TestSts().decide_at(StsPath(_ic()), STIFF, dv=MAX_DV - 1) is True


@pytest.mark.parametrize(
    "avg_n, plateau_n, gap_n",
    [(2, 3, 1), (1, 1, 0), (3, 2, 0), (2, 4, 2), (1, 3, 3), (8, 22, 2), (1, 1, 1), (2, 2, 5)],
)
def test_plateau_level_is_the_minimum_over_the_aged_window(avg_n, plateau_n, gap_n):
    rng = random.Random(avg_n * 100 + plateau_n * 10 + gap_n)
    p = StsPath(_ic(sts_avg_n=avg_n, sts_plateau_n=plateau_n, sts_gap_n=gap_n))
    hist: list[int] = []
    for _ in range(3 * (avg_n + plateau_n + gap_n) + 5):  # past power-up, wrapping the rings
        a = rng.randint(-3000, 3000)
        hist.append(a)
        p.push(a)
        assert p.plateau_level() == plateau_rule(hist, avg_n, plateau_n, gap_n), hist


def test_means_truncate_toward_zero():
    p = StsPath(_ic())
    p.push(-3)  # (0 + -3) / 2 = -1.5
    assert p.value == -1
    assert p.hist[p.hist_idx] == -1


def test_switched_off_skips_the_plateau():
    p = StsPath(_ic(sts_on=False))
    assert TestSts().decide_at(p, STIFF + 1000) is False


def test_power_up_state():
    p = StsPath(_ic())
    assert (p.avg_sum, p.short_sum, p.stiff, p.hist_idx) == (0, 0, 0, 0)
    assert p.hist == [0] * (GAP_N + PLATEAU_N) and p.plateau_level() == 0


def _ramp_to(p, newest: int, last: int) -> None:
    """AVG_N = SHORT_N = 2, GAP_N = 1: newest x3 makes m = newest, then ``last``: m aged 1 is
    ``newest`` and s = trunc((newest + last) / 2)."""
    for a in (newest, newest, newest, last):
        p.push(a)


def test_with_a_healthy_satellite_the_rise_is_asked_to_the_lsb():
    """newest = 1300: s = 2099 rises 799 (blocked), s = 2100 rises 800 (fires); without the
    satellite's health the rise is not asked."""
    for last, sat, fires in ((2898, True, False), (2900, True, True), (2898, False, True)):
        p = StsPath(_ic(sts_plateau_n=2))
        _ramp_to(p, 1300, last)
        stiff = (1300 + last) // 2
        assert p.newest() == 1300 and p.plateau_level() == 1300 and p.rise() == stiff - 1300
        p.satellite_ok = sat
        assert p.step(0, 0, 0) is fires, (stiff, sat)


@pytest.mark.parametrize("gap_n", [0, 1, 2, 5])
def test_newest_is_the_mean_aged_gap_n(gap_n):
    rng = random.Random(gap_n)
    p = StsPath(_ic(sts_gap_n=gap_n))
    hist: list[int] = []
    ms: list[int] = []
    for _ in range(40):
        a = rng.randint(-3000, 3000)
        hist.append(a)
        ms.append(window_mean(hist, AVG_N))
        p.push(a)
        aged = ([0] * (gap_n + PLATEAU_N) + ms)[::-1]
        assert p.newest() == aged[gap_n]
        assert p.rise() == window_mean(hist, SHORT_N) - aged[gap_n]


def test_power_up_without_a_satellite():
    assert StsPath(_ic()).satellite_ok is False


def _activity_rule(history: list[int]) -> int:
    """The rough-road activity restated: slow += round_shift(a << 8 - slow, SLOW_SHIFT),
    act += round_shift(|a << 8 - slow| - act, ACT_SHIFT), rounding half up, from 0."""
    slow = act = 0
    for a in history:
        slow += ((a << 8) - slow + (1 << (SLOW_SHIFT - 1))) >> SLOW_SHIFT
        act += (abs((a << 8) - slow) - act + (1 << (ACT_SHIFT - 1))) >> ACT_SHIFT
    return act


@pytest.mark.parametrize("swing", [0, 300, 999, 1500, 3000])
def test_an_event_that_began_on_a_rough_road_is_not_decided(swing):
    """A swing of +/-swing AU for 40 samples, then the wake-up (reset) and the pattern that
    fires: decided only where the activity taken at the wake-up is below the limit."""
    p = StsPath(_ic())
    hist = [swing if i % 2 else -swing for i in range(40)]
    for a in hist:
        p.push(a)
    assert p.activity_q8 == _activity_rule(hist)
    p.reset()
    assert p.activity_at_wake == _activity_rule(hist)
    gated = _activity_rule(hist) >= ROUGH_LIMIT_Q8
    assert gated is (swing >= 1500) and TestSts().decide_at(p, STIFF) is not gated
    if gated:
        assert p.held_at_wake == p.held == HELD_ACTIVITY
    # the activity after the wake-up does not count: the crash's own swing is no rough road
    q = StsPath(_ic())
    q.reset()
    for a in hist:
        q.push(a)
    assert TestSts().decide_at(q, STIFF) is True


def test_power_up_holds_nothing():
    p = StsPath(_ic())
    assert p.held == 0
    p.reset()
    assert p.held_at_wake == 0 and p.held == 0 and p.abs_sum == 0


def test_a_swing_the_other_way_before_the_wake_up_does_not_hold_the_event():
    """A tap or a push from behind just before a crash (X at -3000 AU, then the wake-up): the
    crash is decided (a test that held it made an underride 16 ms late; helper 42)."""
    p = StsPath(_ic())
    for a in [0] * 10 + [-3000] * 4:
        p.push(a)
    p.reset()
    assert p.held_at_wake == 0 and TestSts().decide_at(p, STIFF) is True


@pytest.mark.parametrize("swing", [1, 1000, 1999])  # dv < MAX_DV
def test_a_velocity_that_swung_back_since_the_wake_up_is_not_decided(swing):
    """After the wake-up, a sample of -swing (the engine's dv, the sum of a since the wake-up,
    is the caller's): the pattern that fires is decided from dv >= (swing >> 1) on, to the LSB;
    the absolute integral counts every awake step, decided or not."""
    for dv, fires in ((swing // 2 - 1, False), (swing // 2, True)):
        p = StsPath(_ic())
        p.reset()
        p.step(-swing, -swing, 0)
        assert p.abs_sum == swing
        assert TestSts().decide_at(p, STIFF, dv=dv) is fires, dv
        assert p.held == (0 if fires else HELD_SWUNG_BACK)
