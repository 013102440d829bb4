"""Issue 12, "the module on the bus" (findings 1-6): the node as a hostile bus would try it.

Each regression test is named after its finding; the property tests cover the class. The rules
under test are the node's (can_replay/node.py docstring), restated here as numbers:
CONFIRM = 3 consecutive frames for a jump, RECENT = 64 counters remembered, a conflict marks the
next sample invalid and the stream faults at the third conflict in a row.
"""

from __future__ import annotations

import logging
import os
import threading
import time

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from acu.cli import main
from can_replay import codec
from can_replay.node import FAULT_BIT_STREAM, FirmwareNode
from can_replay.secoc import load_key
from can_replay.session import ReplayOptions, replay_pulse
from can_replay.uds import (
    DEV_SECURITY_SECRET,
    RID_CLEAR_ALL,
    RID_CLEAR_UNLOCKED,
    Diagnostics,
    UdsServer,
    download_image,
    security_key,
)
from firmware_model.edr import EdrStore, Recorder
from firmware_model.runner import run_pulse
from sensing.calibration import load_calibration
from sensing.library import library_pulse
from sensing.sensor import central_only
from tests.bus_harness import CollectBus, feed, sample_msg, stream

CONFIRM = 3  # restated, not imported: a changed rule must fail here
STREAM_FAULT_BIT = 0x80


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


@pytest.fixture(scope="module")
def ref(cal):
    return {n: run_pulse(library_pulse(n), cal).result for n in ("frontal-30mph", "door-slam")}


def _node(cal, recorder=None, **kw) -> tuple[FirmwareNode, CollectBus]:
    bus = CollectBus()
    return FirmwareNode(bus, cal, recorder=recorder, **kw), bus


# ---- finding 1: ECUReset mid-crash, the deploy frame first, exceptions never silent ----------


def _ms_to_msg_index(s, ms: float) -> int:
    """Index of the first frame due at or after crash time ``ms``."""
    due = (s.t0 + ms * s.fs_hz / 1000) / s.fs_hz
    return next(i for i, m in enumerate(s.msgs) if m.timestamp >= due - 1e-9)


def _replay_with_reset(cal, tmp_path, at_ms: float | None, name="frontal-30mph", lead_in_ms=0.0):
    s = stream(name, cal, lead_in_ms=lead_in_ms)
    img = tmp_path / f"edr-{at_ms}.img"
    rec = Recorder(EdrStore(img, fsync=False), cal)
    node, bus = _node(cal, recorder=rec)
    diag = Diagnostics(node)
    answer = None
    at = None if at_ms is None else _ms_to_msg_index(s, at_ms)
    for i, m in enumerate(s.msgs):
        if i == at:
            answer = diag.handle(bytes([0x11, 0x01]))
        node.on_message_received(m)
    node.flush()
    rec.flush()
    return answer, bus.deploys(), img.read_bytes(), node


def test_f01_ecu_reset_mid_crash_is_refused_and_the_deploy_frame_goes_out(cal, tmp_path, ref):
    answer, deploys, image, node = _replay_with_reset(cal, tmp_path, 8.0)
    assert answer == bytes([0x7F, 0x11, 0x22])  # conditionsNotCorrect: the module is awake
    _, clean_deploys, clean_image, _ = _replay_with_reset(cal, tmp_path, None)
    assert deploys == clean_deploys and deploys and deploys[0]["Stage1"] == 1
    assert image == clean_image
    events = [r for r in EdrStore(tmp_path / "edr-8.0.img", create=False).records()]
    assert len(events) == 1 and events[0].has(1)  # one locked deployment record
    assert node.counts["internal_errors"] == 0 and node.counts["edr_errors"] == 0


