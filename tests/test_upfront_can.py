"""The upfront satellite on the bus: UFS_SAMPLE (DBC, codec), the variant coding in
VEHICLE_STATE, the replayer's frames, the node's alignment by sample counter, the EDR's
sensing fields and their download over UDS. The reference everywhere is ``acu run``
(``firmware_model.runner.run_pulse``) on the same pulse."""

import logging

import can
import cantools
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from acu.edr_report import event_json, image_report, text_report
from can_replay import codec
from can_replay.errors import FrameError
from can_replay.inject import parse_inject
from can_replay.logreplay import read_log, replay_log
from can_replay.node import UFS_AHEAD, FirmwareNode
from can_replay.offline import CollectBus, feed, stream
from can_replay.session import ReplayOptions, replay_pulse
from can_replay.uds import UdsServer, download_image
from firmware_model.edr import EdrStore, Recorder
from firmware_model.edr.record import NO_TIME, EventRecord, unpack
from firmware_model.runner import run_pulse
from sensing.calibration import load_calibration
from sensing.library import library_pulse
from sensing.sensor import UPFRONT_SENSOR, central_only

LSB_U = 0.9375  # AccelU factor in acu.dbc, restated: the satellite's 480 g / 512 counts
CRASHES = ("frontal-35mph", "pole-20mph")


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


def vbus(name: str) -> dict:
    return {"interface": "virtual", "channel": f"ufs-{name}"}


@pytest.fixture(scope="module")
def runs(cal):
    """``acu run`` of each crash, with its satellite and central-only."""
    out = {}
    for n in (*CRASHES, "door-slam"):
        p = library_pulse(n)
        out[n] = run_pulse(p, cal).result
        out[n, "central"] = run_pulse(central_only(p), cal).result
    return out


def _same_decision(out: dict, ref) -> None:
    """A replay's result against ``acu run``'s: decision, stage and path times, sensing, and
    whether the fallback decided."""
    want = ref.to_json("x", None, "fast")
    assert out["deployed"] == want["deployed"]
    assert out["ttf_ms"] == want["ttf_ms"]
    assert out["stages"] == want["stages"]
    assert out["paths"] == want["paths"]
    assert (out["upfront"], out["sensing"]) == (want["upfront"], want["sensing"])
    assert out["fallback_decided"] == want["fallback_decided"]


# ---- DBC and codec -------------------------------------------------------------------------


def test_dbc_frame_id_priority_and_layout():
    db = cantools.database.load_file(codec.dbc_path())
    m = db.get_message_by_name("UFS_SAMPLE")
    assert m.frame_id == codec.ID_UFS_SAMPLE == 0x083 and m.length == 6 and not m.is_fd
    assert m.senders == ["UFS"]
    # below the central sample frames in priority, above every low-rate frame
    central = db.get_message_by_name("ACC_SAMPLE").frame_id
    assert central < m.frame_id < db.get_message_by_name("VEHICLE_STATE").frame_id
    sig = m.get_signal_by_name("AccelU")
    assert sig.is_signed and sig.length == 16 and sig.scale == LSB_U == UPFRONT_SENSOR.lsb_g
    assert db.get_message_by_name("VEHICLE_STATE").get_signal_by_name("UpfrontFitted").length == 1


@given(st.integers(0, 0xFFFF), st.integers(0, 15), st.integers(-32768, 32767))
def test_ufs_codec_matches_cantools(counter, alive, u):
    data = codec.encode_ufs_sample(counter, alive, u)
    assert codec.decode_ufs_sample(data) == codec.UfsFrame(counter, alive, u)
    d = codec.database().decode_message(codec.ID_UFS_SAMPLE, data)
    assert (d["SampleCounter"], d["AliveCounter"]) == (counter, alive)
    assert d["AccelU"] == pytest.approx(u * LSB_U)


@given(st.integers(0, 0xFFFF), st.integers(0, 15), st.integers(-512, 511), st.integers(0, 5))
def test_a_corrupt_ufs_frame_is_a_crc_error(counter, alive, u, byte):
    data = bytearray(codec.encode_ufs_sample(counter, alive, u))
    data[byte] ^= 0x10
    with pytest.raises(FrameError) as e:
        codec.decode_ufs_sample(bytes(data))
    assert e.value.kind == "crc"


