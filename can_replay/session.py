"""A replay session: replayer and node wired together (in-process on the virtual bus), or the
replayer alone against a node in another process (``acu node``)."""

from __future__ import annotations

import contextlib
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import can

from firmware_model.lateral import LATERAL_OUTPUTS
from firmware_model.runner import (
    frontal_rttf,
    lateral_required_ms,
    lateral_streams,
    sample_for_module,
    stream_of,
    upfront_of,
    vehicle_signals,
)
from sensing.calibration import Calibration
from sensing.pulse import Pulse
from sensing.sensor import SampledPulse

from .bus import open_bus
from .codec import (
    EVENT_TIME_ZERO,
    ID_DEPLOY,
    ID_DEPLOY_LAT,
    ID_SAMPLE,
    ID_SAMPLES_FD,
    ID_SAMPLES_FD_AUTH,
    ID_STATUS,
    ID_TEST_EVENT,
    ID_UFS_SAMPLE,
    ID_VEHICLE,
    check_central_scale,
    decode_message,
    encode_message,
)
from .errors import BusConfigError, FrameError, ReplayOptionError
from .inject import InjectSpec, check_fits
from .lateral_rx import coding_signals
from .node import FAULT_BIT_STREAM, STATE_FAULT, FirmwareNode
from .replayer import Replayer, ReplayStats, Scheduled, check_speed, sample_schedule

log = logging.getLogger(__name__)

VEHICLE_PERIOD_S = 0.1


def coded_vehicle_signals(
    pulse: Pulse, belted: bool, upfront: bool, lateral: dict[str, bool] | None = None
) -> dict:
    """The pulse's vehicle signals with the module's variant coding: ``UpfrontFitted`` when the
    replay carries a satellite, and the lateral channels ``lateral`` says are fitted (the node
    codes itself from the first VEHICLE_STATE, which goes out before the first sample)."""
    return dict(
        vehicle_signals(pulse, belted), UpfrontFitted=int(upfront), **coding_signals(lateral)
    )


def lateral_of(sp: SampledPulse) -> tuple[dict, dict[str, bool]] | None:
    """The lateral sensors' streams for LAT_SAMPLE (z, gyro, sat_left, sat_right; Y goes in
    ACC_SAMPLE) and DOOR_SAMPLE (door_left, door_right, the fitted ones) and which lateral
    channels are fitted, None when the lateral module has nothing to decide on: what ``acu
    run`` gives the lateral module (``firmware_model.runner.lateral_streams``)."""
    got = lateral_streams(sp)
    if got is None:
        return None
    streams, fitted = got
    return {c: v for c, v in streams.items() if c != "y"}, fitted


def with_vehicle_frames(schedule: list[Scheduled], signals: dict, fs_hz: float) -> list[Scheduled]:
    """Interleave VEHICLE_STATE frames (10 Hz) with the samples, for the EDR's pre-crash data."""
    if not schedule:
        return schedule
    end = schedule[-1].due_s
    out: list[Scheduled] = []
    t, alive, i = 0.0, 0, 0
    while t <= end:
        while i < len(schedule) and schedule[i].due_s < t:  # the vehicle frame goes first
            out.append(schedule[i])
            i += 1
        msg = can.Message(
            arbitration_id=ID_VEHICLE,
            data=encode_message(ID_VEHICLE, alive, **signals),
            is_extended_id=False,
        )
        out.append(Scheduled(t, msg))
        alive += 1
        t += VEHICLE_PERIOD_S
    out.extend(schedule[i:])
    return out


