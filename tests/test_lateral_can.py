"""The lateral module (side impact, rollover) on the bus: LAT_SAMPLE and ACU_DEPLOY_LAT (DBC,
codec), the variant coding in VEHICLE_STATE, the replayer's frames, the node's alignment by
sample counter, the lateral fault bits of ACU_STATUS, log replay, and the EDR's lateral event
(format 3) downloaded over UDS. The reference everywhere is ``acu run``
(``firmware_model.runner.run_pulse(...).lateral``) on the same pulse.

Rollover: a synthetic roll (``rollover_pulse``: the roll rate ramping to 250 deg/s with
-0.8 g lateral, which the shipped calibration fires on), and the rollover library's pulses
(``sensing.rollover_library.ROLLOVER_LIBRARY``, by ``get_pulse``)."""

import logging

import can
import cantools
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from acu.edr_report import event_json, html_view, image_report, text_report
from can_replay import codec
from can_replay.errors import FrameError
from can_replay.inject import parse_inject
from can_replay.lateral_rx import LAT_AHEAD, coding_from_vehicle, coding_signals
from can_replay.logreplay import read_log, replay_log
from can_replay.node import FirmwareNode
from can_replay.offline import CollectBus, feed, stream
from can_replay.session import ReplayOptions, replay_pulse
from can_replay.uds import UdsServer, download_image
from firmware_model.edr import EdrStore, Recorder
from firmware_model.edr.record import (
    NO_TIME,
    ROLL_POINTS,
    T0_CAUSES,
    EventRecord,
    unpack,
)
from firmware_model.edr.storage import HEADER_SIZE, IMAGE_SIZE, analyse_image
from firmware_model.errors import EdrStorageError
from firmware_model.lateral import LATERAL_OUTPUTS
from firmware_model.lateral.engine import CHANNELS
from firmware_model.runner import run_pulse
from sensing.analysis import get_pulse
from sensing.calibration import load_calibration
from sensing.library import library_pulse
from sensing.pulse import Pulse, PulseMeta
from sensing.rollover_library import ROLLOVER_LIBRARY
from sensing.sensor import GYRO_SENSOR, SIDE_SENSOR

# acu.dbc's LAT_SAMPLE, restated (not read back from the DBC): central Z at the central ADC's
# LSB in 16 bits, the gyro's 12-bit code, the B-pillar satellites' 10-bit codes
LSB_Z, LSB_P, LSB_S = 0.05859375, 0.146484375, 0.46875
SIDE_CRASHES = ("side-mdb-54kmh", "side-iihs-40kmh")


def rollover_pulse(name: str = "roll-synthetic", direction: int = 1, fs: float = 2000.0) -> Pulse:
    """0.5 s at rest, then the roll rate ramping at 400 deg/s^2 to 250 deg/s (with a 3 deg/s
    ripple: a real gyro is never constant, so no stuck fault) and -0.8 g lateral (the vehicle
    rolls to the right, ``direction`` 1; -1 mirrors it); Z at 1 g."""
    n0, n = int(0.5 * fs), int(1.1 * fs)
    t = (np.arange(n) - n0) / fs
    rate = np.clip(400.0 * t, 0.0, 250.0)
    rate = rate + np.where(rate > 20.0, 3.0 * np.sin(2 * np.pi * 7.0 * t), 0.0)
    y = np.where(t >= 0, -0.8 * direction, 0.0)
    return Pulse(
        np.vstack([y, np.ones(n), direction * rate]),
        fs,
        PulseMeta(name=name, kind="rollover", expected="must-fire"),
        t0_index=n0,
        channel_names=("y", "z", "roll_rate_dps"),
    )


def offset_then_rollover(gap_s: float = 0.7) -> Pulse:
    """The offset crash odb40-35mph (x, y, ufs), ``gap_s`` at rest, then ``rollover_pulse``'s
    roll: one power cycle, two events."""
    a = library_pulse("odb40-35mph")
    fs = a.fs_hz
    roll = rollover_pulse(fs=fs)
    n_gap, n_roll = int(gap_s * fs), roll.n_samples
    n = a.n_samples + n_gap + n_roll
    ch = {c: np.concatenate([a.channel(c), np.zeros(n_gap + n_roll)]) for c in a.channel_names}
    tail = slice(a.n_samples + n_gap, n)
    ch["y"] = ch["y"] if "y" in ch else np.zeros(n)
    ch["y"][tail] = roll.channel("y")
    ch["z"] = np.ones(n)
    ch["roll_rate_dps"] = np.zeros(n)
    ch["roll_rate_dps"][tail] = roll.channel("roll_rate_dps")
    names = (
        *a.channel_names,
        *(c for c in ("y", "z", "roll_rate_dps") if c not in a.channel_names),
    )
    return Pulse(
        np.vstack([ch[c] for c in names]),
        fs,
        PulseMeta(name="odb40-35mph-then-rollover"),
        t0_index=a.t0_index,
        channel_names=names,
    )


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


def vbus(name: str) -> dict:
    return {"interface": "virtual", "channel": f"lat-{name}"}


def pulse_of(name: str) -> Pulse:
    return rollover_pulse() if name == "roll-synthetic" else get_pulse(name)


@pytest.fixture(scope="module")
def runs(cal):
    """``acu run`` (its default, the fast engine) of every pulse the tests replay."""
    names = (*SIDE_CRASHES, "side-misuse-door-slam", "roll-synthetic")
    return {n: run_pulse(pulse_of(n), cal) for n in names}


def _same_lateral(out: dict, run) -> None:
    """A replay's lateral decision against ``acu run``'s, every key of its JSON; and the frontal
    module's decision (held at X = 0 g for a side or rollover pulse) alike."""
    want = run.lateral.to_json()
    got = {k: v for k, v in out["lateral"].items() if k != "required_ms"}
    assert got == want
    ref = run.result.to_json("x", None, "reference")
    assert (out["deployed"], out["ttf_ms"], out["stages"]) == (
        ref["deployed"],
        ref["ttf_ms"],
        ref["stages"],
    )


# ---- DBC and codec -------------------------------------------------------------------------


