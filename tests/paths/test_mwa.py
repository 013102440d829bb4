"""MWA: the trailing mean of the last N corrected samples (C division, truncation toward zero)
against a threshold interpolated in dv with Q16 slopes (arithmetic shift: floor); fires at
mean >= threshold. Threshold table restated: dv <= bp[0] -> thr[0]; bp[i] <= dv < bp[i+1] ->
thr[i] + ((dv - bp[i]) * slope[i] >> 16); dv >= bp[-1] -> thr[-1]. Where the satellite judges
(``satellite_ok``, the engine's) the threshold is (thr * scale_q8) >> 8."""

from __future__ import annotations

import pytest

from firmware_model.paths import MwaPath

from .contract import A_MAX, INT32_MAX, INT32_MIN, PathContract, intcal, trunc_div

N = 4
BP = (0, 300, 600)
THR = (1000, 700, 650)
SLOPE = (-43691, -10923)  # Q16: about -2/3 and -1/6 AU per dv count, not exact on purpose
SCALE_Q8 = 385  # 1.504: (1000 * 385) >> 8 = 1503 (1503.9 floored)


def threshold_at(dv: int) -> int:
    """The table rule, restated (independently of MwaPath.threshold_at)."""
    if dv <= BP[0]:
        return THR[0]
    if dv >= BP[-1]:
        return THR[-1]
    i = max(j for j in range(len(BP)) if BP[j] <= dv)
    return THR[i] + (((dv - BP[i]) * SLOPE[i]) >> 16)


def _ic():
    return intcal(**TestMwa.CAL)


class TestMwa(PathContract):
    PATH = MwaPath
    NAME = "mwa"
    CAL = dict(
        mwa_on=True,
        mwa_n=N,
        mwa_bp_acc=BP,
        mwa_thr_au=THR,
        mwa_slope_q16=SLOPE,
        mwa_sat_scale_q8=SCALE_Q8,
    )
    ENABLE = "mwa_on"
    THRESHOLD = 1000  # thr[0], at dv = 0
    WINDOW_N = N
    WINDOW_SEQ = (1000, -7, 3, 4001, -5000, 2, 2, 1, -1, -3, 8, 0, 0, 5)

    def decide_at(self, p, metric: int) -> bool:
        # sum = 4 m + 3: the mean is m only if it truncates (rounding would give m + 1)
        for a in (metric, metric, metric, metric + 3):
            p.push(a)
        return p.step(0, 0, 0)

    def window_metric(self, history):
        return trunc_div(sum(([0] * N + history)[-N:]), N)

    def saturation_cases(self):
        hi, lo = self.make(), self.make()
        for _ in range(N):
            hi.push(A_MAX)
            lo.push(-A_MAX)
        fired_hi = hi.step(0, INT32_MAX, 0)
        fired_lo = lo.step(0, INT32_MIN, 0)
        return [
            ("mean of a full window at +2**20", hi.value, A_MAX),
            ("mean of a full window at -2**20", lo.value, -A_MAX),
            ("threshold at dv = INT32_MAX", hi.threshold, THR[-1]),
            ("threshold at dv = INT32_MIN", lo.threshold, THR[0]),
            ("fires at dv = INT32_MAX", fired_hi, True),
            ("not at dv = INT32_MIN", fired_lo, False),
        ]


# hand-computed: 1000 + floor(dv * -43691 / 2**16) on the first segment, 700 + floor((dv - 300)
# * -10923 / 2**16) on the second
@pytest.mark.parametrize(
    "dv, thr",
    [
        (INT32_MIN, 1000),
        (-1, 1000),
        (0, 1000),  # at the first breakpoint: thr[0] (dv <= bp[0])
        (1, 999),  # floor(-0.667) = -1 (truncation would give 1000)
        (100, 933),  # floor(-66.67) = -67
        (299, 800),  # floor(-199.33) = -200
        (300, 700),  # at bp[1]: the second segment starts (dv < bp[i + 1] is strict)
        (450, 674),  # floor(-25.0008) = -26
        (500, 666),  # floor(-33.33) = -34
        (598, 650),  # floor(-49.67) = -50
        (599, 650),
        (600, 650),  # at the last breakpoint: thr[-1]
        (INT32_MAX, 650),
    ],
)
def test_threshold_table_hand_computed(dv, thr):
    assert threshold_at(dv) == thr  # the restated rule agrees with the hand numbers
    assert MwaPath(_ic()).threshold_at(dv) == thr


@pytest.mark.parametrize("dv, thr", [(100, 933), (450, 674), (600, 650)])
def test_fires_at_the_interpolated_threshold_not_one_below(dv, thr):
    for mean, fires in ((thr - 1, False), (thr, True)):
        p = MwaPath(_ic())
        for _ in range(N):
            p.push(mean)
        assert p.step(0, dv, 0) is fires
        assert (p.value, p.threshold) == (mean, thr)


def test_mean_truncates_toward_zero_for_negative_sums():
    p = MwaPath(_ic())
    for a in (-1, -1, -1, -2):  # -5 / 4 = -1.25: C gives -1, a floor would give -2
        p.push(a)
    assert p.mean() == -1
    p.step(0, 0, 0)
    assert p.value == -1


def test_power_up_state_is_zero():
    p = MwaPath(_ic())
    assert (p.sum, p.idx, p.value, p.threshold, p.ring) == (0, 0, 0, 0, [0] * N)
    assert p.step(0, 0, 0) is False  # an empty window is a mean of 0, below 1000


def test_where_the_satellite_judges_the_threshold_is_scaled_and_floored():
    p = MwaPath(_ic())
    p.satellite_ok = True
    for a in (1503, 1503, 1503, 1503):
        p.push(a)
    assert p.step(0, 0, 0) is True and p.threshold == 1503
    q = MwaPath(_ic())
    q.satellite_ok = True
    for a in (1502, 1502, 1502, 1502):
        q.push(a)
    assert q.step(0, 0, 0) is False


@pytest.mark.parametrize("dv", [-5, 0, 1, 150, 299, 300, 301, 599, 600, 10**6])
def test_the_scaled_threshold_is_the_table_rule_times_the_q8_scale(dv):
    p = MwaPath(_ic())
    p.satellite_ok = True
    p.step(0, dv, 0)
    assert p.threshold == (threshold_at(dv) * SCALE_Q8) >> 8
    p.satellite_ok = False
    p.step(0, dv, 0)
    assert p.threshold == threshold_at(dv)


def test_power_up_without_a_satellite():
    assert MwaPath(_ic()).satellite_ok is False
