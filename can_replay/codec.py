"""Frames of the shipped DBC (``acu.dbc``): the message catalogue is the DBC and nowhere else.

The sample frames are the hot path (2 kHz, and 20,000+ frames/s in fast replay): they are packed
with ``struct`` layouts that ``_check_layouts`` derives and verifies against the DBC at import
(cantools' generic encode/decode costs ~20-40 us per frame). The low-rate frames (deploy,
status, vehicle) go through cantools itself. Every protected frame carries an AUTOSAR E2E alive
counter and CRC (``e2e``), with data IDs from the DBC's ``E2EDataIdBase`` attribute.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from functools import cache, lru_cache
from importlib import resources

import cantools

from sensing.sensor import DOOR_CHANNELS, DOOR_SENSOR, GYRO_SENSOR, SIDE_SENSOR

from . import secoc
from .e2e import crc8_profile2, crc16_profile5, data_id_list
from .errors import FrameError, LayoutError

ID_DEPLOY, ID_SAMPLE, ID_SAMPLES_FD, ID_VEHICLE, ID_STATUS, ID_DIAG_REQ, ID_DIAG_RESP = (
    0x010,
    0x080,
    0x081,
    0x200,
    0x300,
    0x7E0,
    0x7E8,
)
ID_SAMPLES_FD_AUTH = 0x082  # SecOC-style authenticated CAN FD samples (``secoc``)
ID_DIAG_FUNCTIONAL = 0x7DF  # OBD/UDS functional request address (every module listens)
ID_TEST_EVENT = 0x310  # the replay tool's time-zero marker (the module ignores it)
# The upfront satellite's samples: right above the central sample frames (0x080-0x082), so the
# central stream wins arbitration when both are queued and both beat every low-rate frame
ID_UFS_SAMPLE = 0x083
# The lateral module's sensors of one sample (central Z, gyro, B-pillar satellites), after the
# upfront satellite's; and its deploy command, right after the frontal one
ID_LAT_SAMPLE = 0x084
# The same sensors authenticated (SecOC on), below every low-rate frame and after LAT_SAMPLE:
# with a key the replay sends this frame instead of LAT_SAMPLE
ID_LAT_SAMPLES_FD_AUTH = 0x085
# The door pressure sensors' samples (left and right front doors), right after the lateral
# frames: a side decision rests on them as on the B-pillar satellites, so they keep the sample
# frames' priority over every low-rate frame; a frame of their own since LAT_SAMPLE is full
ID_DOOR_SAMPLE = 0x086
# The same authenticated (SecOC on): the replay sends it instead of DOOR_SAMPLE with a key
ID_DOOR_SAMPLES_FD_AUTH = 0x087
ID_DEPLOY_LAT = 0x011
EVENT_TIME_ZERO = 1
FD_SAMPLES_PER_FRAME = 14
FD_AUTH_SAMPLES_PER_FRAME = 12
# 6 lateral samples of 4 x 16 bit fill the 48 bytes ACC_SAMPLES_FD_AUTH gives its 12 (x, y), and
# 6 divides 12: every authenticated central frame ends where a lateral one does, so the
# lateral samples of a central frame fed at once are all there when it arrives
LAT_AUTH_SAMPLES_PER_FRAME = 6
# 12 door samples of 2 x 16 bit fill the same 48 bytes, and every authenticated central frame
# (12 samples) ends where a door frame does; the side decision waits for the central frame
# under SecOC anyway, so 12 costs no decision time over 6 and halves the door frames' load
DOOR_AUTH_SAMPLES_PER_FRAME = 12

_SAMPLE = struct.Struct("<BBHhh")  # CRC, counter nibble, SampleCounter, AccelX, AccelY
_UFS = struct.Struct("<BBHh")  # CRC, counter nibble, SampleCounter, AccelU (6 bytes)
_FD_HEAD = struct.Struct("<HBHB")  # CRC16, AliveCounter, SampleCounter, NSamples
_FD_BODY = struct.Struct("<" + "hh" * FD_SAMPLES_PER_FRAME)


@lru_cache(maxsize=1)
def database() -> cantools.database.can.Database:
    text = resources.files("can_replay").joinpath("acu.dbc").read_text()
    return cantools.database.load_string(text, database_format="dbc")


def dbc_path() -> str:
    return str(resources.files("can_replay").joinpath("acu.dbc"))


def _data_id_base(frame_id: int) -> int:
    return int(database().get_message_by_frame_id(frame_id).dbc.attributes["E2EDataIdBase"].value)


SAMPLE_IDS = data_id_list(_data_id_base(ID_SAMPLE))
FD_DATA_ID = _data_id_base(ID_SAMPLES_FD)
UFS_IDS = data_id_list(_data_id_base(ID_UFS_SAMPLE))  # disjoint from SAMPLE_IDS (masquerade)
FD_AUTH_DATA_ID = _data_id_base(ID_SAMPLES_FD_AUTH)
LAT_IDS = data_id_list(_data_id_base(ID_LAT_SAMPLE))  # disjoint from SAMPLE_IDS and UFS_IDS
LAT_AUTH_DATA_ID = _data_id_base(ID_LAT_SAMPLES_FD_AUTH)
DOOR_IDS = data_id_list(_data_id_base(ID_DOOR_SAMPLE))  # disjoint from every sample frame's
DOOR_AUTH_DATA_ID = _data_id_base(ID_DOOR_SAMPLES_FD_AUTH)


@dataclass(frozen=True, slots=True)
class SampleFrame:
    counter: int  # 16-bit sample counter
    alive: int  # 4-bit E2E counter
    x: int  # counts
    y: int


def encode_sample(counter: int, alive: int, x: int, y: int) -> bytes:
    buf = bytearray(_SAMPLE.pack(0, alive & 0xF, counter & 0xFFFF, x, y))
    buf[0] = crc8_profile2(buf, SAMPLE_IDS[alive & 0xF])
    return bytes(buf)


def decode_sample(data: bytes) -> SampleFrame:
    if len(data) != 8:
        raise FrameError("dlc", f"ACC_SAMPLE has {len(data)} bytes, 8 expected")
    crc, alive, counter, x, y = _SAMPLE.unpack(data)
    alive &= 0xF
    if crc != crc8_profile2(data, SAMPLE_IDS[alive]):
        raise FrameError("crc", f"ACC_SAMPLE counter {counter}: CRC mismatch")
    return SampleFrame(counter, alive, x, y)


@dataclass(frozen=True, slots=True)
class UfsFrame:
    counter: int  # 16-bit sample counter of the central stream
    alive: int  # 4-bit E2E counter
    u: int  # the satellite's counts


def encode_ufs_sample(counter: int, alive: int, u: int) -> bytes:
    """UFS_SAMPLE: one upfront satellite sample (by struct: it is a 2 kHz frame)."""
    buf = bytearray(_UFS.pack(0, alive & 0xF, counter & 0xFFFF, u))
    buf[0] = crc8_profile2(buf, UFS_IDS[alive & 0xF])
    return bytes(buf)


def decode_ufs_sample(data: bytes) -> UfsFrame:
    """:raises FrameError: a length other than the DBC's, or a CRC that fails."""
    if len(data) != _UFS.size:
        raise FrameError("dlc", f"UFS_SAMPLE has {len(data)} bytes, {_UFS.size} expected")
    crc, alive, counter, u = _UFS.unpack(data)
    alive &= 0xF
    if crc != crc8_profile2(data, UFS_IDS[alive]):
        raise FrameError("crc", f"UFS_SAMPLE counter {counter}: CRC mismatch")
    return UfsFrame(counter, alive, u)