@dataclass
class ReplayOptions:
    realtime: bool = True
    speed: float = 1.0
    lead_in_ms: float = 0.0
    loops: int = 1
    inject: InjectSpec | None = None
    fd: bool = False
    log_path: str | None = None
    node: bool = True
    settle_s: float = 2.0
    edr_out: str | None = None
    secoc_key: bytes | None = None

    def validate(self) -> None:
        """Every option in range, NaN and inf refused (:raises ReplayOptionError:)."""
        check_speed(self.speed)
        if not isinstance(self.loops, int) or not 1 <= self.loops <= 10_000:
            raise ReplayOptionError(f"--loops {self.loops}: must be an integer from 1 to 10000")
        if not (0 <= self.lead_in_ms <= 600_000):
            raise ReplayOptionError(
                f"--lead-in-ms {self.lead_in_ms}: must be from 0 to 600000 ms (10 min)"
            )


def open_logger(path: str) -> can.Listener:
    """python-can's writer for ``path`` (by suffix), with a clear error where it cannot be."""
    suffix = Path(path).suffix.lower()
    if suffix == ".mf4":
        try:
            import asammdf  # noqa: F401  (python-can's MF4 writer needs it)
        except ImportError:
            raise BusConfigError(
                f"--log {path}: MF4 needs asammdf: pip install 'acu-emulator[mf4]'"
            ) from None
    try:
        return can.Logger(path)
    except ValueError as e:  # an unknown suffix: python-can lists the ones it knows
        raise BusConfigError(f"--log {path}: {e}") from None
    except OSError as e:
        raise BusConfigError(f"--log {path}: cannot write: {e.strerror or e}") from None


class DirectedLogger(can.Listener):
    """The log's writer, with each frame's direction set by what this replay sent: python-can's
    SocketCAN marks every frame made on this host as Tx (MSG_DONTROUTE), the in-process node's
    replies too, so the bus's own flag cannot tell our frames from the module's there."""

    def __init__(self, logger: can.Listener, schedule: list[Scheduled]) -> None:
        self.logger = logger
        self.sent = {_key(s.msg) for s in schedule}
        self.own_logged = 0  # our frames written so far: the log is complete when all are

    def on_message_received(self, msg: can.Message) -> None:
        msg.is_rx = _key(msg) not in self.sent
        self.logger(msg)
        if not msg.is_rx:
            self.own_logged += 1

    def stop(self) -> None:
        self.logger.stop()


def _key(m: can.Message) -> tuple:
    return (m.arbitration_id, m.is_extended_id, bytes(m.data))


def with_time_zero_marker(
    schedule: list[Scheduled], t0_counter: int, fs_hz: float
) -> list[Scheduled]:
    """Put the TEST_EVENT time-zero frame into the schedule at time zero: a bus log of the
    replay then says where time zero is (``acu replay LOG`` measures fire times from it, as a
    crash-test rig's T0 contact does). The module ignores the frame."""
    due = t0_counter / fs_hz
    msg = can.Message(
        arbitration_id=ID_TEST_EVENT,
        data=encode_message(
            ID_TEST_EVENT,
            0,
            EventCode=EVENT_TIME_ZERO,
            SampleCounter=t0_counter & 0xFFFF,
            SampleRate=int(round(fs_hz)),
        ),
        is_extended_id=False,
    )
    k = next((i for i, s in enumerate(schedule) if s.due_s > due), len(schedule))
    return [*schedule[:k], Scheduled(due, msg), *schedule[k:]]


def warm_up(cal: Calibration) -> None:
    """Run the per-frame code once before the clock starts (first-call costs are not lateness)."""
    from firmware_model.engine import ReferenceEngine

    from .codec import decode_sample, encode_sample

    eng = ReferenceEngine(cal)
    for k in range(64):
        f = decode_sample(encode_sample(k, k, 0, 0))
        eng.step(f.x, f.y, True)


