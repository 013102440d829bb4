"""The lateral module under SecOC: LAT_SAMPLES_FD_AUTH (0x085), and the hole it closes.

Before it, with ``--secoc-key`` the central samples were authenticated but LAT_SAMPLE (central
Z, gyro, B-pillar satellites; E2E profile 2 with public data IDs) was not: the rollover path's
safing can be armed by Z, so forged LAT_SAMPLE frames (a gyro roll and Z off rest) fired both
curtains and the pretensioners of a module its user believed protected
(``test_the_forgery_fires_a_module_without_a_key`` shows what such frames do without a key).

The rules under test (``can_replay/node.py``, ``can_replay/lateral_rx.py``,
``can_replay/secoc.py``), restated as numbers, not imported:

* with a key the lateral samples come only from LAT_SAMPLES_FD_AUTH: CAN FD, 64 bytes, up to 6
  samples of (Z, gyro, left, right) int16, a 16-bit sample counter, E2E profile 5, a 48-bit
  freshness value (0.5 ms ticks) and the AES-128 CMAC over the CAN ID and bytes 0..59
  truncated to 32 bits;
* a plain LAT_SAMPLE is counted (``lat_unauthenticated``) and dropped; a wrong MAC counts
  ``mac_errors``; a freshness value not above the last accepted lateral one, or older than 2 s
  on the receiver's clock, counts ``freshness_errors``; none of them is used;
* a dropped lateral sample is a missing sample: two in a row latch the channel's timeout
  fault, and a faulted channel never fires;
* without a key nothing changes (LAT_SAMPLE as before), and an authenticated lateral frame is
  counted (``lat_unauthenticated``) and dropped.

Limits, restated: a forger who guesses the 32-bit MAC (one chance in 4.3e9 per frame) or holds
the key passes; a forger can always withhold frames (the channels fault: nothing fires, the
warning lamp lights); a genuine frame delayed by less than 2 s is still genuine (placed by its
sample counter, or late); a recording less than 2 s old is refused only by the freshness order,
so once a newer lateral frame was accepted (before that, at start-up, it is taken as the
genuine frame it is, and the live frames of the same samples conflict with it). The receiver's clock is set by the tests where they need a fixed one
(``_node``): the freshness check is the only wall clock the node reads.
"""

from __future__ import annotations

import time

import can
import cantools
import numpy as np
import pytest
from cantools.autosar import compute_profile5_crc
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from can_replay import codec, secoc
from can_replay.errors import FrameError
from can_replay.inject import parse_inject
from can_replay.logreplay import read_log
from can_replay.node import FirmwareNode
from can_replay.offline import CollectBus, feed, stream
from can_replay.session import ReplayOptions, replay_pulse
from firmware_model.lateral import LATERAL_OUTPUTS
from firmware_model.runner import run_pulse
from sensing.analysis import get_pulse
from sensing.calibration import load_calibration
from sensing.pulse import Pulse, PulseMeta

# restated from acu.dbc and secoc.py (a changed layout or rule must fail here)
ID_LAT_AUTH = 0x085
LAT_PER_FRAME = 6
LSB_Z, LSB_P, LSB_S = 0.05859375, 0.146484375, 0.46875
TICKS_PER_S = 2000
FRESHNESS_WINDOW_S = 2.0
FV_AT, MAC_AT = 54, 60

KEY = bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c")
FS = 2000.0
N = int(0.8 * FS)  # the at-rest stream the attacks run against
N0 = int(0.2 * FS)
LATERAL_CHANNELS = {"z", "sat_left", "sat_right", "gyro"}  # the ones LAT frames carry
PROPERTY = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def rest_pulse() -> Pulse:
    """Every lateral channel fitted, the vehicle at rest (Z 1 g): nothing may fire."""
    zero = np.zeros(N)
    return Pulse(
        np.vstack([zero, np.ones(N), zero, zero, zero]),
        FS,
        PulseMeta(name="lateral-rest", kind="rollover", expected="must-not-fire"),
        t0_index=N0,
        channel_names=("y", "z", "roll_rate_dps", "sat_left", "sat_right"),
    )