def test_f01_reset_accepted_at_rest_leaves_engine_and_recorder_consistent(cal, tmp_path):
    """A reset at rest (asleep, vehicle stopped): then a crash is recorded as one clean event."""
    img = tmp_path / "rest.img"
    rec = Recorder(EdrStore(img, fsync=False), cal)
    node, bus = _node(cal, recorder=rec)
    diag = Diagnostics(node)
    for c in range(400):  # 200 ms at rest, no vehicle frames: speed unknown is 0
        node.on_message_received(sample_msg(c, 0, ts=c / 2000))
    assert diag.handle(bytes([0x11, 0x01])) == bytes([0x51, 0x01])
    assert node.engine.k == 0 and not rec.capturing and rec.event_starts == []
    feed(node, stream("frontal-30mph", cal).msgs)
    rec.flush()
    (r,) = EdrStore(img, create=False).records()
    assert r.has(1) and r.t_first != 0xFFFF and node.counts["internal_errors"] == 0
    assert bus.deploys() and node.counts["edr_errors"] == 0


def test_f01_a_failing_recorder_never_stops_the_deploy_frame(cal, caplog, ref):
    class Broken:
        capturing = False

        def vehicle_frame(self, k, v):
            pass

        def sample(self, eng):
            raise RuntimeError("flash controller on fire")

    node, bus = _node(cal, recorder=Broken())
    with caplog.at_level(logging.ERROR, logger="can_replay.node"):
        feed(node, stream("frontal-30mph", cal).msgs)
    deploys = bus.deploys()
    assert deploys and deploys[0]["DecisionSample"] == ref["frontal-30mph"].fire_index
    assert node.counts["edr_errors"] > 0 and "flash controller on fire" in caplog.text
    st_, bits = node.state()
    assert bits & STREAM_FAULT_BIT and node.internal_fault  # a DTC, and the lamp (status)


def test_f01_an_exception_in_the_receive_path_is_counted_logged_never_silent(cal, caplog):
    node, _ = _node(cal)
    real = node.engine.step
    calls = {"n": 0}

    def flaky(*a):
        calls["n"] += 1
        if calls["n"] == 5:
            raise ValueError("bit flip in RAM")
        return real(*a)

    node.engine.step = flaky
    with caplog.at_level(logging.ERROR, logger="can_replay.node"):
        feed(node, [sample_msg(c, 0, ts=c / 2000) for c in range(20)])
    assert node.counts["internal_errors"] == 1 and "bit flip in RAM" in caplog.text
    assert node.state()[1] & FAULT_BIT_STREAM and node.counts["samples_fed"] >= 18


def test_f01_uds_requests_run_on_the_module_thread_and_a_storm_changes_no_decision(
    cal, tmp_path, ref
):
    """UDS over ISO-TP during a fast replay: every request is answered, no decision moves."""
    img = tmp_path / "storm.img"
    bus = can.Bus(interface="virtual", channel="storm", receive_own_messages=False)
    tool = can.Bus(interface="virtual", channel="storm")
    rep = can.Bus(interface="virtual", channel="storm")
    node = FirmwareNode(
        bus, cal, recorder=Recorder(EdrStore(img, fsync=False), cal), trace=True
    ).start()
    seen_threads = set()
    orig = node.call

    def spy(fn, *a, **k):
        return orig(lambda *x: (seen_threads.add(threading.current_thread().name), fn(*x))[1], *a)

    node.call = spy
    notifier = can.Notifier(bus, [node], timeout=0.05)
    srv = UdsServer(bus, notifier, node).start()
    stop = threading.Event()
    answers = []

    def storm():
        while not stop.is_set():
            info = download_image(tool, tmp_path / "dl.img")
            answers.append(info["bytes"])

    t = threading.Thread(target=storm)
    t.start()
    try:
        s = stream("frontal-30mph", cal)
        for m in s.msgs:
            rep.send(m)
            time.sleep(0.0002)
        deadline = time.time() + 10
        while node.processed < len(s.msgs) and time.time() < deadline:
            time.sleep(0.01)
    finally:
        stop.set()
        t.join(30)
        during = set(seen_threads)
        srv.stop()
        notifier.stop()
        node.stop()
        for b in (bus, tool, rep):
            b.shutdown()
    res = node.result(s.t0)
    assert answers and res.ttf_ms == ref["frontal-30mph"].ttf_ms
    assert during == {"acu-module"} and node.counts["internal_errors"] == 0
    # no trace value moved either: every internal signal of every sample, as `acu run` has it
    clean = run_pulse(library_pulse("frontal-30mph"), cal, engine="reference", trace=True)
    assert np.array_equal(np.array(node.engine.trace, dtype=np.int64), clean.trace)


