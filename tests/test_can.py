"""CAN layer: DBC, codec against cantools, E2E against cantools.autosar, replay into the node."""

import json

import can
import cantools
import numpy as np
import pytest
from cantools.autosar import compute_profile2_crc, compute_profile5_crc
from hypothesis import given
from hypothesis import strategies as st

from acu.cli import main
from can_replay import codec
from can_replay.e2e import crc8_profile2, crc16_profile5
from can_replay.errors import FrameError, InjectSpecError
from can_replay.inject import parse_inject
from can_replay.node import FirmwareNode
from can_replay.offline import CollectBus, feed, stream
from can_replay.session import ReplayOptions, replay_pulse
from firmware_model.runner import run_pulse
from sensing import library_pulse
from sensing.calibration import load_calibration
from sensing.library import LIBRARY

LSB = 240 / 4096


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


def vbus(name):
    return {"interface": "virtual", "channel": f"test-{name}"}


# ---- DBC and codec ---------------------------------------------------------------------------


def test_dbc_loads_in_cantools_with_every_message():
    db = cantools.database.load_file(codec.dbc_path())
    names = {m.name for m in db.messages}
    assert {
        "ACC_SAMPLE",
        "ACC_SAMPLES_FD",
        "ACU_DEPLOY",
        "ACU_STATUS",
        "VEHICLE_STATE",
        "DIAG_REQUEST",
        "DIAG_RESPONSE",
    } <= names
    assert db.get_message_by_name("ACC_SAMPLES_FD").is_fd
    assert (
        db.get_message_by_name("ACU_DEPLOY").frame_id
        < db.get_message_by_name("ACC_SAMPLE").frame_id
    )  # priority


@given(
    st.integers(0, 0xFFFF), st.integers(0, 15), st.integers(-2048, 2047), st.integers(-2048, 2047)
)
def test_sample_codec_matches_cantools(counter, alive, x, y):
    data = codec.encode_sample(counter, alive, x, y)
    msg = cantools.database.load_file(codec.dbc_path()).get_message_by_name("ACC_SAMPLE")
    d = msg.decode(data, scaling=True)
    assert d["SampleCounter"] == counter and d["AliveCounter"] == alive
    assert d["AccelX"] == pytest.approx(x * LSB) and d["AccelY"] == pytest.approx(y * LSB)
    assert data[0] == compute_profile2_crc(data, codec.SAMPLE_IDS[alive])
    assert codec.decode_sample(data) == codec.SampleFrame(counter, alive, x, y)


@given(st.binary(min_size=2, max_size=64), st.integers(0, 255))
def test_profile2_crc_equals_cantools(payload, data_id):
    assert crc8_profile2(payload, data_id) == compute_profile2_crc(payload, data_id)


@given(st.binary(min_size=4, max_size=64), st.integers(0, 0xFFFF))
def test_profile5_crc_equals_cantools(payload, data_id):
    assert crc16_profile5(payload, data_id) == compute_profile5_crc(payload, data_id)


def test_fd_frame_round_trip_and_cantools_decode():
    xs, ys = list(range(-7, 7)), list(range(100, 114))
    data = codec.encode_samples_fd(65530, 200, xs, ys)
    frames = codec.decode_samples_fd(data)
    assert [f.counter for f in frames] == [(65530 + i) & 0xFFFF for i in range(14)]
    assert [f.x for f in frames] == xs
    d = (
        cantools.database.load_file(codec.dbc_path())
        .get_message_by_name("ACC_SAMPLES_FD")
        .decode(data)
    )
    assert d["AccelY13"] == pytest.approx(113 * LSB)
    assert compute_profile5_crc(data, codec.FD_DATA_ID) == data[0] | data[1] << 8


