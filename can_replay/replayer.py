"""The replayer: sample frames on a CAN bus at the module rate, paced by absolute deadlines.

Real time: frame i is due at ``t_start + i / (fs * speed)`` (absolute, so errors never
accumulate: the drift of relative sleeps is what ``can.MessageSync`` suffers). The loop sleeps
until ``SPIN_S`` before the deadline and spins the rest, then records the frame's lateness.
Fast: as fast as the bus takes frames, with flow control (at most ``window`` frames ahead of
what the node reports processed), so nothing is lost.
"""

from __future__ import annotations

import gc
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import can
import numpy as np

from . import secoc
from .codec import (
    DOOR_AUTH_SAMPLES_PER_FRAME,
    DOOR_FRAME_CHANNELS,
    FD_AUTH_SAMPLES_PER_FRAME,
    FD_SAMPLES_PER_FRAME,
    ID_DOOR_SAMPLE,
    ID_DOOR_SAMPLES_FD_AUTH,
    ID_LAT_SAMPLE,
    ID_LAT_SAMPLES_FD_AUTH,
    ID_SAMPLE,
    ID_SAMPLES_FD,
    ID_SAMPLES_FD_AUTH,
    ID_UFS_SAMPLE,
    LAT_AUTH_SAMPLES_PER_FRAME,
    LAT_FRAME_CHANNELS,
    encode_door_sample,
    encode_door_samples_fd_auth,
    encode_lat_sample,
    encode_lat_samples_fd_auth,
    encode_sample,
    encode_samples_fd,
    encode_samples_fd_auth,
    encode_ufs_sample,
)
from .errors import BusConfigError, ReplayOptionError
from .inject import InjectSpec
from .stats import LatencyHistogram

SPIN_S = 0.0003
FLOW_TIMEOUT_S = 5.0  # a fast replay waits this long for the node to take frames
SWITCH_INTERVAL_S = 5e-5  # the interpreter's GIL hand-over interval while a replay is paced


@dataclass
class Scheduled:
    due_s: float  # from the start of the replay, at speed 1
    msg: can.Message


STALL_US = 1000.0  # a frame handed over later than this after its deadline is in a host stall
STALLS_KEPT = 100  # the first stalls are listed; all are counted
TARGET_P99_US = 100.0  # the paced replay's own targets (README, bench/replay_timing.py)
TARGET_MAX_US = 1000.0


@dataclass
class Stall:
    """A run of frames sent more than ``STALL_US`` late: the host did not give us the CPU."""

    first_frame: int
    due_ms: float  # the first late frame's deadline, ms from the start of the replay
    frames: int
    length_us: float  # the worst lateness in the run: how long the host held us up


@dataclass
class ReplayStats:
    frames_sent: int = 0
    send_errors: int = 0
    lateness: LatencyHistogram = field(default_factory=LatencyHistogram)
    wall_s: float = 0.0
    stalls: list[Stall] = field(default_factory=list)
    stall_count: int = 0

    def stalls_summary(self) -> dict:
        return {
            "over_us": STALL_US,
            "count": self.stall_count,
            "longest_us": max((s.length_us for s in self.stalls), default=None),
            "listed": [
                {
                    "frame": s.first_frame,
                    "due_ms": round(s.due_ms, 3),
                    "frames": s.frames,
                    "length_us": round(s.length_us, 1),
                }
                for s in self.stalls
            ],
        }

    def timing_misses(self) -> list[str]:
        """What missed the paced replay's targets (empty when on time or not paced)."""
        lat = self.lateness.summary()
        out = []
        if lat["p99"] is not None and lat["p99"] > TARGET_P99_US:
            out.append(f"send lateness p99 {lat['p99']:.0f} us > {TARGET_P99_US:.0f} us")
        if lat["max"] is not None and lat["max"] > TARGET_MAX_US:
            out.append(f"send lateness max {lat['max']:.0f} us > {TARGET_MAX_US:.0f} us")
        return out