def roll_pulse() -> Pulse:
    """A genuine roll to the right: the rate ramping at 400 deg/s^2 to 250 deg/s (with a 3 deg/s
    ripple), -0.8 g lateral, Z 1 g; the same length as ``rest_pulse``."""
    t = (np.arange(N) - N0) / FS
    rate = np.clip(400.0 * t, 0.0, 250.0)
    rate = rate + np.where(rate > 20.0, 3.0 * np.sin(2 * np.pi * 7.0 * t), 0.0)
    zero = np.zeros(N)
    return Pulse(
        np.vstack([np.where(t >= 0, -0.8, 0.0), np.ones(N), rate, zero, zero]),
        FS,
        PulseMeta(name="lateral-roll", kind="rollover", expected="must-fire"),
        t0_index=N0,
        channel_names=("y", "z", "roll_rate_dps", "sat_left", "sat_right"),
    )


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


@pytest.fixture(scope="module")
def clean(cal):
    """``acu run``'s lateral decision on the at-rest pulse: what every attack must leave."""
    ref = run_pulse(rest_pulse(), cal).lateral
    assert not ref.deployed and not ref.faults
    return ref


def _secoc_stream(cal, pulse: Pulse):
    """The pulse's frames as the replayer sends them with the key, and the time they were made
    (the receiver's clock in ``_node``: a live bus)."""
    now = time.time()
    return stream(pulse.meta.name, cal, pulse=pulse, secoc_key=KEY), now


def _node(cal, now_s: float, key: bytes | None = KEY) -> tuple[FirmwareNode, CollectBus]:
    bus = CollectBus()
    node = FirmwareNode(bus, cal, secoc_key=key)
    if key is not None:
        clock = lambda: now_s  # noqa: E731
        node.verifier.clock = node.lat_verifier.clock = node.door_verifier.clock = clock
    return node, bus


def _merged(msgs: list, extra: list) -> list:
    """``extra`` among ``msgs`` by timestamp, each before the frames due at the same time."""
    tagged = [(m.timestamp, 1, k, m) for k, m in enumerate(msgs)]
    tagged += [(m.timestamp, 0, k, m) for k, m in enumerate(extra)]
    return [t[3] for t in sorted(tagged, key=lambda t: t[:3])]


def _is_lat_auth(m: can.Message) -> bool:
    return m.arbitration_id == codec.ID_LAT_SAMPLES_FD_AUTH


def _span(m: can.Message) -> tuple[int, int]:
    """First and last sample counter of a LAT_SAMPLES_FD_AUTH frame."""
    fr = codec.decode_lat_samples_fd_auth(bytes(m.data))
    return fr[0].counter, fr[-1].counter


def _fv(m: can.Message) -> int:
    return int.from_bytes(bytes(m.data)[FV_AT:MAC_AT], "little")


def _roll_rows(start: int, peak: int, direction: int, dz_cg: int, sl: int, sr: int) -> dict:
    """A forger's roll from sample ``start``: the rate ramping at 400 deg/s^2 to ``peak``, Z
    ``dz_cg`` centi-g off rest (enough arms the rollover safing without any Y), satellites at
    ``sl``/``sr``: sample -> (z, p, sl, sr) codes."""
    z = int(round((1.0 + dz_cg / 100.0) / LSB_Z))
    rows = {}
    for i in range(start, N):
        rate = direction * min(400.0 * (i - start) / FS, float(peak))
        rows[i] = (z, max(-2047, min(2047, int(round(rate / LSB_P)))), sl, sr)
    return rows


def _plain(i: int, row: tuple) -> can.Message:
    return can.Message(
        arbitration_id=codec.ID_LAT_SAMPLE,
        data=codec.encode_lat_sample(i, *row),
        is_extended_id=False,
        timestamp=i / FS,
    )