@dataclass(frozen=True, slots=True)
class LatFrame:
    # the central stream's sample counter: modulo 256 in LAT_SAMPLE (low nibble: the E2E
    # counter), 16 bit in LAT_SAMPLES_FD_AUTH
    counter: int
    z: int  # central Z counts (the central ADC's LSB)
    p: int  # gyro counts
    sl: int  # left B-pillar satellite counts
    sr: int  # right B-pillar satellite counts


LAT_VALUES = ("AccelZ", "RollRate", "AccelSL", "AccelSR")  # LatFrame's z, p, sl, sr
# the lateral module's channels those values carry, in the frame's order (sender and receiver)
LAT_FRAME_CHANNELS = ("z", "gyro", "sat_left", "sat_right")


def _fields(frame_id: int, names: tuple[str, ...]) -> tuple[tuple[int, int], ...]:
    """(start bit, width) of each value of a packed classic frame, from the DBC: the fields
    are not byte aligned (LAT_SAMPLE: four sensors in 8 bytes), so they are packed into one
    integer."""
    msg = database().get_message_by_frame_id(frame_id)
    return tuple((msg.get_signal_by_name(n).start, msg.get_signal_by_name(n).length) for n in names)


_LAT_FIELDS = _fields(ID_LAT_SAMPLE, LAT_VALUES)


def _pack(name: str, nbytes: int, ids: tuple[int, ...], fields, names, counter: int, vals) -> bytes:
    """A profile-2 frame of byte 0 CRC, byte 1 the 8-bit sample counter (its low nibble the
    E2E counter) and signed ``fields``. :raises ValueError: a value outside its field"""
    c = counter & 0xFF
    v = c << 8
    for (at, width), vname, val in zip(fields, names, vals, strict=True):
        half = 1 << (width - 1)
        if not -half <= val < half:
            raise ValueError(f"{name} {vname} {val}: outside its signed {width}-bit field")
        v |= (val & (2 * half - 1)) << at
    buf = bytearray(v.to_bytes(nbytes, "little"))
    buf[0] = crc8_profile2(buf, ids[c & 0xF])
    return bytes(buf)


def _unpack(name: str, nbytes: int, ids: tuple[int, ...], fields, data: bytes) -> list[int]:
    """[counter, values...] of a frame ``_pack`` made. :raises FrameError: length, CRC"""
    if len(data) != nbytes:
        raise FrameError("dlc", f"{name} has {len(data)} bytes, {nbytes} expected")
    c = data[1]
    if data[0] != crc8_profile2(data, ids[c & 0xF]):
        raise FrameError("crc", f"{name} counter {c}: CRC mismatch")
    v = int.from_bytes(data, "little")
    out = [c]
    for at, width in fields:
        f = (v >> at) & ((1 << width) - 1)
        out.append(f - (1 << width) if f >> (width - 1) else f)
    return out