# ---- finding 2: a forged jump is an outlier, not 32,000 samples of history -------------------


def _inject(msgs, at: int, forged: can.Message) -> list:
    return msgs[:at] + [forged] + msgs[at:]


@pytest.mark.parametrize("offset", [32000, 100, 1, -100, -30000])
def test_f02_one_frame_far_ahead_or_behind_is_dropped_and_the_crash_deploys(cal, ref, offset):
    s = stream("frontal-30mph", cal)
    at = _ms_to_msg_index(s, -2.0)
    counter = codec.decode_sample(bytes(s.msgs[at].data)).counter
    forged = sample_msg((counter + offset) & 0xFFFF, 0, ts=s.msgs[at].timestamp)
    node, bus = _node(cal)
    feed(node, _inject(s.msgs, at, forged))
    res = node.result(s.t0)
    assert res.fire_index == ref["frontal-30mph"].fire_index  # the same sample as without it
    assert node.counts["outliers"] == 1 and node.counts["frames_lost"] == 0
    assert res.faults == []


def test_f02_a_real_gap_confirmed_by_three_frames_is_a_loss_and_faults(cal):
    node, _ = _node(cal)
    msgs = [sample_msg(c, 0, ts=c / 2000) for c in range(50)]
    msgs += [sample_msg(c, 0, ts=c / 2000) for c in range(90, 90 + CONFIRM)]
    feed(node, msgs)
    assert node.counts["frames_lost"] == 40 and node.engine.fe_x.fault == "timeout"


# ---- finding 3: a second sender, an old recording, SecOC -----------------------------------


@pytest.mark.parametrize("forger_first", [False, True])
def test_f03_a_shadow_sender_one_counter_ahead_never_hijacks_the_stream(cal, forger_first):
    """The legitimate stream is at rest; a second sender sends a crash one counter ahead. Sent
    right after each legitimate frame, its frames conflict with the next legitimate one: the
    module faults. Sent before, they are lone jumps: outliers, dropped."""
    crash = stream("frontal-35mph", cal, vehicle=False).msgs
    node, bus = _node(cal)
    msgs = [sample_msg(c, 0, ts=c / 2000) for c in range(200)]
    for i, fm in enumerate(crash):
        c = 200 + i
        f = codec.decode_sample(bytes(fm.data))
        pair = [sample_msg(c, 0, ts=c / 2000), sample_msg(c + 1, f.x, f.y, ts=c / 2000 + 1e-5)]
        msgs += pair[::-1] if forger_first else pair
    feed(node, msgs)
    assert not bus.deploys()
    if forger_first:
        assert node.counts["outliers"] >= len(crash) - 1 and node.stream_fault is None
    else:
        assert node.stream_fault == "conflict" and node.counts["conflicts"] >= 2
        assert node.state()[0] == 3  # status: fault


def test_f03_an_old_recording_replayed_into_a_running_stream_is_not_a_restart(cal):
    node, bus = _node(cal)
    rest = [sample_msg(c, 0, ts=c / 2000) for c in range(5000)]
    feed(node, rest)
    crash = stream("frontal-35mph", cal, vehicle=False).msgs
    msgs = []
    for i, m in enumerate(crash):  # the recording (counters from 0) beside the live stream
        c = 5000 + i
        m.timestamp = c / 2000
        msgs += [m, sample_msg(c, 0, ts=c / 2000 + 1e-5)]
    feed(node, msgs)
    assert not bus.deploys() and node.counts["restarts"] == 0
    assert node.counts["restarts_refused"] + node.counts["outliers"] > 0