def sample_schedule(
    cx,
    cy,
    fs_hz: float,
    lead_in_n: int = 0,
    loops: int = 1,
    inject: InjectSpec | None = None,
    t0_index: int = 0,
    fd: bool = False,
    secoc_key: bytes | None = None,
    cu=None,
    lat: dict | None = None,
) -> list[Scheduled]:
    """Frames for the sample stream (lead-in of repeated first samples, then ``loops`` copies),
    with the faults of ``inject`` applied. Sample counters run on across loops (16-bit wrap).
    ``fd``: CAN FD frames of 14 samples; ``secoc_key``: authenticated CAN FD frames of 12.
    ``cu``: the upfront satellite's counts, one classic UFS_SAMPLE per sample (in every mode:
    the satellite is its own node), the central injections not applied to them but
    ``ufs_drop``. ``lat``: the lateral sensors' counts by channel (``z``, ``gyro``,
    ``sat_left``, ``sat_right``; an absent one sent as 0), one classic LAT_SAMPLE per sample
    after the satellite's, likewise hit only by ``lat_drop``; with ``secoc_key`` instead
    LAT_SAMPLES_FD_AUTH frames of 6 (``lat_drop`` removes every frame holding a dropped
    sample), each sent when its last sample exists, before the central frame due then.
    ``lat``'s ``door_left`` / ``door_right`` (either present: the doors are fitted; an absent one
    sent as 0): one classic DOOR_SAMPLE per sample after the LAT_SAMPLE, or with ``secoc_key``
    DOOR_SAMPLES_FD_AUTH frames of 12, likewise; no injection hits them."""
    cx = np.asarray(cx, dtype=np.int64)
    cy = np.zeros_like(cx) if cy is None else np.asarray(cy, dtype=np.int64)
    xs = np.concatenate([np.full(lead_in_n, cx[0]), np.tile(cx, loops)]).tolist()
    ys = np.concatenate([np.full(lead_in_n, cy[0]), np.tile(cy, loops)]).tolist()
    n = len(xs)
    t0 = lead_in_n + t0_index
    alive = list(range(n))
    dropped = set()
    crc_bad = set()
    dup = set()
    delayed = {}
    inj = inject or InjectSpec()
    starts = [t0 + int(round(inj.at_ms * fs_hz / 1000))]
    if inj.every_ms > 0:
        step = max(1, int(round(inj.every_ms * fs_hz / 1000)))
        starts = list(range(starts[0], n, step))
    for s in starts:
        dropped.update(range(s, min(n, s + inj.drop)))
        crc_bad.update(range(s, min(n, s + inj.crc)))
        dup.update(range(s, min(n, s + inj.dup)))
        for i in range(s, min(n, s + inj.delay_n)):
            delayed[i] = inj.delay_ms / 1000.0
        if inj.counter_freeze_ms:
            m = int(round(inj.counter_freeze_ms * fs_hz / 1000))
            for i in range(s, min(n, s + m)):
                alive[i] = alive[s]
        if inj.stuck_ms:
            m = int(round(inj.stuck_ms * fs_hz / 1000))
            for i in range(s, min(n, s + m)):
                xs[i], ys[i] = xs[s], ys[s]
    out: list[Scheduled] = []
    period = 1.0 / fs_hz
    ufs = None
    if cu is not None:
        cu = np.asarray(cu, dtype=np.int64)
        us = np.concatenate([np.full(lead_in_n, cu[0]), np.tile(cu, loops)]).tolist()
        ufs_dropped = set()
        for s in starts:
            ufs_dropped.update(range(s, min(n, s + inj.ufs_drop)))
        ufs = [
            None if i in ufs_dropped else _ufs_msg(i, int(us[i])) for i in range(n)
        ]  # the satellite's E2E counter follows the sample counter, as the central one's does
    # one clock reading for both authenticated streams: each frame's freshness value is its
    # first sample's time on it, so both run on the sender's one time base
    fv0 = secoc.now_ticks() if secoc_key is not None else 0
    lat_cols = None if lat is None else _lat_cols(lat, len(cx), lead_in_n, loops)
    lat_gone = set()
    for s in starts:
        lat_gone.update(range(s, min(n, s + inj.lat_drop)))
    door_gone = set()
    for s in starts:
        door_gone.update(range(s, min(n, s + inj.door_drop)))
    door_cols = None
    if lat is not None and any(lat.get(c) is not None for c in DOOR_STREAMS):
        door_cols = _cols(lat, DOOR_STREAMS, len(cx), lead_in_n, loops)
    lats = doors = None
    lat_auth: list[Scheduled] = []
    if lat_cols is not None and secoc_key is not None:
        lat_auth = _lat_auth_schedule(lat_cols, lat_gone, period, fv0, secoc_key)
    elif lat_cols is not None:
        lats = _lat_msgs(lat_cols, lat_gone)
    if door_cols is not None and secoc_key is not None:
        lat_auth += _door_auth_schedule(door_cols, door_gone, period, fv0, secoc_key)
    elif door_cols is not None:
        doors = _door_msgs(door_cols, door_gone)
    # the satellites' frames of sample i, in the order they go out after its central frame
    sats = [
        [
            m
            for m in (
                ufs[i] if ufs else None,
                lats[i] if lats else None,
                doors[i] if doors else None,
            )
            if m is not None
        ]
        for i in range(n if ufs is not None or lats is not None or doors is not None else 0)
    ]
    if fd or secoc_key is not None:
        out = _fd_schedule(xs, ys, alive, dropped, crc_bad, dup, delayed, period, secoc_key, fv0)
        if not sats and not lat_auth:
            return out
        # at its sample's time; before a CAN FD frame due at the same moment, so a frame fed
        # at once (authenticated) finds its last sample's satellite values already there
        sat = [Scheduled(i * period, m) for i, ms in enumerate(sats) for m in ms]
        return sorted(sat + lat_auth + out, key=lambda s: s.due_s)
    for i in range(n):
        if i in dropped:
            out.extend(Scheduled(i * period, m) for m in (sats[i] if sats else ()))
            continue
        data = bytearray(encode_sample(i, alive[i], int(xs[i]), int(ys[i])))
        if i in crc_bad:
            data[0] ^= 0x5A
        msg = can.Message(arbitration_id=ID_SAMPLE, data=data, is_extended_id=False)
        due = i * period + delayed.get(i, 0.0)
        out.append(Scheduled(due, msg))
        if i in dup:
            out.append(
                Scheduled(
                    due,
                    can.Message(arbitration_id=ID_SAMPLE, data=bytes(data), is_extended_id=False),
                )
            )
        if sats:
            # after the central frame of the same counter: the node holds that one until the
            # next frame arrives, by which time the satellites' samples are there
            out.extend(Scheduled(i * period, m) for m in sats[i])
    if delayed:
        out.sort(key=lambda s: s.due_s)
    return out