def test_bad_frames_are_errors():
    good = bytearray(codec.encode_sample(1, 1, 2, 3))
    with pytest.raises(FrameError, match="dlc"):
        codec.decode_sample(bytes(good[:7]))
    good[4] ^= 1
    with pytest.raises(FrameError, match="crc"):
        codec.decode_sample(bytes(good))
    with pytest.raises(FrameError, match="dlc"):
        codec.decode_samples_fd(b"\0" * 8)


def test_low_rate_frames_through_cantools():
    data = codec.encode_message(
        codec.ID_VEHICLE,
        3,
        VehicleSpeed=56.25,
        Accelerator=12.5,
        ServiceBrake=1,
        BeltDriver=1,
        IgnitionCycle=4242,
    )
    d = codec.decode_message(codec.ID_VEHICLE, data)
    assert d["VehicleSpeed"] == pytest.approx(56.25) and d["IgnitionCycle"] == 4242
    bad = bytearray(data)
    bad[3] ^= 0x10
    with pytest.raises(FrameError):
        codec.decode_message(codec.ID_VEHICLE, bytes(bad))


def _with_crc(frame_id: int, payload: bytes) -> bytes:
    """``payload`` with its E2E profile-2 CRC (byte 0) for the alive counter it carries."""
    from can_replay.e2e import data_id_list

    buf = bytearray(payload)
    ids = data_id_list(codec._data_id_base(frame_id))
    buf[0] = crc8_profile2(buf, ids[buf[1] & 0xF])
    return bytes(buf)


ACCELERATOR_MAX_PCT = 100.0  # Part 563: accelerator pedal, % full (the field holds 127.5)
ROLL_DIRECTIONS = 3  # ACU_DEPLOY_LAT.RollDirection 0 none, 1 left, 2 right (the field holds 4)


@given(st.binary(min_size=8, max_size=8))
def test_property_a_low_rate_frame_decodes_inside_its_declared_ranges_or_is_refused(payload):
    """Any VEHICLE_STATE payload with a valid CRC: every signal inside the DBC's declared range,
    or a range error naming the signal (an accelerator at 127.5 % was decoded and recorded)."""
    data = _with_crc(codec.ID_VEHICLE, payload)
    raw_pedal = data[4]
    try:
        d = codec.decode_message(codec.ID_VEHICLE, data)
    except FrameError as e:
        assert e.kind == "range" and "Accelerator" in str(e)
        assert raw_pedal * 0.5 > ACCELERATOR_MAX_PCT
        return
    assert 0.0 <= d["Accelerator"] <= ACCELERATOR_MAX_PCT and raw_pedal * 0.5 == d["Accelerator"]
    msg = codec.database().get_message_by_frame_id(codec.ID_VEHICLE)
    for s in msg.signals:
        assert s.minimum <= d[s.name] <= s.maximum, s.name