def encode_lat_sample(counter: int, z: int, p: int, sl: int, sr: int) -> bytes:
    """LAT_SAMPLE: the lateral sensors of sample ``counter`` (its low 8 bits are sent).

    :raises ValueError: a value outside its field (never wrapped into another value)"""
    return _pack("LAT_SAMPLE", 8, LAT_IDS, _LAT_FIELDS, LAT_VALUES, counter, (z, p, sl, sr))


def decode_lat_sample(data: bytes) -> LatFrame:
    """:raises FrameError: a length other than the DBC's, or a CRC that fails."""
    return LatFrame(*_unpack("LAT_SAMPLE", 8, LAT_IDS, _LAT_FIELDS, data))


@dataclass(frozen=True, slots=True)
class DoorFrame:
    # the central stream's sample counter: modulo 256 in DOOR_SAMPLE (low nibble: the E2E
    # counter), 16 bit in DOOR_SAMPLES_FD_AUTH
    counter: int
    left: int  # left front door's pressure counts (0.1 kPa)
    right: int  # right front door's


DOOR_VALUES = ("DoorPressureL", "DoorPressureR")  # DoorFrame's left, right
DOOR_FRAME_CHANNELS = DOOR_CHANNELS  # the channels DOOR_SAMPLE carries, in its order
_DOOR_FIELDS = _fields(ID_DOOR_SAMPLE, DOOR_VALUES)
DOOR_SAMPLE_BYTES = database().get_message_by_frame_id(ID_DOOR_SAMPLE).length


def encode_door_sample(counter: int, left: int, right: int) -> bytes:
    """DOOR_SAMPLE: both door pressure sensors' samples of sample ``counter`` (its low 8 bits
    are sent, as LAT_SAMPLE sends them).

    :raises ValueError: a value outside its field (never wrapped into another value)"""
    return _pack(
        "DOOR_SAMPLE",
        DOOR_SAMPLE_BYTES,
        DOOR_IDS,
        _DOOR_FIELDS,
        DOOR_VALUES,
        counter,
        (left, right),
    )


def decode_door_sample(data: bytes) -> DoorFrame:
    """:raises FrameError: a length other than the DBC's, or a CRC that fails (a counter
    other than the sender's fails it too: the counter picks the CRC's data ID)."""
    return DoorFrame(*_unpack("DOOR_SAMPLE", DOOR_SAMPLE_BYTES, DOOR_IDS, _DOOR_FIELDS, data))


def encode_samples_fd(counter: int, alive: int, xs, ys) -> bytes:
    n = len(xs)
    if not 1 <= n <= FD_SAMPLES_PER_FRAME or len(ys) != n:
        raise ValueError("1..14 samples per CAN FD frame")
    vals = []
    for i in range(FD_SAMPLES_PER_FRAME):
        vals += [int(xs[i]), int(ys[i])] if i < n else [0, 0]
    buf = bytearray(
        _FD_HEAD.pack(0, alive & 0xFF, counter & 0xFFFF, n) + _FD_BODY.pack(*vals) + b"\0\0"
    )
    crc = crc16_profile5(buf, FD_DATA_ID)
    buf[0], buf[1] = crc & 0xFF, crc >> 8
    return bytes(buf)


def decode_samples_fd(data: bytes) -> list[SampleFrame]:
    if len(data) != 64:
        raise FrameError("dlc", f"ACC_SAMPLES_FD has {len(data)} bytes, 64 expected")
    crc, alive, counter, n = _FD_HEAD.unpack_from(data)
    if crc != crc16_profile5(data, FD_DATA_ID):
        raise FrameError("crc", f"ACC_SAMPLES_FD counter {counter}: CRC mismatch")
    if not 1 <= n <= FD_SAMPLES_PER_FRAME:
        raise FrameError("range", f"ACC_SAMPLES_FD NSamples {n}")
    v = _FD_BODY.unpack_from(data, _FD_HEAD.size)
    return [SampleFrame((counter + i) & 0xFFFF, alive, v[2 * i], v[2 * i + 1]) for i in range(n)]


_AUTH_BODY = struct.Struct("<" + "hh" * FD_AUTH_SAMPLES_PER_FRAME)
_AUTH_FV_AT = _FD_HEAD.size + _AUTH_BODY.size  # 54: freshness value, then the MAC at 60
_LAT_AUTH_BODY = struct.Struct("<" + "hhhh" * LAT_AUTH_SAMPLES_PER_FRAME)  # z, p, sl, sr


def _seal(buf: bytearray, fv: int, e2e_data_id: int, frame_id: int, key: bytes) -> bytes:
    """An authenticated frame from its head and samples (54 bytes): the freshness value, the
    E2E profile 5 CRC over bytes 2..59, then the MAC over bytes 0..59 (SecOC's data ID: the
    frame's CAN ID, so one frame's bytes never authenticate as another's)."""
    buf += (fv & (1 << 48) - 1).to_bytes(secoc.FV_BYTES, "little")
    crc = crc16_profile5(buf, e2e_data_id)  # the MAC is not E2E's
    buf += bytes(secoc.MAC_BYTES)
    buf[0], buf[1] = crc & 0xFF, crc >> 8
    n_auth = len(buf) - secoc.MAC_BYTES
    buf[n_auth:] = secoc.mac(key, frame_id, bytes(buf[:n_auth]))
    return bytes(buf)