class RemoteWatcher(can.Listener):
    """Collects what a remote node says: deploy frames and its last status."""

    def __init__(self) -> None:
        self.deploys: list[dict] = []
        self.lateral_deploys: list[dict] = []
        self.status: dict | None = None
        self.last_sample = -1
        self.corrupt_frames = 0
        self.bus_errors = 0

    def on_message_received(self, msg: can.Message) -> None:
        if msg.is_extended_id or msg.arbitration_id not in (ID_DEPLOY, ID_DEPLOY_LAT, ID_STATUS):
            return
        try:
            if msg.arbitration_id == ID_DEPLOY:
                self.deploys.append(decode_message(ID_DEPLOY, bytes(msg.data)))
            elif msg.arbitration_id == ID_DEPLOY_LAT:
                self.lateral_deploys.append(decode_message(ID_DEPLOY_LAT, bytes(msg.data)))
            else:
                self.status = decode_message(ID_STATUS, bytes(msg.data))
                # LastSample has 16 bits: unwrapped frame to frame (status every 20 samples)
                raw = int(self.status["LastSample"])
                last = self.last_sample
                self.last_sample = raw if last < 0 else near_16bit(raw, last)
        except FrameError as e:  # a corrupt deploy or status frame: counted and said
            self.corrupt_frames += 1
            log.warning("corrupt frame 0x%03X from the module: %s", msg.arbitration_id, e)

    def on_error(self, exc: Exception) -> None:
        self.bus_errors += 1
        log.warning("bus error on the replay side: %s", exc)


def checked_stream(pulse: Pulse, cal: Calibration, opts: ReplayOptions):
    """The module's sample stream and lead-in, once every option has been checked against it
    (:raises ReplayOptionError:, ``InjectSpecError``): (sampled pulse, x, y, lead-in samples);
    the satellite's counts are ``upfront_of(sp)``."""
    opts.validate()
    sp = sample_for_module(pulse, cal)
    cx, cy = stream_of(sp)
    lead_n = int(round(opts.lead_in_ms * sp.fs_hz / 1000.0))
    if opts.inject is not None:
        check_fits(opts.inject, lead_n + len(cx) * opts.loops, lead_n + sp.t0_index, sp.fs_hz)
    return sp, cx, cy, lead_n


def replay_pulse(
    pulse: Pulse, cal: Calibration, bus_config: dict, opts: ReplayOptions, belted: bool = False
) -> dict:
    sp, cx, cy, lead_n = checked_stream(pulse, cal, opts)
    cu = upfront_of(sp)
    lat = lateral_of(sp)
    fs = sp.fs_hz
    fd = opts.fd or opts.secoc_key is not None  # authenticated frames are CAN FD frames
    schedule = sample_schedule(
        cx,
        cy,
        fs,
        lead_n,
        opts.loops,
        opts.inject,
        sp.t0_index,
        fd=fd,
        secoc_key=opts.secoc_key,
        cu=cu,
        lat=None if lat is None else lat[0],
    )
    coding = coded_vehicle_signals(pulse, belted, cu is not None, None if lat is None else lat[1])
    schedule = with_vehicle_frames(schedule, coding, fs)
    t0 = lead_n + sp.t0_index
    schedule = with_time_zero_marker(schedule, t0, fs)
    rttf, rttf_note = frontal_rttf(pulse)
    cfg = dict(bus_config, fd=True) if fd else dict(bus_config)
    warm_up(cal)
    out, can_out, stats = play_into_module(
        schedule, cal, cfg, opts, belted=belted, t0=t0, name=pulse.meta.name, rttf=rttf, fs=fs
    )
    out["expected"] = pulse.meta.expected
    # why a frontal input has no RTTF (a side or rollover input is judged by its own time)
    out["rttf_note"] = rttf_note if out.get("lateral") is None else None
    if out.get("lateral") is not None:
        out["lateral"]["required_ms"] = lateral_required_ms(pulse)
    out["can"] = can_summary(bus_config, opts, fd, stats, can_out)
    return out