def test_a_roll_direction_the_signal_cannot_have_is_refused():
    good = codec.encode_message(codec.ID_DEPLOY_LAT, 2, RollDirection=2)
    assert codec.decode_message(codec.ID_DEPLOY_LAT, good)["RollDirection"] == 2
    msg = codec.database().get_message_by_frame_id(codec.ID_DEPLOY_LAT)
    sig = msg.get_signal_by_name("RollDirection")
    assert sig.maximum == ROLL_DIRECTIONS - 1
    raw = bytearray(good)
    raw[sig.start // 8] |= 3 << (sig.start % 8)  # the field's fourth value
    with pytest.raises(FrameError, match="RollDirection 3 is outside its range 0 .. 2"):
        codec.decode_message(codec.ID_DEPLOY_LAT, _with_crc(codec.ID_DEPLOY_LAT, bytes(raw)))


def test_the_node_never_takes_an_out_of_range_vehicle_state(cal, tmp_path):
    """The EDR records what the node took: a frame whose accelerator is beyond 100 % is counted
    as a range error and the vehicle state stays the last good one."""
    from firmware_model.edr import EdrStore, Recorder

    rec = Recorder(EdrStore(tmp_path / "edr.img", fsync=False), cal)
    node = FirmwareNode(CollectBus(), cal, recorder=rec)
    ok = codec.encode_message(codec.ID_VEHICLE, 1, VehicleSpeed=50.0, Accelerator=40.0)
    feed(node, [can.Message(arbitration_id=codec.ID_VEHICLE, data=ok, is_extended_id=False)])
    assert rec.vehicle["Accelerator"] == 40.0 and node.counts["range_errors"] == 0
    bad = bytearray(codec.encode_message(codec.ID_VEHICLE, 2, VehicleSpeed=60.0))
    bad[4] = 255  # 127.5 %
    feed(
        node,
        [
            can.Message(
                arbitration_id=codec.ID_VEHICLE,
                data=_with_crc(codec.ID_VEHICLE, bytes(bad)),
                is_extended_id=False,
            )
        ],
    )
    assert node.counts["range_errors"] == 1
    assert rec.vehicle["Accelerator"] == 40.0 and rec.vehicle["VehicleSpeed"] == 50.0
    assert node.vehicle["Accelerator"] == 40.0


def test_bus_load_of_the_classic_layout():
    lo, hi = codec.bus_load_percent(2000, 8, 500_000)
    assert lo == pytest.approx(44.4) and hi == pytest.approx(54.0)


def test_inject_spec_parser():
    s = parse_inject("drop=3,dup=2,crc=1,counter_freeze=5,stuck=10,delay=4:2.5,at=3")
    assert (
        s.drop,
        s.dup,
        s.crc,
        s.counter_freeze_ms,
        s.stuck_ms,
        s.delay_n,
        s.delay_ms,
        s.at_ms,
    ) == (3, 2, 1, 5, 10, 4, 2.5, 3)
    for bad in ("drop", "drop=-1", "delay=3", "explode=1", "crc=x"):
        with pytest.raises(InjectSpecError):
            parse_inject(bad)


# ---- replay into the node --------------------------------------------------------------------


def test_every_must_fire_case_over_virtual_has_the_ttf_of_acu_run(cal):
    for name, e in LIBRARY.items():
        if e.expected != "must-fire":
            continue
        p = e.pulse()
        out = replay_pulse(p, cal, vbus(name), ReplayOptions(realtime=False))
        ref = run_pulse(p, cal).result
        assert out["deployed"] and out["ttf_ms"] == ref.ttf_ms, name
        assert out["stages"] == run_pulse(p, cal).to_json("fast")["stages"], name
        assert out["can"]["frames_lost"] == 0 and out["can"]["crc_errors"] == 0, name


@pytest.mark.parametrize("name", ["frontal-30mph", "door-slam"])
def test_realtime_replay_with_lead_in_and_speed(cal, name):
    p = library_pulse(name)
    out = replay_pulse(
        p, cal, vbus("rt" + name), ReplayOptions(realtime=True, lead_in_ms=50, speed=2.0)
    )
    ref = run_pulse(p, cal).result
    assert out["deployed"] == ref.deployed and out["ttf_ms"] == ref.ttf_ms
    assert out["can"]["frames_received"] == 100 + ref.n_samples  # sample frames
    assert (
        out["can"]["frames_sent"] > out["can"]["frames_received"]
    )  # plus the 10 Hz vehicle frames
    assert out["can"]["lateness_us"]["p50"] is not None


@pytest.mark.parametrize(
    "spec", ["crc=20", "drop=10", "counter_freeze=10", "delay=4:5", "drop=1,every=2"]
)
def test_corrupting_faults_are_flagged_and_never_fired_on(cal, spec):
    out = replay_pulse(
        library_pulse("frontal-35mph"),
        cal,
        vbus(spec),
        ReplayOptions(realtime=False, inject=parse_inject(spec)),
    )
    assert not out["deployed"], spec
    assert any(f["channel"] == "x" for f in out["faults"]), spec
    node = out["can"]["node"]
    assert node["crc_errors"] + node["frames_lost"] + node["counter_errors"] > 0


def test_duplicates_leave_the_decision_unchanged(cal):
    p = library_pulse("frontal-35mph")
    out = replay_pulse(
        p, cal, vbus("dup"), ReplayOptions(realtime=False, inject=parse_inject("dup=8"))
    )
    assert out["ttf_ms"] == run_pulse(p, cal).result.ttf_ms
    assert out["can"]["node"]["repeated"] == 8 and out["faults"] == []


def test_fault_after_the_decision_does_not_undo_it(cal):
    p = library_pulse("frontal-35mph")
    out = replay_pulse(
        p, cal, vbus("late"), ReplayOptions(realtime=False, inject=parse_inject("crc=50,at=60"))
    )
    assert out["deployed"] and out["ttf_ms"] == run_pulse(p, cal).result.ttf_ms


def test_can_fd_layout_gives_the_same_decision(cal):
    p = library_pulse("frontal-30mph")
    out = replay_pulse(p, cal, dict(vbus("fd"), fd=True), ReplayOptions(realtime=False, fd=True))
    assert out["ttf_ms"] == run_pulse(p, cal).result.ttf_ms and out["can"]["frames_lost"] == 0


def test_blf_and_asc_logs_written_and_replayed(cal, tmp_path, capsys):
    p = library_pulse("frontal-30mph")
    ref = run_pulse(p, cal).result
    for suffix in (".blf", ".asc"):
        log = tmp_path / f"r{suffix}"
        replay_pulse(p, cal, vbus("log" + suffix), ReplayOptions(realtime=False, log_path=str(log)))
        with can.LogReader(str(log)) as r:
            ids = [m.arbitration_id for m in r]
        assert ids.count(codec.ID_SAMPLE) == ref.n_samples and codec.ID_DEPLOY in ids
        assert main(["replay", str(log), "--fast", "--json", "--channel", "log2" + suffix]) == 0
        out = json.loads(capsys.readouterr().out)
        # from the crash's time zero (the log's TEST_EVENT frame), as `acu run` gives it
        assert out["deployed"] and out["stages"]["first"] == ref.ttf_ms
        assert ref.ttf_ms == 1000.0 * (ref.fire_index - ref.t0_index) / ref.fs_hz


def test_no_node_mode_reads_the_remote_deploy_frame(cal):
    bus = can.Bus(interface="virtual", channel="test-remote")
    node = FirmwareNode(bus, cal)
    notifier = can.Notifier(bus, [node], timeout=0.05)
    try:
        p = library_pulse("frontal-30mph")
        out = replay_pulse(p, cal, vbus("remote"), ReplayOptions(realtime=False, node=False))
    finally:
        notifier.stop()
        bus.shutdown()
    assert out["remote"] and out["deployed"] and out["ttf_ms"] == run_pulse(p, cal).result.ttf_ms


def test_node_counts_foreign_ids_and_bad_dlc(cal):
    class NullBus:
        def send(self, msg):
            pass

    node = FirmwareNode(NullBus(), cal)
    std = {"is_extended_id": False}
    node.on_message_received(can.Message(arbitration_id=0x123, data=b"\1\2", **std))
    node.on_message_received(can.Message(arbitration_id=codec.ID_SAMPLE, data=b"\1\2\3", **std))
    node.on_message_received(
        can.Message(arbitration_id=codec.ID_SAMPLE, data=codec.encode_sample(0, 0, 5000, 0), **std)
    )
    assert (
        node.counts["foreign_ids"] == 1
        and node.counts["dlc_errors"] == 1
        and node.counts["range_errors"] == 1
    )


def test_acu_replay_json_fields(capsys):
    assert main(["replay", "frontal-30mph", "--fast", "--json", "--channel", "cli"]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in (
        "pulse",
        "deployed",
        "ttf_ms",
        "ttf_wakeup_ms",
        "rttf_ms",
        "margin_ms",
        "stages",
        "paths",
        "safing",
        "faults",
    ):
        assert k in out
    for k in (
        "frames_sent",
        "frames_received",
        "frames_lost",
        "crc_errors",
        "counter_errors",
        "lateness_us",
        "decision_latency_us",
    ):
        assert k in out["can"]
    assert set(out["can"]["decision_latency_us"]) >= {"p50", "p99", "max"}
    assert np.isfinite(out["ttf_ms"])


def test_node_counts_a_long_gap_and_resyncs_after_a_sender_restart(cal):
    """A confirmed jump is a loss (counted in full, fed as missing up to GAP_FEED_MAX); a restart
    near 0 after a silence is a resync, not a loss (node rules in can_replay/node.py)."""

    class NullBus:
        def send(self, msg):
            pass

    node = FirmwareNode(NullBus(), cal)
    t = [0.0]

    def feed(c, dt=0.0005):
        t[0] += dt
        node.on_message_received(
            can.Message(
                arbitration_id=codec.ID_SAMPLE,
                data=codec.encode_sample(c, c, 0, 0),
                is_extended_id=False,
                timestamp=t[0],
            )
        )

    for c in range(10):
        feed(c)
    for c in range(3000, 3003):  # 2990 samples never arrived: three consistent frames confirm it
        feed(c, dt=1.5)
    assert node.counts["frames_lost"] == 2990 and node.engine.fe_x.fault == "timeout"
    assert node.counts["samples_fed"] == 10 + 64 + 2  # the last frame is held (one frame)
    for c in range(3):  # the sender restarted after a silence: resynchronised, not a loss
        feed(c, dt=0.5 if c == 0 else 0.0005)
    node.flush()
    assert node.counts["restarts"] == 1 and node.counts["frames_lost"] == 2990
    assert node.counts["samples_fed"] == 10 + 64 + 3 + 3


def test_the_node_s_times_are_from_the_replay_s_time_zero_marker(cal):
    """A node elsewhere on the bus (``acu node``) knows first contact only from the replay's
    TEST_EVENT frame: its summary's times are from it, and without one they say they are not
    (helper 28: ``acu node``'s summary gave times from the stream's first sample as ``ttf_ms``)."""
    from acu.commands.node import time_zero_text

    p = library_pulse("frontal-30mph")
    ref = run_pulse(p, cal).result
    bus = can.Bus(interface="virtual", channel="test-t0")
    node = FirmwareNode(bus, cal)
    notifier = can.Notifier(bus, [node], timeout=0.05)
    try:
        replay_pulse(p, cal, vbus("t0"), ReplayOptions(realtime=False, node=False))
    finally:
        notifier.stop()
        bus.shutdown()
    t0 = node.time_zero_sample
    lead = int(round(20.0 * ref.fs_hz / 1000.0))  # the library's 20 ms before time zero
    assert t0 is not None and t0 >= lead
    assert node.result(t0).ttf_ms == ref.ttf_ms
    assert node.result(0).ttf_ms != ref.ttf_ms  # the label would be wrong without the marker
    assert time_zero_text(t0).startswith("first contact: the TEST_EVENT time-zero frame")
    node.call(node.power_cycle)  # a new power-up waits for a new marker
    assert node.time_zero_sample is None
    assert "the times are not from first contact" in time_zero_text(None)


def _time_zero_marker(counter: int) -> can.Message:
    return can.Message(
        arbitration_id=codec.ID_TEST_EVENT,
        data=codec.encode_message(
            codec.ID_TEST_EVENT, 0, EventCode=1, SampleCounter=counter, SampleRate=2000
        ),
        is_extended_id=False,
    )


def test_a_second_replay_s_marker_is_ignored_and_the_summary_says_so(cal):
    """A node not power-cycled between two replays keeps the first replay's time zero: the
    summary's times are from it, and it says a later marker was ignored (they read as the
    second replay's times from first contact before)."""
    from acu.commands.node import time_zero_text

    s = stream("frontal-30mph", cal)
    node = FirmwareNode(CollectBus(), cal)
    feed(node, [_time_zero_marker(s.t0), *s.msgs])
    first = node.time_zero_sample
    assert first == s.t0 and node.time_zero_ignored == 0
    assert "ignored" not in time_zero_text(first, node.time_zero_ignored)
    feed(node, [_time_zero_marker(s.t0)])  # the same marker again is no second replay
    assert node.time_zero_ignored == 0
    later = _time_zero_marker(s.t0 + 700)
    feed(node, [later, later])
    assert node.time_zero_sample == first
    assert node.time_zero_ignored == 2 and node.counts["time_zero_ignored"] == 2
    text = time_zero_text(first, node.time_zero_ignored)
    assert "2 later time-zero frame(s)" in text and "not from a later replay" in text
    node.power_cycle()  # not started: this thread owns the module
    assert node.time_zero_ignored == 0 and node.time_zero_sample is None
    assert node.counts["time_zero_ignored"] == 2  # the counts run over power cycles


def test_a_second_replay_after_a_sender_restart_has_its_marker_counted_too(cal):
    """Two replays into one node, the second's counters from 0 again: both markers carry
    counter t0, but the second is another replay's (helper 31: it was taken for a repeat of
    the first, and the summary's 345.0 ms read as from the second crash's first contact)."""
    from acu.commands.node import time_zero_text

    a = stream("door-slam", cal)
    b = stream("frontal-30mph", cal)
    for m in b.msgs:
        m.timestamp += a.msgs[-1].timestamp + 10.0
    node = FirmwareNode(CollectBus(), cal)
    feed(node, [_time_zero_marker(a.t0), *a.msgs])
    first = node.time_zero_sample
    feed(node, [*b.msgs[: b.t0 * 2], _time_zero_marker(b.t0), *b.msgs[b.t0 * 2 :]])
    assert node.counts["restarts"] == 1
    assert node.time_zero_sample == first and node.time_zero_ignored == 1
    assert "1 later time-zero frame(s)" in time_zero_text(first, node.time_zero_ignored)


def test_a_time_zero_marker_after_its_sample_was_fed_still_finds_it(cal):
    s = stream("frontal-30mph", cal)
    marker = can.Message(
        arbitration_id=codec.ID_TEST_EVENT,
        data=codec.encode_message(
            codec.ID_TEST_EVENT, 0, EventCode=1, SampleCounter=s.t0, SampleRate=2000
        ),
        is_extended_id=False,
    )
    samples = [i for i, m in enumerate(s.msgs) if m.arbitration_id == codec.ID_SAMPLE]
    late = samples[s.t0 + 5]  # five sample frames after time zero's
    node = FirmwareNode(CollectBus(), cal)
    feed(node, [*s.msgs[:late], marker, *s.msgs[late:]])
    assert node.time_zero_sample == s.t0


@pytest.mark.parametrize("range_g,bits", [(60.0, 12), (120.0, 13), (240.0, 12)])
def test_a_calibration_of_another_central_sensor_cannot_use_the_bus(cal, range_g, bits):
    """ACC_SAMPLE carries the module's counts at the DBC's 0.0586 g: a calibration of another
    range or ADC width would write frames every DBC tool reads at the wrong scale (helper 30:
    range_g = 60 read twice the acceleration, and its log's RTTF was 11.1 ms for 22.3). Refused
    for a replay, a module elsewhere and a node, before any frame."""
    from dataclasses import replace

    from can_replay.errors import BusConfigError

    other = replace(cal, module=replace(cal.module, range_g=range_g, bits=bits))
    with pytest.raises(BusConfigError, match="the bus's ACC_SAMPLE.AccelX is 0.05859375 g"):
        replay_pulse(
            library_pulse("frontal-30mph"), other, vbus("scale"), ReplayOptions(realtime=False)
        )
    with pytest.raises(BusConfigError, match="times the acceleration"):
        FirmwareNode(CollectBus(), other)