def _open(data: bytes, name: str, e2e_data_id: int, per: int) -> tuple[int, int, int]:
    """(alive, counter, n) of an authenticated frame whose length, CRC and NSamples check (its
    MAC is the node's to check). :raises FrameError:"""
    if len(data) != 64:
        raise FrameError("dlc", f"{name} has {len(data)} bytes, 64 expected")
    crc, alive, counter, n = _FD_HEAD.unpack_from(data)
    if crc != crc16_profile5(data[: -secoc.MAC_BYTES], e2e_data_id):
        raise FrameError("crc", f"{name} counter {counter}: CRC mismatch")
    if not 1 <= n <= per:
        raise FrameError("range", f"{name} NSamples {n}")
    return alive, counter, n


def encode_samples_fd_auth(counter: int, alive: int, xs, ys, fv: int, key: bytes) -> bytes:
    """ACC_SAMPLES_FD_AUTH: E2E profile 5 over the samples, then freshness value and MAC."""
    n = len(xs)
    if not 1 <= n <= FD_AUTH_SAMPLES_PER_FRAME or len(ys) != n:
        raise ValueError("1..12 samples per authenticated CAN FD frame")
    vals = []
    for i in range(FD_AUTH_SAMPLES_PER_FRAME):
        vals += [int(xs[i]), int(ys[i])] if i < n else [0, 0]
    buf = bytearray(_FD_HEAD.pack(0, alive & 0xFF, counter & 0xFFFF, n) + _AUTH_BODY.pack(*vals))
    return _seal(buf, fv, FD_AUTH_DATA_ID, ID_SAMPLES_FD_AUTH, key)


def decode_samples_fd_auth(data: bytes) -> list[SampleFrame]:
    """The samples of an authenticated frame (its CRC checked; the MAC is the node's to check)."""
    alive, counter, n = _open(
        data, "ACC_SAMPLES_FD_AUTH", FD_AUTH_DATA_ID, FD_AUTH_SAMPLES_PER_FRAME
    )
    v = _AUTH_BODY.unpack_from(data, _FD_HEAD.size)
    return [SampleFrame((counter + i) & 0xFFFF, alive, v[2 * i], v[2 * i + 1]) for i in range(n)]


def _encode_rows_auth(
    name: str, what: str, values: tuple[str, ...], per: int, body: struct.Struct, ids, args
) -> bytes:
    """An authenticated CAN FD frame of up to ``per`` rows of signed 16-bit ``values`` from
    sample ``counter``: E2E profile 5, then freshness value and MAC, as ACC_SAMPLES_FD_AUTH
    (``ids``: its E2E data ID and CAN ID; ``args``: counter, alive, samples, fv, key).

    :raises ValueError: 0 or more than ``per`` rows, a value outside its signed 16-bit field"""
    counter, alive, samples, fv, key = args
    n = len(samples)
    if not 1 <= n <= per:
        raise ValueError(f"1..{per} samples per authenticated {what} frame")
    vals: list[int] = []
    for row in samples:
        for vname, v in zip(values, row, strict=True):
            if not -32768 <= v <= 32767:
                raise ValueError(f"{name} {vname} {v}: outside its signed 16-bit field")
            vals.append(int(v))
    vals += [0] * (len(values) * (per - n))
    buf = bytearray(_FD_HEAD.pack(0, alive & 0xFF, counter & 0xFFFF, n) + body.pack(*vals))
    return _seal(buf, fv, ids[0], ids[1], key)


def _decode_rows_auth(data: bytes, name: str, data_id: int, per: int, body, width: int):
    """(16-bit sample counter of each row, its values) of a frame ``_encode_rows_auth`` made
    (its CRC checked; the MAC is the node's to check). :raises FrameError:"""
    _, counter, n = _open(data, name, data_id, per)
    v = body.unpack_from(data, _FD_HEAD.size)
    return [((counter + i) & 0xFFFF, v[width * i : width * i + width]) for i in range(n)]


def encode_lat_samples_fd_auth(counter: int, alive: int, samples, fv: int, key: bytes) -> bytes:
    """LAT_SAMPLES_FD_AUTH: up to 6 lateral samples (``samples``: (z, p, sl, sr) each, from
    sample ``counter``), E2E profile 5, then freshness value and MAC, as ACC_SAMPLES_FD_AUTH.

    :raises ValueError: 0 or more than 6 samples, a value outside its signed 16-bit field"""
    ids = (LAT_AUTH_DATA_ID, ID_LAT_SAMPLES_FD_AUTH)
    args = (counter, alive, samples, fv, key)
    return _encode_rows_auth(
        "LAT_SAMPLES_FD_AUTH",
        "lateral",
        LAT_VALUES,
        LAT_AUTH_SAMPLES_PER_FRAME,
        _LAT_AUTH_BODY,
        ids,
        args,
    )


def decode_lat_samples_fd_auth(data: bytes) -> list[LatFrame]:
    """The lateral samples of an authenticated frame, with 16-bit sample counters (its CRC
    checked; the MAC is the node's to check). :raises FrameError:"""
    rows = _decode_rows_auth(
        data, "LAT_SAMPLES_FD_AUTH", LAT_AUTH_DATA_ID, LAT_AUTH_SAMPLES_PER_FRAME, _LAT_AUTH_BODY, 4
    )
    return [LatFrame(c, *v) for c, v in rows]