def play_into_module(
    schedule: list[Scheduled],
    cal: Calibration,
    cfg: dict,
    opts: ReplayOptions,
    *,
    belted: bool | None,
    t0: int,
    name: str,
    rttf: float | None,
    fs: float,
    timing_is_real: bool = True,
) -> tuple[dict, dict, ReplayStats]:
    """Play ``schedule`` on a bus of ``cfg`` into the module: an in-process node (with its EDR
    when ``opts.edr_out``), or, ``opts.node`` False, an ``acu node`` elsewhere whose deploy and
    status frames are read back; the bus traffic logged when ``opts.log_path``. The one wiring
    of a pulse replay and a log replay. Returns (decision JSON, the node's CAN figures, the
    replayer's statistics); times from sample ``t0``."""
    # before any frame: the bus's sample frames are the DBC's sensor (a remote module too)
    check_central_scale(2.0 * cal.module.range_g / (1 << cal.module.bits))
    logger = open_logger(opts.log_path) if opts.log_path else None
    # the log is what the replaying bus sees: its own frames as the bus hands them back (stamped
    # by the bus at hand-over, on the same clock as the module's replies, under the bus's
    # channel name), so no writer is shared between threads
    rep_cfg = dict(cfg, receive_own_messages=True) if logger else cfg
    if logger and not opts.realtime:
        log.warning(
            "--log with --fast: the log's timestamps are those of a replay as fast as the "
            "node takes frames, not real time (its frames, counters and decisions are exact)"
        )
    node = None
    watcher = RemoteWatcher()
    # lifetimes in with blocks, undone in reverse: the notifiers stop first (the node's before
    # the node, so nothing reaches it after it drained; their listeners, the logger among
    # them, stop with them), then the node's thread, then the buses
    with contextlib.ExitStack() as stack:
        rep_bus = stack.enter_context(open_bus(**rep_cfg))
        node_bus = stack.enter_context(open_bus(**cfg)) if opts.node else None
        if opts.node:
            recorder = None
            if opts.edr_out:
                from firmware_model.edr import EdrStore, Recorder

                recorder = Recorder(EdrStore(opts.edr_out), cal)
            node = stack.enter_context(
                FirmwareNode(
                    node_bus,
                    cal,
                    belted,
                    watch_timeouts=opts.realtime,
                    recorder=recorder,
                    secoc_key=opts.secoc_key,
                )
            )  # started here, stopped (idempotent) when the block ends
        directed = DirectedLogger(logger, schedule) if logger else None
        listeners = [watcher] + ([directed] if directed else [])
        stack.enter_context(can.Notifier(rep_bus, listeners, timeout=0.05))
        n_samples = stream_samples(schedule)
        if node is not None:
            stack.enter_context(can.Notifier(node_bus, [node], timeout=0.05))
            flow = lambda: node.processed  # noqa: E731
        else:
            # the remote module says how many samples it stepped; the schedule counts frames
            # (satellite, CAN FD and vehicle frames too): scale one to the other
            per = len(schedule) / max(1, n_samples)
            flow = lambda: int(remote_processed(watcher) * per)  # noqa: E731
        rep = Replayer(rep_bus, speed=opts.speed, realtime=opts.realtime, flow=flow)
        time.sleep(0.05)  # let the notifier threads reach their blocking recv
        stats = rep.play(schedule)
        if opts.realtime and timing_is_real:
            warn_timing(stats)
        deadline = time.time() + opts.settle_s + 0.002 * len(schedule) * (0 if opts.realtime else 1)
        if node is not None:
            while node.processed < stats.frames_sent and time.time() < deadline:
                time.sleep(0.001)
        else:
            while remote_processed(watcher) < n_samples - 25 and time.time() < deadline:
                time.sleep(0.01)
            time.sleep(0.05)
        if directed is not None:
            # a slow writer (MF4) lags behind the bus: stopping its notifier now would leave
            # the frames still queued on the bus out of the log
            log_deadline = time.time() + opts.settle_s + 0.001 * stats.frames_sent
            while directed.own_logged < stats.frames_sent and time.time() < log_deadline:
                time.sleep(0.005)
    if node is not None and node.recorder is not None:
        node.recorder.flush()
    if node is not None:
        out = node.result(t0).to_json(name, rttf, "reference")
        lat = node.lateral_result(t0)
        out["lateral"] = None if lat is None else lat.to_json()
        return out, node.can_stats(), stats
    can_out = {
        "frames_lost": (watcher.status or {}).get("FramesLost"),
        "remote_status": watcher.status,
    }
    out = remote_decision(watcher, name, rttf, t0, fs)
    out["lateral"] = remote_lateral(watcher, t0, fs)
    return out, can_out, stats