def test_dbc_lateral_frames_ids_priority_and_layout():
    db = cantools.database.load_file(codec.dbc_path(), strict=True)
    lat = db.get_message_by_name("LAT_SAMPLE")
    assert lat.frame_id == codec.ID_LAT_SAMPLE == 0x084 and lat.length == 8 and not lat.is_fd
    assert lat.senders == ["LATERAL"]
    # after the central and the upfront satellite's sample frames, before every low-rate frame
    ufs = db.get_message_by_name("UFS_SAMPLE").frame_id
    assert ufs < lat.frame_id < db.get_message_by_name("VEHICLE_STATE").frame_id
    want = {  # name: (start, length, scale)
        "SampleCounter": (8, 8, 1),
        "AccelZ": (16, 16, LSB_Z),
        "RollRate": (32, 12, LSB_P),
        "AccelSL": (44, 10, LSB_S),
        "AccelSR": (54, 10, LSB_S),
    }
    for name, (start, length, scale) in want.items():
        s = lat.get_signal_by_name(name)
        assert (s.start, s.length, s.scale) == (start, length, scale), name
        assert s.is_signed == (name != "SampleCounter")
    assert LSB_P == GYRO_SENSOR.lsb_g and LSB_S == SIDE_SENSOR.lsb_g
    assert GYRO_SENSOR.bits <= 12 and SIDE_SENSOR.bits <= 10  # every code fits its field
    dep = db.get_message_by_name("ACU_DEPLOY_LAT")
    assert dep.frame_id == codec.ID_DEPLOY_LAT == 0x011 and dep.senders == ["ACU"]
    assert db.get_message_by_name("ACU_DEPLOY").frame_id < dep.frame_id < 0x080
    assert {s.name for s in dep.signals} >= {
        "ThoraxLeft",
        "CurtainLeft",
        "ThoraxRight",
        "CurtainRight",
        "RollPretensioners",
        "RollDirection",
        "DecisionSample",
        "FiredNow",
        "SidePath",
        "RolloverPath",
        "RollAngle",
    }
    vs = db.get_message_by_name("VEHICLE_STATE")
    for name, bit in (
        ("LateralYFitted", 12),
        ("CentralZFitted", 44),
        ("SideLeftFitted", 45),
        ("SideRightFitted", 46),
        ("GyroFitted", 47),
    ):
        assert (vs.get_signal_by_name(name).start, vs.get_signal_by_name(name).length) == (bit, 1)
    status = db.get_message_by_name("ACU_STATUS")
    for i, name in enumerate(
        ("LatYFault", "LatZFault", "SideLeftFault", "SideRightFault", "GyroFault")
    ):
        assert status.get_signal_by_name(name).start == 26 + i
    # own E2E data IDs: no sample frame's payload passes as another's
    assert not set(codec.LAT_IDS) & (set(codec.SAMPLE_IDS) | set(codec.UFS_IDS))


@given(
    st.integers(0, 0xFFFF),
    st.integers(-32768, 32767),
    st.integers(-2048, 2047),
    st.integers(-512, 511),
    st.integers(-512, 511),
)
def test_lat_codec_matches_cantools(counter, z, p, sl, sr):
    data = codec.encode_lat_sample(counter, z, p, sl, sr)
    assert codec.decode_lat_sample(data) == codec.LatFrame(counter & 0xFF, z, p, sl, sr)
    d = codec.database().decode_message(codec.ID_LAT_SAMPLE, data)
    assert d["SampleCounter"] == counter & 0xFF
    assert (d["AccelZ"], d["RollRate"], d["AccelSL"], d["AccelSR"]) == pytest.approx(
        (z * LSB_Z, p * LSB_P, sl * LSB_S, sr * LSB_S)
    )