def encode_door_samples_fd_auth(counter: int, alive: int, samples, fv: int, key: bytes) -> bytes:
    """DOOR_SAMPLES_FD_AUTH: up to 12 door samples (``samples``: (left, right) each, from
    sample ``counter``), E2E profile 5, then freshness value and MAC, as ACC_SAMPLES_FD_AUTH.

    :raises ValueError: 0 or more than 12 samples, a value outside its signed 16-bit field"""
    ids = (DOOR_AUTH_DATA_ID, ID_DOOR_SAMPLES_FD_AUTH)
    args = (counter, alive, samples, fv, key)
    return _encode_rows_auth(
        "DOOR_SAMPLES_FD_AUTH",
        "door",
        DOOR_VALUES,
        DOOR_AUTH_SAMPLES_PER_FRAME,
        _AUTH_BODY,
        ids,
        args,
    )


def decode_door_samples_fd_auth(data: bytes) -> list[DoorFrame]:
    """The door samples of an authenticated frame, with 16-bit sample counters (its CRC
    checked; the MAC is the node's to check). :raises FrameError:"""
    rows = _decode_rows_auth(
        data, "DOOR_SAMPLES_FD_AUTH", DOOR_AUTH_DATA_ID, DOOR_AUTH_SAMPLES_PER_FRAME, _AUTH_BODY, 2
    )
    return [DoorFrame(c, *v) for c, v in rows]


# CRC, alive | state << 4, FaultBits, WarningLamp | UpfrontFault << 1 | the lateral channels'
# faults << 2 (LatYFault .. GyroFault) | DoorFault << 7, LastSample, FramesLost
_STATUS = struct.Struct("<BBBBHH")
STATUS_IDS = data_id_list(_data_id_base(ID_STATUS))


def encode_status(
    alive: int,
    state: int,
    fault_bits: int,
    lamp: int,
    last_sample: int,
    frames_lost: int,
    upfront_fault: int = 0,
    lateral_faults: int = 0,
) -> bytes:
    """ACU_STATUS by struct: it goes out every 20 samples from the node's receive thread.
    ``lateral_faults``: bit i for the lateral module's channel i (y, z, sat_left, sat_right,
    gyro, door_left, door_right: ``firmware_model.lateral.engine.CHANNELS``); both doors share
    the frame's one DoorFault bit."""
    buf = bytearray(
        _STATUS.pack(
            0,
            (alive & 0xF) | (state & 0xF) << 4,
            fault_bits & 0xFF,
            (lamp & 1)
            | (upfront_fault & 1) << 1
            | (lateral_faults & 0x1F) << 2
            | int(bool(lateral_faults & 0x60)) << 7,
            last_sample & 0xFFFF,
            min(frames_lost, 0xFFFF),
        )
    )
    buf[0] = crc8_profile2(buf, STATUS_IDS[alive & 0xF])
    return bytes(buf)


# ---- low-rate frames through cantools ----------------------------------------------------------


def encode_message(frame_id: int, alive: int, **signals) -> bytes:
    """Encode a profile-2 protected frame with cantools (signals in physical units), then E2E."""
    msg = database().get_message_by_frame_id(frame_id)
    values = {s.name: 0 for s in msg.signals}
    values.update(signals)
    values["AliveCounter"] = alive & 0xF
    values["CRC"] = 0
    buf = bytearray(msg.encode(values, scaling=True, strict=True))
    buf[0] = crc8_profile2(buf, data_id_list(_data_id_base(frame_id))[alive & 0xF])
    return bytes(buf)


def decode_message(frame_id: int, data: bytes) -> dict:
    """A low-rate frame's signals (physical units) through cantools: its length, its E2E
    CRC, and every signal inside the DBC's declared range. :raises FrameError:"""
    msg = database().get_message_by_frame_id(frame_id)
    if len(data) != msg.length:
        raise FrameError("dlc", f"{msg.name} has {len(data)} bytes, {msg.length} expected")
    alive = data[1] & 0xF
    if data[0] != crc8_profile2(data, data_id_list(_data_id_base(frame_id))[alive]):
        raise FrameError("crc", f"{msg.name}: CRC mismatch")
    signals = msg.decode(data, decode_choices=False)
    for name, lo, hi in _declared_ranges(frame_id):
        v = signals[name]
        if not lo <= v <= hi:
            # a frame with a valid CRC can still carry a value its field holds and the signal
            # cannot have (an accelerator pedal at 127.5 %, a roll direction 3): cantools
            # decodes it as it is, and the EDR would record it as a reading
            raise FrameError(
                "range", f"{msg.name}: {name} {v:g} is outside its range {lo:g} .. {hi:g}"
            )
    return signals


@cache
def _declared_ranges(frame_id: int) -> tuple[tuple[str, float, float], ...]:
    """The DBC's declared physical range of each signal of a cantools-decoded frame."""
    msg = database().get_message_by_frame_id(frame_id)
    return tuple(
        (s.name, s.minimum, s.maximum)
        for s in msg.signals
        if s.minimum is not None and s.maximum is not None
    )


def decode_sample_frame(frame_id: int, data: bytes) -> list[SampleFrame]:
    """The samples of any sample frame (classic, FD, authenticated FD: its CRC checked, the
    MAC is the node's to check). :raises FrameError:"""
    if frame_id == ID_SAMPLE:
        return [decode_sample(data)]
    if frame_id == ID_SAMPLES_FD:
        return decode_samples_fd(data)
    if frame_id == ID_SAMPLES_FD_AUTH:
        return decode_samples_fd_auth(data)
    raise FrameError("format", f"0x{frame_id:03X} is not a sample frame")


