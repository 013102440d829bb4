"""Bus logs edited by hand or by accident, replayed with ``acu replay LOG``: each ends in a clear
error or the right result (helper 29 found each of these giving plausible wrong times).

Limits restated: the module samples at the calibration's 2000 Hz; a TEST_EVENT frame's
SampleRate of 0 means "not stated"; the module takes its coding and belt from VEHICLE_STATE
before its first sample."""

from __future__ import annotations

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acu.cli import main
from can_replay import codec
from can_replay.codec import EVENT_TIME_ZERO, ID_SAMPLE, ID_TEST_EVENT, ID_VEHICLE
from can_replay.errors import ReplayOptionError
from can_replay.logreplay import replay_log
from can_replay.session import ReplayOptions, replay_pulse
from sensing.calibration import load_calibration
from sensing.library import library_pulse

FS_HZ = 2000


@pytest.fixture(scope="module")
def base(tmp_path_factory, cal):
    """frontal-30mph replayed once into a log: (its frames, the replay's result)."""
    path = tmp_path_factory.mktemp("base") / "base.asc"
    out = replay_pulse(
        library_pulse("frontal-30mph"),
        cal,
        {"interface": "virtual", "channel": "hostile-base"},
        ReplayOptions(realtime=False, log_path=str(path)),
    )
    with can.LogReader(str(path)) as r:
        msgs = list(r)
    return msgs, out


def _write(path, msgs) -> str:
    with can.Logger(str(path)) as w:
        for m in msgs:
            w(m)
    return str(path)


def _marker(counter: int, rate: int = FS_HZ, ts: float = 0.0) -> can.Message:
    data = codec.encode_message(
        ID_TEST_EVENT, 0, EventCode=EVENT_TIME_ZERO, SampleCounter=counter, SampleRate=rate
    )
    return can.Message(timestamp=ts, arbitration_id=ID_TEST_EVENT, data=data, is_extended_id=False)


def _is(m: can.Message, aid: int) -> bool:
    return not m.is_extended_id and m.arbitration_id == aid


def _replay(path: str) -> dict:
    return replay_log(
        path, {"interface": "virtual", "channel": "hostile"}, load_calibration(), realtime=False
    )


def _counter(m: can.Message) -> int:
    (f,) = codec.decode_sample_frame(ID_SAMPLE, bytes(m.data))
    return f.counter


def _t0_counter(msgs) -> int:
    (m,) = [m for m in msgs if _is(m, ID_TEST_EVENT)]
    return int(codec.decode_message(ID_TEST_EVENT, bytes(m.data))["SampleCounter"])


@pytest.fixture(scope="module")
def unedited(base, tmp_path_factory):
    """The log replayed as it is: the pulse replay's fire time (its RTTF is the log's samples',
    at the module's rate)."""
    msgs, out = base
    back = _replay(_write(tmp_path_factory.mktemp("same") / "same.asc", msgs))
    assert back["ttf_ms"] == out["ttf_ms"] and back["rttf_ms"] is not None
    return back


@settings(max_examples=12, deadline=None)
@given(rate=st.integers(1, 65535).filter(lambda r: r != FS_HZ))
def test_property_a_marker_rate_other_than_the_module_s_is_refused(base, tmp_path_factory, rate):
    """The RTTF was computed at the marker's rate and the fire time at the module's: a 1000 Hz
    marker gave RTTF 33.1 ms for 22.8, the margin mixing two time bases."""
    msgs, _ = base
    t0 = _t0_counter(msgs)
    edited = [_marker(t0, rate, m.timestamp) if _is(m, ID_TEST_EVENT) else m for m in msgs]
    path = _write(tmp_path_factory.mktemp("rate") / "r.asc", edited)
    with pytest.raises(ReplayOptionError, match=f"the samples are at {rate} Hz; the module"):
        _replay(path)


def test_a_marker_without_a_rate_is_the_module_s(base, unedited, tmp_path):
    msgs, _ = base
    t0 = _t0_counter(msgs)
    edited = [_marker(t0, 0, m.timestamp) if _is(m, ID_TEST_EVENT) else m for m in msgs]
    back = _replay(_write(tmp_path / "r0.asc", edited))
    assert (back["ttf_ms"], back["rttf_ms"]) == (unedited["ttf_ms"], unedited["rttf_ms"])