def _ufs_msg(counter: int, u: int) -> can.Message:
    return can.Message(
        arbitration_id=ID_UFS_SAMPLE,
        data=encode_ufs_sample(counter, counter, u),
        is_extended_id=False,
    )


LAT_STREAMS = LAT_FRAME_CHANNELS  # LAT_SAMPLE's values, in its order
DOOR_STREAMS = DOOR_FRAME_CHANNELS  # DOOR_SAMPLE's values, in its order


def _lat_cols(lat: dict, n_pulse: int, lead_in_n: int, loops: int) -> list[list[int]]:
    """The lateral streams in LAT_STREAMS order, with lead-in and loops as the central one."""
    return _cols(lat, LAT_STREAMS, n_pulse, lead_in_n, loops)


def _cols(
    lat: dict, names: tuple[str, ...], n_pulse: int, lead_in_n: int, loops: int
) -> list[list[int]]:
    """``lat``'s streams ``names`` (an absent one 0), with lead-in and loops as the central
    one."""
    cols = []
    for c in names:
        v = lat.get(c)
        v = np.zeros(n_pulse, dtype=np.int64) if v is None else np.asarray(v, dtype=np.int64)
        if len(v) != n_pulse:
            raise ValueError(f"lateral stream {c}: {len(v)} samples, the central one {n_pulse}")
        cols.append(np.concatenate([np.full(lead_in_n, v[0]), np.tile(v, loops)]).tolist())
    return cols