def _auth(i: int, rows: list, fv: int, key: bytes) -> can.Message:
    return can.Message(
        arbitration_id=codec.ID_LAT_SAMPLES_FD_AUTH,
        data=codec.encode_lat_samples_fd_auth(i, i // LAT_PER_FRAME, rows, fv, key),
        is_extended_id=False,
        is_fd=True,
        bitrate_switch=True,
        timestamp=(i + len(rows) - 1) / FS,
    )


def _with_crc(data: bytearray) -> bytes:
    crc = compute_profile5_crc(bytes(data[:MAC_AT]), codec.LAT_AUTH_DATA_ID)
    data[0], data[1] = crc & 0xFF, crc >> 8
    return bytes(data)


def _fired_nothing(node: FirmwareNode, bus: CollectBus, t0: int):
    lat = node.lateral_result(t0)
    assert not lat.deployed and not bus.lateral_deploys() and not bus.deploys()
    return lat


def _timeouts(lat) -> set:
    return {f["channel"] for f in lat.faults if f["fault"] == "timeout"}


# ---- DBC and codec -------------------------------------------------------------------------


def test_dbc_lat_samples_fd_auth_id_layout_and_e2e():
    db = cantools.database.load_file(codec.dbc_path(), strict=True)
    m = db.get_message_by_name("LAT_SAMPLES_FD_AUTH")
    assert m.frame_id == codec.ID_LAT_SAMPLES_FD_AUTH == ID_LAT_AUTH and m.is_fd
    assert m.length == 64 and m.senders == ["LATERAL"]
    # after LAT_SAMPLE, before every low-rate frame: the sample frames keep their priority
    assert codec.ID_LAT_SAMPLE < m.frame_id < db.get_message_by_name("VEHICLE_STATE").frame_id
    attrs = {k: v.value for k, v in m.dbc.attributes.items()}
    assert attrs["E2EProfile"] == 5 and attrs["VFrameFormat"] == 14
    assert attrs["E2EDataIdBase"] == codec.LAT_AUTH_DATA_ID
    assert codec.LAT_AUTH_DATA_ID not in {codec.FD_DATA_ID, codec.FD_AUTH_DATA_ID}
    want = {"CRC": (0, 16), "AliveCounter": (16, 8), "SampleCounter": (24, 16)}
    want |= {"NSamples": (40, 8), "FreshnessValue": (432, 48), "Mac": (480, 32)}
    for i in range(LAT_PER_FRAME):
        for k, (name, lsb) in enumerate(
            (("AccelZ", LSB_Z), ("RollRate", LSB_P), ("AccelSL", LSB_S), ("AccelSR", LSB_S))
        ):
            s = m.get_signal_by_name(f"{name}{i}")
            assert (s.start, s.length, s.scale, s.is_signed) == (
                48 + 64 * i + 16 * k,
                16,
                lsb,
                True,
            )
    for name, (start, length) in want.items():
        s = m.get_signal_by_name(name)
        assert (s.start, s.length) == (start, length), name
    assert "bytes 0..59" in m.comment and "Bus load" in m.comment


@given(
    st.integers(0, 0xFFFF),
    st.integers(0, 255),
    st.lists(st.tuples(*[st.integers(-32768, 32767)] * 4), min_size=1, max_size=LAT_PER_FRAME),
    st.integers(0, (1 << 48) - 1),
    st.binary(min_size=16, max_size=16),
)
def test_lat_auth_codec_round_trip_matches_cantools(counter, alive, rows, fv, key):
    data = codec.encode_lat_samples_fd_auth(counter, alive, rows, fv, key)
    assert len(data) == 64
    got = codec.decode_lat_samples_fd_auth(data)
    assert got == [codec.LatFrame((counter + i) & 0xFFFF, *r) for i, r in enumerate(rows)]
    d = codec.database().decode_message(ID_LAT_AUTH, data)
    assert (d["SampleCounter"], d["AliveCounter"], d["NSamples"]) == (counter, alive, len(rows))
    assert d["FreshnessValue"] == fv and d["CRC"] == compute_profile5_crc(
        data[:MAC_AT], codec.LAT_AUTH_DATA_ID
    )
    for i, (z, p, sl, sr) in enumerate(rows):
        assert (d[f"AccelZ{i}"], d[f"RollRate{i}"]) == pytest.approx((z * LSB_Z, p * LSB_P))
        assert (d[f"AccelSL{i}"], d[f"AccelSR{i}"]) == pytest.approx((sl * LSB_S, sr * LSB_S))
    # the MAC is the node's verifier's: this frame verifies, under its own CAN ID only
    v = secoc.Verifier(key, ID_LAT_AUTH, clock=lambda: fv / TICKS_PER_S)
    assert v.check(data) is None and v.check(data) == "freshness"  # the second time: a replay
    assert secoc.Verifier(key, codec.ID_SAMPLES_FD_AUTH, clock=lambda: 0.0).check(data) == "mac"


@given(st.integers(0, 8 * 64 - 1), st.integers(0, 0xFFFF), st.integers(-2048, 2047))
def test_a_bit_error_is_a_crc_error_or_in_the_mac_a_mac_error(bit, counter, p):
    data = bytearray(codec.encode_lat_samples_fd_auth(counter, 1, [(17, p, -3, 4)] * 2, 99, KEY))
    data[bit // 8] ^= 1 << (bit % 8)
    if bit < 8 * MAC_AT:  # CRC-16 over bytes 2..59: every single-bit error
        with pytest.raises(FrameError) as e:
            codec.decode_lat_samples_fd_auth(bytes(data))
        assert e.value.kind == "crc"
    else:  # the MAC is not E2E's: the frame decodes, and fails authentication
        codec.decode_lat_samples_fd_auth(bytes(data))
        assert secoc.Verifier(KEY, ID_LAT_AUTH, clock=lambda: 0.0).check(bytes(data)) == "mac"


def test_lat_auth_frame_length_range_and_masquerade():
    good = codec.encode_lat_samples_fd_auth(7, 0, [(0, 0, 0, 0)], 5, KEY)
    with pytest.raises(FrameError, match="64 expected"):
        codec.decode_lat_samples_fd_auth(good[:48])
    for n in (0, 7):  # a valid CRC (public) around an NSamples the frame cannot hold
        bad = bytearray(good)
        bad[5] = n
        with pytest.raises(FrameError) as e:
            codec.decode_lat_samples_fd_auth(_with_crc(bad))
        assert e.value.kind == "range"
    for rows in ([], [(0, 0, 0, 0)] * 7):
        with pytest.raises(ValueError, match="1..6 samples"):
            codec.encode_lat_samples_fd_auth(0, 0, rows, 0, KEY)
    for row in ((40000, 0, 0, 0), (0, -32769, 0, 0)):  # never wrapped into another value
        with pytest.raises(ValueError, match="outside"):
            codec.encode_lat_samples_fd_auth(0, 0, [row], 0, KEY)
    # a central authenticated frame is not a lateral one: its E2E data ID differs, and with
    # the CRC recomputed (it is public) its MAC, made under 0x082, does not verify under 0x085
    central = codec.encode_samples_fd_auth(7, 0, [100] * 6, [0] * 6, 5, KEY)
    with pytest.raises(FrameError, match="CRC"):
        codec.decode_lat_samples_fd_auth(central)
    forged = _with_crc(bytearray(central))
    codec.decode_lat_samples_fd_auth(forged)
    assert secoc.Verifier(KEY, ID_LAT_AUTH, clock=lambda: 0.0).check(forged) == "mac"


def test_bus_load_of_the_authenticated_lateral_frame():
    """64-byte CAN FD with bit rate switch: 30 nominal + 549 data bits, 34 + 678 with
    worst-case stuffing; 2000/6 frames/s at 500 kbit/s nominal and 2 Mbit/s data."""
    assert codec.fd_frame_bits(64) == ((30, 549), (34, 678))
    lat = codec.fd_bus_load_percent(2000 / 6)
    assert lat == pytest.approx((11.15, 13.567), abs=0.01)
    acc = codec.fd_bus_load_percent(2000 / 12)
    assert [a + b for a, b in zip(lat, acc, strict=True)] == pytest.approx((16.7, 20.35), abs=0.03)
    # with the upfront satellite's classic frames: it all fits a 500 kbit/s / 2 Mbit/s bus
    ufs = codec.bus_load_percent(0, 8, 500_000, 2000)
    total = [a + b + c for a, b, c in zip(lat, acc, ufs, strict=True)]
    assert total == pytest.approx((54.7, 66.35), abs=0.03) and total[1] < 100
    # small FD frames have a 17-bit CRC
    assert codec.fd_frame_bits(8)[0] == (30, 1 + 4 + 64 + 4 + 17 + 6)


# ---- (a) the hole closed: forged plain LAT_SAMPLE frames under SecOC -----------------------


def test_the_forgery_fires_a_module_without_a_key(cal):
    """What the attack does where nothing authenticates the lateral frames: the lateral node's
    LAT_SAMPLE frames replaced, from 0.2 s, by a forged roll (Z 0.5 g off rest, the gyro
    ramping to 250 deg/s) fire both curtains and the pretensioners, with Y at rest."""
    s = stream("lateral-rest", cal, pulse=rest_pulse())
    rows = _roll_rows(N0, 250, 1, 50, 0, 0)
    msgs = [
        m for m in s.msgs if m.arbitration_id != codec.ID_LAT_SAMPLE or round(m.timestamp * FS) < N0
    ]
    node, bus = _node(cal, time.time(), key=None)
    feed(node, _merged(msgs, [_plain(i, r) for i, r in rows.items()]))
    lat = node.lateral_result(s.t0)
    assert {o for o in LATERAL_OUTPUTS if lat.outputs[o] is not None} == {
        "curtain_left",
        "curtain_right",
        "roll_pretensioners",
    }
    assert set(lat.fired_by.values()) == {None, "rollover"}


@PROPERTY
@given(
    start=st.integers(0, N - 12),
    peak=st.integers(30, 300),
    direction=st.sampled_from([1, -1]),
    dz_cg=st.integers(-300, 300),
    sl=st.integers(-512, 511),
    sr=st.integers(-512, 511),
    every=st.integers(1, 3),
    withheld=st.booleans(),
)
def test_property_forged_plain_lateral_frames_never_fire_under_secoc(
    cal, clean, start, peak, direction, dz_cg, sl, sr, every, withheld
):
    """Any forged LAT_SAMPLE (a gyro roll, Z off rest, satellites at any code; every sample
    from ``start`` or one in ``every``) on a SecOC bus: counted, dropped, never fired on;
    beside the genuine authenticated lateral frames it changes nothing, and with the genuine
    ones withheld from ``start`` the lateral channels fault."""
    s, now = _secoc_stream(cal, rest_pulse())
    rows = _roll_rows(start, peak, direction, dz_cg, sl, sr)
    forged = [_plain(i, rows[i]) for i in range(start, N, every)]
    msgs = s.msgs
    if withheld:
        msgs = [m for m in msgs if not (_is_lat_auth(m) and _span(m)[1] >= start)]
    node, bus = _node(cal, now)
    feed(node, _merged(msgs, forged))
    lat = _fired_nothing(node, bus, s.t0)
    c = node.counts
    assert c["lat_unauthenticated"] == len(forged) and c["unauthenticated"] == 0
    assert c["mac_errors"] == c["freshness_errors"] == 0
    if withheld:
        assert _timeouts(lat) == LATERAL_CHANNELS and c["lat_missing"] >= 2
    else:
        assert lat.to_json() == clean.to_json() and c["lat_missing"] == 0


# ---- (b) forged authenticated frames: a wrong MAC ------------------------------------------


@st.composite
def _mac_forgeries(draw, genuine: list, fv0: int):
    """Forged LAT_SAMPLES_FD_AUTH frames, and the genuine ones they stand for (withheld when
    ``instead``): a roll with a random MAC or one made with another key, at fresh (or later)
    freshness values; or genuine frames with bits flipped (the E2E CRC recomputed: it is
    public) anywhere but the CRC and NSamples bytes."""
    kind = draw(st.sampled_from(["random_mac", "wrong_key", "bitflip"]))
    instead = draw(st.booleans())
    out, replaced = [], set()
    if kind == "bitflip":
        picks = draw(st.lists(st.integers(0, len(genuine) - 1), min_size=1, max_size=12))
        for j in sorted(set(picks)):
            data = bytearray(genuine[j].data)
            bits = draw(
                st.lists(
                    st.integers(16, 8 * 64 - 1).filter(lambda b: b // 8 != 5),
                    min_size=1,
                    max_size=3,
                    unique=True,
                )
            )
            for b in bits:
                data[b // 8] ^= 1 << (b % 8)
            m = genuine[j]
            out.append(
                can.Message(
                    arbitration_id=m.arbitration_id,
                    data=_with_crc(data),
                    is_extended_id=False,
                    is_fd=True,
                    timestamp=m.timestamp,
                )
            )
            replaced.add(j)
        return out, replaced, instead
    start = LAT_PER_FRAME * draw(st.integers(0, (N - 12) // LAT_PER_FRAME))
    rows = _roll_rows(
        start, draw(st.integers(30, 300)), draw(st.sampled_from([1, -1])), 80, -511, 511
    )
    ahead = draw(st.integers(0, 1 << 20))  # a forger may claim the future: still no MAC
    other = draw(st.binary(min_size=16, max_size=16).filter(lambda k: k != KEY))
    for i in range(start, N, LAT_PER_FRAME):
        chunk = [rows[k] for k in range(i, min(N, i + LAT_PER_FRAME))]
        m = _auth(i, chunk, fv0 + i + ahead, other if kind == "wrong_key" else KEY)
        if kind == "random_mac":
            mac = draw(st.binary(min_size=4, max_size=4))
            assume(mac != bytes(m.data[MAC_AT:]))
            m.data = bytearray(bytes(m.data[:MAC_AT]) + mac)
        out.append(m)
        replaced.add(i // LAT_PER_FRAME)
    return out, replaced, instead


@PROPERTY
@given(data=st.data())
def test_property_a_wrong_mac_never_fires_and_counts_mac_errors(cal, clean, data):
    """Every forged authenticated lateral frame without the key's MAC is refused
    (``mac_errors``, one each), before its freshness value is looked at: a forged frame from
    the future locks nothing out. Beside the genuine frames nothing changes; instead of them,
    the lateral channels fault and nothing fires."""
    s, now = _secoc_stream(cal, rest_pulse())
    genuine = [m for m in s.msgs if _is_lat_auth(m)]
    fv0 = _fv(genuine[0]) - _span(genuine[0])[0]
    forged, replaced, instead = data.draw(_mac_forgeries(genuine, fv0))
    gone = {id(genuine[j]) for j in replaced} if instead else set()
    msgs = [m for m in s.msgs if id(m) not in gone]
    node, bus = _node(cal, now)
    feed(node, _merged(msgs, forged))
    lat = _fired_nothing(node, bus, s.t0)
    c = node.counts
    assert c["mac_errors"] == len(forged) and c["freshness_errors"] == 0
    if instead:
        assert _timeouts(lat) == LATERAL_CHANNELS
    else:
        assert lat.to_json() == clean.to_json() and c["lat_missing"] == 0


# ---- (c) replayed authenticated frames -----------------------------------------------------


@PROPERTY
@given(
    picks=st.lists(st.integers(0, N // LAT_PER_FRAME - 1), min_size=1, max_size=10),
    lag=st.integers(0, 60),
)
def test_property_a_replayed_lateral_frame_is_stale_and_unused(cal, clean, picks, lag):
    """Genuine lateral frames recorded on the bus and sent again ``lag`` lateral frames later
    (0: right after themselves): each a ``freshness_errors``, none used (the decision is the
    clean one, no sample placed twice)."""
    s, now = _secoc_stream(cal, rest_pulse())
    genuine = [m for m in s.msgs if _is_lat_auth(m)]
    replays = []
    for j in picks:
        at = genuine[min(len(genuine) - 1, j + lag)]
        m = genuine[j]
        copy = can.Message(
            arbitration_id=m.arbitration_id,
            data=bytes(m.data),
            is_extended_id=False,
            is_fd=True,
            timestamp=at.timestamp,
        )
        replays.append(copy)
    # after the genuine frame due at the same time (a recording sent again comes later)
    tagged = [(m.timestamp, 0, k, m) for k, m in enumerate(s.msgs)]
    tagged += [(m.timestamp, 1, k, m) for k, m in enumerate(replays)]
    msgs = [t[3] for t in sorted(tagged, key=lambda t: t[:3])]
    node, bus = _node(cal, now)
    feed(node, msgs)
    lat = _fired_nothing(node, bus, s.t0)
    c = node.counts
    assert c["freshness_errors"] == len(replays) and c["mac_errors"] == 0
    assert c["lat_repeated"] == c["lat_late"] == c["lat_missing"] == 0
    assert lat.to_json() == clean.to_json()


@pytest.mark.parametrize("before", [True, False], ids=["before-the-stream", "interleaved"])
@pytest.mark.parametrize("later_s", [FRESHNESS_WINDOW_S + 1.0, 60.0, 86400.0])
def test_a_roll_recorded_earlier_and_replayed_later_never_fires(cal, clean, later_s, before):
    """A genuine roll's lateral frames (0.8 s of them), recorded ``later_s`` before the live
    at-rest stream (the same key, the same sample counters), sent into it: its newest frame
    older than the 2 s window, all of it is stale, even before any live frame was accepted;
    the same recording on its own live bus fires."""
    t_rec = time.time() - later_s
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(secoc, "now_ticks", lambda clock=None: int(t_rec * TICKS_PER_S))
        rec = stream("lateral-roll", cal, pulse=roll_pulse(), secoc_key=KEY)
    live, now = _secoc_stream(cal, rest_pulse())
    # the recording is a real rollover: on its own bus, at its own time, it fires
    node, bus = _node(cal, t_rec)
    feed(node, rec.msgs)
    assert node.lateral_result(rec.t0).outputs["roll_pretensioners"] is not None
    recorded = [m for m in rec.msgs if _is_lat_auth(m)]
    if before:
        for m in recorded:
            m.timestamp = -1.0  # all of it ahead of the live stream's first frame
    node, bus = _node(cal, now)
    feed(node, _merged(live.msgs, recorded))
    lat = _fired_nothing(node, bus, live.t0)
    assert node.counts["freshness_errors"] == len(recorded) and node.counts["mac_errors"] == 0
    assert lat.to_json() == clean.to_json()


# ---- (d) real crashes over the virtual bus with SecOC = acu run ----------------------------


@pytest.mark.parametrize("name", ["side-mdb-54kmh", "roll-curb-28kmh"])
def test_real_crashes_over_the_virtual_bus_with_secoc_equal_acu_run(cal, name):
    """``acu run``, the virtual bus without SecOC and with it (``--fd --secoc-key``): the same
    lateral outputs, paths and fire samples."""
    p = get_pulse(name)
    ref = run_pulse(p, cal).lateral
    assert ref.deployed
    want = ref.to_json()
    outs = {}
    for mode, opts in (
        ("plain", ReplayOptions(realtime=False)),
        ("secoc", ReplayOptions(realtime=False, fd=True, secoc_key=KEY)),
    ):
        out = replay_pulse(p, cal, {"interface": "virtual", "channel": f"ls-{mode}-{name}"}, opts)
        outs[mode] = {k: v for k, v in out["lateral"].items() if k != "required_ms"}
        c = out["can"]["node"]
        assert c["lat_missing"] == 0 and c["frames_lost"] == 0
        assert c["mac_errors"] == c["freshness_errors"] == c["lat_unauthenticated"] == 0
    assert outs["plain"] == outs["secoc"] == want
    # the fire samples: the node's ACU_DEPLOY_LAT frames against acu run's output samples
    s, now = _secoc_stream(cal, p)
    node, bus = _node(cal, now)
    feed(node, s.msgs)
    got = node.lateral_result(s.t0)
    assert got.outputs == ref.outputs and got.fired_by == ref.fired_by
    fired = {ref.outputs[o] for o in LATERAL_OUTPUTS if ref.outputs[o] is not None}
    assert {d["DecisionSample"] for d in bus.lateral_deploys()} == fired


def test_a_paced_side_crash_with_secoc_equals_acu_run(cal):
    p = get_pulse("side-mdb-54kmh")
    ref = run_pulse(p, cal).lateral.to_json()
    opts = ReplayOptions(fd=True, secoc_key=KEY)
    out = replay_pulse(p, cal, {"interface": "virtual", "channel": "ls-paced"}, opts)
    assert {k: v for k, v in out["lateral"].items() if k != "required_ms"} == ref
    assert out["can"]["mode"] == "realtime" and out["can"]["node"]["freshness_errors"] == 0


def test_lateral_frames_lost_under_secoc_fault_the_channels_and_never_fire(cal):
    """``lat_drop=1`` at time zero: the authenticated frame holding that sample is lost whole
    (6 missing samples); the satellites time out at its second sample, nothing fires."""
    p = get_pulse("side-mdb-54kmh")
    opts = ReplayOptions(realtime=False, fd=True, secoc_key=KEY, inject=parse_inject("lat_drop=1"))
    out = replay_pulse(p, cal, {"interface": "virtual", "channel": "ls-drop"}, opts)
    lat = out["lateral"]
    assert not lat["deployed"]
    assert {(f["channel"], f["fault"]) for f in lat["faults"]} == {
        ("sat_left", "timeout"),
        ("sat_right", "timeout"),
    }
    assert out["can"]["node"]["lat_missing"] == LAT_PER_FRAME


# ---- the node's other branches -------------------------------------------------------------


def test_without_a_key_an_authenticated_lateral_frame_is_dropped_and_lat_sample_works(cal):
    """No key: LAT_SAMPLE as before; a LAT_SAMPLES_FD_AUTH cannot be checked, so it is
    counted (``lat_unauthenticated``) and dropped, however genuine."""
    p = get_pulse("side-mdb-54kmh")
    ref = run_pulse(p, cal).lateral
    plain = stream(p.meta.name, cal, pulse=p)
    auth, _ = _secoc_stream(cal, p)
    extra = [m for m in auth.msgs if _is_lat_auth(m)]
    central = [m for m in auth.msgs if m.arbitration_id == codec.ID_SAMPLES_FD_AUTH]
    node, bus = _node(cal, time.time(), key=None)
    feed(node, _merged(plain.msgs, extra + central))
    assert node.counts["lat_unauthenticated"] == len(extra)
    assert node.counts["unauthenticated"] == len(central)  # the central ones likewise
    assert node.lateral_result(plain.t0).to_json() == ref.to_json()


def test_a_short_corrupt_or_overfull_authenticated_lateral_frame_is_counted(cal, clean):
    s, now = _secoc_stream(cal, rest_pulse())
    g = next(m for m in s.msgs if _is_lat_auth(m) and _span(m)[0] == 60)
    bad_n = bytearray(g.data)
    bad_n[5] = 9
    bad_crc = bytearray(g.data)
    bad_crc[0] ^= 0x5A
    bads = [bytes(g.data[:32]), _with_crc(bad_n), bytes(bad_crc)]
    extra = [
        can.Message(
            arbitration_id=ID_LAT_AUTH, data=d, is_extended_id=False, is_fd=True, timestamp=0.03
        )
        for d in bads
    ]
    node, bus = _node(cal, now)
    feed(node, _merged(s.msgs, extra))
    c = node.counts
    assert (c["dlc_errors"], c["range_errors"], c["lat_crc_errors"]) == (1, 1, 1)
    assert _fired_nothing(node, bus, s.t0).to_json() == clean.to_json()


def test_a_log_of_a_secoc_replay_holds_its_authenticated_lateral_frames(cal, tmp_path):
    path = tmp_path / "secoc.blf"
    opts = ReplayOptions(realtime=False, fd=True, secoc_key=KEY, log_path=str(path))
    p = get_pulse("side-mdb-54kmh")
    out = replay_pulse(p, cal, {"interface": "virtual", "channel": "ls-log"}, opts)
    content = read_log(path)
    n = stream(p.meta.name, cal, pulse=p).n_samples
    assert content.lat_frames == out["can"]["lat_frames_received"] == -(-n // LAT_PER_FRAME)


def test_acu_replay_says_the_secoc_counts(tmp_path, capsys):
    """A rejected authenticated frame is a missing sample: ``acu replay`` prints the counts
    that say why samples went missing (here none)."""
    from acu.cli import main

    key = tmp_path / "k.hex"
    key.write_text(KEY.hex())
    assert main(["replay", "side-mdb-54kmh", "--fast", "--fd", "--secoc-key", str(key)]) == 0
    out = capsys.readouterr().out
    assert "SecOC: MAC errors 0, stale or repeated (freshness) 0" in out
    assert "unauthenticated 0 central / 0 lateral" in out
