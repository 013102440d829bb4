"""The event data recorder: Part 563 records, capture rules, accuracy, crash-proof storage, UDS."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest

from acu.cli import main
from acu.edr_report import image_report
from can_replay.node import FirmwareNode
from can_replay.session import ReplayOptions, replay_pulse
from can_replay.uds import UdsServer, download_image
from firmware_model.edr import EdrStore, Recorder
from firmware_model.edr.record import FLAG_COMPLETE, FLAG_LOCKED, RECORD_SIZE
from firmware_model.edr.storage import HEADER_SIZE
from firmware_model.runner import record_pulse, sample_for_module
from sensing import library_pulse, load_pulse
from sensing.calibration import load_calibration
from sensing.conditioning import condition
from sensing.kinematics import delta_v
from sensing.library import LIBRARY


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


def _events(path):
    return image_report(path)["events"]


def test_30mph_locked_deployment_then_8mph_does_not_overwrite(cal, tmp_path):
    img = tmp_path / "e.bin"
    store = EdrStore(img)
    record_pulse(library_pulse("frontal-30mph"), cal, store)
    for _ in range(3):
        record_pulse(library_pulse("frontal-8mph"), cal, store)
    ev = _events(img)
    dep = [e for e in ev if e["deployment"]]
    assert len(dep) == 1 and dep[0]["locked"] and dep[0]["complete"] and dep[0]["event_id"] == 1
    non = [e for e in ev if not e["deployment"]]
    assert len(non) == 2 and all(not e["locked"] for e in non)
    assert sorted(e["event_id"] for e in non) == [3, 4]  # the oldest non-deployment was overwritten


def test_8mph_alone_is_an_unlocked_non_deployment_record(cal, tmp_path):
    img = tmp_path / "e.bin"
    record_pulse(library_pulse("frontal-8mph"), cal, EdrStore(img))
    (e,) = _events(img)
    assert not e["deployment"] and not e["locked"] and e["complete"]
    assert e["time_to_first_stage_ms"] is None
    assert len(e["delta_v_long_kmh"]) == 26


def test_abuse_event_below_trigger_is_not_recorded(cal, tmp_path):
    img = tmp_path / "e.bin"
    record_pulse(library_pulse("door-slam"), cal, EdrStore(img))
    assert _events(img) == []


def test_memory_full_of_locked_records(cal, tmp_path):
    img = tmp_path / "e.bin"
    store = EdrStore(img)
    for _ in range(4):
        record_pulse(library_pulse("frontal-35mph"), cal, store)
    rep = image_report(img)
    assert len(rep["events"]) == 3 and all(e["locked"] for e in rep["events"])
    assert rep["events_not_recorded_memory_full"] == 1 and rep["events_seen"] == 4
    assert [e["event_id"] for e in rep["events"]] == [1, 2, 3]


def test_multi_event_in_one_power_cycle(cal, tmp_path):
    img = tmp_path / "e.bin"
    rec, eng, _ = record_pulse(library_pulse("frontal-30mph"), cal, EdrStore(img))
    record_pulse(library_pulse("frontal-8mph"), cal, None, recorder=rec, engine=eng, lead_in_s=1.0)
    ev = sorted(_events(img), key=lambda e: e["event_id"])
    assert [e["event_number"] for e in ev] == [1, 2]
    # 300 ms of pulse + 400 ms of tail + 1.0 s of lead-in between the two wake-ups
    assert ev[1]["multi_event"] and 1600 <= ev[1]["time_from_event_1_ms"] <= 1800
    assert not ev[1]["deployment"]


@pytest.mark.parametrize("precrash,n,period", [("part563", 11, 500), ("2024", 201, 100)])
def test_precrash_buffer_and_belt_at_minus_1s(cal, tmp_path, precrash, n, period):
    img = tmp_path / "e.bin"
    record_pulse(library_pulse("frontal-30mph"), cal, EdrStore(img), belted=True, precrash=precrash)
    (e,) = _events(img)
    pc = e["precrash"]
    assert (
        len(pc["speed_kmh"]) == n
        and pc["period_ms"] == period
        and pc["t_s"][0] == -(n - 1) * period / 1000
    )
    assert pc["speed_kmh"][-1] == pytest.approx(48.28, abs=0.01)
    assert e["belt_driver_buckled_at_minus_1s"] and e["ignition_cycles_at_crash"] == 1234
    assert e["time_to_pretensioner_ms"] is not None  # belted: the pretensioner fires


def test_r160_acceleration_at_500hz(cal, tmp_path):
    img = tmp_path / "e.bin"
    rec, _, _ = record_pulse(library_pulse("frontal-35mph"), cal, EdrStore(img), r160=True)
    (e,) = _events(img)
    a = e["r160_accel_g_500hz"]
    assert len(a) == 126 and max(a) <= 50 and min(a) >= -50 and max(a) >= 30
    assert all(isinstance(v, int) for v in a)


def _reference_dv_check(cal, pulse, tmp_path):
    img = tmp_path / f"{pulse.meta.name}.bin"
    _, eng, t0 = record_pulse(pulse, cal, EdrStore(img))
    evs = _events(img)
    assert evs, pulse.meta.name
    e = evs[0]
    sp = sample_for_module(pulse, cal)
    wake_ms = (e["wake_sample"] - t0) * 1000.0 / sp.fs_hz  # EDR time zero on the crash's time axis
    c = condition(pulse, 60)
    k0 = c.t0_index + int(round(wake_ms * c.fs_hz / 1000.0))
    ref = delta_v(c.x_g[k0:], c.fs_hz) * 3.6
    for i, v in enumerate(e["delta_v_long_kmh"]):
        if v is None:
            continue
        r = ref[min(int(round(i * 0.010 * c.fs_hz)), ref.size - 1)]
        assert abs(v - r) <= max(0.10 * abs(r), 1.0), (
            pulse.meta.name,
            i,
            v,
            r,
        )  # Part 563: +/-10 %, 1 km/h
    t_ref = np.argmax(ref[: int(0.3 * c.fs_hz)]) / c.fs_hz * 1000
    assert e["max_delta_v_long_kmh"] == pytest.approx(
        ref[: int(0.3 * c.fs_hz)].max(), rel=0.10, abs=1.0
    )
    # time of maximum within +/-3 ms, unless the plateau is flat to within the 1 km/h resolution
    plateau = ref[: int(0.3 * c.fs_hz)] >= ref[: int(0.3 * c.fs_hz)].max() - 0.5
    assert (
        abs(e["time_max_delta_v_ms"] - t_ref) <= 3.0
        or plateau[int(e["time_max_delta_v_ms"] * c.fs_hz / 1000)]
    )


def test_accuracy_on_the_library(cal, tmp_path):
    for name in (
        "frontal-30mph",
        "frontal-14mph",
        "pole-25mph",
        "odb40-40mph",
        "angular30-30mph",
        "car-to-car-40mph",
    ):
        _reference_dv_check(cal, LIBRARY[name].pulse(), tmp_path)


def test_accuracy_on_nhtsa(cal, tmp_path, nhtsa_dir):
    for f in ("v10146.093", "v10146.094", "v07292.145"):
        _reference_dv_check(cal, load_pulse(nhtsa_dir / f), tmp_path)


def test_kill_at_random_never_loses_a_locked_record(tmp_path):
    """kill -9 the recording process at random moments, 120 times; every image is checked."""
    img = tmp_path / "kill.bin"
    rng = random.Random(20261214)
    writer = Path(__file__).with_name("edr_writer.py")
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    locked_blob = None
    incomplete_seen = 0
    for _ in range(120):
        p = subprocess.Popen(
            [sys.executable, str(writer), str(img)], stdout=subprocess.PIPE, env=env
        )
        assert p.stdout.readline().strip() == b"ready"
        time.sleep(rng.uniform(0.0, 0.03))
        p.send_signal(signal.SIGKILL)
        p.wait()
        store = EdrStore(img)
        slots = store.slots()
        assert slots[0].record is not None and slots[0].record.has(FLAG_LOCKED)
        image = store.read_image()
        o = 2 * HEADER_SIZE + slots[0].copy * RECORD_SIZE
        blob = image[o : o + RECORD_SIZE]
        locked_blob = locked_blob or blob
        assert blob == locked_blob  # byte for byte, every time
        for s in slots:
            incomplete_seen += s.incomplete_copies
            if s.record is not None:
                assert s.record.event_id >= 1  # presented records all passed their CRC
        image_report(img)  # the report reads every image
    assert incomplete_seen > 0, "no kill landed mid-write: the test proved nothing"


def test_uds_download_equals_the_node_image_and_negative_responses(cal, tmp_path):
    img = tmp_path / "node.bin"
    out = replay_pulse(
        library_pulse("frontal-30mph"),
        cal,
        {"interface": "virtual", "channel": "edr-replay"},
        ReplayOptions(realtime=False, edr_out=str(img), lead_in_ms=1000),
    )
    assert out["deployed"]
    bus = can.Bus(interface="virtual", channel="edr-uds")
    tool = can.Bus(interface="virtual", channel="edr-uds")
    node = FirmwareNode(bus, cal, recorder=Recorder(EdrStore(img), cal))
    notifier = can.Notifier(bus, [node], timeout=0.05)
    srv = UdsServer(bus, notifier, node).start()
    try:
        info = download_image(tool, tmp_path / "dl.bin")
        assert (tmp_path / "dl.bin").read_bytes() == img.read_bytes() and info[
            "bytes"
        ] == img.stat().st_size
        assert srv.handle(bytes([0x22, 0xAB, 0xCD])) == bytes(
            [0x7F, 0x22, 0x31]
        )  # unknown identifier
        assert srv.handle(bytes([0x22, 0xFA])) == bytes([0x7F, 0x22, 0x13])  # bad length
        assert srv.handle(bytes([0x85, 0x01])) == bytes([0x7F, 0x85, 0x11])  # service not supported
        assert srv.handle(bytes([0x3E, 0x00]))[0] == 0x7E
    finally:
        srv.stop()
        notifier.stop()
        bus.shutdown()
        tool.shutdown()
    (e,) = _events(tmp_path / "dl.bin")
    assert (
        e["deployment"]
        and e["locked"]
        and e["precrash"]["speed_kmh"][-1] == pytest.approx(48.28, abs=0.01)
    )


def test_acu_edr_show_json_and_html(cal, tmp_path, capsys):
    img = tmp_path / "e.bin"
    assert main(["run", "frontal-30mph", "--edr-out", str(img)]) == 0
    capsys.readouterr()
    html = tmp_path / "r.html"
    assert main(["edr", "show", str(img), "--json", "--html", str(html)]) == 0
    rep = json.loads(capsys.readouterr().out)
    e = rep["events"][0]
    for k in (
        "event_number",
        "locked",
        "deployment",
        "delta_v_long_kmh",
        "max_delta_v_long_kmh",
        "time_max_delta_v_ms",
        "time_to_first_stage_ms",
        "complete",
    ):
        assert k in e
    assert len(e["delta_v_long_kmh"]) == 26
    text = html.read_text()
    assert (
        "Deployment timing" in text and "Pre-crash data" in text and "data:image/png;base64" in text
    )


def test_corrupt_image_is_a_clear_error(tmp_path):
    from firmware_model.errors import EdrStorageError

    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"xx")
    with pytest.raises(EdrStorageError):
        EdrStore(bad)


def test_edr_records_the_faults_active_during_the_event(cal, tmp_path, capsys):
    """The record's fault byte comes from the one fault table (ACU_STATUS FaultBits layout)."""
    from can_replay.inject import parse_inject

    img = tmp_path / "f.img"
    replay_pulse(
        library_pulse("frontal-35mph"),
        cal,
        {"interface": "virtual", "channel": "edr-faults"},
        ReplayOptions(realtime=False, edr_out=str(img), inject=parse_inject("crc=10,at=2")),
    )
    assert main(["edr", "show", str(img), "--json"]) == 0
    (e,) = json.loads(capsys.readouterr().out)["events"]
    assert e["faults_during_event"] == ["x timeout", "y fault"]
    clean = tmp_path / "c.img"
    assert main(["run", "frontal-30mph", "--edr-out", str(clean)]) == 0
    capsys.readouterr()
    assert main(["edr", "show", str(clean), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["events"][0]["faults_during_event"] == []


def test_r160_points_are_500_hz_at_any_module_rate(tmp_path):
    """The R160 longitudinal acceleration is sampled at 500 Hz whatever the module's rate
    (helper 29: it took every 4th sample, so at 4 kHz its 'at 500 Hz' points were 1 kHz data
    over 0-125 ms, the time axis stretched twice); a rate that is no multiple of 500 Hz is
    refused by name."""
    from dataclasses import replace

    import numpy as np

    from firmware_model.edr import EdrStore, Recorder
    from firmware_model.errors import EdrStorageError
    from firmware_model.runner import record_pulse
    from sensing import library_pulse
    from sensing.calibration import load_calibration

    cal = load_calibration()
    crossing_ms = {}
    for fs in (2000.0, 4000.0):
        c = replace(cal, module=replace(cal.module, fs_hz=fs))
        img = tmp_path / f"r{fs:g}.img"
        _, _, t0 = record_pulse(
            library_pulse("frontal-30mph"), c, EdrStore(img, fsync=False), r160=True
        )
        (rec,) = EdrStore(img).records()
        a = np.abs(np.asarray(rec.r160_accel_g))
        assert len(a) == 126
        # from the crash's time zero: the record's points are 2 ms apart from its own time zero
        start_ms = 1000.0 * (rec.wake_sample - t0) / fs
        crossing_ms[fs] = start_ms + 2.0 * int(np.argmax(a >= 20))
    # the same crash at both rates: 20 g reached at the same time, within one 2 ms point
    assert abs(crossing_ms[4000.0] - crossing_ms[2000.0]) <= 2.0, crossing_ms
    with pytest.raises(EdrStorageError, match="multiple of 500 Hz"):
        Recorder(
            EdrStore(tmp_path / "x.img"),
            replace(cal, module=replace(cal.module, fs_hz=1750.0)),
            r160=True,
        )


def test_a_pause_in_the_stream_mid_crash_does_not_cut_the_event_in_two(cal, tmp_path, monkeypatch):
    """A sender or host stall longer than CAPTURE_SILENCE_S at 60 ms into a crash, no request
    meanwhile: the capture goes on with the samples that follow, one event of the whole crash
    (helper 31: the stall committed a 'complete' record of 31.6 km/h whose delta-V stopped
    after 50 ms, and the rest of the crash made a second, phantom event)."""
    import can_replay.node as node_mod
    from can_replay.offline import CollectBus, stream

    monkeypatch.setattr(node_mod, "CAPTURE_SILENCE_S", 0.2)
    img = tmp_path / "node.bin"
    rec = Recorder(EdrStore(img), cal)
    node = FirmwareNode(CollectBus(), cal, recorder=rec).start()
    s = stream("frontal-30mph", cal)
    pause_at = (s.t0 + 0.060 * s.fs_hz) / s.fs_hz  # due time of the sample 60 ms after t0
    try:
        paused = False
        for m in s.msgs:
            if not paused and m.timestamp >= pause_at:
                node.call(lambda: None)  # every frame so far handled, then the stall
                time.sleep(0.5)
                paused = True
            node.on_message_received(m)
        node.call(lambda: None)
    finally:
        node.stop()
        rec.flush()
    (r,) = EdrStore(img).records()
    assert r.has(FLAG_COMPLETE)
    assert r.max_dv_long_dkmh > 500  # the whole crash: 54.6 km/h, not the first 50 ms' 31.6


def test_a_second_replay_after_a_restart_is_never_part_of_the_first_event(cal, tmp_path):
    """A capture stays open past a replay's data (a 150 ms record of an 8 mph barrier), and no
    pause ends it any more: the next replay (a sender restart, counters from 0) ends it. The
    35 mph crash that follows is an event of its own, its deployment in its own record (helper
    34: it was charged to the 8 mph event's record, t_first 348 ms, and locked it)."""
    from dataclasses import replace

    from can_replay.offline import CollectBus, feed, stream
    from sensing.library import library_pulse

    p = library_pulse("frontal-8mph")
    short = replace(p, accel_g=p.accel_g[:, : p.t0_index + int(0.150 * p.fs_hz)])

    def record(second: bool):
        img = tmp_path / f"{second}.bin"
        rec = Recorder(EdrStore(img), cal)
        node = FirmwareNode(CollectBus(), cal, recorder=rec)
        a = stream("a", cal, pulse=short)
        feed(node, a.msgs)
        if second:
            b = stream("frontal-35mph", cal)
            for m in b.msgs:
                m.timestamp += a.msgs[-1].timestamp + 10.0
            feed(node, b.msgs)
        rec.flush()
        return EdrStore(img).records()

    (alone,) = record(False)
    first, second = record(True)
    assert first.pack() == alone.pack() and not first.has(FLAG_LOCKED)
    assert second.event_id == 2 and second.has(FLAG_LOCKED) and second.t_first < 40


def test_a_download_during_a_capture_waits_for_its_end_and_is_the_whole_event(
    cal, tmp_path, monkeypatch
):
    """A replay into a node elsewhere stops mid-capture (the capture runs past the data): the
    node commits the capture once its stream has been silent CAPTURE_SILENCE_S, and until then
    answers the EDR's DIDs with NRC 0x22, so a retrieval never takes the half-written slot
    (helper 30: it did, reported 'power lost', no second stage, 1.6 km/h, and the module
    refused resets and clears for as long as it ran)."""
    import can_replay.node as node_mod
    from can_replay.offline import stream

    monkeypatch.setattr(node_mod, "CAPTURE_SILENCE_S", 0.3)
    img = tmp_path / "node.bin"
    bus = can.Bus(interface="virtual", channel="edr-capture")
    tool = can.Bus(interface="virtual", channel="edr-capture")
    rec = Recorder(EdrStore(img), cal)
    node = FirmwareNode(bus, cal, recorder=rec).start()
    notifier = can.Notifier(bus, [node], timeout=0.05)
    srv = UdsServer(bus, notifier, node).start()
    try:
        for m in stream("frontal-30mph", cal).msgs:
            node.on_message_received(m)
        node.call(lambda: None)  # every frame handled
        assert node.call(lambda: rec.capturing)
        assert srv.handle(bytes([0x22, 0xFA, 0x01])) == bytes([0x7F, 0x22, 0x22])
        info = download_image(tool, tmp_path / "dl.bin")  # waits for the capture's end
        assert not node.call(lambda: rec.capturing)
        assert (tmp_path / "dl.bin").read_bytes() == img.read_bytes()
        assert info["bytes"] == img.stat().st_size
        (r,) = EdrStore(img).records()
        assert r.t_second != 0xFFFF and r.has(FLAG_COMPLETE)
        assert r.max_dv_long_dkmh > 400  # the whole event: about 54 km/h
    finally:
        srv.stop()
        notifier.stop()
        node.stop()
        bus.shutdown()
        tool.shutdown()