def test_ufs_frame_length_and_masquerade():
    with pytest.raises(FrameError, match="dlc"):
        codec.decode_ufs_sample(codec.encode_ufs_sample(1, 1, 5) + b"\0\0")
    # the first 6 bytes of a central sample frame (its own data IDs) do not pass as a satellite's
    central = codec.encode_sample(7, 7, 100, 0)[:6]
    with pytest.raises(FrameError, match="crc"):
        codec.decode_ufs_sample(central)
    assert not set(codec.UFS_IDS) & set(codec.SAMPLE_IDS)


def test_vehicle_state_carries_the_variant_coding():
    data = codec.encode_message(codec.ID_VEHICLE, 3, UpfrontFitted=1, BeltDriver=1)
    d = codec.decode_message(codec.ID_VEHICLE, data)
    assert d["UpfrontFitted"] == 1 and d["BeltDriver"] == 1
    assert (
        codec.decode_message(codec.ID_VEHICLE, codec.encode_message(0x200, 3))["UpfrontFitted"] == 0
    )


def test_bus_load_counts_the_satellite_frames():
    # ACC_SAMPLE 111..135 bits + UFS_SAMPLE 95..115 bits, 2000 of each a second
    assert codec.bus_load_percent(2000) == pytest.approx((44.4, 54.0))
    assert codec.bus_load_percent(2000, ufs_frames_per_s=2000) == pytest.approx((82.4, 100.0))
    assert codec.bus_load_percent(2000, 8, 1_000_000, 2000) == pytest.approx((41.2, 50.0))


# ---- replay over the virtual bus = acu run -------------------------------------------------


@pytest.mark.parametrize("name", CRASHES)
def test_replay_with_satellite_equals_acu_run(cal, runs, name):
    out = replay_pulse(library_pulse(name), cal, vbus(name), ReplayOptions(realtime=False))
    _same_decision(out, runs[name])
    assert out["upfront"] == "healthy" and out["paths"]["ufs"]["t_ms"] is not None
    c = out["can"]
    assert c["frames_lost"] == 0 and c["ufs_missing"] == 0
    assert c["ufs_frames_received"] == c["frames_received"]  # one satellite frame per sample


def test_central_only_pulse_sends_no_satellite_frames_and_says_so(cal, runs):
    p = central_only(library_pulse("frontal-35mph"))
    out = replay_pulse(p, cal, vbus("central"), ReplayOptions(realtime=False))
    _same_decision(out, runs["frontal-35mph", "central"])
    assert out["sensing"] == "central-only (upfront not fitted)"
    assert out["can"]["ufs_frames_received"] == 0 and not out["faults"]


def test_realtime_replay_with_satellite_equals_acu_run(cal, runs):
    out = replay_pulse(library_pulse("pole-20mph"), cal, vbus("rt"), ReplayOptions())
    _same_decision(out, runs["pole-20mph"])


@pytest.mark.parametrize("mode", ["fd", "secoc"])
def test_fd_and_authenticated_streams_keep_the_satellite_classic(cal, runs, mode):
    """CAN FD (and SecOC) central frames, the satellite's classic UFS frames beside them."""
    kw = {"fd": True} if mode == "fd" else {"secoc_key": bytes(range(16))}
    s = stream("frontal-35mph", cal, **kw)
    assert any(m.arbitration_id == codec.ID_UFS_SAMPLE and not m.is_fd for m in s.msgs)
    node = FirmwareNode(CollectBus(), cal, secoc_key=kw.get("secoc_key"))
    feed(node, s.msgs)
    res = node.result(s.t0)
    ref = runs["frontal-35mph"]
    assert (res.fire_index, res.paths, res.upfront) == (ref.fire_index, ref.paths, "healthy")
    assert node.counts["ufs_missing"] == 0