def test_f03_a_sender_restart_after_silence_is_accepted(cal, ref):
    node, bus = _node(cal)
    feed(node, [sample_msg(c, 0, ts=c / 2000) for c in range(5000)])
    s = stream("frontal-30mph", cal, vehicle=False)
    for m in s.msgs:
        m.timestamp += 10.0  # ten seconds later, from counter 0
    feed(node, s.msgs)
    assert node.counts["restarts"] == 1 and bus.deploys()


def _after_a_restart(cal, first: str, name: str, lead_in_ms: float = 0.0):
    """``first``'s stream, then ten seconds later ``name``'s (counters from 0 again) into one
    node not power-cycled; and ``name``'s alone into a fresh node. Both with their satellite
    frames and coding. Returns (node, its sample index at the second stream's time zero,
    fresh node, the fresh node's)."""
    from sensing.analysis import get_pulse

    node, _ = _node(cal, belted=None)
    a = stream(first, cal, pulse=get_pulse(first), lead_in_ms=lead_in_ms)
    feed(node, a.msgs)
    b = stream(name, cal, pulse=get_pulse(name))
    for m in b.msgs:
        m.timestamp += a.msgs[-1].timestamp + 10.0
    k_before = node.engine.k
    feed(node, b.msgs)
    fresh, _ = _node(cal, belted=None)
    feed(fresh, stream(name, cal, pulse=get_pulse(name)).msgs)
    return node, k_before + b.t0, fresh, b.t0


@pytest.mark.parametrize("name", ["mm-small-car-8mph", "frontal-30mph"])
def test_f03_a_restart_keeps_the_upfront_satellite_s_samples_sent_while_it_was_confirmed(cal, name):
    """The satellite frames of the three central frames that confirm a sender restart came
    'behind' the old stream and were dropped as late: the satellite's timeout latched, and the
    crash was decided central-only (the 8 mph barrier fired at 25.0 ms, frontal-30mph at 12.5
    for 10.0; helper 31). A restart's satellite samples are its own: as a fresh node decides."""
    node, t0, fresh, t0_fresh = _after_a_restart(cal, "door-slam", name)
    r, r0 = node.engine.result(t0), fresh.engine.result(t0_fresh)
    assert node.counts["restarts"] == 1
    assert node.counts["ufs_late"] == 0 and node.counts["ufs_missing"] == 0
    assert r.upfront == "healthy"
    assert (r.deployed, r.ttf_ms) == (r0.deployed, r0.ttf_ms)


@pytest.mark.parametrize("lead_in_ms", [0.0, 60.0, 100.0])
def test_f03_a_restart_keeps_the_lateral_samples_sent_while_it_was_confirmed(cal, lead_in_ms):
    """The same for the lateral frames: after a restart every lateral channel latched its
    timeout and side-mdb-54kmh did not fire (a fresh node fires thorax and curtain left at
    1.5 ms). LAT_SAMPLE's counter has 8 bits: the old stream ending at counter 280, 400 or
    480 (low byte 24, 144, 224) places the new stream's first frames behind, or ahead of, the
    old position (helper 34: the take-back held only for the first)."""
    node, t0, fresh, t0_fresh = _after_a_restart(
        cal, "side-misuse-door-slam", "side-mdb-54kmh", lead_in_ms
    )
    lat, lat0 = node.lat.engine.result(t0), fresh.lat.engine.result(t0_fresh)
    assert node.counts["lat_late"] == 0 and node.counts["lat_missing"] == 0
    assert all(fe.fault is None for fe in node.lat.engine.fe.values())
    assert lat.to_json()["outputs"] == lat0.to_json()["outputs"]
    assert lat0.to_json()["outputs"]["thorax_left"] == 1.5


