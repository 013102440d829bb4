"""The door pressure sensors on the bus: DOOR_SAMPLE (0x086) and, under SecOC,
DOOR_SAMPLES_FD_AUTH (0x087); their coding in VEHICLE_STATE, their fault bit in ACU_STATUS, the
door path's bit in ACU_DEPLOY_LAT, the replayer's frames and the node's alignment by sample
counter. The reference everywhere is ``acu run`` (``firmware_model.runner.run_pulse``), or the
lateral engine run on the same streams with the samples the bus lost marked missing.

Rules restated (acu.dbc, codec.py, lateral_rx.py; not imported):

* DOOR_SAMPLE: classic, 5 bytes: CRC (E2E profile 2, data IDs 0xB0-0xBF), the central sample
  counter modulo 256 (its low nibble the E2E counter), DoorPressureL and DoorPressureR signed
  12 bit at 0.1 kPa (the sensor's codes are 10 bit); one frame per sample, after LAT_SAMPLE;
* DOOR_SAMPLES_FD_AUTH: CAN FD, 64 bytes, ACC_SAMPLES_FD_AUTH's layout: 12 samples of (left,
  right) int16, E2E profile 5 with data ID 0x1237, 48-bit freshness, 32-bit truncated CMAC over
  its CAN ID and bytes 0..59; with a key a plain DOOR_SAMPLE is counted
  (``door_unauthenticated``) and dropped;
* a door sample missing (lost, corrupt, late, conflicting, out of range, unauthenticated) is
  missing on the coded doors only: two in a row latch that door's timeout fault.
"""

from __future__ import annotations

import time
from collections import defaultdict

import can
import cantools
import numpy as np
import pytest
from cantools.autosar import compute_profile2_crc, compute_profile5_crc
from hypothesis import given
from hypothesis import strategies as st

from can_replay import codec, secoc
from can_replay.errors import FrameError
from can_replay.lateral_rx import (
    LAT_AHEAD,
    LateralLink,
    coding_from_vehicle,
    coding_signals,
    fault_signals,
    lateral_active,
)
from can_replay.node import FirmwareNode
from can_replay.offline import CollectBus, feed, stream
from can_replay.session import ReplayOptions, _fired_by, replay_pulse
from firmware_model.lateral import LateralEngine
from firmware_model.runner import lateral_streams, run_pulse, sample_for_module
from sensing.analysis import get_pulse
from sensing.pulse import Pulse
from sensing.sensor import DOOR_SENSOR

ID_DOOR, ID_DOOR_AUTH = 0x086, 0x087
DOOR_BYTES, DOOR_BITS, LSB_D = 5, 12, 0.1
DOOR_DATA_ID_BASE, DOOR_AUTH_DATA_ID = 0xB0, 0x1237
DOOR_PER_FRAME = 12
MAC_AT = 60
KEY = bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c")
POLE = "side-pole-32kmh"  # the door path fires first (the satellite's path 4 ms later)
SLAM = "side-misuse-door-slam"  # must not fire


@pytest.fixture(scope="module")
def runs(cal):
    return {n: run_pulse(get_pulse(n), cal) for n in (POLE, "side-mdb-54kmh", SLAM)}


def _door_msg(counter: int, left: int, right: int = 0, crc_ok: bool = True) -> can.Message:
    data = bytearray(codec.encode_door_sample(counter, left, right))
    if not crc_ok:
        data[0] ^= 0x5A
    return can.Message(arbitration_id=ID_DOOR, data=bytes(data), is_extended_id=False)


def _door_counter(m: can.Message) -> int:
    return codec.decode_door_sample(bytes(m.data)).counter


def _is_door(m: can.Message) -> bool:
    return m.arbitration_id == ID_DOOR


def _after_central(msgs, counter: int, extra) -> list:
    """``extra`` right after the central frame of ``counter``."""
    out = []
    for m in msgs:
        out.append(m)
        if m.arbitration_id == codec.ID_SAMPLE and int.from_bytes(m.data[2:4], "little") == counter:
            out.extend(extra)
    return out


def _replace_door(msgs, k: int, fs: float, fn) -> list:
    """``msgs`` with the DOOR_SAMPLE of sample ``k`` replaced by ``fn(frame)``'s frames."""
    out = []
    for m in msgs:
        if _is_door(m) and _door_counter(m) == k & 0xFF and abs(m.timestamp - k / fs) < 1e-9:
            out.extend(fn(codec.decode_door_sample(bytes(m.data))))
        else:
            out.append(m)
    return out


def _expected(cal, lic, pulse: Pulse, missing: dict[str, set[int]] | None = None):
    """The lateral engine on ``pulse``'s streams, the samples in ``missing`` (channel -> sample
    indices) fed as missing: what a node that lost them must decide."""
    sp = sample_for_module(pulse, cal)
    streams, fitted = lateral_streams(sp)
    n = sp.n_samples
    present = {}
    for c, gone in (missing or {}).items():
        ok = np.ones(n, dtype=bool)
        ok[sorted(gone)] = False
        present[c] = ok
    return LateralEngine(lic, fitted).run(streams, sp.t0_index, present=present)


def _without(pulse: Pulse, channel: str) -> Pulse:
    return pulse.without_channel(channel)


# ---- DBC and codec -------------------------------------------------------------------------


