"""The sensor front end, restated (firmware_model/frontend.py docstring):

* a = (raw << 8) - round_shift(off_q16, 8); asleep, off_q16 += round_shift((raw << 16) - off_q16,
  SHIFT) (round half up); off_q16 = raw << 16 at the first present sample after power-up;
* clipped: raw <= counts_min or raw >= counts_max (not valid, still integrated);
* saturation fault at SAT_N consecutive rail samples; stuck fault at STUCK_N identical present
  samples while awake with |a| >= QUIET; timeout at MISSING_N consecutive missing samples or at
  the leaky bucket's 16 (+8 per missing sample, -1 per present one, floor 0);
* the first fault latches (name and sample index) until power-up; a faulted channel is never
  valid; a missing sample repeats the last raw value and is not valid.
"""

from __future__ import annotations

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from firmware_model.frontend import FAULT_CODES, FrontEnd

from .contract import intcal

CMIN, CMAX = -2048, 2047
SHIFT, SAT_N, STUCK_N, MISSING_N, QUIET = 2, 4, 5, 2, 1000
MISS_UP, MISS_LIMIT = 8, 16

CAL = dict(
    counts_min=CMIN,
    counts_max=CMAX,
    off_shift=SHIFT,
    sat_n=SAT_N,
    stuck_n=STUCK_N,
    missing_n=MISSING_N,
    quiet_au=QUIET,
)


def fe(**over) -> FrontEnd:
    return FrontEnd(intcal(**{**CAL, **over}), "x")


def test_fault_codes():
    # offset: latched by the frontal engine on X (tests/test_offset_fault.py), in the one table
    assert FAULT_CODES == {"saturation": 1, "stuck": 2, "timeout": 3, "offset": 4}


def test_first_present_sample_sets_the_offset():
    f = fe()
    assert f.measure(100, True, False, 0) == (0, True)
    assert f.off_q16 == 100 << 16 and f.powered
    assert f.measure(101, True, False, 1) == (256, True)  # (101 << 8) - (100 << 8)


def test_a_missing_first_sample_does_not_set_the_offset():
    f = fe(missing_n=3)
    assert f.measure(0, False, False, 0) == (0, False)
    assert not f.powered and f.off_q16 == 0
    f.measure(50, True, False, 1)
    assert f.off_q16 == 50 << 16


def test_offset_tracker_rounds_half_up():
    f = fe()
    f.measure(100, True, False, 0)
    f.measure(101, True, False, 1)
    f.track()  # + round_shift(65536, 2) = (65536 + 2) >> 2 = 16384
    assert f.off_q16 == (100 << 16) + 16384
    g = fe()
    g.measure(0, True, False, 0)
    g.off_q16 = 2  # diff -2: (-2 + 2) >> 2 = 0; diff -3 -> (-1) >> 2 = -1
    g.track()
    assert g.off_q16 == 2
    g.off_q16 = 3
    g.track()
    assert g.off_q16 == 2


def test_corrected_sample_rounds_the_offset_half_up():
    f = fe()
    f.measure(0, True, False, 0)
    f.off_q16 = 128  # round_shift(128, 8) = 1
    assert f.measure(0, True, False, 1)[0] == -1
    f.off_q16 = 127  # round_shift(127, 8) = 0
    assert f.measure(0, True, False, 2)[0] == 0


@pytest.mark.parametrize(
    "raw, clipped", [(CMIN, True), (CMIN + 1, False), (CMAX - 1, False), (CMAX, True)]
)
def test_clipping_at_the_rails(raw, clipped):
    f = fe()
    f.measure(0, True, False, 0)
    a, valid = f.measure(raw, True, False, 1)
    assert f.clipped is clipped and valid is not clipped
    assert a == raw << 8  # integrated all the same


def test_saturation_fault_at_sat_n_consecutive_rail_samples():
    f = fe()
    for k in range(SAT_N - 1):
        f.measure(CMAX, True, False, k)
    f.measure(0, True, False, SAT_N - 1)  # breaks the run
    for k in range(SAT_N - 1):
        f.measure(CMIN, True, False, 10 + k)
    assert f.fault is None and f.rail_run == SAT_N - 1
    f.measure(CMIN, True, False, 20)
    assert (f.fault, f.fault_index) == ("saturation", 20)


def test_timeout_at_missing_n_consecutive_missing_samples():
    f = fe()
    f.measure(10, True, False, 0)
    assert f.measure(999, False, False, 1) == (0, False)  # held at the last raw value
    assert f.fault is None and f.last_raw == 10
    f.measure(999, False, False, 2)
    assert (f.fault, f.fault_index) == ("timeout", 2)