def _lat_msgs(cols: list[list[int]], gone: set) -> list:
    """One LAT_SAMPLE per sample (None where ``lat_drop`` removes it)."""
    return _classic_msgs(
        ID_LAT_SAMPLE, lambda i: encode_lat_sample(i, *(c[i] for c in cols)), len(cols[0]), gone
    )


def _door_msgs(cols: list[list[int]], gone: set) -> list:
    """One DOOR_SAMPLE per sample (None where ``door_drop`` removes it)."""
    return _classic_msgs(
        ID_DOOR_SAMPLE, lambda i: encode_door_sample(i, cols[0][i], cols[1][i]), len(cols[0]), gone
    )


def _classic_msgs(frame_id: int, encode, n: int, gone: set) -> list:
    """One classic frame ``encode(i)`` per sample i (None where ``gone``)."""
    return [
        None
        if i in gone
        else can.Message(arbitration_id=frame_id, data=encode(i), is_extended_id=False)
        for i in range(n)
    ]


def _door_auth_schedule(
    cols: list[list[int]], gone: set, period: float, fv0: int, key: bytes
) -> list[Scheduled]:
    """DOOR_SAMPLES_FD_AUTH frames of 12 samples (none holding a sample ``door_drop`` removes)."""
    return _auth_schedule(
        cols,
        gone,
        period,
        DOOR_AUTH_SAMPLES_PER_FRAME,
        ID_DOOR_SAMPLES_FD_AUTH,
        lambda i, rows: encode_door_samples_fd_auth(
            i, i // DOOR_AUTH_SAMPLES_PER_FRAME, rows, fv0 + i, key
        ),
    )


def _lat_auth_schedule(
    cols: list[list[int]], gone: set, period: float, fv0: int, key: bytes
) -> list[Scheduled]:
    """LAT_SAMPLES_FD_AUTH frames of 6 samples (none holding a sample ``lat_drop`` removes)."""
    return _auth_schedule(
        cols,
        gone,
        period,
        LAT_AUTH_SAMPLES_PER_FRAME,
        ID_LAT_SAMPLES_FD_AUTH,
        lambda i, rows: encode_lat_samples_fd_auth(
            i, i // LAT_AUTH_SAMPLES_PER_FRAME, rows, fv0 + i, key
        ),
    )


def _auth_schedule(cols, gone: set, period: float, per: int, frame_id: int, encode):
    """Authenticated CAN FD frames of ``per`` samples of ``cols`` (``encode(i, rows)``), each
    due when its last sample exists; a frame holding a sample in ``gone`` is not sent."""
    n = len(cols[0])
    out = []
    for i in range(0, n, per):
        j = min(n, i + per)
        if any(s in gone for s in range(i, j)):
            continue
        rows = list(zip(*(c[i:j] for c in cols), strict=True))
        msg = can.Message(
            arbitration_id=frame_id,
            data=encode(i, rows),
            is_extended_id=False,
            is_fd=True,
            bitrate_switch=True,
        )
        out.append(Scheduled((j - 1) * period, msg))
    return out