def warn_timing(stats) -> None:
    """Say so when a paced replay missed its own timing target (the decision is unaffected:
    the firmware runs on sample counters; what suffers is the bus timing a log shows)."""
    misses = stats.timing_misses()
    if misses:
        longest = stats.stalls_summary()["longest_us"]
        log.warning(
            "the replay missed its timing target: %s; %d host stall(s) over 1 ms%s",
            ", ".join(misses),
            stats.stall_count,
            "" if longest is None else f", longest {longest / 1000:.1f} ms",
        )


def can_summary(bus_config: dict, opts: ReplayOptions, fd: bool, stats, can_out: dict) -> dict:
    """The ``can`` block of a replay's result (the same keys for a pulse and a log replay)."""
    lat = stats.lateness.summary()
    return {
        "interface": bus_config.get("interface"),
        "channel": bus_config.get("channel"),
        "fd": fd,
        "secoc": opts.secoc_key is not None,
        "mode": "realtime" if opts.realtime else "fast",
        "speed": opts.speed,
        "frames_sent": stats.frames_sent,
        "send_errors": stats.send_errors,
        "frames_received": can_out.get("frames_received"),
        "frames_lost": can_out.get("frames_lost"),
        "crc_errors": can_out.get("crc_errors"),
        "counter_errors": can_out.get("counter_errors"),
        "lateness_us": {k: lat[k] for k in ("p50", "p99", "max", "n")},
        "stalls": stats.stalls_summary(),
        "decision_latency_us": (can_out.get("decision_latency_us") or {}),
        "deploy_latency_us": can_out.get("deploy_latency_us"),
        "ufs_frames_received": can_out.get("ufs_frames"),
        "ufs_missing": can_out.get("ufs_missing"),
        "lat_frames_received": can_out.get("lat_frames"),
        "lat_missing": can_out.get("lat_missing"),
        "door_frames_received": can_out.get("door_frames"),
        "door_missing": can_out.get("door_missing"),
        "wall_s": round(stats.wall_s, 4),
        "inject": opts.inject.text if opts.inject else "",
        "node": {k: v for k, v in can_out.items() if k not in ("decision_latency_us",)},
        "log": opts.log_path,
    }


def stream_samples(schedule: list[Scheduled]) -> int:
    """Central samples the schedule carries (classic frames 1, CAN FD frames NSamples)."""
    n = 0
    for s in schedule:
        m = s.msg
        if m.is_extended_id:
            continue
        if m.arbitration_id == ID_SAMPLE:
            n += 1
        elif m.arbitration_id in (ID_SAMPLES_FD, ID_SAMPLES_FD_AUTH) and len(m.data) > 5:
            n += m.data[5]
    return n


def ufs_frames(schedule: list[Scheduled]) -> int:
    return sum(
        1 for s in schedule if s.msg.arbitration_id == ID_UFS_SAMPLE and not s.msg.is_extended_id
    )