def test_log_replay_reads_the_satellite_frames(cal, runs, tmp_path, caplog):
    path = tmp_path / "r.blf"
    opts = ReplayOptions(realtime=False, log_path=str(path))
    original = replay_pulse(library_pulse("frontal-35mph"), cal, vbus("log1"), opts)
    content = read_log(path)
    assert content.ufs_frames == original["can"]["ufs_frames_received"] > 0
    back = replay_log(path, vbus("log2"), cal, realtime=False)
    _same_decision(back, runs["frontal-35mph"])
    assert back["upfront_source"].startswith("the log's VEHICLE_STATE frames code a satellite")
    # the same frames without the coding: central-only, and said
    stripped = tmp_path / "no-coding.blf"
    with can.Logger(str(stripped)) as w:
        for m in can.LogReader(str(path)):
            if m.arbitration_id != codec.ID_VEHICLE:
                w(m)
    with caplog.at_level(logging.WARNING, logger="can_replay.logreplay"):
        back = replay_log(stripped, vbus("log3"), cal, realtime=False)
    _same_decision(back, runs["frontal-35mph", "central"])
    assert "no VEHICLE_STATE frame codes a satellite" in caplog.text


# ---- loss: the satellite faults, the module decides central-only ------------------------


def _without_ufs(msgs, counters) -> list:
    return [
        m
        for m in msgs
        if not (
            m.arbitration_id == codec.ID_UFS_SAMPLE
            and codec.decode_ufs_sample(bytes(m.data)).counter in counters
        )
    ]


def test_ufs_frames_dropped_mid_crash_over_the_bus(cal, runs):
    out = replay_pulse(
        library_pulse("frontal-35mph"),
        cal,
        vbus("drop"),
        ReplayOptions(realtime=False, inject=parse_inject("ufs_drop=6")),
    )
    central = runs["frontal-35mph", "central"].to_json("x", None, "fast")
    assert out["upfront"] == "faulted" and out["sensing"] == "central-only (upfront faulted)"
    assert [f["fault"] for f in out["faults"] if f["channel"] == "u"] == ["timeout"]
    # dropped from time zero: the path never fires, the central paths decide as without it
    assert out["paths"]["ufs"]["t_ms"] is None
    assert out["ttf_ms"] == central["ttf_ms"] and out["stages"] == central["stages"]
    assert out["can"]["frames_lost"] == 0 and out["can"]["ufs_missing"] == 6


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_property_satellite_loss_never_fires_earlier_than_central_only(cal, runs, data):
    """Whatever satellite frames go missing (two or more in a row: the timeout fault) before
    the UFS path would fire, the module fires no earlier than central-only, and the UFS path
    never fires after the fault latched."""
    name = data.draw(st.sampled_from(CRASHES))
    s = stream(name, cal)
    full, central = runs[name], runs[name, "central"]
    k_ufs = full.paths["ufs"]
    start = data.draw(st.integers(0, k_ufs - 2))
    n = data.draw(st.integers(2, 40))
    node = FirmwareNode(CollectBus(), cal)
    feed(node, _without_ufs(s.msgs, set(range(start, start + n))))
    res = node.result(s.t0)
    (fault,) = [f for f in res.faults if f["channel"] == "u"]
    assert res.upfront == "faulted" and fault["fault"] == "timeout"
    assert fault["index"] == start + 1  # the second missing sample
    assert res.paths["ufs"] is None  # no earlier than the fault: it never fired
    assert res.fire_index == central.fire_index >= full.fire_index


# ---- forged satellite frames ----------------------------------------------------------------


def _ufs(counter: int, u: int, alive: int | None = None, crc_ok: bool = True, ts: float = 0.0):
    data = bytearray(codec.encode_ufs_sample(counter, counter if alive is None else alive, u))
    if not crc_ok:
        data[0] ^= 0x5A
    return can.Message(
        arbitration_id=codec.ID_UFS_SAMPLE, data=bytes(data), is_extended_id=False, timestamp=ts
    )


def _insert_after_central(msgs, counter: int, forged) -> list:
    """``forged`` right after the central frame of ``counter`` (before its satellite frame)."""
    out = []
    for m in msgs:
        out.append(m)
        if m.arbitration_id == codec.ID_SAMPLE and int.from_bytes(m.data[2:4], "little") == counter:
            out.extend(forged)
    return out