def test_dbc_door_frames_ids_priority_layout_and_e2e():
    db = cantools.database.load_file(codec.dbc_path(), strict=True)
    ids = [m.frame_id for m in db.messages]
    assert len(ids) == len(set(ids))  # every ID once
    consts = {k: v for k, v in vars(codec).items() if k.startswith("ID_")}
    assert len(set(consts.values())) == len(consts)  # no two names for one ID in the codec
    assert set(ids) <= set(consts.values())
    door = db.get_message_by_name("DOOR_SAMPLE")
    auth = db.get_message_by_name("DOOR_SAMPLES_FD_AUTH")
    assert door.frame_id == codec.ID_DOOR_SAMPLE == ID_DOOR and not door.is_fd
    assert door.length == DOOR_BYTES and door.senders == ["DOOR"]
    assert auth.frame_id == codec.ID_DOOR_SAMPLES_FD_AUTH == ID_DOOR_AUTH and auth.is_fd
    assert auth.length == 64 and auth.senders == ["DOOR"]
    # the sample frames keep their priority: right after the lateral frames, before every
    # low-rate frame
    lat_auth = db.get_message_by_name("LAT_SAMPLES_FD_AUTH").frame_id
    assert (
        lat_auth < door.frame_id < auth.frame_id < db.get_message_by_name("VEHICLE_STATE").frame_id
    )
    want = {"CRC": (0, 8, 1), "SampleCounter": (8, 8, 1)}
    want |= {"DoorPressureL": (16, DOOR_BITS, LSB_D), "DoorPressureR": (28, DOOR_BITS, LSB_D)}
    for name, (start, length, scale) in want.items():
        s = door.get_signal_by_name(name)
        assert (s.start, s.length, s.scale) == (start, length, scale), name
        assert s.is_signed == name.startswith("Door")
        assert s.unit == "kPa" or not name.startswith("Door")
    assert LSB_D == DOOR_SENSOR.lsb_g and DOOR_SENSOR.bits <= DOOR_BITS  # every code fits
    for i in range(DOOR_PER_FRAME):
        for k, name in enumerate(("DoorPressureL", "DoorPressureR")):
            s = auth.get_signal_by_name(f"{name}{i}")
            assert (s.start, s.length, s.scale, s.is_signed) == (
                48 + 32 * i + 16 * k,
                16,
                LSB_D,
                True,
            )
    for name, (start, length) in {
        "CRC": (0, 16),
        "AliveCounter": (16, 8),
        "SampleCounter": (24, 16),
        "NSamples": (40, 8),
        "FreshnessValue": (432, 48),
        "Mac": (480, 32),
    }.items():
        assert (auth.get_signal_by_name(name).start, auth.get_signal_by_name(name).length) == (
            start,
            length,
        )
    attrs = {k: v.value for k, v in door.dbc.attributes.items()}
    assert (attrs["E2EProfile"], attrs["E2EDataIdBase"]) == (2, DOOR_DATA_ID_BASE)
    attrs = {k: v.value for k, v in auth.dbc.attributes.items()}
    assert (attrs["E2EProfile"], attrs["E2EDataIdBase"], attrs["VFrameFormat"]) == (
        5,
        DOOR_AUTH_DATA_ID,
        14,
    )
    # own data IDs: disjoint from every other profile-2 frame's, distinct from every FD one's
    p2, p5 = set(), set()
    for m in db.messages:
        a = {k: v.value for k, v in m.dbc.attributes.items()}
        if m.frame_id in (ID_DOOR, ID_DOOR_AUTH):
            continue
        if a.get("E2EProfile") == 2:
            p2 |= {(a["E2EDataIdBase"] + i) & 0xFF for i in range(16)}
        elif a.get("E2EProfile") == 5:
            p5.add(a["E2EDataIdBase"])
    assert set(codec.DOOR_IDS) == {DOOR_DATA_ID_BASE + i for i in range(16)}
    assert not set(codec.DOOR_IDS) & p2 and DOOR_AUTH_DATA_ID not in p5
    # the coding, the fault bit and the door path's bit
    vs = db.get_message_by_name("VEHICLE_STATE")
    assert vs.get_signal_by_name("DoorLeftFitted").start == 13
    assert vs.get_signal_by_name("DoorRightFitted").start == 14
    assert db.get_message_by_name("ACU_STATUS").get_signal_by_name("DoorFault").start == 31
    assert db.get_message_by_name("ACU_DEPLOY_LAT").get_signal_by_name("DoorPath").start == 21
    assert "LAT_SAMPLE is full" in door.comment and "Bus load" in auth.comment


@given(st.integers(0, 0xFFFF), st.integers(-2048, 2047), st.integers(-2048, 2047))
def test_door_codec_round_trip_matches_cantools(counter, left, right):
    data = codec.encode_door_sample(counter, left, right)
    assert len(data) == DOOR_BYTES
    assert codec.decode_door_sample(data) == codec.DoorFrame(counter & 0xFF, left, right)
    d = codec.database().decode_message(ID_DOOR, data)
    assert d["SampleCounter"] == counter & 0xFF
    assert (d["DoorPressureL"], d["DoorPressureR"]) == pytest.approx((left * LSB_D, right * LSB_D))
    assert d["CRC"] == compute_profile2_crc(data, DOOR_DATA_ID_BASE + (counter & 0xF))


@given(st.integers(0, 255), st.integers(DOOR_SENSOR.counts_min, DOOR_SENSOR.counts_max))
def test_every_code_of_the_door_sensor_travels(counter, code):
    for left, right in ((code, 0), (0, code), (code, -code - 1)):
        got = codec.decode_door_sample(codec.encode_door_sample(counter, left, right))
        assert (got.left, got.right) == (left, right)