def remote_lateral(w: RemoteWatcher, t0: int, fs: float) -> dict | None:
    """The lateral decisions a remote module sent (ACU_DEPLOY_LAT), in ms from time zero; None
    when it sent none (no lateral deployment, or no lateral module: the frames cannot tell)."""
    if not w.lateral_deploys:
        return None
    outputs: dict[str, float | None] = dict.fromkeys(LATERAL_OUTPUTS)
    fired_by: dict[str, str | None] = dict.fromkeys(LATERAL_OUTPUTS)
    direction = None
    for d in w.lateral_deploys:
        k = near_16bit(int(d["DecisionSample"]), t0)
        now = {o for i, o in enumerate(LATERAL_OUTPUTS) if int(d["FiredNow"]) >> i & 1}
        for o in now:
            if outputs[o] is None:
                outputs[o] = 1000.0 * (k - t0) / fs
                fired_by[o] = _fired_by(o, now, bool(d["SidePath"]), bool(d["DoorPath"]))
        direction = {1: "right", 2: "left"}.get(int(d["RollDirection"]), direction)
    return {
        "deployed": True,
        "outputs": outputs,
        "fired_by": fired_by,
        "roll_direction": direction,
        "remote": True,
        "deploy_frames": w.lateral_deploys,
    }


def _fired_by(output: str, now: set[str], side_path: bool, door_path: bool = False) -> str:
    """Which path fired ``output`` among the outputs ``now`` of one ACU_DEPLOY_LAT frame: a
    thorax bag only the side or the door path fires (the side path when its bit is set: the
    engine runs it first), the pretensioners only the rollover path; a curtain the path of
    its side's thorax bag when that fired with it, else the rollover path. (One frame per
    decision sample cannot tell the side path on one side from the door path on the other in
    the same sample: both sides struck within 0.5 ms.)"""
    if output == "roll_pretensioners":
        return "rollover"
    thorax = "side" if side_path or not door_path else "door"
    if output.startswith("thorax"):
        return thorax
    side = output.removeprefix("curtain_")
    return thorax if (side_path or door_path) and f"thorax_{side}" in now else "rollover"


def near_16bit(raw: int, ref: int) -> int:
    """The sample index whose low 16 bits are ``raw`` nearest ``ref`` (a frame's 16-bit sample
    counter unwrapped: DecisionSample next to time zero, LastSample next to the last one)."""
    return ref + ((raw - ref + 0x8000) & 0xFFFF) - 0x8000


def remote_processed(w: RemoteWatcher) -> int:
    """The remote module's last sample stepped, unwrapped (-1: no status frame yet)."""
    return w.last_sample


def remote_decision(w: RemoteWatcher, name: str, rttf, t0: int, fs: float) -> dict:
    """The first stage a remote module sent (ACU_DEPLOY), in ms from time zero ``t0`` (the
    replay's sample index, unwrapped: a lead-in past 65,536 samples wrapped DecisionSample and
    gave -32758 ms for 10.0, helper 31)."""
    first = next((d for d in w.deploys if d["Stage1"]), None)
    ttf = None
    if first is not None:
        ttf = 1000.0 * (near_16bit(int(first["DecisionSample"]), t0) - t0) / fs
    out = {
        "pulse": name,
        "deployed": first is not None,
        "ttf_ms": ttf,
        # TtfWakeup counts samples (the DBC's unit)
        "ttf_wakeup_ms": None if first is None else 1000.0 * int(first["TtfWakeup"]) / fs,
        "rttf_ms": rttf,
        "margin_ms": None if ttf is None or rttf is None else rttf - ttf,
        "remote": True,
        "deploy_frames": w.deploys,
    }
    refused = remote_stream_fault(w.status)
    if refused:
        out["faults"] = [{"channel": "stream", "fault": refused, "t_ms": None}]
    return out


def remote_stream_fault(status: dict | None) -> str | None:
    """What the remote module's last ACU_STATUS says of a refused stream, or None: state FAULT
    with bit 7 (the node's stream or internal fault: a stream it cannot follow, or one sampled
    at another rate than its own) means it decided nothing on the samples from there, which a
    replay must say rather than print a bare 'no deploy' (helper 36)."""
    if not status:
        return None
    if (
        int(status.get("State", 0)) != STATE_FAULT
        or not int(status.get("FaultBits", 0)) & FAULT_BIT_STREAM
    ):
        return None
    return (
        "the module refused the stream (ACU_STATUS state FAULT, bit 7: a stream it cannot "
        "follow, or sampled at another rate than its calibration's; its log says which)"
    )