@pytest.mark.parametrize("where", ["before", "after"])
def test_markers_that_disagree_are_refused_and_a_repeated_one_is_not(base, tmp_path, where):
    """A spurious marker at counter 0 before the real one moved every time by 20 ms unsaid."""
    msgs, out = base
    t0 = _t0_counter(msgs)
    k = next(i for i, m in enumerate(msgs) if _is(m, ID_TEST_EVENT))
    at = 0 if where == "before" else k + 1
    other = 0 if where == "before" else t0 + 40
    edited = [*msgs[:at], _marker(other, ts=msgs[at].timestamp), *msgs[at:]]
    with pytest.raises(ReplayOptionError, match=r"time-zero frames disagree \(sample counters"):
        _replay(_write(tmp_path / "two.asc", edited))
    again = [*msgs[: k + 1], _marker(t0, ts=msgs[k].timestamp), *msgs[k + 1 :]]
    back = _replay(_write(tmp_path / "again.asc", again))
    assert back["ttf_ms"] == out["ttf_ms"]


@pytest.mark.parametrize("counter", [5000, 640, 65535])
def test_a_marker_outside_the_log_s_samples_is_refused(base, tmp_path, counter):
    """Counter 5000 of a 640-sample log printed 'first stage -2470.0 ms', exit 0."""
    msgs, _ = base
    edited = [_marker(counter, ts=m.timestamp) if _is(m, ID_TEST_EVENT) else m for m in msgs]
    with pytest.raises(ReplayOptionError, match="is outside the log's samples"):
        _replay(_write(tmp_path / "out.asc", edited))


def test_two_streams_interleaved_give_no_rttf_of_neither(base, tmp_path, cal):
    """frontal-30mph and a pothole in one log: the RTTF was 40.8 ms, neither stream's.

    Each pothole sample frame follows the frontal stream's frame of the same counter. (Merged by
    the logs' timestamps, which a replay as fast as the node takes frames stamps by the wall
    clock, the test was flaky, 1 run in 3 to 6: where the pothole's frames fell behind by more
    than the frontal crash's 20 samples to its fire, the node had fired on a whole, consistent
    crash before the first conflicting payload came.)"""
    msgs, _ = base
    path = tmp_path / "pothole.asc"
    replay_pulse(
        library_pulse("pothole"),
        cal,
        {"interface": "virtual", "channel": "hostile-pothole"},
        ReplayOptions(realtime=False, log_path=str(path)),
    )
    with can.LogReader(str(path)) as r:
        other = {_counter(m): m for m in r if _is(m, ID_SAMPLE)}
    merged = []
    for m in msgs:
        merged.append(m)
        if _is(m, ID_SAMPLE) and _counter(m) in other:
            twin = other.pop(_counter(m))
            twin.timestamp = m.timestamp
            merged.append(twin)
    merged += other.values()
    back = _replay(_write(tmp_path / "merged.asc", merged))
    assert back["rttf_ms"] is None and not back["deployed"]
    assert back["rttf_note"].startswith("no RTTF: the log's sample frames give two X values for")


def test_a_vehicle_state_after_the_first_sample_codes_nothing(base, tmp_path, capsys):
    """The module takes its belt and coding before its first sample: a log whose first
    VEHICLE_STATE comes later runs unbelted and central-only, and says so (it said 'belted,
    the log's VEHICLE_STATE frames' while the module had refused the frame)."""
    msgs, _ = base
    first = next(i for i, m in enumerate(msgs) if _is(m, ID_SAMPLE))
    buckled = codec.encode_message(ID_VEHICLE, 3, VehicleSpeed=48.0, BeltDriver=1, UpfrontFitted=1)
    late = [m for m in msgs if not _is(m, ID_VEHICLE)]
    late.insert(
        first + 200,
        can.Message(
            timestamp=late[first + 200].timestamp,
            arbitration_id=ID_VEHICLE,
            data=buckled,
            is_extended_id=False,
        ),
    )
    back = _replay(_write(tmp_path / "late.asc", late))
    assert back["belt"] == "unbelted" and back["upfront"] == "not fitted"
    assert back["belt_source"].startswith("the module's reading of the log's VEHICLE_STATE")
    assert back["upfront_source"].startswith("not coded")


def test_a_log_cut_mid_crash_says_why_it_has_no_rttf_and_records_no_edr(base, tmp_path, capsys):
    msgs, _ = base
    t0 = _t0_counter(msgs)
    keep = []
    for m in msgs:
        if _is(m, ID_SAMPLE) and codec.decode_sample(bytes(m.data)).counter > t0 + 40:
            break  # 20 ms after time zero
        keep.append(m)
    path = _write(tmp_path / "cut.asc", keep)
    back = _replay(path)
    assert back["rttf_ms"] is None and back["rttf_note"].startswith(
        "no RTTF: the record ends 20.0 ms"
    )
    img = tmp_path / "e.img"
    assert main(["replay", path, "--fast", "-c", "hostile-cut", "--edr-out", str(img)]) == 2
    assert "not recorded" in capsys.readouterr().err and not img.exists()