@given(st.integers(0, 255), st.integers(-2048, 2047), st.integers(0, 63))
def test_any_single_bit_error_in_a_lat_frame_is_a_crc_error(counter, p, bit):
    data = bytearray(codec.encode_lat_sample(counter, 17, p, -3, 4))
    data[bit // 8] ^= 1 << (bit % 8)
    with pytest.raises(FrameError) as e:
        codec.decode_lat_sample(bytes(data))
    assert e.value.kind == "crc"


@given(st.binary(min_size=0, max_size=16))
def test_fuzzed_lat_frames_decode_or_raise_frame_error(data):
    try:
        f = codec.decode_lat_sample(data)
    except FrameError as e:
        assert e.kind in ("dlc", "crc")
    else:  # a frame that passes its CRC re-encodes to the same bytes
        assert codec.encode_lat_sample(f.counter, f.z, f.p, f.sl, f.sr) == data


def test_lat_frame_length_range_and_masquerade():
    with pytest.raises(FrameError, match="dlc"):
        codec.decode_lat_sample(codec.encode_lat_sample(1, 0, 0, 0, 0)[:6])
    # a central sample frame's bytes (its own data IDs) do not pass as a lateral one
    with pytest.raises(FrameError, match="crc"):
        codec.decode_lat_sample(codec.encode_sample(7, 7, 100, 0))
    for args in ((0, 0, 2048, 0, 0), (0, 0, 0, 512, 0), (0, 0, 0, 0, -513), (0, 40000, 0, 0, 0)):
        with pytest.raises(ValueError, match="outside"):  # never wrapped into another value
            codec.encode_lat_sample(*args)


def test_bus_load_with_the_lateral_frames():
    # ACC_SAMPLE and LAT_SAMPLE 111..135 bits, UFS_SAMPLE 95..115 bits, 2000 of each a second
    assert codec.bus_load_percent(0, 8, 1_000_000, lat_frames_per_s=2000) == pytest.approx(
        (22.2, 27.0)
    )
    full = codec.bus_load_percent(2000, 8, 500_000, 2000, 2000)
    assert full == pytest.approx((126.8, 154.0))  # does not fit a 500 kbit/s bus
    assert codec.bus_load_percent(2000, 8, 1_000_000, 2000, 2000) == pytest.approx((63.4, 77.0))
    # the central stream on CAN FD: the classic satellite frames alone at 500 kbit/s
    assert codec.bus_load_percent(0, 8, 500_000, 2000, 2000) == pytest.approx((82.4, 100.0))


def test_vehicle_state_carries_the_lateral_coding():
    fitted = {"y": True, "z": False, "sat_left": True, "sat_right": True, "gyro": False}
    fitted |= {"door_left": True, "door_right": False}
    data = codec.encode_message(codec.ID_VEHICLE, 3, BeltDriver=1, **coding_signals(fitted))
    d = codec.decode_message(codec.ID_VEHICLE, data)
    assert coding_from_vehicle(d) == fitted and d["BeltDriver"] == 1
    # a VEHICLE_STATE of before the lateral module (all zero there): nothing coded
    old = codec.decode_message(codec.ID_VEHICLE, codec.encode_message(codec.ID_VEHICLE, 3))
    assert not any(coding_from_vehicle(old).values())


def test_status_frame_layout_with_the_lateral_faults():
    data = codec.encode_status(5, 2, 0x41, 1, 4321, 17, 0, 0b10101)
    d = codec.decode_message(codec.ID_STATUS, data)
    assert (d["LatYFault"], d["LatZFault"], d["SideLeftFault"]) == (1, 0, 1)
    assert (d["SideRightFault"], d["GyroFault"], d["UpfrontFault"]) == (0, 1, 0)


# ---- replay over the virtual bus = acu run -------------------------------------------------


SECOC_KEY = bytes(range(16))


@pytest.mark.parametrize("mode", ["classic", "secoc"])
@pytest.mark.parametrize("name", [*SIDE_CRASHES, "roll-synthetic"])
def test_fast_replay_of_a_side_crash_and_a_rollover_equals_acu_run(cal, runs, name, mode):
    """Over the virtual bus, unauthenticated (ACC_SAMPLE, LAT_SAMPLE) and with SecOC
    (``--fd --secoc-key``: ACC_SAMPLES_FD_AUTH of 12 samples, LAT_SAMPLES_FD_AUTH of 6): the
    lateral decision of ``acu run``, key for key."""
    key = SECOC_KEY if mode == "secoc" else None
    opts = ReplayOptions(realtime=False, fd=key is not None, secoc_key=key)
    out = replay_pulse(pulse_of(name), cal, vbus(f"fast-{mode}-{name}"), opts)
    _same_lateral(out, runs[name])
    assert out["lateral"]["deployed"]
    c = out["can"]
    assert c["frames_lost"] == 0 and c["lat_missing"] == 0
    if key is None:
        assert c["lat_frames_received"] == c["frames_received"]  # one lateral frame per sample
    else:  # two authenticated lateral frames per central one (the last may be shorter)
        assert c["secoc"] and c["lat_frames_received"] in (
            2 * c["frames_received"],
            2 * c["frames_received"] - 1,
        )
        node = c["node"]
        assert node["mac_errors"] == node["freshness_errors"] == 0
        assert node["unauthenticated"] == node["lat_unauthenticated"] == 0
    if name.startswith("side"):  # the struck (left) side only, by the side or the door path
        assert out["lateral"]["fired_by"]["thorax_left"] in ("side", "door")
        # one door frame per central frame: per sample, or 12 samples in each under SecOC
        assert c["door_missing"] == 0 and c["door_frames_received"] == c["frames_received"]
        assert out["lateral"]["outputs"]["thorax_right"] is None
        assert out["lateral"]["required_ms"] == pytest.approx(
            pulse_of(name).extra["required_time_ms"]
        )
    else:
        assert out["lateral"]["roll_direction"] == "right"
        assert out["lateral"]["fired_by"]["roll_pretensioners"] == "rollover"


def test_library_rollovers_over_the_bus_equal_acu_run(cal):
    """The rollover library's pulses: a must-fire roll, one to the left, a misuse event: the
    node's lateral decision is ``acu run``'s, key for key (faults included)."""
    names = list(ROLLOVER_LIBRARY)
    expected = {n: get_pulse(n).meta.expected for n in names}
    picks = [
        next(n for n in names if expected[n] == "must-fire" and not n.endswith("-left")),
        next(n for n in names if n.endswith("-left")),
        next(n for n in names if expected[n] == "must-not-fire" and "misuse" in n),
    ]
    deployed = {}
    for name in picks:
        p = get_pulse(name)
        ref = run_pulse(p, cal)
        out = replay_pulse(p, cal, vbus(f"lib-{name}"), ReplayOptions(realtime=False))
        _same_lateral(out, ref)
        assert out["lateral"]["fitted"]["gyro"] and out["can"]["lat_missing"] == 0
        deployed[name] = out["lateral"]["deployed"]
    # whether each fires is the calibration's business (tests/test_lateral.py); a rollover
    # decision over the bus is this test's
    assert any(deployed.values()), deployed


def test_paced_replay_of_a_side_crash_equals_acu_run(cal, runs):
    out = replay_pulse(pulse_of("side-mdb-54kmh"), cal, vbus("paced"), ReplayOptions())
    _same_lateral(out, runs["side-mdb-54kmh"])
    assert out["can"]["mode"] == "realtime" and out["can"]["lat_missing"] == 0


@pytest.mark.parametrize("mode", ["fd", "secoc"])
@pytest.mark.parametrize("name", ["side-mdb-54kmh", "roll-synthetic"])
def test_fd_keeps_the_lateral_frames_classic_and_secoc_authenticates_them(cal, runs, mode, name):
    """CAN FD central frames of 14 samples with the classic LAT frames beside them at their
    samples' times; SecOC: central frames of 12, LAT_SAMPLES_FD_AUTH of 6 and no LAT_SAMPLE.
    The same decision, sample for sample."""
    kw = {"fd": True} if mode == "fd" else {"secoc_key": SECOC_KEY}
    s = stream(name, cal, pulse=pulse_of(name), **kw)
    classic = [m for m in s.msgs if m.arbitration_id == codec.ID_LAT_SAMPLE]
    auth = [m for m in s.msgs if m.arbitration_id == codec.ID_LAT_SAMPLES_FD_AUTH]
    if mode == "fd":
        assert classic and not auth and not any(m.is_fd for m in classic)
    else:
        assert auth and not classic and all(m.is_fd and len(m.data) == 64 for m in auth)
    node = FirmwareNode(CollectBus(), cal, secoc_key=kw.get("secoc_key"))
    feed(node, s.msgs)
    assert node.lateral_result(s.t0).to_json() == runs[name].lateral.to_json()
    assert node.counts["lat_missing"] == 0


def test_fd_replay_over_the_bus(cal, runs):
    out = replay_pulse(
        pulse_of("roll-synthetic"), cal, vbus("fd"), ReplayOptions(realtime=False, fd=True)
    )
    _same_lateral(out, runs["roll-synthetic"])
    assert out["can"]["fd"]


def test_a_frontal_pulse_sends_no_lateral_frames(cal):
    out = replay_pulse(
        library_pulse("frontal-35mph"), cal, vbus("frontal"), ReplayOptions(realtime=False)
    )
    assert out["lateral"] is None and out["can"]["lat_frames_received"] == 0


def test_the_deploy_frame_says_what_fired_at_which_sample(cal, runs):
    for name in ("side-mdb-54kmh", "roll-synthetic"):
        s = stream(name, cal, pulse=pulse_of(name))
        bus = CollectBus()
        node = FirmwareNode(bus, cal)
        feed(node, s.msgs)
        ref = runs[name].lateral
        (d,) = bus.lateral_deploys()  # one decision sample: one frame
        fired = [o for o in LATERAL_OUTPUTS if ref.outputs[o] is not None]
        assert {ref.outputs[o] for o in fired} == {d["DecisionSample"]}
        assert d["FiredNow"] == sum(1 << LATERAL_OUTPUTS.index(o) for o in fired)
        if name == "roll-synthetic":
            assert (d["RolloverPath"], d["SidePath"], d["RollDirection"]) == (1, 0, 1)
            assert d["RollPretensioners"] == d["CurtainLeft"] == d["CurtainRight"] == 1
            # the roll angle at the decision: the engine's integrated rate, 0.01 deg
            assert 5.0 < d["RollAngle"] < 55.0
        else:
            by = {ref.fired_by[o] for o in fired}
            assert (d["SidePath"], d["DoorPath"]) == (int("side" in by), int("door" in by))
            assert (d["ThoraxLeft"], d["ThoraxRight"]) == (1, 0)
        # the lateral deploy frame goes out before the status frames of its sample and after
        i = next(i for i, m in enumerate(bus.sent) if m.arbitration_id == codec.ID_DEPLOY_LAT)
        before = [
            codec.decode_message(codec.ID_STATUS, bytes(m.data))["LastSample"]
            for m in bus.sent[:i]
            if m.arbitration_id == codec.ID_STATUS
        ]
        assert all(k < d["DecisionSample"] for k in before)


@pytest.mark.parametrize("name", ["side-mdb-54kmh", "roll-synthetic"])
def test_a_remote_module_reports_its_lateral_decision_by_deploy_frames(cal, runs, name):
    """``--no-node``: the lateral decision read from the module's ACU_DEPLOY_LAT frames."""
    node_bus = can.Bus(interface="virtual", channel=f"lat-remote-{name}")
    node = FirmwareNode(node_bus, cal).start()
    notifier = can.Notifier(node_bus, [node], timeout=0.05)
    try:
        out = replay_pulse(
            pulse_of(name),
            cal,
            vbus(f"remote-{name}"),
            ReplayOptions(realtime=False, node=False, settle_s=5),
        )
    finally:
        notifier.stop()
        node.stop()
        node_bus.shutdown()
    ref = runs[name].lateral.to_json()
    assert out["lateral"]["remote"] and out["lateral"]["outputs"] == ref["outputs"]
    assert out["lateral"]["fired_by"] == ref["fired_by"]
    assert out["lateral"]["roll_direction"] == ref["roll_direction"]


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log", ".mf4"])
def test_log_replay_reads_the_lateral_frames_back(cal, runs, tmp_path, suffix):
    path = tmp_path / f"side{suffix}"
    opts = ReplayOptions(realtime=False, log_path=str(path))
    original = replay_pulse(pulse_of("side-mdb-54kmh"), cal, vbus(f"log{suffix}"), opts)
    content = read_log(path)
    assert content.lat_frames == original["can"]["lat_frames_received"] > 0
    assert content.door_frames == original["can"]["door_frames_received"] > 0
    back = replay_log(path, vbus(f"back{suffix}"), cal, realtime=False)
    _same_lateral(back, runs["side-mdb-54kmh"])
    assert back["lateral_source"].startswith("the log's VEHICLE_STATE frames code y, sat_left")
    assert back["lateral_source"].endswith(f", {content.door_frames} door frames")
    assert back["rttf_ms"] is None and "X samples are all 0" in back["rttf_source"]


def test_a_log_with_lateral_frames_but_no_coding_says_so(cal, tmp_path, caplog):
    path = tmp_path / "r.blf"
    replay_pulse(
        pulse_of("side-mdb-54kmh"),
        cal,
        vbus("nc1"),
        ReplayOptions(realtime=False, log_path=str(path)),
    )
    stripped = tmp_path / "no-coding.blf"
    with can.Logger(str(stripped)) as w:
        for m in can.LogReader(str(path)):
            if m.arbitration_id != codec.ID_VEHICLE:
                w(m)
    with caplog.at_level(logging.WARNING, logger="can_replay.logreplay"):
        back = replay_log(stripped, vbus("nc2"), cal, realtime=False)
    assert back["lateral"] is None and "no VEHICLE_STATE frame codes a side" in caplog.text


# ---- dropped and forged lateral frames: never fired on, and said ----------------------------


def test_lateral_frames_dropped_at_the_crash_never_fire_and_fault(cal):
    out = replay_pulse(
        pulse_of("side-mdb-54kmh"),
        cal,
        vbus("drop"),
        ReplayOptions(realtime=False, inject=parse_inject("lat_drop=4")),
    )
    lat = out["lateral"]
    assert not lat["deployed"]
    faults = {(f["channel"], f["fault"]) for f in lat["faults"]}
    assert faults == {("sat_left", "timeout"), ("sat_right", "timeout")}
    # from time zero: the second missing sample latches the timeout
    assert {f["t_ms"] for f in lat["faults"]} == {0.5}
    c = out["can"]
    assert c["lat_missing"] == 4 and c["frames_lost"] == 0  # the central stream is intact


def _lat_counter(m: can.Message) -> int:
    return codec.decode_lat_sample(bytes(m.data)).counter


def _forged(counter: int, sl: int, crc_ok: bool = True, z: int = 17, p: int = 0) -> can.Message:
    data = bytearray(codec.encode_lat_sample(counter, z, p, sl, 0))
    if not crc_ok:
        data[0] ^= 0x5A
    return can.Message(arbitration_id=codec.ID_LAT_SAMPLE, data=bytes(data), is_extended_id=False)


def _insert_after_central(msgs, counter: int, forged) -> list:
    """``forged`` right after the central frame of ``counter`` (before its lateral frame)."""
    out = []
    for m in msgs:
        out.append(m)
        if m.arbitration_id == codec.ID_SAMPLE and int.from_bytes(m.data[2:4], "little") == counter:
            out.extend(forged)
    return out


def test_genuine_lateral_frames_replaced_by_corrupt_ones_never_fire(cal):
    """From time zero the satellites' frames carry a crash (the left satellite near its rail,
    inboard) with a wrong CRC: rejected, counted, the satellites time out; nothing fires."""
    s = stream("side-mdb-54kmh", cal, pulse=pulse_of("side-mdb-54kmh"))
    crash = -(SIDE_SENSOR.counts_max - 1)  # the left satellite reads -Y inboard
    msgs = [
        _forged(_lat_counter(m), crash, crc_ok=False)
        if m.arbitration_id == codec.ID_LAT_SAMPLE and m.timestamp >= (s.t0 - 1e-3) / s.fs_hz
        else m
        for m in s.msgs
    ]
    node = FirmwareNode(CollectBus(), cal)
    feed(node, msgs)
    lat = node.lateral_result(s.t0)
    assert not lat.deployed and node.counts["lat_crc_errors"] > 0
    assert {f["fault"] for f in lat.faults} == {"timeout"}
    assert node.state()[1] & 16  # CRC errors seen, in ACU_STATUS FaultBits


@pytest.mark.parametrize(
    "kind, count",
    [
        ("crc", ("lat_crc_errors",)),
        ("alive", ("lat_late",)),
        ("far", ("lat_outliers",)),
        ("replayed", ("lat_late",)),
        ("conflict", ("lat_conflicts",)),
    ],
)
def test_a_forged_lateral_frame_is_rejected_and_never_fires(cal, runs, kind, count):
    """A frame of crash level (the left satellite on its rail less one count, inboard) in a
    door slam, which must not fire: rejected by CRC, window or conflict, and counted. The E2E
    counter is the sample counter's low nibble, so a wrong one ("alive") claims another sample
    (here one already fed: late)."""
    name = "side-misuse-door-slam"
    s = stream(name, cal, pulse=pulse_of(name))
    at = s.t0 + 20
    crash = -(SIDE_SENSOR.counts_max - 1)  # the left satellite reads -Y inboard
    forged = {
        "crc": [_forged(at, crash, crc_ok=False)],
        "alive": [_forged((at & ~0xF) | ((at + 9) & 0xF), crash)],  # at 60: claims 53
        "far": [_forged(at + LAT_AHEAD + 3, crash)],
        "replayed": [_forged(at - 4, crash)],  # a counter whose sample was fed already
        "conflict": [_forged(at, crash)],  # valid, then the genuine one for the same sample
    }[kind]
    node = FirmwareNode(CollectBus(), cal)
    feed(node, _insert_after_central(s.msgs, at, forged * 5))
    lat = node.lateral_result(s.t0)
    assert sum(node.counts[c] for c in count) >= 1 and not lat.deployed
    clean = FirmwareNode(CollectBus(), cal)
    feed(clean, s.msgs)
    if kind == "conflict":  # two payloads for one sample: its lateral values are not used
        assert node.counts["lat_missing"] == 1
    else:  # rejected outright: the decision is the clean one, sample for sample
        assert lat == clean.lateral_result(s.t0) and node.counts["lat_missing"] == 0
    assert lat.to_json()["outputs"] == runs[name].lateral.to_json()["outputs"]


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    forgeries=st.lists(
        st.tuples(
            st.integers(-80, 80),  # where, from time zero (the central frame it follows)
            st.integers(-300, 300),  # its sample counter, relative to that frame's
            st.integers(-512, 511),  # the left satellite's value
            st.integers(-2048, 2047),  # the gyro's
            st.booleans(),  # a valid CRC
        ),
        min_size=1,
        max_size=20,
    )
)
def test_property_forged_lateral_frames_are_never_used(cal, forgeries):
    """While the genuine lateral frames are on the bus, no forged LAT frame (any counter, any
    values, valid CRC or not) is ever fed: a door slam stays undeployed, and every forged frame
    is accounted for by a count that says why it was refused (CRC, late, out of window,
    repeat, conflict)."""
    name = "side-misuse-door-slam"
    s = stream(name, cal, pulse=pulse_of(name))
    msgs = list(s.msgs)
    for where, rel, sl, p, crc_ok in forgeries:
        at = max(0, s.t0 + where)
        msgs = _insert_after_central(msgs, at, [_forged(at + rel, sl, crc_ok, p=p)])
    node = FirmwareNode(CollectBus(), cal)
    feed(node, msgs)
    lat = node.lateral_result(s.t0)
    assert not lat.deployed
    c = node.counts
    refused = sum(
        c[k]
        for k in ("lat_crc_errors", "lat_late", "lat_outliers", "lat_repeated", "lat_conflicts")
    )
    assert refused >= len(forgeries)


