"""One EDR event record: the Part 563 (and UN R160) data elements, in a fixed binary layout.

Integers only, little endian. Units: delta-V in 0.1 km/h (Part 563 asks 1 km/h resolution),
times in module samples (0.5 ms at 2 kHz) from the EDR's time zero, speed 0.01 km/h,
accelerator 0.5 %, R160 acceleration 1 g. ``NOT_RECORDED`` marks a value past the end of the
recording (end of event + 30 ms) or a stage that did not fire.

Format 2 (``EDRv2``) adds the sensing at the end of the body: the upfront satellite's status
during the event (``UPFRONT_STATES``: not fitted, healthy, faulted), its fault (the fault
table's code, ``firmware_model.paths.registry``) and the time the UFS path's condition was first
met (samples from the EDR time zero, ``NO_TIME`` if not).

Format 3 (``EDRv3``) adds the lateral event after it (49 CFR 563 Table II elements where the
module has them): what set time zero (``T0_CAUSES``), the lateral module's coded channels (bit i:
``firmware_model.lateral.engine.CHANNELS[i]``) and the fault each latched during the event (the
fault table's code per channel, 0 none), the
time to deploy of each lateral output (``LATERAL_OUTPUTS`` order: thorax bag and curtain per
side, rollover pretensioners; samples from time zero, ``NO_TIME`` if not fired), which of them
the rollover path fired (bit i), the roll direction (``ROLL_DIRECTIONS``) and the vehicle roll
angle at 10 Hz from -1.0 s to +6.0 s (``ROLL_POINTS``, 0.1 deg; ``roll_n`` points recorded, 0
without a gyro; the points lie on the module's 100 ms grid, the one shown at 0 s taken
``roll_offset`` samples before time zero). The lateral delta-V and its maximum are the format's
existing elements.

Format 4 (``EDRv4``) adds ``roll_rail``: the first roll point whose angle integrated a gyro
sample on its rail (``ROLL_NO_RAIL``: none since power-up). The module integrates a railed rate
as the rail's value, a lower bound of the true rate (``firmware_model.lateral.engine``), so from
that point on the recorded angle's magnitude is a lower bound of the vehicle's roll, not a value
within Table III's accuracy: a multi-turn dolly roll at 500 deg/s on a +/-300 deg/s gyro would
otherwise read as a plausible angle short by a half turn. It also adds the UN R160 lateral
acceleration beside the longitudinal one (``r160_lat_g``: 500 Hz from time zero to 250 ms, 1 g,
+/-50 g; the lateral delta-V's acceleration, Y positive to the left as the record's lateral
delta-V; recorded with the R160 option, as the longitudinal one).

Format 5 (``EDRv5``) adds the door pressure sensors: ``door_left`` and ``door_right`` in the
fitted bits and the per-channel fault codes, and ``lat_by_door`` (bit i: ``LATERAL_OUTPUTS[i]``
fired by the door-pressure path), so a report says which path deployed a side bag. Records of
formats 1 to 4 are "unsupported version" to this reader, as any other format (and their
images, of another size, are refused as an unsupported image version).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

from ..errors import FirmwareLayoutError
from ..lateral import LATERAL_OUTPUTS
from ..lateral.engine import CHANNELS as LATERAL_CHANNELS
from ..paths.registry import fault_name

DV_POINTS = 26  # 0, 10, ... 250 ms
PRECRASH_MAX = 201  # 20 s at 10 Hz (the 2024 amendment); 11 used for 5 s at 2 Hz
R160_POINTS = 126  # 0 .. 250 ms at 500 Hz
NOT_RECORDED = -32768
NO_TIME = 0xFFFF
# a pre-crash speed the module was not given (no VEHICLE_STATE frame yet, or an input without an
# impact speed): the all-ones "not available" of the 16-bit 0.01 km/h field, as on the bus
# (VEHICLE_STATE.VehicleSpeed raw 0xFFFF); never shown as a speed
SPEED_NOT_AVAILABLE = 0xFFFF
SPEED_NOT_AVAILABLE_KMH = SPEED_NOT_AVAILABLE / 100.0
MAGIC = b"EDRv5\0"
UPFRONT_STATES = ("not fitted", "healthy", "faulted")  # stored as the index
# what set the EDR time zero (49 CFR 563.5 "time zero"), stored as the index
T0_CAUSES = (
    "frontal algorithm wake-up",
    "longitudinal delta-V over 0.8 km/h within 20 ms",
    "lateral delta-V over 0.8 km/h within 5 ms",
    "side path wake-up",
    "deployment",
)
T0_WAKE, T0_LONG_DV, T0_LATERAL_DV, T0_SIDE_WAKE, T0_DEPLOYMENT = range(len(T0_CAUSES))
ROLL_DIRECTIONS = ("none", "right", "left")  # right: right side down (roll angle positive)
ROLL_POINTS = 71  # -1.0 .. +6.0 s at 10 Hz
ROLL_PRE = 10  # points before the one at 0 s
ROLL_NO_RAIL = 255  # roll_rail: the gyro was never on its rail

FLAG_LOCKED, FLAG_DEPLOYMENT, FLAG_COMPLETE, FLAG_MEMORY_FULL, FLAG_MULTI, FLAG_R160 = (
    1,
    2,
    4,
    8,
    16,
    32,
)

_HEAD = struct.Struct(
    "<6sHIIIBBB"
)  # magic, event_number, seq, wake sample, event id, flags, faults, precrash_n
_DV = struct.Struct(f"<{DV_POINTS}h{DV_POINTS}h")
_MAX = struct.Struct("<hHhH")  # max long, its time (samples), max lat, its time
_STAGES = struct.Struct("<HHHH")  # pretensioner, first, second, time from event 1 (ms)
_PRE = struct.Struct(f"<{PRECRASH_MAX}H{PRECRASH_MAX}B{PRECRASH_MAX}B")
_MISC = struct.Struct(
    "<HHBBBBH"
)  # ignition at crash, precrash period ms, belt drv, belt pass, lamp, r160 n, fs
_R160 = struct.Struct(f"<{R160_POINTS}b")
_R160_LAT = struct.Struct(f"<B{R160_POINTS}b")  # points recorded, lateral acceleration (g)
_SENSING = struct.Struct("<BBH")  # upfront status, upfront fault code, UFS path time (samples)
# time-zero cause, lateral fitted bits, a fault code per lateral channel, fired-by-rollover
# bits, fired-by-door bits, roll direction, roll offset (samples), a time per lateral output (samples), roll
# points recorded, the first point after the gyro's rail, roll angle
_N_CH, _N_OUT = len(LATERAL_CHANNELS), len(LATERAL_OUTPUTS)
_LATERAL = struct.Struct(f"<BB{_N_CH}BBBBH{_N_OUT}HBB{ROLL_POINTS}h")
BODY_SIZE = (
    _HEAD.size
    + _DV.size
    + _MAX.size
    + _STAGES.size
    + _PRE.size
    + _MISC.size
    + _R160.size
    + _R160_LAT.size
    + _SENSING.size
    + _LATERAL.size
)
RECORD_SIZE = BODY_SIZE + 4  # + CRC-32


@dataclass
class EventRecord:
    event_number: int = 1
    seq: int = 0
    wake_sample: int = 0
    event_id: int = 0
    flags: int = 0
    fault_bits: int = 0
    dv_long_dkmh: list[int] = field(default_factory=lambda: [NOT_RECORDED] * DV_POINTS)
    dv_lat_dkmh: list[int] = field(default_factory=lambda: [NOT_RECORDED] * DV_POINTS)
    max_dv_long_dkmh: int = 0
    t_max_dv_long: int = 0
    max_dv_lat_dkmh: int = 0
    t_max_dv_lat: int = 0
    t_pretensioner: int = NO_TIME
    t_first: int = NO_TIME
    t_second: int = NO_TIME
    t_from_event1_ms: int = NO_TIME
    precrash_speed: list[int] = field(default_factory=list)  # 0.01 km/h, oldest first, last = 0 s
    precrash_accel: list[int] = field(default_factory=list)  # 0.5 %
    precrash_brake: list[int] = field(default_factory=list)
    precrash_period_ms: int = 500
    ignition_at_crash: int = 0
    belt_driver: int = 0
    belt_passenger: int = 0
    warning_lamp: int = 0
    r160_accel_g: list[int] = field(default_factory=list)
    r160_lat_g: list[int] = field(default_factory=list)  # g, Y positive to the left
    fs_hz: int = 2000
    upfront: int = 0  # index into UPFRONT_STATES
    upfront_fault: int = 0  # the fault table's code of the satellite's fault (0: none)
    t_ufs: int = NO_TIME  # the UFS path's condition first met, samples from time zero
    t0_cause: int = 0  # index into T0_CAUSES
    lat_fitted: int = 0  # bit i: LATERAL_CHANNELS[i] coded (0: no lateral module)
    # the fault table's code of the fault LATERAL_CHANNELS[i] latched during the event (0: none)
    lat_faults: list[int] = field(default_factory=lambda: [0] * len(LATERAL_CHANNELS))
    lat_by_roll: int = 0  # bit i: LATERAL_OUTPUTS[i] fired by the rollover path
    lat_by_door: int = 0  # bit i: LATERAL_OUTPUTS[i] fired by the door-pressure path
    roll_direction: int = 0  # index into ROLL_DIRECTIONS
    roll_offset: int = 0  # samples from the 0 s roll point to time zero
    t_lateral: list[int] = field(default_factory=lambda: [NO_TIME] * len(LATERAL_OUTPUTS))
    roll_ddeg: list[int] = field(default_factory=list)  # 0.1 deg, from -1.0 s, 10 Hz
    roll_rail: int = ROLL_NO_RAIL  # roll_ddeg[roll_rail:] are lower bounds (the gyro railed)

    def has(self, flag: int) -> bool:
        return bool(self.flags & flag)

    @property
    def lateral_channels(self) -> list[str]:
        return [c for i, c in enumerate(LATERAL_CHANNELS) if self.lat_fitted >> i & 1]

    @property
    def lateral_faulted(self) -> list[str]:
        """ "<channel> <fault>" for each lateral channel that faulted during the event."""
        out = []
        for c, code in zip(LATERAL_CHANNELS, self.lat_faults, strict=True):
            if code:
                try:
                    out.append(f"{c} {fault_name(code)}")
                except FirmwareLayoutError:
                    out.append(f"{c} fault code {code}")
        return out

    @property
    def upfront_status(self) -> str:
        """ "not fitted", "healthy" or "faulted: <fault>" (as ``acu edr show`` prints it)."""
        if not 0 <= self.upfront < len(UPFRONT_STATES):
            return f"unknown ({self.upfront})"
        state = UPFRONT_STATES[self.upfront]
        if state != "faulted":
            return state
        try:
            return f"faulted: {fault_name(self.upfront_fault)}"
        except FirmwareLayoutError:
            return f"faulted: fault code {self.upfront_fault}"

    @property
    def sensing(self) -> str:
        """What decided, as ``FirmwareResult.sensing`` says it."""
        if self.upfront == UPFRONT_STATES.index("healthy"):
            return "central + upfront"
        return f"central-only (upfront {self.upfront_status})"

    def pack(self) -> bytes:
        """The stored bytes. :raises ValueError: a field outside its stored range (a bug in
        the writer: the message names the struct error, never a silently wrapped value)."""
        try:
            return self._pack()
        except struct.error as e:
            raise ValueError(f"EDR record event {self.event_id}: field out of range: {e}") from e

    def _pack(self) -> bytes:
        n = len(self.precrash_speed)
        pad = PRECRASH_MAX - n
        r = list(self.r160_accel_g) + [0] * (R160_POINTS - len(self.r160_accel_g))
        body = b"".join(
            [
                _HEAD.pack(
                    MAGIC,
                    self.event_number,
                    self.seq,
                    self.wake_sample,
                    self.event_id,
                    self.flags,
                    self.fault_bits,
                    n,
                ),
                _DV.pack(*self.dv_long_dkmh, *self.dv_lat_dkmh),
                _MAX.pack(
                    self.max_dv_long_dkmh,
                    self.t_max_dv_long,
                    self.max_dv_lat_dkmh,
                    self.t_max_dv_lat,
                ),
                _STAGES.pack(
                    self.t_pretensioner, self.t_first, self.t_second, self.t_from_event1_ms
                ),
                _PRE.pack(
                    *self.precrash_speed,
                    *[0] * pad,
                    *self.precrash_accel,
                    *[0] * pad,
                    *self.precrash_brake,
                    *[0] * pad,
                ),
                _MISC.pack(
                    self.ignition_at_crash,
                    self.precrash_period_ms,
                    self.belt_driver,
                    self.belt_passenger,
                    self.warning_lamp,
                    len(self.r160_accel_g),
                    self.fs_hz,
                ),
                _R160.pack(*r),
                _R160_LAT.pack(
                    len(self.r160_lat_g),
                    *self.r160_lat_g,
                    *[0] * (R160_POINTS - len(self.r160_lat_g)),
                ),
                _SENSING.pack(self.upfront, self.upfront_fault, self.t_ufs),
                _LATERAL.pack(
                    self.t0_cause,
                    self.lat_fitted,
                    *self.lat_faults,
                    self.lat_by_roll,
                    self.lat_by_door,
                    self.roll_direction,
                    self.roll_offset,
                    *self.t_lateral,
                    len(self.roll_ddeg),
                    self.roll_rail,
                    *self.roll_ddeg,
                    *[0] * (ROLL_POINTS - len(self.roll_ddeg)),
                ),
            ]
        )
        return body + struct.pack("<I", zlib.crc32(body))


def crc_ok(blob: bytes) -> bool:
    return (
        len(blob) == RECORD_SIZE
        and zlib.crc32(blob[:BODY_SIZE]) == struct.unpack_from("<I", blob, BODY_SIZE)[0]
    )


def unpack(blob: bytes) -> EventRecord:
    """Parse a record whose CRC has been checked (``crc_ok``)."""
    off = 0
    magic, ev, seq, wake, eid, flags, faults, n = _HEAD.unpack_from(blob, off)
    off += _HEAD.size
    if magic != MAGIC:
        raise ValueError("not an EDR record")
    dv = _DV.unpack_from(blob, off)
    off += _DV.size
    mx = _MAX.unpack_from(blob, off)
    off += _MAX.size
    stg = _STAGES.unpack_from(blob, off)
    off += _STAGES.size
    pre = _PRE.unpack_from(blob, off)
    off += _PRE.size
    ign, period, bd, bp, lamp, rn, fs = _MISC.unpack_from(blob, off)
    off += _MISC.size
    r = _R160.unpack_from(blob, off)
    off += _R160.size
    r_lat = _R160_LAT.unpack_from(blob, off)
    off += _R160_LAT.size
    upfront, upfront_fault, t_ufs = _SENSING.unpack_from(blob, off)
    off += _SENSING.size
    lat = _LATERAL.unpack_from(blob, off)
    o = 2 + _N_CH  # after the cause, the fitted bits and the fault codes
    roll_n = min(lat[o + 4 + _N_OUT], ROLL_POINTS)
    n = min(n, PRECRASH_MAX)
    return EventRecord(
        event_number=ev,
        seq=seq,
        wake_sample=wake,
        event_id=eid,
        flags=flags,
        fault_bits=faults,
        dv_long_dkmh=list(dv[:DV_POINTS]),
        dv_lat_dkmh=list(dv[DV_POINTS:]),
        max_dv_long_dkmh=mx[0],
        t_max_dv_long=mx[1],
        max_dv_lat_dkmh=mx[2],
        t_max_dv_lat=mx[3],
        t_pretensioner=stg[0],
        t_first=stg[1],
        t_second=stg[2],
        t_from_event1_ms=stg[3],
        precrash_speed=list(pre[:n]),
        precrash_accel=list(pre[PRECRASH_MAX : PRECRASH_MAX + n]),
        precrash_brake=list(pre[2 * PRECRASH_MAX : 2 * PRECRASH_MAX + n]),
        precrash_period_ms=period,
        ignition_at_crash=ign,
        belt_driver=bd,
        belt_passenger=bp,
        warning_lamp=lamp,
        r160_accel_g=list(r[: min(rn, R160_POINTS)]),
        r160_lat_g=list(r_lat[1 : 1 + min(r_lat[0], R160_POINTS)]),
        fs_hz=fs,
        upfront=upfront,
        upfront_fault=upfront_fault,
        t_ufs=t_ufs,
        t0_cause=lat[0],
        lat_fitted=lat[1],
        lat_faults=list(lat[2:o]),
        lat_by_roll=lat[o],
        lat_by_door=lat[o + 1],
        roll_direction=lat[o + 2],
        roll_offset=lat[o + 3],
        t_lateral=list(lat[o + 4 : o + 4 + _N_OUT]),
        roll_rail=lat[o + 5 + _N_OUT],
        roll_ddeg=list(lat[o + 6 + _N_OUT : o + 6 + _N_OUT + roll_n]),
    )
