"""Bus logs with true timing, and ``acu replay LOG`` (issue 13, item 1).

Round trip: a pulse replayed with ``--log`` in BLF, ASC, candump ``.log`` and MF4, then the log
replayed back, gives the same decision and fire time; the log decoded with cantools is the
module's sample stream, in g, at 0.5 ms spacing; sent frames are Tx, the module's are Rx, on
one clock, under the bus's channel name.
"""

from __future__ import annotations

import math

import can
import cantools
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from acu.cli import main
from can_replay.codec import ID_DEPLOY, ID_SAMPLE, ID_TEST_EVENT, dbc_path
from can_replay.errors import ReplayOptionError
from can_replay.logreplay import read_log, replay_log
from can_replay.session import ReplayOptions, replay_pulse
from firmware_model.runner import run_pulse, sample_for_module, stream_of
from sensing.calibration import load_calibration
from sensing.library import library_pulse

FORMATS = (".blf", ".asc", ".log", ".mf4")
LSB_G = 0.05859375  # AccelX factor in acu.dbc, restated
PERIOD_MS = 0.5  # 2 kHz


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


@pytest.fixture(scope="module")
def crash():
    return library_pulse("frontal-30mph")


def _bus(name: str) -> dict:
    return {"interface": "virtual", "channel": name}


@pytest.fixture(scope="module")
def acu_run_ttf(cal, crash):
    """``acu run``'s fire time of the crash (central + upfront: the library pulse has a
    satellite channel, and the replay carries it)."""
    res = run_pulse(crash, cal).result
    return res.ms_from_t0(res.fire_index)


@pytest.fixture(scope="module")
def logs(tmp_path_factory, cal, crash):
    """Each format written once by a paced replay: (path, the replay's result)."""
    out = {}
    d = tmp_path_factory.mktemp("logs")
    for suffix in FORMATS:
        path = d / f"r{suffix}"
        res = replay_pulse(crash, cal, _bus(f"log{suffix[1:]}"), ReplayOptions(log_path=str(path)))
        out[suffix] = (path, res)
    return out


@pytest.mark.parametrize("suffix", FORMATS)
def test_round_trip_same_decision_and_fire_time(logs, cal, suffix, acu_run_ttf):
    path, original = logs[suffix]
    assert original["deployed"] and original["ttf_ms"] == acu_run_ttf
    assert original["upfront"] == "healthy"
    for realtime in (False, True):
        back = replay_log(path, _bus(f"back{suffix[1:]}{realtime}"), cal, realtime=realtime)
        assert back["deployed"] == original["deployed"]
        assert back["ttf_ms"] == original["ttf_ms"]
        assert back["stages"] == original["stages"]
        assert back["paths"] == original["paths"]
        assert back["upfront"] == "healthy"
        assert back["time_reference"] == "time zero (TEST_EVENT frame)"
        assert back["can"]["frames_lost"] == 0
    # the RTTF from the log's samples (the ADC stream, not the float pulse): within a sample
    assert back["rttf_ms"] == pytest.approx(original["rttf_ms"], abs=1.0)


@pytest.mark.parametrize("suffix", FORMATS)
def test_log_decodes_with_cantools_to_the_pulse_in_g_at_0_5_ms(logs, cal, crash, suffix):
    path, res = logs[suffix]
    db = cantools.database.load_file(dbc_path())
    msgs = list(can.LogReader(str(path)))
    samples = [m for m in msgs if m.arbitration_id == ID_SAMPLE]
    decoded = [db.decode_message(ID_SAMPLE, bytes(m.data)) for m in samples]
    counters = [d["SampleCounter"] for d in decoded]
    assert counters == list(range(len(counters)))
    cx, _ = stream_of(sample_for_module(crash, cal))
    assert np.array_equal(np.array([d["AccelX"] for d in decoded]), cx * LSB_G)
    stamps_ms = (np.array([m.timestamp for m in samples]) - samples[0].timestamp) * 1000.0
    # the log records when each frame really went out: never backwards
    assert np.all(np.diff(stamps_ms) >= 0)
    # and on its schedule, not one vertical line: the replay sends on absolute deadlines, so
    # frame i went out i periods after the first, off by no more than the lateness the replay
    # itself measured and reported (no fixed time bound: a host stall makes a replay late and
    # then catch up, and a fixed bound made this a timed test that failed on a loaded host)
    late_max_ms = res["can"]["lateness_us"]["max"] / 1000.0
    off_ms = stamps_ms - np.arange(len(samples)) * PERIOD_MS
    assert np.all(np.abs(off_ms) <= late_max_ms + 2.0), np.abs(off_ms).max()