@pytest.mark.parametrize(
    "kind, count",
    [
        ("crc", "ufs_crc_errors"),
        ("alive", "ufs_counter_errors"),
        ("far", "ufs_outliers"),
        ("replayed", "ufs_late"),
        ("conflict", "ufs_conflicts"),
    ],
)
def test_a_forged_ufs_frame_is_rejected_and_never_fires_the_path(cal, runs, kind, count):
    """A frame of crash level (the satellite's rail less one count) on an event that must not
    fire: rejected by CRC, alive counter, window or conflict; the path never fires on it."""
    s = stream("door-slam", cal)
    at = s.t0 + 20
    hi = UPFRONT_SENSOR.counts_max - 1
    forged = {
        "crc": [_ufs(at, hi, crc_ok=False)],
        "alive": [_ufs(at + 1, hi, alive=at + 5)],
        "far": [_ufs(at + UFS_AHEAD + 3, hi)],
        "replayed": [_ufs(at - 4, hi)],  # a counter whose sample was fed already
        "conflict": [_ufs(at, hi)],  # a valid frame, then the genuine one for the same sample
    }[kind]
    node = FirmwareNode(CollectBus(), cal)
    feed(node, _insert_after_central(s.msgs, at, forged * 5))
    res = node.result(s.t0)
    assert node.counts[count] >= 1
    assert res.fire_index is None and res.paths["ufs"] is None
    if kind != "conflict":  # rejected outright: the decision is the clean one, sample for sample
        clean = FirmwareNode(CollectBus(), cal)
        feed(clean, s.msgs)
        assert res == clean.result(s.t0) and node.counts["ufs_missing"] == 0
    else:  # two payloads for one sample: that sample's satellite value is not used
        assert node.counts["ufs_missing"] == 1


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    forgeries=st.lists(
        st.tuples(
            st.integers(-80, 80),  # where, from time zero (the central frame it follows)
            st.integers(-100, 100),  # its counter, relative to that frame's
            st.integers(0, 15),  # its alive counter
            st.booleans(),  # a valid CRC
        ),
        min_size=1,
        max_size=20,
    )
)
def test_property_forged_ufs_frames_never_fire_a_must_not_fire_event(cal, forgeries):
    """While the genuine satellite is on the bus, no forged UFS frame (any counter, alive
    counter, CRC) is ever used: a must-not-fire event stays undeployed, the path silent."""
    s = stream("door-slam", cal)
    msgs = list(s.msgs)
    hi = UPFRONT_SENSOR.counts_max - 1
    for where, rel, alive, crc_ok in forgeries:
        at = s.t0 + where
        c = (at + rel) & 0xFFFF
        msgs = _insert_after_central(msgs, at, [_ufs(c, hi, alive=alive, crc_ok=crc_ok)])
    node = FirmwareNode(CollectBus(), cal)
    feed(node, msgs)
    res = node.result(s.t0)
    assert res.fire_index is None and res.paths["ufs"] is None


# ---- variant coding, status, errors -------------------------------------------------------


def test_without_coding_the_satellite_frames_are_ignored(cal, runs):
    s = stream("frontal-35mph", cal)
    msgs = [m for m in s.msgs if m.arbitration_id != codec.ID_VEHICLE]
    node = FirmwareNode(CollectBus(), cal)
    feed(node, msgs)
    res = node.result(s.t0)
    central = runs["frontal-35mph", "central"]
    assert (res.fire_index, res.paths, res.upfront) == (
        central.fire_index,
        central.paths,
        "not fitted",
    )
    assert node.counts["ufs_unexpected"] > 0 and not res.faults


def test_the_coding_is_fixed_once_the_stream_runs(cal, runs):
    s = stream("frontal-35mph", cal)
    late = can.Message(
        arbitration_id=codec.ID_VEHICLE,
        data=codec.encode_message(codec.ID_VEHICLE, 9, UpfrontFitted=0),
        is_extended_id=False,
    )
    msgs = _insert_after_central(s.msgs, 5, [late])
    node = FirmwareNode(CollectBus(), cal)
    feed(node, msgs)
    res = node.result(s.t0)
    assert node.counts["variant_refused"] == 1
    assert res.upfront == "healthy" and res.fire_index == runs["frontal-35mph"].fire_index
    node.call(node.power_cycle)  # after power-up the coding is taken again
    feed(node, [late])
    assert not node.engine.upfront_fitted