def _with_lat(msgs, k: int, fs: float, fn) -> list:
    """``msgs`` (stamped with their due times) with the LAT frame of sample ``k`` replaced by
    ``fn(frame)``'s frames."""
    out = []
    for m in msgs:
        if (
            m.arbitration_id == codec.ID_LAT_SAMPLE
            and _lat_counter(m) == k & 0xFF
            and abs(m.timestamp - k / fs) < 1e-9
        ):
            out.extend(fn(codec.decode_lat_sample(bytes(m.data))))
        else:
            out.append(m)
    return out


def _lat_msg(counter: int, z: int, p: int, sl: int = 0, sr: int = 0) -> can.Message:
    return can.Message(
        arbitration_id=codec.ID_LAT_SAMPLE,
        data=codec.encode_lat_sample(counter, z, p, sl, sr),
        is_extended_id=False,
    )


def test_a_lateral_value_out_of_its_channels_range_is_missing(cal, runs):
    """Central Z travels in 16 bits for a module's ADC of up to 16: a code beyond this module's
    12 bits is out of range, that channel's sample missing (two in a row: its timeout fault),
    the other channels of the frame still used."""
    s = stream("roll-synthetic", cal, pulse=pulse_of("roll-synthetic"))
    k = s.t0 + 40
    bad = lambda f: [_lat_msg(f.counter, 3000, f.p)]  # noqa: E731
    node = FirmwareNode(CollectBus(), cal)
    feed(node, _with_lat(s.msgs, k, s.fs_hz, bad))
    assert node.counts["lat_range_errors"] == 1 and node.counts["lat_missing"] == 0
    lat = node.lateral_result(s.t0)
    assert not lat.faults and lat.rollover_index == runs["roll-synthetic"].lateral.rollover_index
    node = FirmwareNode(CollectBus(), cal)
    feed(node, _with_lat(_with_lat(s.msgs, k, s.fs_hz, bad), k + 1, s.fs_hz, bad))
    lat = node.lateral_result(s.t0)
    assert [(f["channel"], f["fault"], f["index"]) for f in lat.faults] == [("z", "timeout", k + 1)]
    # Y still arms the rollover safing: the gyro decides, as without the fault
    assert lat.rollover_index == runs["roll-synthetic"].lateral.rollover_index