def _fd_schedule(xs, ys, alive, dropped, crc_bad, dup, delayed, period, secoc_key, fv0=0):
    """CAN FD frames; a fault on any of a frame's samples applies to the whole frame."""
    per = FD_SAMPLES_PER_FRAME if secoc_key is None else FD_AUTH_SAMPLES_PER_FRAME
    n = len(xs)
    out: list[Scheduled] = []
    for i in range(0, n, per):
        j = min(n, i + per)
        span = range(i, j)
        if any(s in dropped for s in span):
            continue
        a = (alive[i] // per) & 0xFF  # a frozen sample alive counter freezes the frame's
        if secoc_key is None:
            data = bytearray(encode_samples_fd(i, a, xs[i:j], ys[i:j]))
            fid = ID_SAMPLES_FD
        else:
            data = bytearray(encode_samples_fd_auth(i, a, xs[i:j], ys[i:j], fv0 + i, secoc_key))
            fid = ID_SAMPLES_FD_AUTH
        if any(s in crc_bad for s in span):
            data[0] ^= 0x5A
        due = (j - 1) * period + max((delayed.get(s, 0.0) for s in span), default=0.0)
        copies = 2 if any(s in dup for s in span) else 1
        for _ in range(copies):
            msg = can.Message(
                arbitration_id=fid,
                data=bytes(data),
                is_extended_id=False,
                is_fd=True,
                bitrate_switch=True,
            )
            out.append(Scheduled(due, msg))  # sent when its last sample exists
    if delayed:
        out.sort(key=lambda s: s.due_s)
    return out


def check_speed(speed: float) -> None:
    """A replay speed factor above 0 and up to 1000 (NaN refused). :raises ReplayOptionError:"""
    if not (speed > 0 and speed <= 1000):
        raise ReplayOptionError(f"--speed {speed}: must be above 0 and up to 1000")


class Replayer:
    def __init__(
        self,
        bus: can.BusABC,
        speed: float = 1.0,
        realtime: bool = True,
        flow: Callable[[], int] | None = None,
        window: int = 256,
        switch_interval_s: float | None = SWITCH_INTERVAL_S,
        pause_gc: bool = True,
    ) -> None:
        check_speed(speed)
        self.bus = bus
        self.speed = speed
        self.realtime = realtime
        self.flow = flow
        self.window = window
        self.switch_interval_s = switch_interval_s
        self.pause_gc = pause_gc

    def play(self, schedule: list[Scheduled]) -> ReplayStats:
        # While the clock matters: hand the GIL over within 50 us (default 5 ms) so the node's
        # thread cannot hold a deadline hostage, and keep the cyclic GC (millisecond pauses over
        # the prepared frames) out of the timed loop. Both restored afterwards; both can be
        # turned off, which bench/replay_timing.py does to measure what each is worth.
        switch, gc_on = sys.getswitchinterval(), gc.isenabled()
        if self.switch_interval_s is not None:
            sys.setswitchinterval(self.switch_interval_s)
        if self.pause_gc:
            gc.disable()
        try:
            return self._play(schedule)
        finally:
            sys.setswitchinterval(switch)
            if gc_on:
                gc.enable()

    def _play(self, schedule: list[Scheduled]) -> ReplayStats:
        st = ReplayStats()
        send = self.bus.send
        scale = 1.0 / self.speed
        perf = time.perf_counter
        stall: Stall | None = None
        t_start = perf()
        for i, item in enumerate(schedule):
            if self.realtime:
                # absolute deadlines: after a stall the frames that fell due go out at once and
                # the schedule resumes on time (nothing is shifted, nothing accumulates)
                due = t_start + item.due_s * scale
                rest = due - perf() - SPIN_S
                if rest > 0:
                    time.sleep(rest)
                while perf() < due:
                    pass
                late_us = (perf() - due) * 1e6
                st.lateness.add(late_us)
                if late_us > STALL_US:
                    if stall is None:
                        stall = Stall(i, item.due_s * scale * 1000.0, 0, 0.0)
                        st.stall_count += 1
                        if len(st.stalls) < STALLS_KEPT:
                            st.stalls.append(stall)
                    stall.frames += 1
                    stall.length_us = max(stall.length_us, late_us)
                else:
                    stall = None
            elif self.flow is not None:
                since = None
                while i - self.flow() > self.window:
                    time.sleep(0.0001)
                    since = since or perf()
                    if perf() - since > FLOW_TIMEOUT_S:  # a fast replay nobody takes frames of
                        raise BusConfigError(
                            f"no module takes the frames: {self.window} frames ahead and no "
                            f"progress for {FLOW_TIMEOUT_S:g} s (is an `acu node` on the bus?)"
                        )
            try:
                send(item.msg)
                st.frames_sent += 1
            except can.CanOperationError:
                # ENOBUFS on SocketCAN: the kernel queue is full; retry after a short pause
                if self._retry(item.msg):
                    st.frames_sent += 1
                else:
                    st.send_errors += 1
        st.wall_s = perf() - t_start
        return st

    def _retry(self, msg: can.Message, attempts: int = 20) -> bool:
        for k in range(attempts):
            time.sleep(0.0002 * (k + 1))
            try:
                self.bus.send(msg)
                return True
            except can.CanOperationError:
                continue
        return False