def test_status_frame_says_the_satellite_fault(cal):
    s = stream("frontal-35mph", cal)
    bus = CollectBus()
    node = FirmwareNode(bus, cal)
    feed(node, _without_ufs(s.msgs, set(range(10, 14))))
    status = [
        codec.decode_message(codec.ID_STATUS, bytes(m.data))
        for m in bus.sent
        if m.arbitration_id == codec.ID_STATUS
    ]
    assert status[0]["UpfrontFault"] == 0 and status[-1]["UpfrontFault"] == 1
    assert status[-1]["WarningLamp"] == 1


def test_an_error_handling_a_satellite_frame_is_counted_never_swallowed(cal, monkeypatch):
    s = stream("frontal-35mph", cal)
    node = FirmwareNode(CollectBus(), cal)
    calls = {"n": 0}
    real = node._take_ufs

    def failing(counter):
        calls["n"] += 1
        if calls["n"] == 30:
            raise RuntimeError("satellite buffer broken")
        return real(counter)

    monkeypatch.setattr(node, "_take_ufs", failing)
    with node:  # the module thread: the error is raised there
        for m in s.msgs:
            node.on_message_received(m)
    assert node.counts["internal_errors"] == 1
    assert "satellite buffer broken" in node.internal_fault
    # the frames after it are still handled (the failing frame and the held one are lost: a DTC)
    assert node.state()[1] & 128 and node.counts["samples_fed"] >= s.n_samples - 2


# ---- EDR: the sensing in the record, downloaded over UDS -----------------------------------


@given(
    st.integers(0, 2),
    st.integers(0, 255),
    st.integers(0, 0xFFFF),
)
def test_record_sensing_fields_round_trip(upfront, fault, t_ufs):
    r = EventRecord(upfront=upfront, upfront_fault=fault, t_ufs=t_ufs)
    back = unpack(r.pack())
    assert (back.upfront, back.upfront_fault, back.t_ufs) == (upfront, fault, t_ufs)


def _download(cal, img, tmp_path, tag: str) -> dict:
    bus = can.Bus(interface="virtual", channel=f"ufs-uds-{tag}")
    tool = can.Bus(interface="virtual", channel=f"ufs-uds-{tag}")
    node = FirmwareNode(bus, cal, recorder=Recorder(EdrStore(img), cal))
    notifier = can.Notifier(bus, [node], timeout=0.05)
    srv = UdsServer(bus, notifier, node).start()
    try:
        download_image(tool, tmp_path / f"dl-{tag}.bin")
    finally:
        srv.stop()
        notifier.stop()
        bus.shutdown()
        tool.shutdown()
    assert (tmp_path / f"dl-{tag}.bin").read_bytes() == img.read_bytes()
    return image_report(tmp_path / f"dl-{tag}.bin")


@pytest.mark.parametrize("inject", ["", "ufs_drop=4"])
def test_edr_record_downloaded_over_uds_carries_the_satellite(cal, runs, tmp_path, inject):
    img = tmp_path / "node.bin"
    opts = ReplayOptions(
        realtime=False, edr_out=str(img), lead_in_ms=1000, inject=parse_inject(inject)
    )
    out = replay_pulse(library_pulse("frontal-35mph"), cal, vbus(f"edr{inject}"), opts)
    rep = _download(cal, img, tmp_path, inject or "clean")
    (e,) = rep["events"]
    assert e["deployment"]
    if not inject:
        assert e["upfront_satellite"] == "healthy" and e["sensing"] == "central + upfront"
        # the path's time from the EDR time zero (the wake-up), as the node's result has it
        ufs_ms = out["paths"]["ufs"]["t_ms"] - out["wakeup_ms"]
        assert e["time_to_ufs_path_ms"] == pytest.approx(ufs_ms)
        assert e["time_to_ufs_path_ms"] == e["time_to_first_stage_ms"]  # it decided
    else:
        assert e["upfront_satellite"] == "faulted: timeout"
        assert e["sensing"] == "central-only (upfront faulted: timeout)"
        assert e["time_to_ufs_path_ms"] is None and "u timeout" in e["faults_during_event"]
    text = text_report(rep)
    assert f"sensing: {e['sensing']}" in text


def test_edr_report_of_a_central_only_record():
    e = event_json(EventRecord(upfront=0, t_ufs=NO_TIME))
    assert e["upfront_satellite"] == "not fitted" and e["time_to_ufs_path_ms"] is None
    assert e["sensing"] == "central-only (upfront not fitted)"