def test_lateral_frames_before_the_stream_is_synchronised(cal, runs):
    """Before the central stream's first CONFIRM frames, LAT frames are kept by their 8-bit
    counter and placed once its first counter is known: repeats dropped, a second payload a
    conflict (that sample missing), far counters late or out of window."""
    s = stream("side-mdb-54kmh", cal, pulse=pulse_of("side-mdb-54kmh"))
    fs = s.fs_hz
    msgs = _with_lat(s.msgs, 0, fs, lambda f: [_lat_msg(0, f.z, f.p, f.sl, f.sr)] * 2)  # repeat
    msgs = _with_lat(msgs, 1, fs, lambda f: [_lat_msg(1, f.z, f.p, f.sl, f.sr), _lat_msg(1, 5, 0)])
    first = next(i for i, m in enumerate(msgs) if m.arbitration_id == codec.ID_SAMPLE)
    msgs[first:first] = [_lat_msg(200, 0, 0), _lat_msg(100, 0, 0)]  # 56 behind, 100 ahead
    node = FirmwareNode(CollectBus(), cal)
    feed(node, msgs)
    c = node.counts
    assert (c["lat_repeated"], c["lat_conflicts"], c["lat_late"], c["lat_outliers"]) == (1, 1, 1, 1)
    assert c["lat_missing"] == 1  # sample 1, whose two payloads were both refused
    lat = node.lateral_result(s.t0)
    assert lat.to_json()["outputs"] == runs["side-mdb-54kmh"].lateral.to_json()["outputs"]


