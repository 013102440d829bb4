"""The paced replay's timing bookkeeping (issue 13, items 6 and 7): an exact, unclipped latency
histogram, host stalls found and reported with their length, a warning when the replay misses
its own target. Limits restated: stall > 1 ms, targets p99 100 us and max 1 ms, histogram 1 us
bins up to 20 ms with exact values above."""

from __future__ import annotations

import logging
import time

import can
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from can_replay.replayer import Replayer, ReplayStats, Scheduled
from can_replay.session import warn_timing
from can_replay.stats import HIST_US, LatencyHistogram

STALL_US = 1000.0
HIST_RANGE_US = 20_000


def test_limits_restated():
    assert HIST_US == HIST_RANGE_US


def _nearest_rank(values, q):
    a = np.sort(np.asarray(values, dtype=float))
    return a[max(1, int(np.ceil(q / 100.0 * a.size))) - 1]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.floats(min_value=0, max_value=19_999.0),
            st.floats(min_value=20_000.0, max_value=5e6),  # beyond the histogram
        ),
        min_size=1,
        max_size=300,
    ),
    st.sampled_from([50, 90, 99, 99.9, 100]),
)
def test_property_percentiles_are_exact_and_never_clipped(values, q):
    h = LatencyHistogram()
    for v in values:
        h.add(v)
    ref = _nearest_rank(values, q)
    got = h.percentile(q)
    if ref < HIST_RANGE_US:
        assert got == float(int(ref))  # 1-us bins below 20 ms
    else:
        assert got == round(ref, 1)  # the measured value, not the histogram's edge
    s = h.summary()
    assert s["max"] == round(max(values), 1)
    assert s["over_hist"] == sum(v >= HIST_RANGE_US for v in values)


def test_a_91_ms_stall_is_a_91_ms_p99_not_20000():
    h = LatencyHistogram()
    for _ in range(50):
        h.add(10.0)
    h.add(91_000.0)
    assert h.percentile(99) == 91_000.0 and h.summary()["max"] == 91_000.0


class _StallingBus(can.BusABC):
    """A bus whose send blocks once, for ``stall_s``, at frame ``at``: a host stall on demand."""

    def __init__(self, at: int, stall_s: float) -> None:
        super().__init__(channel="stall")
        self.at, self.stall_s, self.n = at, stall_s, 0

    def send(self, msg, timeout=None) -> None:
        if self.n == self.at:
            time.sleep(self.stall_s)
        self.n += 1

    def _recv_internal(self, timeout):
        return None, False


def _schedule(n: int, period_s: float = 0.0005) -> list[Scheduled]:
    return [
        Scheduled(
            i * period_s, can.Message(arbitration_id=0x80, data=bytes(8), is_extended_id=False)
        )
        for i in range(n)
    ]


def test_a_stall_is_reported_with_its_length_and_the_schedule_catches_up(caplog):
    bus = _StallingBus(at=100, stall_s=0.008)
    try:
        st_ = Replayer(bus).play(_schedule(400))
    finally:
        bus.shutdown()
    assert st_.frames_sent == 400
    # frame 100's send blocks, so frame 101 is the first late one (this shared host may add
    # stalls of its own elsewhere: the one we made must be among them)
    ours = [s for s in st_.stalls if s.first_frame == 101]
    assert ours and ours[0].length_us >= 7000 and ours[0].frames >= 10
    # absolute deadlines: the frames that fell due go out at once and the schedule resumes on
    # time, so our stall ends within a few dozen frames (relative sleeps would leave all 299
    # later frames 8 ms late). Counted in frames, not wall time: a timed bound on this shared
    # host failed when the host stalled on its own.
    assert ours[0].frames < 150
    summary = st_.stalls_summary()
    assert summary["count"] == st_.stall_count and summary["over_us"] == STALL_US
    with caplog.at_level(logging.WARNING, logger="can_replay"):
        warn_timing(st_)
    assert "missed its timing target" in caplog.text and "host stall" in caplog.text


def test_no_warning_when_on_time(caplog):
    st_ = ReplayStats()
    for _ in range(100):
        st_.lateness.add(5.0)
    with caplog.at_level(logging.WARNING, logger="can_replay"):
        warn_timing(st_)
    assert caplog.text == ""