@given(st.integers(0, 255), st.integers(-512, 511), st.integers(0, 8 * DOOR_BYTES - 1))
def test_any_single_bit_error_in_a_door_frame_is_a_crc_error(counter, left, bit):
    data = bytearray(codec.encode_door_sample(counter, left, -7))
    data[bit // 8] ^= 1 << (bit % 8)
    with pytest.raises(FrameError) as e:
        codec.decode_door_sample(bytes(data))
    assert e.value.kind == "crc"


@given(st.integers(0, 255), st.integers(1, 255))
def test_a_wrong_counter_is_a_crc_error(counter, delta):
    data = bytearray(codec.encode_door_sample(counter, 100, -100))
    data[1] = (counter + delta) & 0xFF  # another sample's counter under this sample's CRC
    with pytest.raises(FrameError, match="CRC mismatch") as e:
        codec.decode_door_sample(bytes(data))
    assert e.value.kind == "crc"


@given(st.binary(min_size=0, max_size=12))
def test_fuzzed_door_frames_decode_or_raise_frame_error(data):
    try:
        f = codec.decode_door_sample(data)
    except FrameError as e:
        assert e.kind in ("dlc", "crc")
    else:  # a frame that passes its CRC re-encodes to the same bytes (no spare bits)
        assert codec.encode_door_sample(f.counter, f.left, f.right) == data


def test_door_frame_length_range_and_masquerade():
    good = codec.encode_door_sample(9, 1, 2)
    for n in (0, 4, 6, 8):
        with pytest.raises(FrameError, match=f"DOOR_SAMPLE has {n} bytes, 5 expected") as e:
            codec.decode_door_sample((good + bytes(8))[:n])
        assert e.value.kind == "dlc"
    for left, right in ((2048, 0), (0, -2049), (40000, 0)):
        with pytest.raises(ValueError, match="outside its signed 12-bit field"):  # never wrapped
            codec.encode_door_sample(0, left, right)
    # a lateral frame's payload with its own (public) CRC: LAT_SAMPLE's data IDs, not these
    lat = bytearray(codec.encode_lat_sample(9, 1, 2, 0, 0)[:DOOR_BYTES])
    lat[0] = compute_profile2_crc(bytes(lat), 0xA0 + 9)
    with pytest.raises(FrameError, match="crc"):
        codec.decode_door_sample(bytes(lat))


@given(
    st.integers(0, 0xFFFF),
    st.integers(0, 255),
    st.lists(
        st.tuples(st.integers(-32768, 32767), st.integers(-32768, 32767)), min_size=1, max_size=12
    ),
    st.integers(0, (1 << 48) - 1),
)
def test_door_auth_codec_round_trip_matches_cantools(counter, alive, rows, fv):
    data = codec.encode_door_samples_fd_auth(counter, alive, rows, fv, KEY)
    assert len(data) == 64
    got = codec.decode_door_samples_fd_auth(data)
    assert got == [codec.DoorFrame((counter + i) & 0xFFFF, *r) for i, r in enumerate(rows)]
    d = codec.database().decode_message(ID_DOOR_AUTH, data)
    assert (d["SampleCounter"], d["AliveCounter"], d["NSamples"]) == (counter, alive, len(rows))
    assert d["FreshnessValue"] == fv
    assert d["CRC"] == compute_profile5_crc(data[:MAC_AT], DOOR_AUTH_DATA_ID)
    for i, (left, right) in enumerate(rows):
        assert (d[f"DoorPressureL{i}"], d[f"DoorPressureR{i}"]) == pytest.approx(
            (left * LSB_D, right * LSB_D)
        )
    # the MAC verifies under the door frame's own CAN ID only
    v = secoc.Verifier(KEY, ID_DOOR_AUTH, clock=lambda: fv / secoc.TICKS_PER_S)
    assert v.check(data) is None and v.check(data) == "freshness"
    assert secoc.Verifier(KEY, codec.ID_LAT_SAMPLES_FD_AUTH, clock=lambda: 0.0).check(data) == "mac"


@given(st.integers(0, 8 * 64 - 1), st.integers(0, 0xFFFF))
def test_a_bit_error_in_an_auth_door_frame_is_a_crc_or_a_mac_error(bit, counter):
    data = bytearray(codec.encode_door_samples_fd_auth(counter, 1, [(17, -3)] * 5, 99, KEY))
    data[bit // 8] ^= 1 << (bit % 8)
    if bit < 8 * MAC_AT:
        with pytest.raises(FrameError) as e:
            codec.decode_door_samples_fd_auth(bytes(data))
        assert e.value.kind == "crc"
    else:
        codec.decode_door_samples_fd_auth(bytes(data))
        assert secoc.Verifier(KEY, ID_DOOR_AUTH, clock=lambda: 0.0).check(bytes(data)) == "mac"


def _with_crc5(data: bytearray, data_id: int = DOOR_AUTH_DATA_ID) -> bytes:
    crc = compute_profile5_crc(bytes(data[:MAC_AT]), data_id)
    data[0], data[1] = crc & 0xFF, crc >> 8
    return bytes(data)


def test_auth_door_frame_length_range_and_masquerade():
    good = codec.encode_door_samples_fd_auth(7, 0, [(0, 0)], 5, KEY)
    with pytest.raises(FrameError, match="64 expected"):
        codec.decode_door_samples_fd_auth(good[:48])
    for n in (0, 13):
        bad = bytearray(good)
        bad[5] = n
        with pytest.raises(FrameError) as e:
            codec.decode_door_samples_fd_auth(_with_crc5(bad))
        assert e.value.kind == "range"
    for rows in ([], [(0, 0)] * 13):
        with pytest.raises(ValueError, match="1..12 samples"):
            codec.encode_door_samples_fd_auth(0, 0, rows, 0, KEY)
    for row in ((32768, 0), (0, -32769)):
        with pytest.raises(ValueError, match="outside its signed 16-bit field"):
            codec.encode_door_samples_fd_auth(0, 0, [row], 0, KEY)
    # the central authenticated frame has this very layout: its data ID and MAC tell them apart
    central = codec.encode_samples_fd_auth(7, 0, [100] * 6, [0] * 6, 5, KEY)
    with pytest.raises(FrameError, match="CRC"):
        codec.decode_door_samples_fd_auth(central)
    forged = _with_crc5(bytearray(central))
    assert len(codec.decode_door_samples_fd_auth(forged)) == 6
    assert secoc.Verifier(KEY, ID_DOOR_AUTH, clock=lambda: 0.0).check(forged) == "mac"


def test_bus_load_with_the_door_frames():
    # DOOR_SAMPLE: 5 bytes, 87..105 bits with worst-case stuffing, 2000 a second
    assert codec.frame_bits(DOOR_BYTES) == (87, 105)
    alone = codec.bus_load_percent(0, 8, 1_000_000, door_frames_per_s=2000)
    assert alone == pytest.approx((17.4, 21.0))
    # ACC, UFS, LAT and DOOR on a classic 1 Mbit/s bus: it fits, nearly full
    full = codec.bus_load_percent(2000, 8, 1_000_000, 2000, 2000, 2000)
    assert full == pytest.approx((80.8, 98.0)) and full[1] < 100
    # the central stream on CAN FD: the classic satellite frames
    assert codec.bus_load_percent(0, 8, 1_000_000, 2000, 2000, 2000) == pytest.approx((58.6, 71.0))
    # SecOC: 2000/12 authenticated door frames of 64 bytes, 500 kbit/s nominal, 2 Mbit/s data
    assert codec.fd_bus_load_percent(2000 / DOOR_PER_FRAME) == pytest.approx(
        (5.575, 6.783), abs=0.001
    )


def test_vehicle_state_codes_the_doors_and_status_says_their_fault():
    fitted = dict.fromkeys(("y", "sat_left", "door_right"), True)
    d = codec.decode_message(
        codec.ID_VEHICLE, codec.encode_message(codec.ID_VEHICLE, 1, **coding_signals(fitted))
    )
    assert (d["DoorLeftFitted"], d["DoorRightFitted"]) == (0, 1)
    got = coding_from_vehicle(d)
    assert got["door_right"] and not got["door_left"] and got["sat_left"]
    assert lateral_active({"door_left": True}) and not lateral_active({"y": True, "z": True})
    for mask, door in ((0, 0), (1 << 5, 1), (1 << 6, 1), (0b1100000, 1), (0b11111, 0)):
        data = codec.encode_status(1, 1, 0, 1, 7, 0, 0, mask)
        st_ = codec.decode_message(codec.ID_STATUS, data)
        assert st_["DoorFault"] == door and st_["GyroFault"] == (mask >> 4) & 1
        assert fault_signals(mask)["DoorFault"] == door
    assert fault_signals(0b10010) == {
        "LatYFault": 0,
        "LatZFault": 1,
        "SideLeftFault": 0,
        "SideRightFault": 0,
        "GyroFault": 1,
        "DoorFault": 0,
    }


def test_the_remote_reading_of_the_door_path():
    now = {"thorax_left", "curtain_left"}
    assert _fired_by("thorax_left", now, False, True) == "door"
    assert _fired_by("curtain_left", now, False, True) == "door"
    assert _fired_by("thorax_left", now, True, False) == "side"
    assert _fired_by("curtain_right", {"curtain_right"}, False, True) == "rollover"
    assert _fired_by("roll_pretensioners", {"roll_pretensioners"}, False, True) == "rollover"


# ---- the replay: acu run, the virtual bus, CAN FD, SecOC ------------------------------------


@pytest.mark.parametrize("mode", ["classic", "fd", "secoc"])
@pytest.mark.parametrize("name", [POLE, "side-mdb-54kmh"])
def test_a_side_crash_with_door_sensors_over_the_bus_equals_acu_run(cal, runs, name, mode):
    key = KEY if mode == "secoc" else None
    opts = ReplayOptions(realtime=False, fd=mode != "classic", secoc_key=key)
    out = replay_pulse(
        get_pulse(name), cal, {"interface": "virtual", "channel": f"door-{mode}-{name}"}, opts
    )
    want = runs[name].lateral.to_json()
    assert {k: v for k, v in out["lateral"].items() if k != "required_ms"} == want
    assert want["fired_by"]["thorax_left"] == "door"  # the door path decides these crashes
    assert out["lateral"]["fitted"]["door_left"] and out["lateral"]["fitted"]["door_right"]
    c = out["can"]
    assert c["door_missing"] == c["lat_missing"] == c["frames_lost"] == 0
    # one door frame per central frame: per sample classic, 12 samples per frame under SecOC
    # (as the central frames), per sample beside CAN FD central frames of 14
    n = c["lat_frames_received"] if key is None else c["frames_received"]
    assert c["door_frames_received"] == n
    node = c["node"]
    assert node["door_crc_errors"] == node["door_unauthenticated"] == node["mac_errors"] == 0


@pytest.mark.parametrize("mode", ["classic", "secoc"])
def test_door_frames_dropped_at_the_crash_fault_the_doors_and_the_side_path_decides(cal, lic, mode):
    """``--inject door_drop=4`` from time zero (under SecOC: the one frame holding them): the
    doors time out at the second missing sample and are never fired on; the 32 km/h pole then
    fires on the B-pillar path alone, as the engine decides with those door samples missing."""
    from can_replay.inject import parse_inject

    key = KEY if mode == "secoc" else None
    opts = ReplayOptions(realtime=False, secoc_key=key, inject=parse_inject("door_drop=4"))
    p = get_pulse(POLE)
    out = replay_pulse(p, cal, {"interface": "virtual", "channel": f"door-drop-{mode}"}, opts)
    lat = out["lateral"]
    assert lat["fired_by"]["thorax_left"] == "side"
    assert {(f["channel"], f["fault"]) for f in lat["faults"]} == {
        ("door_left", "timeout"),
        ("door_right", "timeout"),
    }
    t0 = sample_for_module(p, cal).t0_index
    per = 1 if key is None else codec.DOOR_AUTH_SAMPLES_PER_FRAME
    gone = set(range(t0, t0 + 4)) if key is None else set(range(t0 - t0 % per, t0 - t0 % per + per))
    want = _expected(cal, lic, p, {"door_left": gone, "door_right": gone}).to_json()
    assert {k: v for k, v in lat.items() if k != "required_ms"} == want
    assert out["can"]["frames_lost"] == 0 and out["can"]["door_missing"] == len(gone)


def test_the_deploy_frame_says_the_door_path_and_a_remote_module_reads_it(cal, runs):
    s = stream(POLE, cal, pulse=get_pulse(POLE))
    bus = CollectBus()
    node = FirmwareNode(bus, cal)
    feed(node, s.msgs)
    (d,) = bus.lateral_deploys()
    ref = runs[POLE].lateral
    assert d["DecisionSample"] == ref.outputs["thorax_left"] == ref.door_index["left"]
    assert (d["DoorPath"], d["SidePath"], d["RolloverPath"]) == (1, 0, 0)
    node_bus = can.Bus(interface="virtual", channel="door-remote")
    remote = FirmwareNode(node_bus, cal).start()
    notifier = can.Notifier(node_bus, [remote], timeout=0.05)
    try:
        out = replay_pulse(
            get_pulse(POLE),
            cal,
            {"interface": "virtual", "channel": "door-remote"},
            ReplayOptions(realtime=False, node=False, settle_s=5),
        )
    finally:
        notifier.stop()
        remote.stop()
        node_bus.shutdown()
    want = ref.to_json()
    assert out["lateral"]["outputs"] == want["outputs"]
    assert out["lateral"]["fired_by"] == want["fired_by"]


def test_only_the_fitted_door_is_sent_and_coded(cal, lic):
    """A pulse with the left door sensor only: its DOOR_SAMPLE frames carry the right door as
    0, VEHICLE_STATE codes the left one only, and the node decides as ``acu run``."""
    p = _without(get_pulse(POLE), "door_right")
    s = stream(p.meta.name, cal, pulse=p)
    doors = [codec.decode_door_sample(bytes(m.data)) for m in s.msgs if _is_door(m)]
    assert len(doors) == s.n_samples and {f.right for f in doors} == {0}
    assert max(abs(f.left) for f in doors) > 10
    vs = [
        codec.decode_message(codec.ID_VEHICLE, bytes(m.data))
        for m in s.msgs
        if m.arbitration_id == codec.ID_VEHICLE
    ]
    assert {(v["DoorLeftFitted"], v["DoorRightFitted"]) for v in vs} == {(1, 0)}
    node = FirmwareNode(CollectBus(), cal)
    feed(node, s.msgs)
    ref = run_pulse(p, cal).lateral
    assert node.lateral_result(s.t0).to_json() == ref.to_json()
    assert ref.fitted["door_left"] and not ref.fitted["door_right"]
    assert node.counts["door_missing"] == 0


def test_a_pulse_without_door_sensors_sends_no_door_frames(cal, runs):
    p = _without(_without(get_pulse("side-mdb-54kmh"), "door_left"), "door_right")
    s = stream(p.meta.name, cal, pulse=p)
    assert not any(_is_door(m) for m in s.msgs)
    node = FirmwareNode(CollectBus(), cal)
    feed(node, s.msgs)
    assert node.lateral_result(s.t0).to_json() == run_pulse(p, cal).lateral.to_json()
    assert node.counts["door_missing"] == node.counts["door_frames"] == 0
    s = stream(p.meta.name, cal, pulse=p, secoc_key=KEY)
    assert not any(m.arbitration_id == ID_DOOR_AUTH for m in s.msgs)


# ---- the node: lost, corrupt, forged door frames ---------------------------------------------


def test_door_frames_lost_at_the_crash_fault_the_doors_and_the_satellite_path_decides(cal, lic):
    """The door frames of 4 samples from time zero are lost: both doors time out at the second
    one, the door path never fires, and the B-pillar satellite's side path fires later: the
    lateral engine's decision with those samples missing, sample for sample."""
    p = get_pulse(POLE)
    s = stream(POLE, cal, pulse=p)
    gone = set(range(s.t0, s.t0 + 4))
    msgs = [m for m in s.msgs if not (_is_door(m) and round(m.timestamp * s.fs_hz) in gone)]
    bus = CollectBus()
    node = FirmwareNode(bus, cal)
    feed(node, msgs)
    got = node.lateral_result(s.t0)
    want = _expected(cal, lic, p, {"door_left": gone, "door_right": gone})
    assert got == want
    assert {(f["channel"], f["fault"], f["index"]) for f in got.faults} == {
        ("door_left", "timeout", s.t0 + 1),
        ("door_right", "timeout", s.t0 + 1),
    }
    assert got.fired_by["thorax_left"] == "side" and got.door_index["left"] is None
    assert node.counts["door_missing"] == 4 and node.counts["lat_missing"] == 0
    status = [
        codec.decode_message(codec.ID_STATUS, bytes(m.data))
        for m in bus.sent
        if m.arbitration_id == codec.ID_STATUS
    ]
    assert (status[0]["DoorFault"], status[0]["WarningLamp"]) == (0, 0)
    assert (status[-1]["DoorFault"], status[-1]["WarningLamp"], status[-1]["SideLeftFault"]) == (
        1,
        1,
        0,
    )


def test_a_lost_lateral_frame_is_missing_on_its_channels_only(cal, lic):
    p = get_pulse(POLE)
    s = stream(POLE, cal, pulse=p)
    k = s.t0 + 30
    msgs = [
        m
        for m in s.msgs
        if not (m.arbitration_id == codec.ID_LAT_SAMPLE and round(m.timestamp * s.fs_hz) == k)
    ]
    node = FirmwareNode(CollectBus(), cal)
    feed(node, msgs)
    sats = {"sat_left": {k}, "sat_right": {k}}
    assert node.lateral_result(s.t0) == _expected(cal, lic, p, sats)
    assert node.counts["lat_missing"] == 1 and node.counts["door_missing"] == 0


def test_corrupt_and_short_door_frames_are_counted_and_missing(cal, lic):
    p = get_pulse(POLE)
    s = stream(POLE, cal, pulse=p)
    k = s.t0 + 2
    msgs = _replace_door(
        s.msgs, k, s.fs_hz, lambda f: [_door_msg(f.counter, f.left, f.right, crc_ok=False)]
    )
    short = can.Message(
        arbitration_id=ID_DOOR, data=codec.encode_door_sample(k + 1, 0, 0)[:4], is_extended_id=False
    )
    msgs = _after_central(msgs, k + 1, [short])
    node = FirmwareNode(CollectBus(), cal)
    feed(node, msgs)
    assert node.counts["door_crc_errors"] == 1 and node.counts["dlc_errors"] == 1
    assert node.counts["door_missing"] == 1
    assert node.lateral_result(s.t0) == _expected(
        cal, lic, p, {"door_left": {k}, "door_right": {k}}
    )
    assert node.state()[1] & 16  # CRC errors seen, in ACU_STATUS FaultBits


@pytest.mark.parametrize(
    "kind, count",
    [
        ("crc", "door_crc_errors"),
        ("late", "door_late"),
        ("far", "door_outliers"),
        ("conflict", "door_conflicts"),
        ("repeat", "door_repeated"),
    ],
)
def test_a_forged_door_frame_is_refused_and_counted(cal, lic, runs, kind, count):
    """A door rise of crash level (the left door near its rail) in a door slam, 2 ms after
    contact (where the slam's own B-pillar satellite confirms 1 km/h): refused by CRC, window
    or conflict, counted; a repeat of the genuine frame is dropped. The slam never fires (and
    one accepted sample would not arm the door path either: its 1 ms hold,
    ``tests/test_door_pressure.py::test_a_one_sample_glitch_in_a_slam_never_arms``)."""
    s = stream(SLAM, cal, pulse=get_pulse(SLAM))
    at = s.t0 + 4
    rail = DOOR_SENSOR.counts_max - 1
    genuine = next(
        codec.decode_door_sample(bytes(m.data))
        for m in s.msgs
        if _is_door(m) and round(m.timestamp * s.fs_hz) == at
    )
    forged = {
        "crc": [_door_msg(at, rail, crc_ok=False)],
        "late": [_door_msg(at - 4, rail)],
        "far": [_door_msg(at + LAT_AHEAD + 3, rail)],
        "conflict": [_door_msg(at, rail)],
        "repeat": [_door_msg(at, genuine.left, genuine.right)],
    }[kind]
    node = FirmwareNode(CollectBus(), cal)
    feed(node, _after_central(s.msgs, at, forged))
    assert node.counts[count] >= 1
    got = node.lateral_result(s.t0)
    assert not got.deployed
    if kind == "conflict":  # two payloads for the sample: its door values are not used
        assert node.counts["door_missing"] == 1
        assert got == _expected(cal, lic, get_pulse(SLAM), {"door_left": {at}, "door_right": {at}})
    else:
        assert node.counts["door_missing"] == 0 and got.to_json() == runs[SLAM].lateral.to_json()


def test_a_door_code_outside_the_sensors_range_is_missing_on_that_door(cal, lic):
    """The field has 12 bits, the sensor 10: a code beyond 511 is out of range; that door's
    sample is missing (two in a row: its timeout), the other door's still used."""
    p = get_pulse(POLE)
    s = stream(POLE, cal, pulse=p)
    k = s.t0 + 10
    bad = lambda f: [_door_msg(f.counter, DOOR_SENSOR.counts_max + 1, f.right)]  # noqa: E731
    msgs = _replace_door(_replace_door(s.msgs, k, s.fs_hz, bad), k + 1, s.fs_hz, bad)
    node = FirmwareNode(CollectBus(), cal)
    feed(node, msgs)
    assert node.counts["door_range_errors"] == 2 and node.counts["door_missing"] == 0
    got = node.lateral_result(s.t0)
    assert got == _expected(cal, lic, p, {"door_left": {k, k + 1}})
    assert [(f["channel"], f["fault"]) for f in got.faults] == [("door_left", "timeout")]
    # out of range on a door that is not coded: nothing to count
    q = _without(p, "door_right")
    s = stream(q.meta.name, cal, pulse=q)
    right_bad = lambda f: [_door_msg(f.counter, f.left, 2047)]  # noqa: E731
    node = FirmwareNode(CollectBus(), cal)
    feed(node, _replace_door(s.msgs, k, s.fs_hz, right_bad))
    assert node.counts["door_range_errors"] == 0
    assert node.lateral_result(s.t0).to_json() == run_pulse(q, cal).lateral.to_json()


def test_door_frames_before_the_stream_is_synchronised(cal, runs):
    """Before the central stream's first frames the door frames are kept by their 8-bit counter:
    a repeat dropped, a second payload a conflict (that sample missing), far counters late or
    out of window."""
    s = stream(POLE, cal, pulse=get_pulse(POLE))
    fs = s.fs_hz
    msgs = _replace_door(s.msgs, 0, fs, lambda f: [_door_msg(0, f.left, f.right)] * 2)
    msgs = _replace_door(msgs, 1, fs, lambda f: [_door_msg(1, f.left, f.right), _door_msg(1, 77)])
    first = next(i for i, m in enumerate(msgs) if m.arbitration_id == codec.ID_SAMPLE)
    msgs[first:first] = [_door_msg(200, 0), _door_msg(100, 0)]  # 56 behind, 100 ahead
    node = FirmwareNode(CollectBus(), cal)
    feed(node, msgs)
    c = node.counts
    assert (c["door_repeated"], c["door_conflicts"], c["door_late"], c["door_outliers"]) == (
        1,
        1,
        1,
        1,
    )
    assert c["door_missing"] == 1 and c["lat_missing"] == 0
    assert node.lateral_result(s.t0).to_json()["outputs"] == runs[POLE].lateral.to_json()["outputs"]


def test_old_door_frames_before_sync_are_stale(lic):
    """Sample c and c + 256 share an 8-bit counter: an old door frame never stands in for a
    lost new one, nor a conflicting old payload for a new one."""
    counts: dict = defaultdict(int)
    link = LateralLink(lic, counts)
    link.code({"y": True, "sat_left": True, "door_left": True}, 0)
    for c in range(303):
        link.on_door_frame(codec.DoorFrame(c & 0xFF, c & 0x1FF, 0), None)
        link.on_frame(codec.LatFrame(c & 0xFF, 0, 0, 0, 0), None)
    link.resolve_presync(300)
    got = link.take(300)
    assert got[8:12] == (300, True, 0, True)  # door_left, ok; door_right uncoded
    assert not link.has(310) and counts["door_conflicts"] == 0
    assert counts["door_late"] > 0  # the ones older than the last wrap


def test_without_door_coding_door_frames_are_ignored(cal, runs):
    """VEHICLE_STATE without the door bits (an older vehicle network): door frames counted
    (``door_unexpected``) and ignored; the module decides without its doors."""
    p = get_pulse(POLE)
    s = stream(POLE, cal, pulse=p)
    recoded = []
    for m in s.msgs:
        if m.arbitration_id == codec.ID_VEHICLE:
            d = codec.decode_message(codec.ID_VEHICLE, bytes(m.data))
            d = {k: v for k, v in d.items() if k not in ("CRC", "AliveCounter")}
            d["DoorLeftFitted"] = d["DoorRightFitted"] = 0
            m = can.Message(
                arbitration_id=codec.ID_VEHICLE,
                data=codec.encode_message(codec.ID_VEHICLE, m.data[1] & 0xF, **d),
                is_extended_id=False,
                timestamp=m.timestamp,
            )
        recoded.append(m)
    node = FirmwareNode(CollectBus(), cal)
    feed(node, recoded)
    q = _without(_without(p, "door_left"), "door_right")
    assert node.lateral_result(s.t0).to_json() == run_pulse(q, cal).lateral.to_json()
    assert node.counts["door_unexpected"] == node.counts["door_frames"] == s.n_samples
    # and without any lateral coding at all
    node = FirmwareNode(CollectBus(), cal)
    feed(node, [m for m in s.msgs if m.arbitration_id != codec.ID_VEHICLE])
    assert node.lateral_result(s.t0) is None and node.counts["door_unexpected"] == s.n_samples


def test_a_quiet_bus_waits_for_the_door_frame(cal):
    """The held central frame waits for its door frame too (sent last: a host stall before it
    must not make a missing door sample)."""
    s = stream(POLE, cal, pulse=get_pulse(POLE))
    node = FirmwareNode(CollectBus(), cal)
    central = [i for i, m in enumerate(s.msgs) if m.arbitration_id == codec.ID_SAMPLE]
    door = next(i for i in range(central[10], central[11]) if _is_door(s.msgs[i]))
    for m in s.msgs[:door]:  # up to the LAT frame of sample 10, not its door frame
        node.on_message_received(m)
    fed = node.counts["samples_fed"]
    node._idle_flush()
    assert node.counts["samples_fed"] == fed
    node.on_message_received(s.msgs[door])
    node._idle_flush()
    assert node.counts["samples_fed"] == fed + 1 and node.counts["door_missing"] == 0


def test_an_error_taking_a_lateral_sample_is_missing_on_every_channel(cal, monkeypatch):
    s = stream(POLE, cal, pulse=get_pulse(POLE))
    node = FirmwareNode(CollectBus(), cal)
    real = node.lat._door.take
    calls = {"n": 0}

    def failing(counter):
        calls["n"] += 1
        if calls["n"] == 25:
            raise RuntimeError("door ring broken")
        return real(counter)

    monkeypatch.setattr(node.lat._door, "take", failing)
    with node:
        for m in s.msgs:
            node.on_message_received(m)
    assert node.counts["internal_errors"] == 1 and "door ring broken" in node.internal_fault
    assert node.engine.k == node.lat.engine.k == s.n_samples


# ---- SecOC ---------------------------------------------------------------------------------


def _secoc(cal, name: str = SLAM, pulse: Pulse | None = None, now: float | None = None):
    now = time.time() if now is None else now
    s = stream(name, cal, pulse=pulse or get_pulse(name), secoc_key=KEY)
    node = FirmwareNode(CollectBus(), cal, secoc_key=KEY)
    node.verifier.clock = node.lat_verifier.clock = node.door_verifier.clock = lambda: now
    return s, node


def _is_door_auth(m: can.Message) -> bool:
    return m.arbitration_id == ID_DOOR_AUTH


def test_under_secoc_door_samples_travel_authenticated(cal, runs):
    s, node = _secoc(cal, POLE)
    auth = [m for m in s.msgs if _is_door_auth(m)]
    assert auth and not any(_is_door(m) for m in s.msgs)
    assert all(m.is_fd and len(m.data) == 64 for m in auth)
    # each sent before the central frame that completes the same 12 samples
    for m in auth:
        first = codec.decode_door_samples_fd_auth(bytes(m.data))[0].counter
        i = s.msgs.index(m)
        nxt = next(x for x in s.msgs[i:] if x.arbitration_id == codec.ID_SAMPLES_FD_AUTH)
        assert int.from_bytes(nxt.data[3:5], "little") == first
    feed(node, s.msgs)
    assert node.lateral_result(s.t0).to_json() == runs[POLE].lateral.to_json()
    assert node.counts["door_missing"] == node.counts["mac_errors"] == 0


@pytest.mark.parametrize("withheld", [False, True])
def test_forged_plain_door_frames_under_secoc_are_counted_and_dropped(cal, lic, runs, withheld):
    """Forged DOOR_SAMPLE frames (the left door on its rail from time zero) on a SecOC bus:
    counted (``door_unauthenticated``), dropped, never used; beside the genuine authenticated
    door frames nothing changes, and with those withheld the doors time out."""
    s, node = _secoc(cal, POLE)
    rail = DOOR_SENSOR.counts_max - 1
    forged = []
    for i in range(s.t0, s.n_samples):
        m = _door_msg(i, rail, rail)
        m.timestamp = i / s.fs_hz
        forged.append(m)
    msgs = [m for m in s.msgs if not (withheld and _is_door_auth(m))]
    merged = sorted(msgs + forged, key=lambda m: m.timestamp)  # stable: the genuine first
    feed(node, merged)
    c = node.counts
    assert c["door_unauthenticated"] == len(forged) and c["lat_unauthenticated"] == 0
    got = node.lateral_result(s.t0)
    if withheld:
        gone = set(range(s.n_samples))
        assert got == _expected(cal, lic, get_pulse(POLE), {"door_left": gone, "door_right": gone})
        assert {f["channel"] for f in got.faults} == {"door_left", "door_right"}
        assert got.door_index == {"left": None, "right": None}
    else:
        assert got.to_json() == runs[POLE].lateral.to_json() and c["door_missing"] == 0


def test_authenticated_door_frames_with_a_bad_mac_stale_or_without_a_key(cal, runs):
    s, node = _secoc(cal, SLAM)
    genuine = [m for m in s.msgs if _is_door_auth(m)]
    g = genuine[3]
    wrong = can.Message(
        arbitration_id=ID_DOOR_AUTH,
        data=bytes(g.data[:MAC_AT]) + bytes(4),
        is_extended_id=False,
        is_fd=True,
        timestamp=g.timestamp,
    )
    replayed = can.Message(
        arbitration_id=ID_DOOR_AUTH,
        data=bytes(g.data),
        is_extended_id=False,
        is_fd=True,
        timestamp=g.timestamp,
    )
    bad_n = bytearray(g.data)
    bad_n[5] = 13
    bad_crc = bytearray(g.data)
    bad_crc[0] ^= 0x5A
    bads = [
        can.Message(
            arbitration_id=ID_DOOR_AUTH,
            data=d,
            is_extended_id=False,
            is_fd=True,
            timestamp=g.timestamp,
        )
        for d in (bytes(g.data[:32]), _with_crc5(bad_n), bytes(bad_crc))
    ]
    msgs = []
    for m in s.msgs:
        if m is g:
            msgs += [wrong, m, replayed, *bads]  # the forgery first: it locks nothing out
        else:
            msgs.append(m)
    feed(node, msgs)
    c = node.counts
    assert (c["mac_errors"], c["freshness_errors"]) == (1, 1)
    assert (c["dlc_errors"], c["range_errors"], c["door_crc_errors"]) == (1, 1, 1)
    assert c["door_missing"] == 0
    assert node.lateral_result(s.t0).to_json() == runs[SLAM].lateral.to_json()
    # no key: an authenticated door frame cannot be checked, and the plain ones work
    plain = stream(SLAM, cal, pulse=get_pulse(SLAM))
    node = FirmwareNode(CollectBus(), cal)
    extra = sorted(genuine, key=lambda m: m.timestamp)
    feed(node, sorted(plain.msgs + extra, key=lambda m: m.timestamp))
    assert node.counts["door_unauthenticated"] == len(genuine)
    assert node.lateral_result(plain.t0).to_json() == runs[SLAM].lateral.to_json()


def test_the_door_frames_have_their_own_freshness_order(cal, runs):
    """A door frame's freshness value is judged against the last door frame's only: the lateral
    and central frames of later samples, accepted first, do not make it stale."""
    s, node = _secoc(cal, POLE)

    def fv(m: can.Message) -> int:
        return int.from_bytes(bytes(m.data)[54:MAC_AT], "little")

    # as the replay sends them: the lateral frame of samples 6..11 before the door frame of
    # 0..11, and a freshness value above the door frame's
    auth = [m for m in s.msgs if m.arbitration_id in (codec.ID_LAT_SAMPLES_FD_AUTH, ID_DOOR_AUTH)]
    i = next(i for i, m in enumerate(auth) if _is_door_auth(m))
    assert auth[i - 1].arbitration_id == codec.ID_LAT_SAMPLES_FD_AUTH and fv(auth[i - 1]) > fv(
        auth[i]
    )
    feed(node, s.msgs)
    assert node.counts["freshness_errors"] == 0 and node.counts["door_missing"] == 0
    assert node.lateral_result(s.t0).to_json() == runs[POLE].lateral.to_json()