def test_a_quiet_bus_does_not_feed_a_sample_before_its_lateral_frame(cal):
    """The held central frame waits for its LAT frame (sent after it: a host stall between the
    two must not make a missing lateral sample); the next central frame feeds it regardless."""
    s = stream("side-mdb-54kmh", cal, pulse=pulse_of("side-mdb-54kmh"))
    node = FirmwareNode(CollectBus(), cal)
    central = [i for i, m in enumerate(s.msgs) if m.arbitration_id == codec.ID_SAMPLE]
    for m in s.msgs[: central[10] + 1]:  # up to the central frame of sample 10, not its LAT
        node.on_message_received(m)
    fed = node.counts["samples_fed"]
    node._idle_flush()
    assert node.counts["samples_fed"] == fed  # held: its lateral sample has not arrived
    for m in s.msgs[central[10] + 1 : central[11]]:  # its UFS/LAT frames
        node.on_message_received(m)
    node._idle_flush()
    assert node.counts["samples_fed"] == fed + 1 and node.counts["lat_missing"] == 0


def test_a_module_without_the_central_y_coded_for_the_lateral_module(cal):
    """A pulse whose central channel is Z only (no Y): the lateral module runs without its Y
    (fed as ``acu run`` feeds an absent channel), the side path never armed by the safing."""
    side = pulse_of("side-mdb-54kmh")
    p = Pulse(
        np.vstack([np.ones(side.n_samples), side.channel("sat_left"), side.channel("sat_right")]),
        side.fs_hz,
        PulseMeta(name="side-without-y"),
        t0_index=side.t0_index,
        channel_names=("z", "sat_left", "sat_right"),
    )
    ref = run_pulse(p, cal)
    assert not ref.lateral.fitted["y"] and ref.lateral.fitted["z"]
    out = replay_pulse(p, cal, vbus("no-y"), ReplayOptions(realtime=False))
    _same_lateral(out, ref)
    assert not out["lateral"]["deployed"]