def test_f03_a_restart_after_an_old_stream_past_counter_32768_is_a_restart(cal):
    """17 s of a first stream (counter 34,640), then a replay from counter 0: the jump looked
    forward (30,896 frames 'lost'), 64 missing samples were fed, the satellite's timeout
    latched and frontal-30mph did not fire (helper 34's case, found on the way)."""
    node, t0, fresh, t0_fresh = _after_a_restart(cal, "door-slam", "frontal-30mph", 17_000.0)
    r, r0 = node.engine.result(t0), fresh.engine.result(t0_fresh)
    assert node.counts["restarts"] == 1 and node.counts["resyncs"] == 0
    assert node.counts["ufs_missing"] == 0 and r.upfront == "healthy"
    assert (r.deployed, r.ttf_ms) == (r0.deployed, r0.ttf_ms) == (True, 10.0)


def test_f03_satellite_frames_behind_a_running_stream_stay_late(cal):
    """What came behind the stream is taken back only by a confirmed restart: frames of
    counters already fed, with the stream going on, are late and never fed."""
    from sensing.analysis import get_pulse

    node, _ = _node(cal, belted=None)
    s = stream("frontal-30mph", cal, pulse=get_pulse("frontal-30mph"))
    ufs = [m for m in s.msgs if m.arbitration_id == codec.ID_UFS_SAMPLE]
    feed(node, s.msgs)
    late = node.counts["ufs_late"]
    feed(node, ufs[:5])  # replayed satellite frames of samples long fed
    assert node.counts["ufs_late"] == late + 5
    assert node.counts["restarts"] == 0


def _key(tmp_path):
    k = tmp_path / "secoc.key"
    k.write_text(os.urandom(16).hex() + "\n")
    return k, load_key(k)