def _check_layouts() -> None:
    """The struct layouts must agree with the DBC (the source of truth)."""
    db = database()
    ref = db.get_message_by_frame_id(ID_SAMPLE).encode(
        {
            "CRC": 0xA5,
            "AliveCounter": 9,
            "SampleCounter": 0xBEEF,
            "AccelX": -1234 * 0.05859375,
            "AccelY": 567 * 0.05859375,
        },
        scaling=True,
    )
    # an explicit error, not ``assert``: ``python -O`` removes asserts
    if bytes(ref) != _SAMPLE.pack(0xA5, 9, 0xBEEF, -1234, 567):
        raise LayoutError("ACC_SAMPLE: the struct layout in codec.py differs from acu.dbc")
    ufs = db.get_message_by_frame_id(ID_UFS_SAMPLE)
    lsb_u = ufs.get_signal_by_name("AccelU").scale
    ref = ufs.encode(
        {"CRC": 0x5A, "AliveCounter": 6, "SampleCounter": 0xBEEF, "AccelU": -345 * lsb_u},
        scaling=True,
    )
    if bytes(ref) != _UFS.pack(0x5A, 6, 0xBEEF, -345) or ufs.length != _UFS.size:
        raise LayoutError("UFS_SAMPLE: the struct layout in codec.py differs from acu.dbc")
    if set(UFS_IDS) & set(SAMPLE_IDS):
        raise LayoutError(
            "UFS_SAMPLE and ACC_SAMPLE share E2E data IDs: one could pass as the other"
        )
    _check_lat_layout(db)
    fd = db.get_message_by_frame_id(ID_SAMPLES_FD)
    sig = {"CRC": 0x1234, "AliveCounter": 7, "SampleCounter": 0xCAFE, "NSamples": 14}
    for i in range(FD_SAMPLES_PER_FRAME):
        sig[f"AccelX{i}"] = (i * 37 - 200) * 0.05859375
        sig[f"AccelY{i}"] = (-i * 11 + 5) * 0.05859375
    vals = []
    for i in range(FD_SAMPLES_PER_FRAME):
        vals += [i * 37 - 200, -i * 11 + 5]
    mine = _FD_HEAD.pack(0x1234, 7, 0xCAFE, 14) + _FD_BODY.pack(*vals) + b"\0\0"
    if bytes(fd.encode(sig, scaling=True)) != mine:
        raise LayoutError("ACC_SAMPLES_FD: the struct layout in codec.py differs from acu.dbc")
    auth = db.get_message_by_frame_id(ID_SAMPLES_FD_AUTH)
    sig = {"CRC": 0x1234, "AliveCounter": 7, "SampleCounter": 0xCAFE, "NSamples": 12}
    vals = []
    for i in range(FD_AUTH_SAMPLES_PER_FRAME):
        sig[f"AccelX{i}"] = (i * 37 - 200) * 0.05859375
        sig[f"AccelY{i}"] = (-i * 11 + 5) * 0.05859375
        vals += [i * 37 - 200, -i * 11 + 5]
    sig["FreshnessValue"], sig["Mac"] = 0x0123456789AB, 0xDEADBEEF
    mine = (
        _FD_HEAD.pack(0x1234, 7, 0xCAFE, 12)
        + _AUTH_BODY.pack(*vals)
        + (0x0123456789AB).to_bytes(6, "little")
        + (0xDEADBEEF).to_bytes(4, "little")
    )
    if _AUTH_FV_AT != 54 or bytes(auth.encode(sig, scaling=True)) != mine:
        raise LayoutError("ACC_SAMPLES_FD_AUTH: the layout in codec.py differs from acu.dbc")
    _check_lat_auth_layout(db)
    _check_door_layouts(db)
    st = db.get_message_by_frame_id(ID_STATUS).encode(
        {
            "CRC": 0,
            "AliveCounter": 5,
            "State": 2,
            "FaultBits": 0x41,
            "WarningLamp": 1,
            "UpfrontFault": 1,
            "LatYFault": 0,
            "LatZFault": 1,
            "SideLeftFault": 0,
            "SideRightFault": 1,
            "GyroFault": 1,
            "DoorFault": 1,
            "LastSample": 4321,
            "FramesLost": 17,
        }
    )
    mine = bytearray(encode_status(5, 2, 0x41, 1, 4321, 17, 1, 0b1011010))
    mine[0] = 0
    if bytes(st) != bytes(mine):
        raise LayoutError("ACU_STATUS: the struct layout in codec.py differs from acu.dbc")