def test_leaky_bucket_one_below_and_at_its_limit():
    f = fe(missing_n=100)
    for k, present in enumerate((True, False, True, False)):  # 0, 8, 7, 15
        f.measure(0, present, False, k)
    assert f.miss_score == MISS_LIMIT - 1 and f.fault is None
    f.measure(0, True, False, 4)  # 14
    f.measure(0, True, False, 5)  # 13
    f.measure(0, False, False, 6)  # 21
    assert (f.fault, f.fault_index) == ("timeout", 6)
    g = fe(missing_n=100)
    g.measure(0, True, False, 0)
    g.measure(0, False, False, 1)
    g.measure(0, False, False, 2)  # 16: at the limit
    assert g.miss_score == MISS_LIMIT and g.fault == "timeout"


def test_leaky_bucket_floors_at_zero():
    f = fe(missing_n=100)
    for k in range(3):
        f.measure(0, True, False, k)
    assert f.miss_score == 0
    f.measure(0, False, False, 3)
    assert f.miss_score == MISS_UP


def _stuck_run(f, raw, n, awake=True, k0=1):
    for k in range(n):
        f.measure(raw, True, awake, k0 + k)


def test_stuck_fault_at_stuck_n_identical_samples_while_awake():
    f = fe()
    f.measure(0, True, False, 0)
    raw = 4  # a = 4 << 8 = 1024 >= QUIET
    f.measure(raw, True, True, 1)  # the first of the run differs from the one before
    _stuck_run(f, raw, STUCK_N - 1, k0=2)
    assert f.fault is None and f.stuck_run == STUCK_N - 1
    f.measure(raw, True, True, 99)
    assert (f.fault, f.fault_index) == ("stuck", 99)


def test_not_stuck_below_the_quiet_level_or_asleep():
    f = fe(quiet_au=1025)  # a = 1024: one LSB below
    f.measure(0, True, False, 0)
    _stuck_run(f, 4, 3 * STUCK_N)
    assert f.fault is None
    g = fe()
    g.measure(0, True, False, 0)
    _stuck_run(g, 4, 3 * STUCK_N, awake=False)
    assert g.fault is None
    h = fe()  # negative a counts by magnitude
    h.measure(0, True, False, 0)
    _stuck_run(h, -4, STUCK_N + 1)
    assert h.fault == "stuck"


def test_first_fault_latches_and_a_faulted_channel_is_never_valid():
    f = fe()
    f.measure(0, True, False, 0)
    f.measure(0, False, False, 1)
    f.measure(0, False, False, 2)
    assert (f.fault, f.fault_index) == ("timeout", 2)
    for k in range(SAT_N):
        f.measure(CMAX, True, False, 3 + k)
    assert (f.fault, f.fault_index) == ("timeout", 2)
    assert f.measure(5, True, False, 10) == (5 << 8, False)


def test_a_missing_sample_clears_the_clip_flag():
    f = fe()
    f.measure(CMAX, True, False, 0)
    assert f.clipped
    f.measure(0, False, False, 1)
    assert not f.clipped


def test_power_up_state():
    f = fe()
    assert (f.channel, f.off_q16, f.last_raw, f.powered, f.fault, f.fault_index) == (
        "x",
        0,
        0,
        False,
        None,
        None,
    )
    assert (f.rail_run, f.stuck_run, f.missing_run, f.miss_score, f.clipped) == (0,) * 4 + (False,)


_STATE = (
    "off_q16",
    "last_raw",
    "powered",
    "rail_run",
    "stuck_run",
    "missing_run",
    "miss_score",
    "fault",
    "fault_index",
    "clipped",
)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            # near the rails, near zero, repeats (the stuck test) and the quiet level's edge
            st.one_of(
                st.integers(0, 3),
                st.integers(0, 3),
                st.sampled_from([CMIN, CMIN + 1, CMAX - 1, CMAX]),
                st.integers(CMIN, CMAX),
            ),
            st.booleans(),  # present
            st.booleans(),  # awake
            st.booleans(),  # track after the sample
            st.integers(0, 15),  # 0: a caller latches a fault after the sample (``latch``)
        ),
        max_size=80,
    )
)
# on the quiet level: the stuck test counts the third sample (the short way must not take it)
@example([(0, True, False, False, 1), (2, True, True, False, 1), (2, True, True, False, 1)])
def test_property_the_short_way_is_the_long_way(samples):
    """``measure`` takes a short way for a steady channel's ordinary sample: the same corrected
    sample, validity and state after every sample as the long way (``_measure``) alone."""
    # a quiet level of 512 AU: codes 2 apart from the offset sit on it exactly
    short, long_ = fe(quiet_au=512), fe(quiet_au=512)
    for k, (raw, present, awake, track, latch) in enumerate(samples):
        got = short.measure(raw, present, awake, k)
        want = long_._measure(raw, present, awake, k)
        assert got == want, k
        assert [getattr(short, a) for a in _STATE] == [getattr(long_, a) for a in _STATE], k
        if track:
            short.track()
            long_.track()
        if latch == 0:
            short.latch("implausible", k)
            long_.latch("implausible", k)