@pytest.mark.parametrize("suffix", FORMATS)
def test_sent_frames_are_tx_replies_rx_on_one_clock(logs, suffix):
    path, _ = logs[suffix]
    msgs = list(can.LogReader(str(path)))
    sent = [m for m in msgs if m.arbitration_id in (ID_SAMPLE, ID_TEST_EVENT, 0x200)]
    replies = [m for m in msgs if m.arbitration_id in (ID_DEPLOY, 0x300)]
    assert sent and replies
    assert not any(m.is_rx for m in sent)
    assert all(m.is_rx for m in replies)
    db = cantools.database.load_file(dbc_path())
    deploy = next(m for m in replies if m.arbitration_id == ID_DEPLOY)
    k = db.decode_message(ID_DEPLOY, bytes(deploy.data), decode_choices=False)["DecisionSample"]
    frame_k = next(
        m
        for m in sent
        if m.arbitration_id == ID_SAMPLE and int.from_bytes(m.data[2:4], "little") == k
    )
    # the module answered the sample it decided on, after it was sent, on the same clock (the
    # bound is one of clocks, not speed: the decision latency is measured in bench/)
    assert 0.0 <= deploy.timestamp - frame_k.timestamp < 1.0


def test_candump_log_names_the_bus_channel(logs):
    path, _ = logs[".log"]
    channels = {line.split()[1] for line in path.read_text().splitlines() if line}
    assert channels == {"loglog"}  # the virtual bus's channel, not a made-up vcan0


def test_log_without_time_zero_frame_is_timed_from_its_first_sample(tmp_path, logs, cal):
    path, original = logs[".blf"]
    stripped = tmp_path / "no_t0.blf"
    with can.Logger(str(stripped)) as w:
        for m in can.LogReader(str(path)):
            if m.arbitration_id != ID_TEST_EVENT:
                w(m)
    back = replay_log(stripped, _bus("strip"), cal, realtime=False)
    assert back["time_reference"] == "first sample frame"
    pre_ms = 20.0  # frontal-30mph's pre-trigger, before time zero
    assert back["ttf_ms"] == pytest.approx(original["ttf_ms"] + pre_ms)


def test_cli_replays_a_log_and_prints_its_timing(logs, capsys, acu_run_ttf):
    path, _ = logs[".asc"]
    assert main(["replay", str(path), "-c", "cli-asc"]) == 0
    out = capsys.readouterr().out
    assert f"DEPLOY; first stage {acu_run_ttf:.1f} ms" in out
    assert "time zero (TEST_EVENT frame)" in out and "sensing: central + upfront" in out
    assert main(["replay", str(path), "-c", "cli-asc2", "--ignore-timestamps", "--json"]) == 0
    import json

    res = json.loads(capsys.readouterr().out)
    assert res["can"]["mode"] == "fast" and res["ttf_ms"] == acu_run_ttf
    assert set(res["can"]["lateness_us"]) >= {"p50", "p99", "max"}


def test_bad_logs_are_one_line_errors(tmp_path, capsys):
    nan_log = tmp_path / "nan.csv"
    with can.Logger(str(nan_log)) as w:
        for t in (0.0, math.nan):
            w(
                can.Message(
                    timestamp=t, arbitration_id=ID_SAMPLE, data=bytes(8), is_extended_id=False
                )
            )
    with pytest.raises(ReplayOptionError, match="not finite"):
        read_log(nan_log)
    long_log = tmp_path / "long.asc"
    with can.Logger(str(long_log)) as w:
        for t in (0.0, 3600.0):
            w(
                can.Message(
                    timestamp=t, arbitration_id=ID_SAMPLE, data=bytes(8), is_extended_id=False
                )
            )
    assert main(["replay", str(long_log), "-c", "long"]) == 2
    assert "--ignore-timestamps" in capsys.readouterr().err
    only_replies = tmp_path / "replies.asc"
    with can.Logger(str(only_replies)) as w:
        w(can.Message(timestamp=1.0, arbitration_id=ID_DEPLOY, data=bytes(8), is_extended_id=False))
    assert main(["replay", str(only_replies), "-c", "replies"]) == 2
    assert "no frame to replay" in capsys.readouterr().err