def _check_lat_auth_layout(db) -> None:
    auth = db.get_message_by_frame_id(ID_LAT_SAMPLES_FD_AUTH)
    sig = {"CRC": 0x1234, "AliveCounter": 7, "SampleCounter": 0xCAFE, "NSamples": 6}
    vals = []
    for i in range(LAT_AUTH_SAMPLES_PER_FRAME):
        # codes the DBC's physical ranges (the sensors') hold, as cantools' strict encode needs
        row = (i * 37 - 200, 100 - i * 301, i * 11 - 40, 5 - i * 23)
        for name, v in zip(LAT_VALUES, row, strict=True):
            sig[f"{name}{i}"] = v * auth.get_signal_by_name(f"{name}{i}").scale
        vals += row
    sig["FreshnessValue"], sig["Mac"] = 0x0123456789AB, 0xDEADBEEF
    mine = (
        _FD_HEAD.pack(0x1234, 7, 0xCAFE, 6)
        + _LAT_AUTH_BODY.pack(*vals)
        + (0x0123456789AB).to_bytes(6, "little")
        + (0xDEADBEEF).to_bytes(4, "little")
    )
    if (
        _FD_HEAD.size + _LAT_AUTH_BODY.size != _AUTH_FV_AT
        or bytes(auth.encode(sig, scaling=True)) != mine
    ):
        raise LayoutError("LAT_SAMPLES_FD_AUTH: the layout in codec.py differs from acu.dbc")
    if LAT_AUTH_DATA_ID in (FD_DATA_ID, FD_AUTH_DATA_ID):
        raise LayoutError("LAT_SAMPLES_FD_AUTH shares its E2E data ID with a central FD frame")
    if FD_AUTH_SAMPLES_PER_FRAME % LAT_AUTH_SAMPLES_PER_FRAME:
        raise LayoutError("an authenticated central frame must end where a lateral one does")


def _check_door_layouts(db) -> None:
    door = db.get_message_by_frame_id(ID_DOOR_SAMPLE)
    vals = {"DoorPressureL": -2048, "DoorPressureR": 1234}
    ref = door.encode(
        {"CRC": 0, "SampleCounter": 0xB7}
        | {n: v * door.get_signal_by_name(n).scale for n, v in vals.items()},
        scaling=True,
    )
    mine = bytearray(encode_door_sample(0x3B7, *vals.values()))
    mine[0] = 0
    if bytes(ref) != bytes(mine):
        raise LayoutError("DOOR_SAMPLE: the packing in codec.py differs from acu.dbc")
    if set(DOOR_IDS) & (set(SAMPLE_IDS) | set(UFS_IDS) | set(LAT_IDS)):
        raise LayoutError("DOOR_SAMPLE shares E2E data IDs with another sample frame")
    auth = db.get_message_by_frame_id(ID_DOOR_SAMPLES_FD_AUTH)
    sig = {"CRC": 0x1234, "AliveCounter": 7, "SampleCounter": 0xCAFE, "NSamples": 12}
    vals_auth = []
    for i in range(DOOR_AUTH_SAMPLES_PER_FRAME):
        row = (i * 37 - 200, 100 - i * 301)
        for name, v in zip(DOOR_VALUES, row, strict=True):
            sig[f"{name}{i}"] = v * auth.get_signal_by_name(f"{name}{i}").scale
        vals_auth += row
    sig["FreshnessValue"], sig["Mac"] = 0x0123456789AB, 0xDEADBEEF
    mine = (
        _FD_HEAD.pack(0x1234, 7, 0xCAFE, 12)
        + _AUTH_BODY.pack(*vals_auth)
        + (0x0123456789AB).to_bytes(6, "little")
        + (0xDEADBEEF).to_bytes(4, "little")
    )
    if bytes(auth.encode(sig, scaling=True)) != mine:
        raise LayoutError("DOOR_SAMPLES_FD_AUTH: the layout in codec.py differs from acu.dbc")
    if DOOR_AUTH_DATA_ID in (FD_DATA_ID, FD_AUTH_DATA_ID, LAT_AUTH_DATA_ID):
        raise LayoutError("DOOR_SAMPLES_FD_AUTH shares its E2E data ID with another FD frame")
    if FD_AUTH_SAMPLES_PER_FRAME % DOOR_AUTH_SAMPLES_PER_FRAME:
        raise LayoutError("an authenticated central frame must end where a door frame does")
    # the fields must hold every code of the door sensor, at its LSB
    for msg, sname in ((door, "DoorPressureL"), (door, "DoorPressureR"), (auth, "DoorPressureL0")):
        s = msg.get_signal_by_name(sname)
        if s.length < DOOR_SENSOR.bits or s.scale != DOOR_SENSOR.lsb_g:
            raise LayoutError(
                f"{msg.name}.{sname}: {s.length} bit at {s.scale}, the sensor has "
                f"{DOOR_SENSOR.bits} bit at {DOOR_SENSOR.lsb_g}"
            )


def _check_lat_layout(db) -> None:
    lat = db.get_message_by_frame_id(ID_LAT_SAMPLE)
    vals = {"AccelZ": -1234, "RollRate": 2047, "AccelSL": -512, "AccelSR": 311}
    ref = lat.encode(
        {"CRC": 0, "SampleCounter": 0xB7}
        | {n: v * lat.get_signal_by_name(n).scale for n, v in vals.items()},
        scaling=True,
    )
    mine = bytearray(encode_lat_sample(0x3B7, *vals.values()))
    mine[0] = 0
    if bytes(ref) != bytes(mine) or lat.length != 8:
        raise LayoutError("LAT_SAMPLE: the packing in codec.py differs from acu.dbc")
    if set(LAT_IDS) & (set(SAMPLE_IDS) | set(UFS_IDS)):
        raise LayoutError("LAT_SAMPLE shares E2E data IDs with another sample frame")
    # the fields must hold every code of the fixed-hardware sensors they carry
    auth = db.get_message_by_frame_id(ID_LAT_SAMPLES_FD_AUTH)
    for name, part in (
        ("RollRate", GYRO_SENSOR),
        ("AccelSL", SIDE_SENSOR),
        ("AccelSR", SIDE_SENSOR),
    ):
        for msg, sname in ((lat, name), (auth, f"{name}0")):
            sig = msg.get_signal_by_name(sname)
            if sig.length < part.bits or sig.scale != part.lsb_g:
                raise LayoutError(
                    f"{msg.name}.{sname}: {sig.length} bit at {sig.scale}, the sensor "
                    f"has {part.bits} bit at {part.lsb_g}"
                )