def test_lateral_engine_out_of_step_is_an_internal_fault(cal):
    s = stream("side-mdb-54kmh", cal, pulse=pulse_of("side-mdb-54kmh"))
    node = FirmwareNode(CollectBus(), cal)
    feed(node, s.msgs[: len(s.msgs) // 2])
    node.lat.engine.k += 1  # a bug would do this: never silent
    feed(node, s.msgs[len(s.msgs) // 2 :])
    assert node.counts["internal_errors"] >= 1 and "lateral engine at sample" in node.internal_fault
    assert node.state()[1] & 128


# ---- variant coding, status, errors -------------------------------------------------------


def test_without_coding_the_lateral_frames_are_ignored(cal):
    s = stream("side-mdb-54kmh", cal, pulse=pulse_of("side-mdb-54kmh"))
    node = FirmwareNode(CollectBus(), cal)
    feed(node, [m for m in s.msgs if m.arbitration_id != codec.ID_VEHICLE])
    assert node.lateral_result(s.t0) is None
    assert node.counts["lat_unexpected"] == node.counts["lat_frames"] > 0


def test_the_lateral_coding_is_fixed_once_the_stream_runs(cal, runs):
    s = stream("side-mdb-54kmh", cal, pulse=pulse_of("side-mdb-54kmh"))
    late = can.Message(
        arbitration_id=codec.ID_VEHICLE,
        data=codec.encode_message(codec.ID_VEHICLE, 9, **coding_signals({"gyro": True})),
        is_extended_id=False,
    )
    node = FirmwareNode(CollectBus(), cal)
    feed(node, _insert_after_central(s.msgs, 5, [late]))
    assert node.counts["variant_refused"] == 1
    assert node.lateral_result(s.t0).to_json() == runs["side-mdb-54kmh"].lateral.to_json()
    node.call(node.power_cycle)  # after power-up the coding is taken again
    feed(node, [late])
    assert node.lat.fitted["gyro"] and not node.lat.fitted["sat_left"]
    assert node.lat.code(dict(node.lat.fitted), 0) is False  # the same coding changes nothing


def test_status_frame_says_the_lateral_faults(cal):
    s = stream("side-mdb-54kmh", cal, pulse=pulse_of("side-mdb-54kmh"))
    bus = CollectBus()
    node = FirmwareNode(bus, cal)
    gone = set(range(30, 34))
    feed(
        node,
        [
            m
            for m in s.msgs
            if not (m.arbitration_id == codec.ID_LAT_SAMPLE and _lat_counter(m) in gone)
        ],
    )
    status = [
        codec.decode_message(codec.ID_STATUS, bytes(m.data))
        for m in bus.sent
        if m.arbitration_id == codec.ID_STATUS
    ]
    first, last = status[0], status[-1]
    assert (first["SideLeftFault"], first["WarningLamp"]) == (0, 0)
    assert (last["SideLeftFault"], last["SideRightFault"], last["WarningLamp"]) == (1, 1, 1)
    assert (last["LatYFault"], last["LatZFault"], last["GyroFault"]) == (0, 0, 0)


def test_an_error_handling_a_lateral_frame_is_counted_never_swallowed(cal, monkeypatch):
    s = stream("side-mdb-54kmh", cal, pulse=pulse_of("side-mdb-54kmh"))
    node = FirmwareNode(CollectBus(), cal)
    calls = {"n": 0}
    real = node.lat.take

    def failing(counter):
        calls["n"] += 1
        if calls["n"] == 30:
            raise RuntimeError("lateral buffer broken")
        return real(counter)

    monkeypatch.setattr(node.lat, "take", failing)
    with node:  # the module thread: the error is raised there
        for m in s.msgs:
            node.on_message_received(m)
    assert node.counts["internal_errors"] == 1
    assert "lateral buffer broken" in node.internal_fault
    # nothing lost: every sample fed, both engines on the same index
    assert node.state()[1] & 128 and node.counts["samples_fed"] == s.n_samples
    assert node.engine.k == s.n_samples and node.lat.engine.k == s.n_samples


def test_a_lateral_coding_without_a_lateral_calibration_is_a_dtc(cal):
    from firmware_model.intcal import to_int_calibration

    s = stream("side-mdb-54kmh", cal, pulse=pulse_of("side-mdb-54kmh"))
    node = FirmwareNode(CollectBus(), to_int_calibration(cal))
    feed(node, s.msgs)
    assert node.internal_fault and "no lateral calibration" in node.internal_fault
    assert node.lateral_result(s.t0) is None


# ---- EDR: the lateral event in the record, downloaded over UDS -----------------------------


@given(
    st.integers(0, len(T0_CAUSES) - 1),
    st.integers(0, (1 << len(CHANNELS)) - 1),
    st.lists(st.integers(0, 255), min_size=len(CHANNELS), max_size=len(CHANNELS)),
    st.integers(0, 31),
    st.integers(0, 2),
    st.integers(0, 0xFFFF),
    st.lists(st.integers(0, NO_TIME), min_size=5, max_size=5),
    st.lists(st.integers(-32768, 32767), max_size=ROLL_POINTS),
)
def test_record_lateral_fields_round_trip(cause, fitted, faults, by_roll, direction, off, t, roll):
    r = EventRecord(
        t0_cause=cause,
        lat_fitted=fitted,
        lat_faults=faults,
        lat_by_roll=by_roll,
        roll_direction=direction,
        roll_offset=off,
        t_lateral=t,
        roll_ddeg=roll,
    )
    assert unpack(r.pack()) == r


def test_an_image_of_the_previous_format_is_refused_clearly(tmp_path, capsys):
    """Format 2 (ACUEDR2, 6674 bytes): never read as this one; ``acu edr show`` exits 2."""
    from acu.cli import main

    old = bytearray(b"\xff" * 6674)
    old[:8] = b"ACUEDR2\0"
    with pytest.raises(EdrStorageError, match="unsupported EDR image version"):
        analyse_image(bytes(old))
    p = tmp_path / "v2.bin"
    p.write_bytes(bytes(old))
    assert main(["edr", "show", str(p)]) == 2
    assert "unsupported EDR image version" in capsys.readouterr().err
    assert IMAGE_SIZE != 6674
    # a single record of format 2 in an image of this one: "unsupported version", data lost
    img = tmp_path / "mixed.bin"
    EdrStore(img)
    b = bytearray(img.read_bytes())
    b[2 * HEADER_SIZE : 2 * HEADER_SIZE + 6] = b"EDRv2\0"
    img.write_bytes(bytes(b))
    rep = image_report(img)
    assert (
        rep["slots"][0]["state"] == "unsupported version" and "EDRv2" in rep["slots"][0]["detail"]
    )


def _download(cal, img, tmp_path, tag: str) -> dict:
    bus = can.Bus(interface="virtual", channel=f"lat-uds-{tag}")
    tool = can.Bus(interface="virtual", channel=f"lat-uds-{tag}")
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


def test_edr_of_a_side_crash_over_uds(cal, runs, tmp_path):
    img = tmp_path / "side.bin"
    opts = ReplayOptions(realtime=False, edr_out=str(img), lead_in_ms=1000)
    out = replay_pulse(pulse_of("side-mdb-54kmh"), cal, vbus("edr-side"), opts)
    rep = _download(cal, img, tmp_path, "side")
    (e,) = rep["events"]
    assert e["deployment"] and e["locked"] and e["complete"]
    lat = e["lateral"]
    assert lat["channels"] == ["y", "sat_left", "sat_right", "door_left", "door_right"]
    assert not lat["faults"]
    # time zero: the side path's wake-up, before the decision; the thorax bag and curtain at
    # the decision, from it
    assert e["time_zero_cause"] == "side path wake-up"
    t_fire = lat["time_to_deploy_ms"]["thorax_left"]
    assert t_fire is not None and 0 <= t_fire == lat["time_to_deploy_ms"]["curtain_left"]
    t0_edr = out["lateral"]["outputs"]["thorax_left"] - t_fire  # ms from the crash's time zero
    assert -5.0 <= t0_edr <= out["lateral"]["outputs"]["thorax_left"]
    assert lat["fired_by"]["thorax_left"] == out["lateral"]["fired_by"]["thorax_left"] == "door"
    assert lat["roll_direction"] == "none"
    assert lat["time_to_deploy_ms"]["thorax_right"] is None and lat["roll_angle"] is None
    # Part 563: the lateral delta-V (the struck left side: pushed right, negative Y) and its
    # maximum; a 54 km/h MDB gives the struck car a lateral delta-V of tens of km/h
    assert e["max_delta_v_lat_kmh"] < -8.0 and 0 < e["time_max_delta_v_lat_ms"] <= 300
    assert e["delta_v_lat_kmh"][0] == 0.0 and e["max_delta_v_long_kmh"] == 0.0  # X at 0 g
    text = text_report(rep)
    assert "lateral: sensors y, sat_left, sat_right" in text
    by = lat["fired_by"]["thorax_left"]
    assert f"thorax left {t_fire:.1f} ms ({by} path)" in text
    view = html_view(rep)["events"][0]
    rows = dict(view["status"])
    assert rows["Side air bag (thorax), left: time to deploy"] == f"{t_fire:.1f} ms ({by} path)"
    assert rows["EDR time zero set by"] == "side path wake-up"


def test_a_frontal_crash_then_a_rollover_is_a_two_event_record(cal, tmp_path):
    """One power cycle: odb40-35mph, 0.7 s at rest, a rollover. Two locked records: event 1
    the frontal deployment, event 2 the rollover (time zero: its deployment), numbered 2 with
    the time from event 1; the roll angle at 10 Hz from -1.0 s."""
    p = offset_then_rollover()
    ref = run_pulse(p, cal)
    img = tmp_path / "two.bin"
    opts = ReplayOptions(realtime=False, edr_out=str(img), lead_in_ms=1000)
    out = replay_pulse(p, cal, vbus("edr-two"), opts)
    assert out["ttf_ms"] == ref.result.ttf_ms
    _same_lateral(out, ref)
    rep = _download(cal, img, tmp_path, "two")
    one, two = rep["events"]
    assert one["deployment"] and one["locked"] and one["event_number"] == 1
    assert one["time_zero_cause"] == "frontal algorithm wake-up"
    assert one["time_to_first_stage_ms"] == pytest.approx(out["ttf_ms"] - out["wakeup_ms"])
    assert not one["lateral"]["deployed"]
    assert two["deployment"] and two["locked"] and two["multi_event"]
    assert two["event_number"] == 2 and two["time_zero_cause"] == "deployment"
    # event 2 began at the rollover decision: its distance from event 1's time zero (wake-up)
    gap_ms = out["lateral"]["rollover_ms"] - out["wakeup_ms"]
    assert abs(two["time_from_event_1_ms"] - gap_ms) <= 1
    lat = two["lateral"]
    assert lat["time_to_deploy_ms"] == {
        "thorax_left": None,
        "curtain_left": 0.0,
        "thorax_right": None,
        "curtain_right": 0.0,
        "roll_pretensioners": 0.0,
    }
    assert set(v for v in lat["fired_by"].values() if v) == {"rollover"}
    assert lat["roll_direction"] == "right" and lat["channels"] == ["y", "z", "gyro"]
    roll = lat["roll_angle"]
    assert roll["t_s"][10] <= 0 < roll["t_s"][11] and roll["t_s"][10] > -0.1
    # the roll before the decision rises to the fire angle; 10 Hz
    pre = [v for v in roll["deg"][:11] if v is not None]
    assert pre == sorted(pre) and 1.0 < pre[-1] < 55.0
    assert np.diff(roll["t_s"]) == pytest.approx(0.1)
    assert one["lateral"]["roll_angle"]["max_abs_deg"] > 30  # event 1's 6 s saw the roll too
    text = text_report(rep)
    assert "time zero: deployment" in text and "roll pretensioners 0.0 ms (rollover path)" in text


def test_edr_of_a_side_crash_with_its_lateral_frames_lost(cal, tmp_path):
    """lat_drop=4 from time zero: no bag fires (the satellites time out); the EDR still records
    the event, triggered by the lateral delta-V, with the satellites' faults."""
    img = tmp_path / "lost.bin"
    opts = ReplayOptions(
        realtime=False, edr_out=str(img), lead_in_ms=1000, inject=parse_inject("lat_drop=4")
    )
    out = replay_pulse(pulse_of("side-mdb-54kmh"), cal, vbus("edr-lost"), opts)
    assert not out["lateral"]["deployed"]
    (e,) = image_report(img)["events"]
    assert not e["deployment"] and not e["locked"]
    assert e["time_zero_cause"] == "lateral delta-V over 0.8 km/h within 5 ms"
    assert e["lateral"]["faults"] == ["sat_left timeout", "sat_right timeout"]
    assert "lateral sat_left timeout" in e["faults_during_event"]
    assert abs(e["max_delta_v_lat_kmh"]) >= 8.0  # Part 563's trigger, lateral


def test_edr_roll_angle_runs_to_six_seconds(cal, tmp_path):
    """The roll angle's 71 points at 10 Hz from -1.0 to +6.0 s: the record is rewritten once
    the last one is in, after the 300 ms capture, and then leaves the recorder idle."""
    roll = rollover_pulse()
    n_after = int(6.5 * roll.fs_hz)
    rest = np.vstack([np.zeros(n_after), np.ones(n_after), np.zeros(n_after)])
    p = Pulse(
        np.hstack([roll.accel_g, rest]),
        roll.fs_hz,
        PulseMeta(name="roll-then-rest"),
        t0_index=roll.t0_index,
        channel_names=roll.channel_names,
    )
    img = tmp_path / "roll.bin"
    s = stream("roll-then-rest", cal, pulse=p, lead_in_ms=1200)
    rec = Recorder(EdrStore(img), cal)
    node = FirmwareNode(CollectBus(), cal, recorder=rec)
    feed(node, s.msgs)
    assert not rec.capturing  # the tail ended by itself, no flush
    (e,) = image_report(img)["events"]
    roll_json = e["lateral"]["roll_angle"]
    assert roll_json["points"] == ROLL_POINTS and None not in roll_json["deg"]
    assert roll_json["t_s"][-1] == pytest.approx(6.0 - roll_json["zero_point_before_t0_ms"] / 1000)
    assert e["complete"] and e["locked"] and e["lateral"]["roll_direction"] == "right"
    assert roll_json["max_abs_deg"] > 30


def test_a_roll_tail_never_overwrites_a_newer_event(cal, tmp_path):
    """The tail's rewrite checks the slot still holds its event (an unlocked record may have
    been overwritten by a newer event meanwhile, as the capture rules allow)."""
    store = EdrStore(tmp_path / "t.bin")
    newer = EventRecord(event_id=6, roll_ddeg=[1])
    store.write_record(0, newer)
    rec = Recorder(store, cal)
    rec._rewrite({"rec": EventRecord(event_id=5, roll_ddeg=[2]), "slot": 0})
    assert store.slots()[0].record.event_id == 6


def test_edr_record_of_a_frontal_only_module_has_no_lateral_event(cal, tmp_path):
    img = tmp_path / "f.bin"
    opts = ReplayOptions(realtime=False, edr_out=str(img), lead_in_ms=1000)
    replay_pulse(library_pulse("frontal-35mph"), cal, vbus("edr-f"), opts)
    (e,) = image_report(img)["events"]
    assert e["lateral"] is None and e["time_zero_cause"] == "frontal algorithm wake-up"
    assert "lateral module: not fitted" in text_report(image_report(img))


def test_edr_report_of_a_lateral_record_with_a_faulted_channel():
    r = EventRecord(
        lat_fitted=0b10011,
        lat_faults=[0, 0, 0, 0, 3, 0, 0],
        t0_cause=2,
        t_lateral=[NO_TIME] * 5,
        roll_ddeg=[-32768] * 3 + [0] * 8 + [12, 34],
    )
    e = event_json(r)
    assert (
        e["lateral"]["faults"] == ["gyro timeout"]
        and "lateral gyro timeout" in e["faults_during_event"]
    )
    roll = e["lateral"]["roll_angle"]
    assert roll["deg"][:3] == [None] * 3 and roll["deg"][-1] == 3.4 and roll["points"] == 13
    assert e["time_zero_cause"] == "lateral delta-V over 0.8 km/h within 5 ms"
    assert list(CHANNELS) == ["y", "z", "sat_left", "sat_right", "gyro", "door_left", "door_right"]


def test_frames_before_sync_older_than_a_counter_wrap_are_stale():
    """Lateral frames that flowed before the central stream: sample c and sample c + 256 share
    an 8-bit counter, and the old one must never stand in for a lost new one."""
    from collections import defaultdict

    from can_replay.codec import LatFrame
    from can_replay.lateral_rx import LateralLink
    from firmware_model.lateral import to_lateral_int_calibration
    from sensing.calibration import load_calibration

    counts: dict = defaultdict(int)
    link = LateralLink(to_lateral_int_calibration(load_calibration()), counts)
    link.code({"y": True, "gyro": True}, 0)
    for c in range(303):  # samples 0 .. 302 before sync; the gyro reads the sample number
        link.on_frame(LatFrame(c & 0xFF, 0, c, 0, 0), None)
    link.resolve_presync(300)
    z, z_ok, p, p_ok, *_ = link.take(300)
    assert p == 300 and p_ok
    # sample 310 never came; its counter's slot held sample 54 (310 - 256): not used
    assert not link.has(310)
    assert counts.get("lat_conflicts", 0) == 0


def test_a_side_crash_says_the_module_deployed_in_json_and_figure(tmp_path, capsys, monkeypatch):
    """``acu run --json``'s "deployed" is the frontal first stage's; "module_deployed" says
    whether the module fired anything, and the --plot figure of a side crash says who fired
    (helper 28: "deployed": false and a figure titled "no deploy" for a side crash that fired
    the thorax bag and curtain at 1.5 ms)."""
    import json

    from acu import run_plot
    from acu.cli import main

    titles = []
    monkeypatch.setattr(
        run_plot.plt.Figure, "suptitle", lambda self, t, **kw: titles.append(t), raising=True
    )
    assert main(["run", "side-mdb-54kmh", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["deployed"], out["module_deployed"]) == (False, True)
    assert main(["run", "frontal-8mph", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["deployed"], out["module_deployed"]) == (False, False)
    assert main(["run", "side-mdb-54kmh", "--plot", str(tmp_path / "s.png")]) == 0
    assert titles and "DEPLOY by the lateral module (frontal: no deploy)" in titles[-1]
    # a replay says it as ``acu run`` does (it had no "module_deployed": helper 41)
    capsys.readouterr()
    for name, want in (("side-mdb-54kmh", (False, True)), ("frontal-8mph", (False, False))):
        assert main(["replay", name, "--fast", "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert (out["deployed"], out["module_deployed"]) == want