@settings(
    max_examples=6,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(lead_in_ms=st.sampled_from([0.0, 0.5, 7.5, 40.0, 123.5]), fd=st.booleans())
def test_property_fire_time_survives_the_log_whatever_the_lead_in(
    tmp_path, cal, crash, lead_in_ms, fd
):
    """Fast replays (timestamps compressed, so only the counters carry time) with any lead-in,
    classic or FD: the log gives back the replay's own fire time."""
    path = tmp_path / f"p{lead_in_ms}{fd}.blf"
    bus = {
        "interface": "virtual",
        "channel": f"prop{lead_in_ms}{fd}",
        **({"fd": True} if fd else {}),
    }
    opts = ReplayOptions(realtime=False, lead_in_ms=lead_in_ms, log_path=str(path), fd=fd)
    original = replay_pulse(crash, cal, bus, opts)
    back = replay_log(path, bus, cal, realtime=False)
    assert (back["deployed"], back["ttf_ms"]) == (original["deployed"], original["ttf_ms"])


def test_belted_log_round_trips_with_the_belt_the_log_carries(tmp_path, cal, crash, capsys):
    """The log's VEHICLE_STATE frames say BeltDriver=1: replayed back the module is belted
    (pretensioner, belted thresholds), as the replay that wrote it."""
    path = tmp_path / "belted.blf"
    original = replay_pulse(
        crash, cal, _bus("belt1"), ReplayOptions(realtime=False, log_path=str(path)), belted=True
    )
    assert original["stages"]["pretensioner"] is not None
    back = replay_log(path, _bus("belt2"), cal, realtime=False)
    assert (back["belt"], back["belt_source"]) == (
        "belted",
        "the module's reading of the log's VEHICLE_STATE (taken before its first sample)",
    )
    assert back["stages"] == original["stages"] and back["ttf_ms"] == original["ttf_ms"]


def test_log_replay_records_the_edr_and_logs_again(tmp_path, logs, capsys):
    path, original = logs[".blf"]
    img, again = tmp_path / "e.img", tmp_path / "again.asc"
    argv = [
        "replay",
        str(path),
        "--fast",
        "-c",
        "again",
        "--edr-out",
        str(img),
        "--log",
        str(again),
    ]
    assert main(argv) == 0
    assert img.stat().st_size > 0
    back = replay_log(again, _bus("again2"), load_calibration(), realtime=False)
    assert back["ttf_ms"] == original["ttf_ms"]


@pytest.mark.parametrize("flag", [["--loops", "2"], ["--lead-in-ms", "5"], ["--inject", "drop=1"]])
def test_pulse_only_options_on_a_log_are_errors(logs, capsys, flag):
    path, _ = logs[".blf"]
    assert main(["replay", str(path), "--fast", "-c", "po", *flag]) == 2
    err = capsys.readouterr().err
    assert flag[0] in err and "not a bus log" in err and err.count("\n") == 1


def test_log_replay_to_a_remote_node_that_is_not_there_is_an_error(logs, capsys):
    path, _ = logs[".blf"]
    assert main(["replay", str(path), "--fast", "--no-node", "-c", "nobody"]) == 2
    assert "no module takes the frames" in capsys.readouterr().err


def test_direction_comes_from_what_the_replay_sent_not_the_bus_flag(tmp_path):
    """python-can's SocketCAN flags every frame made on this host as Tx: the logger sets the
    direction from the schedule instead (a module's reply is Rx even when flagged Tx)."""
    from can_replay.replayer import Scheduled
    from can_replay.session import DirectedLogger

    sent = can.Message(arbitration_id=ID_SAMPLE, data=bytes(8), is_extended_id=False)
    got = []

    class Keep(can.Listener):
        def on_message_received(self, msg):
            got.append(msg)

    d = DirectedLogger(Keep(), [Scheduled(0.0, sent)])
    echo = can.Message(arbitration_id=ID_SAMPLE, data=bytes(8), is_extended_id=False, is_rx=True)
    reply = can.Message(arbitration_id=ID_DEPLOY, data=bytes(8), is_extended_id=False, is_rx=False)
    d(echo)
    d(reply)
    assert [m.is_rx for m in got] == [False, True]


@pytest.mark.parametrize("t0_sample", [100, 32_000, 36_000, 70_000])
def test_time_zero_far_into_a_log_is_unwrapped_against_the_sample_before_it(tmp_path, t0_sample):
    """The 16-bit sample counter wraps every 32.768 s at 2 kHz; a 20 s pre-crash buffer puts
    time zero more than half a wrap after the first sample. Unwrapped against the first sample
    it came out 32.768 s early (fire times off by that much, said to be from the log's time
    zero); against the sample frame just before it, it is where the replay put it."""
    from can_replay.codec import EVENT_TIME_ZERO, encode_message, encode_sample
    from can_replay.logreplay import time_zero_index

    path = tmp_path / "long.blf"
    first = 5  # the log starts at sample counter 5
    with can.Logger(str(path)) as w:
        for k in range(first, t0_sample + 200):
            ts = k / 2000.0
            if k == t0_sample:
                data = encode_message(
                    ID_TEST_EVENT,
                    0,
                    EventCode=EVENT_TIME_ZERO,
                    SampleCounter=k & 0xFFFF,
                    SampleRate=2000,
                )
                w(
                    can.Message(
                        timestamp=ts, arbitration_id=ID_TEST_EVENT, data=data, is_extended_id=False
                    )
                )
            frame = encode_sample(k, k, 0, 0)
            w(can.Message(timestamp=ts, arbitration_id=ID_SAMPLE, data=frame, is_extended_id=False))
    content = read_log(path)
    assert content.first_counter == first
    assert time_zero_index(content) == (t0_sample, "time zero (TEST_EVENT frame)")