_check_layouts()


def check_central_scale(lsb_g: float, what: str = "the calibration's") -> None:
    """The central accelerometer's LSB against ACC_SAMPLE.AccelX's factor in the DBC. The
    module's counts go on the bus as they are, so a calibration of another range or ADC width
    would put frames on the bus that every DBC tool (and ``acu replay LOG``) reads at the wrong
    scale (helper 30: module.range_g = 60 sent counts of 0.0293 g that the DBC reads as 0.0586,
    twice the acceleration; the log's RTTF came out 11.1 ms for 22.3). :raises BusConfigError:"""
    from .errors import BusConfigError

    sig = database().get_message_by_frame_id(ID_SAMPLE).get_signal_by_name("AccelX")
    if abs(lsb_g - sig.scale) > 1e-12 * sig.scale:
        raise BusConfigError(
            f"{what} central accelerometer is {lsb_g:.8g} g per count; the bus's "
            f"ACC_SAMPLE.AccelX is {sig.scale:.8g} g per count (acu.dbc, a +/-120 g 12-bit "
            f"sensor): its frames, and any log of them, would read {sig.scale / lsb_g:.3g} "
            "times the acceleration. The bus carries the DBC's sensor only (module.range_g = "
            "120, module.bits = 12)"
        )


def frame_bits(dlc: int, extended: bool = False) -> tuple[int, int]:
    """Bits on the wire of a classic data frame: (without stuffing, worst-case stuffing), with
    the 3-bit interframe space. Standard frame: 44 + 8 dlc + 3; stuffing adds up to
    floor((34 + 8 dlc - 1) / 4) bits over the stuffed region."""
    overhead = 64 if extended else 44
    stuffed_region = (54 if extended else 34) + 8 * dlc
    base = overhead + 8 * dlc + 3
    return base, base + (stuffed_region - 1) // 4


def bus_load_percent(
    frames_per_s: float,
    dlc: int = 8,
    bitrate: int = 500_000,
    ufs_frames_per_s: float = 0.0,
    lat_frames_per_s: float = 0.0,
    door_frames_per_s: float = 0.0,
) -> tuple[float, float]:
    """Bus load of a periodic frame, plus ``ufs_frames_per_s`` UFS_SAMPLE frames (the upfront
    satellite's), ``lat_frames_per_s`` LAT_SAMPLE frames (the lateral sensors') and
    ``door_frames_per_s`` DOOR_SAMPLE frames (the door pressure sensors'), each at its own
    length: (best case, worst-case stuffing) in percent."""
    out = []
    for k in (0, 1):
        bits = (
            frames_per_s * frame_bits(dlc)[k]
            + ufs_frames_per_s * frame_bits(_UFS.size)[k]
            + lat_frames_per_s * frame_bits(8)[k]
            + door_frames_per_s * frame_bits(DOOR_SAMPLE_BYTES)[k]
        )
        out.append(100.0 * bits / bitrate)
    return out[0], out[1]


def fd_frame_bits(nbytes: int = 64) -> tuple[tuple[int, int], tuple[int, int]]:
    """Bits on the wire of a standard-ID CAN FD data frame with bit rate switch (ISO 11898-1:
    2015, CRC-21 for more than 16 bytes, CRC-17 below), as (nominal-rate bits, data-rate bits):
    (without stuffing, with worst-case stuffing). Nominal: SOF, ID, RRS, IDE, FDF, res, BRS
    (17) and CRC delimiter, ACK, ACK delimiter, EOF, interframe space (13); data: ESI, DLC, the
    data, stuff count and CRC with their fixed stuff bits. Dynamic stuffing (SOF to the end of
    the data) adds up to one bit in four."""
    crc = 21 if nbytes > 16 else 17
    fixed = 4 + crc + -(-(4 + crc) // 4)  # stuff count, CRC, a fixed stuff bit per 4 bits
    nominal, data = 17 + 13, 1 + 4 + 8 * nbytes + fixed
    stuff_nominal = (17 - 1) // 4
    stuff_data = (17 + 5 + 8 * nbytes - 1) // 4 - stuff_nominal
    return (nominal, data), (nominal + stuff_nominal, data + stuff_data)


def fd_bus_load_percent(
    frames_per_s: float,
    nbytes: int = 64,
    bitrate: int = 500_000,
    data_bitrate: int = 2_000_000,
) -> tuple[float, float]:
    """Bus load of a periodic CAN FD frame with bit rate switch: (best case, worst-case
    stuffing) in percent of the bus's time."""
    out = []
    for nominal, data in fd_frame_bits(nbytes):
        out.append(100.0 * frames_per_s * (nominal / bitrate + data / data_bitrate))
    return out[0], out[1]