def test_f03_secoc_rejects_spoofed_forged_and_replayed_frames(cal, tmp_path):
    _, key = _key(tmp_path)
    # no VEHICLE_STATE frames: no coding, no satellite frames, central-only
    s = stream("frontal-30mph", cal, vehicle=False, secoc_key=key)
    p = library_pulse("frontal-30mph")
    central = run_pulse(central_only(p), cal).result
    node, bus = _node(cal, secoc_key=key)
    spoof = sample_msg(5, 20000 // 8)  # plain frames: not taken with a key
    forged_key = os.urandom(16)
    forged = can.Message(
        arbitration_id=codec.ID_SAMPLES_FD_AUTH,
        data=codec.encode_samples_fd_auth(3, 0, [1000] * 12, [0] * 12, 2**40, forged_key),
        is_extended_id=False,
        is_fd=True,
    )
    feed(node, [spoof, forged] + s.msgs + s.msgs[:5])  # and a replay of the first five
    res = node.result(s.t0)
    assert res.fire_index == central.fire_index and res.upfront == "not fitted"
    assert node.counts["unauthenticated"] == 1 and node.counts["mac_errors"] == 1
    assert node.counts["freshness_errors"] == 5


def test_f03_secoc_over_the_virtual_bus_with_the_cli(cal, tmp_path, acu_json, ref):
    k, _ = _key(tmp_path)
    out = acu_json(
        "replay", "frontal-30mph", "--fast", "--json", "--channel", "secoc", "--secoc-key", str(k)
    )
    assert out["deployed"] and out["ttf_ms"] == ref["frontal-30mph"].ttf_ms
    assert out["can"]["secoc"] and out["can"]["node"]["mac_errors"] == 0


def test_f03_secoc_key_file_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "k"
    bad.write_text("not a key")
    for path in (bad, tmp_path / "missing"):
        assert main(["replay", "frontal-30mph", "--fast", "--secoc-key", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--secoc-key" in err


# ---- finding 4: an extended frame is not the standard frame -----------------------------------


def test_f04_extended_frame_with_id_0x80_is_not_a_sample_frame(cal):
    node, _ = _node(cal)
    msgs = []
    for c in range(10):
        m = sample_msg(c, 100)
        m.is_extended_id = True
        msgs.append(m)
    feed(node, msgs)
    assert node.counts["samples_fed"] == 0 and node.counts["foreign_ids"] == 10


def test_f04_fd_flag_and_remote_frames_are_format_errors(cal):
    node, _ = _node(cal)
    m = sample_msg(0, 0)
    m.is_fd = True
    r = can.Message(
        arbitration_id=codec.ID_SAMPLE, is_remote_frame=True, dlc=8, is_extended_id=False
    )
    feed(node, [m, r])
    assert node.counts["format_errors"] == 2 and node.counts["samples_fed"] == 0


# ---- finding 5: UDS security access, clearing records, suppress bit, functional --------------


def _diag_with_records(cal, tmp_path, names=("frontal-8mph", "frontal-30mph")):
    img = tmp_path / "sec.img"
    rec = Recorder(EdrStore(img, fsync=False), cal)
    node, _ = _node(cal, recorder=rec)
    for n in names:
        feed(node, stream(n, cal, vehicle=False).msgs)
        rec.flush()
        node.power_cycle()
    return Diagnostics(node, clock=lambda: clock[0]), rec


clock = [1000.0]


def _unlock(diag) -> None:
    assert diag.handle(bytes([0x10, 0x03]))[:2] == bytes([0x50, 0x03])
    seed = diag.handle(bytes([0x27, 0x01]))
    assert seed[:2] == bytes([0x67, 0x01]) and len(seed) == 6
    assert diag.handle(bytes([0x27, 0x02]) + security_key(DEV_SECURITY_SECRET, seed[2:])) == bytes(
        [0x67, 0x02]
    )


def test_f05_security_access_seed_key_attempts_and_delay(cal, tmp_path):
    diag, _ = _diag_with_records(cal, tmp_path, names=())
    assert diag.handle(bytes([0x27, 0x01])) == bytes([0x7F, 0x27, 0x7F])  # default session
    diag.handle(bytes([0x10, 0x03]))
    assert diag.handle(bytes([0x27, 0x02, 1, 2, 3, 4])) == bytes([0x7F, 0x27, 0x24])  # no seed
    for expected in (0x35, 0x35, 0x36):
        diag.handle(bytes([0x27, 0x01]))
        assert diag.handle(bytes([0x27, 0x02, 0, 0, 0, 0])) == bytes([0x7F, 0x27, expected])
    assert diag.handle(bytes([0x27, 0x01])) == bytes([0x7F, 0x27, 0x37])  # delay running
    clock[0] += 10.5
    diag.handle(bytes([0x3E, 0x00]))  # keep the session (S3 5 s)
    _unlock(diag)
    assert diag.handle(bytes([0x27, 0x01])) == bytes([0x67, 0x01, 0, 0, 0, 0])  # unlocked


def test_f05_clearing_unlocked_records_needs_security_and_never_clears_locked(cal, tmp_path):
    diag, rec = _diag_with_records(cal, tmp_path)
    before = [s.record for s in rec.store.slots() if s.record is not None]
    assert sorted(r.has(1) for r in before) == [False, True]
    req = bytes([0x31, 0x01]) + RID_CLEAR_UNLOCKED.to_bytes(2, "big")
    assert diag.handle(req) == bytes([0x7F, 0x31, 0x7F])  # not in the default session
    diag.handle(bytes([0x10, 0x03]))
    assert diag.handle(req) == bytes([0x7F, 0x31, 0x33])  # securityAccessDenied
    _unlock(diag)
    all_ = bytes([0x31, 0x01]) + RID_CLEAR_ALL.to_bytes(2, "big")
    assert diag.handle(all_) == bytes([0x7F, 0x31, 0x22])  # a locked record: never
    assert diag.handle(req) == bytes([0x71, 0x01, 0x0E, 0x01, 1, 1])  # 1 cleared, 1 kept
    (left,) = [s.record for s in rec.store.slots() if s.record is not None]
    assert left.has(1) and left.event_id == [r for r in before if r.has(1)][0].event_id


def test_f05_suppress_positive_response_and_functional_requests(cal, tmp_path):
    diag, _ = _diag_with_records(cal, tmp_path, names=())
    assert diag.handle(bytes([0x3E, 0x80])) is None
    assert diag.handle(bytes([0x3E, 0x00])) == bytes([0x7E, 0x00])
    assert diag.handle(bytes([0x3E, 0x00]), functional=True) == bytes([0x7E, 0x00])
    ident = diag.handle(bytes([0x22, 0xF1, 0x90]), functional=True)
    assert ident[:3] == bytes([0x62, 0xF1, 0x90]) and b"ACU" in ident
    assert diag.handle(bytes([0x22, 0xFA, 0x00]), functional=True) is None  # 0x31: not sent
    assert diag.handle(bytes([0x11, 0x01]), functional=True) is None  # not functional
    assert diag.handle(bytes([0x85, 0x01]), functional=True) is None
    assert diag.handle(bytes([0x85, 0x01])) == bytes([0x7F, 0x85, 0x11])


def test_f05_functional_requests_over_isotp_on_0x7df(cal):
    import isotp

    bus = can.Bus(interface="virtual", channel="functional")
    tool = can.Bus(interface="virtual", channel="functional")
    node = FirmwareNode(bus, cal).start()
    notifier = can.Notifier(bus, [node], timeout=0.05)
    srv = UdsServer(bus, notifier, node).start()
    tn = can.Notifier(tool, [], timeout=0.05)
    addr = isotp.Address(isotp.AddressingMode.Normal_11bits, rxid=0x7E8, txid=0x7DF)
    stack = isotp.NotifierBasedCanStack(tool, tn, address=addr, params={"tx_padding": 0xCC})
    stack.start()
    try:
        stack.send(bytes([0x3E, 0x00]))
        assert stack.recv(block=True, timeout=3) == bytes([0x7E, 0x00])
    finally:
        stack.stop()
        tn.stop()
        srv.stop()
        notifier.stop()
        node.stop()
        bus.shutdown()
        tool.shutdown()


# ---- finding 6: option values that hung, crashed or were silently ignored --------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["--inject", "delay=3:inf"],
        ["--inject", "delay=1:1e9"],
        ["--inject", "at=nan,drop=1"],
        ["--inject", "stuck=inf"],
        ["--inject", "counter_freeze=nan"],
        ["--inject", "delay=3:nan"],
        ["--inject", "every=nan,drop=1"],
        ["--inject", "drop=1000000"],
        ["--speed", "0"],
        ["--speed", "-1"],
        ["--speed", "nan"],
        ["--loops", "-1"],
        ["--loops", "0"],
        ["--lead-in-ms", "-100"],
        ["--lead-in-ms", "nan"],
    ],
)
def test_f06_bad_replay_options_are_one_line_errors(argv, capsys):
    assert main(["replay", "frontal-30mph", "--fast", "--channel", "f06", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and err.startswith("acu replay: error")


def test_f06_injection_with_fd_is_applied_not_ignored(cal):
    out = replay_pulse(
        library_pulse("frontal-30mph"),
        cal,
        {"interface": "virtual", "channel": "f06fd", "fd": True},
        ReplayOptions(
            realtime=False,
            fd=True,
            inject=__import__("can_replay.inject", fromlist=["parse_inject"]).parse_inject(
                "drop=20,at=2"
            ),
        ),
    )
    assert out["can"]["frames_lost"] >= 14 and not out["deployed"]
    assert any(f["fault"] == "timeout" for f in out["faults"])


# ---- properties: forged frames, resets at every millisecond -----------------------------------


def _forged(draw, counter_near: int) -> can.Message:
    kind = draw(st.sampled_from(["near", "random", "id", "dlc", "ext"]))
    if kind == "near":
        c = (counter_near + draw(st.integers(-3, 3))) & 0xFFFF
    else:
        c = draw(st.integers(0, 0xFFFF))
    x = draw(st.integers(-2048, 2047))
    m = sample_msg(c, x, draw(st.integers(-2048, 2047)), alive=draw(st.integers(0, 15)))
    if kind == "id":
        m.arbitration_id = draw(st.sampled_from([0x081, 0x082, 0x200, 0x010, 0x7E0, 0x123]))
    elif kind == "dlc":
        m.data = m.data[: draw(st.integers(0, 7))]
        m.dlc = len(m.data)
    elif kind == "ext":
        m.is_extended_id = True
    return m


@st.composite
def _attacked(draw, name: str, cal):
    s = stream(name, cal)
    msgs = list(s.msgs)
    per_10ms = int(s.fs_hz / 100)
    out = []
    sample_i = 0
    slots = set()
    for block in range(0, s.n_samples, per_10ms):
        if draw(st.booleans()):
            slots.add(block + draw(st.integers(0, per_10ms - 1)))
    # the start-up window (the first CONFIRM frames define the stream) is trusted, as the node's
    # docstring states: a frame forged just before the stream's first one cannot be told apart
    slots = {s_ for s_ in slots if s_ > CONFIRM}
    for m in msgs:
        if m.arbitration_id == codec.ID_SAMPLE:
            if sample_i in slots:
                f = _forged(draw, sample_i)
                f.timestamp = m.timestamp - 1e-5
                out.append(f)
            sample_i += 1
        out.append(m)
    return s, out


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_property_forged_frames_never_fire_a_must_not_fire_stream(cal, data):
    s, msgs = data.draw(_attacked("door-slam", cal))
    node, bus = _node(cal)
    feed(node, msgs)
    assert not bus.deploys()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_property_a_must_fire_stream_with_one_forged_frame_per_10ms_deploys_within_1ms(
    cal, ref, data
):
    s, msgs = data.draw(_attacked("frontal-30mph", cal))
    node, bus = _node(cal)
    feed(node, msgs)
    res = node.result(s.t0)
    clean = ref["frontal-30mph"]
    assert res.deployed and abs(res.ttf_ms - clean.ttf_ms) <= 1.0


def test_property_ecu_reset_at_every_millisecond_is_refused_or_changes_nothing(cal, tmp_path):
    _, clean_deploys, clean_image, _ = _replay_with_reset(cal, tmp_path, None)
    refused = 0
    for ms in range(-10, 101):
        answer, deploys, image, _ = _replay_with_reset(cal, tmp_path, float(ms))
        if answer == bytes([0x7F, 0x11, 0x22]):
            refused += 1
        else:
            assert answer == bytes([0x51, 0x01])
        assert deploys == clean_deploys and image == clean_image, f"reset at {ms} ms"
    assert refused == 111  # the vehicle moves (48 km/h) or the algorithm is awake throughout


def test_exit_codes_log_mf4_without_asammdf_names_the_extra(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "asammdf", None)  # as on an install without the extra
    out = tmp_path / "x.mf4"
    assert main(["replay", "frontal-30mph", "--fast", "--channel", "mf4", "--log", str(out)]) == 2
    err = capsys.readouterr().err
    assert "acu-emulator[mf4]" in err and err.count("\n") == 1
    trace = tmp_path / "t.mf4"
    assert main(["run", "frontal-30mph", "--trace", str(trace)]) == 2
    err = capsys.readouterr().err
    assert "acu-emulator[mf4]" in err and err.count("\n") == 1


def test_exit_codes_log_with_an_unknown_suffix_is_one_line(tmp_path, capsys):
    out = tmp_path / "x.unknown"
    assert main(["replay", "frontal-30mph", "--fast", "--channel", "sfx", "--log", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("acu replay: error: --log") and err.count("\n") == 1


def test_f12_frame_layout_check_is_not_an_assert_and_holds_under_python_O():
    """codec._check_layouts raised AssertionError, which ``python -O`` removes."""
    import subprocess
    import sys

    code = (
        "import struct, can_replay.codec as c\n"
        "c._SAMPLE = struct.Struct('>BBHhh')  # big endian: not the DBC's layout\n"
        "try:\n    c._check_layouts()\nexcept c.LayoutError as e:\n    print('LayoutError', e)\n"
    )
    out = subprocess.run([sys.executable, "-O", "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("LayoutError ACC_SAMPLE"), out.stderr
