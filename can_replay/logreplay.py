"""``acu replay LOG``: a python-can bus log (BLF, ASC, TRC, candump ``.log``, CSV, MF4) replayed
into the module with the log's own timing, as python-can's player does, but paced by our
replayer's absolute deadlines (``--speed``), or as fast as the node takes frames
(``--ignore-timestamps``).

Fire times: the firmware counts in samples, so a decision's time is its sample counter minus the
counter of time zero. A log written by ``acu replay --log`` carries the TEST_EVENT time-zero
frame and gives the same fire time as the replay that wrote it; a log without it (a sensor bus
recorded elsewhere) has its times measured from its first sample frame, and says so
(``time_reference``). The RTTF is computed from the samples the log holds (decoded with the DBC
into g) from the same reference.

The upfront satellite's UFS_SAMPLE frames are replayed with the rest; whether the module uses
them is the variant coding the log's VEHICLE_STATE frames carry (``UpfrontFitted``), as on the
vehicle: a log with satellite frames but no such coding runs central-only, and says so. The
lateral module's LAT_SAMPLE frames likewise, by the lateral coding (``SideLeftFitted`` ..
``GyroFitted``); its decision is the result's ``lateral``. A log without an X channel (a side or
rollover replay) holds X at 0 counts: its RTTF is none.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

from sensing.analysis import cut_mid_crash, summarise
from sensing.calibration import Calibration
from sensing.pulse import Pulse, PulseMeta

from .codec import (
    EVENT_TIME_ZERO,
    ID_DEPLOY,
    ID_DEPLOY_LAT,
    ID_DIAG_FUNCTIONAL,
    ID_DIAG_REQ,
    ID_DIAG_RESP,
    ID_DOOR_SAMPLE,
    ID_DOOR_SAMPLES_FD_AUTH,
    ID_LAT_SAMPLE,
    ID_LAT_SAMPLES_FD_AUTH,
    ID_SAMPLE,
    ID_SAMPLES_FD,
    ID_SAMPLES_FD_AUTH,
    ID_STATUS,
    ID_TEST_EVENT,
    ID_UFS_SAMPLE,
    ID_VEHICLE,
    database,
    decode_message,
    decode_sample_frame,
)
from .errors import FrameError, ReplayOptionError
from .lateral_rx import coding_from_vehicle, lateral_active
from .replayer import Scheduled, check_speed

log = logging.getLogger(__name__)

# what the module (or a tester's diagnostics) says is not replayed into it
NOT_REPLAYED = frozenset(
    {ID_DEPLOY, ID_DEPLOY_LAT, ID_STATUS, ID_DIAG_REQ, ID_DIAG_RESP, ID_DIAG_FUNCTIONAL}
)
SAMPLE_IDS = (ID_SAMPLE, ID_SAMPLES_FD, ID_SAMPLES_FD_AUTH)
MAX_SPAN_S = 600.0  # a paced replay of a longer log is refused (say --ignore-timestamps)


@dataclass
class LogContent:
    """What a bus log holds for the module: the frames to send, on the log's time base."""

    schedule: list[Scheduled]
    t0_counter: int | None  # the sample counter of time zero (TEST_EVENT), if the log has it
    fs_hz: float | None  # from TEST_EVENT
    first_counter: int | None  # of the first sample frame
    samples: dict[int, int] = field(default_factory=dict)  # unwrapped counter -> x counts
    skipped: int = 0  # error frames, the module's own frames and diagnostics
    ufs_frames: int = 0  # the upfront satellite's UFS_SAMPLE frames
    lat_frames: int = 0  # the lateral sensors' LAT_SAMPLE (or LAT_SAMPLES_FD_AUTH) frames
    door_frames: int = 0  # the door pressure sensors' DOOR_SAMPLE (or DOOR_SAMPLES_FD_AUTH)
    # time zero's counter unwrapped against the sample frame read just before it: the 16-bit
    # counter wraps every 32.768 s at 2 kHz, and a 20 s pre-crash buffer puts time zero more
    # than half a wrap after the first sample (None: no sample frame came before it)
    t0_unwrapped: int | None = None
    # every time-zero marker's sample counter (16 bit), in log order: two that disagree leave
    # first contact unknown
    t0_counters: list[int] = field(default_factory=list)
    # sample counters for which the log's sample frames hold two different X values (two
    # senders interleaved, or a forged frame): such samples are no one stream's
    sample_conflicts: int = 0
    first_sample_pos: int | None = None  # schedule index of the first sample frame


def _copy(m: can.Message) -> can.Message:
    return can.Message(
        arbitration_id=m.arbitration_id,
        data=bytes(m.data),
        is_extended_id=m.is_extended_id,
        is_fd=m.is_fd,
        bitrate_switch=m.bitrate_switch,
        is_remote_frame=m.is_remote_frame,
        dlc=m.dlc,
    )


def read_log(path: str | Path) -> LogContent:
    """The frames of ``path`` to replay, with their times from the first one (s), the
    time-zero marker and the samples the log holds. :raises ReplayOptionError: on a log with
    no frames or timestamps that are not finite."""
    msgs: list[can.Message] = []
    skipped = 0
    with can.LogReader(str(path)) as reader:
        for m in reader:
            if m.is_error_frame or (not m.is_extended_id and m.arbitration_id in NOT_REPLAYED):
                skipped += 1
                continue
            msgs.append(m)
    if not msgs:
        raise ReplayOptionError(f"{path}: the log holds no frame to replay into the module")
    ts = np.array([m.timestamp for m in msgs], dtype=float)
    if not np.all(np.isfinite(ts)):
        bad = int(np.argwhere(~np.isfinite(ts))[0][0])
        raise ReplayOptionError(f"{path}: frame {bad} has a timestamp that is not finite")
    base = float(ts[0])
    out = LogContent([], None, None, None, skipped=skipped)
    last = None  # unwrapped counter of the previous sample frame
    for m, t in zip(msgs, ts, strict=True):
        out.schedule.append(Scheduled(float(t) - base, _copy(m)))
        if m.is_extended_id:
            continue
        aid = m.arbitration_id
        if aid == ID_TEST_EVENT:
            try:
                ev = decode_message(ID_TEST_EVENT, bytes(m.data))
            except FrameError as e:
                log.warning("%s: a corrupt TEST_EVENT frame is ignored: %s", path, e)
                continue
            if int(ev["EventCode"]) != EVENT_TIME_ZERO:
                continue
            out.t0_counters.append(int(ev["SampleCounter"]))
            if out.t0_counter is None:
                out.t0_counter = int(ev["SampleCounter"])
                out.fs_hz = float(ev["SampleRate"]) or None
                if last is not None:
                    out.t0_unwrapped = last + _signed16(out.t0_counter - last)
        elif aid == ID_UFS_SAMPLE:
            out.ufs_frames += 1
        elif aid in (ID_LAT_SAMPLE, ID_LAT_SAMPLES_FD_AUTH):
            out.lat_frames += 1
        elif aid in (ID_DOOR_SAMPLE, ID_DOOR_SAMPLES_FD_AUTH):
            out.door_frames += 1
        elif aid in SAMPLE_IDS and not m.is_remote_frame:
            frames = _decode(aid, bytes(m.data))
            if frames and out.first_sample_pos is None:
                out.first_sample_pos = len(out.schedule) - 1
            for f in frames:
                c = f.counter if last is None else last + _signed16(f.counter - last)
                if out.first_counter is None:
                    out.first_counter = c
                if out.samples.setdefault(c, f.x) != f.x:
                    out.sample_conflicts += 1
                last = c
    return out


def _decode(aid: int, data: bytes) -> list:
    try:
        return decode_sample_frame(aid, data)
    except FrameError:
        return []  # a corrupt frame in the log: the node counts it; it is no sample here


def _signed16(d: int) -> int:
    d &= 0xFFFF
    return d - 0x10000 if d >= 0x8000 else d


def time_zero_index(content: LogContent, path: str | Path = "the log") -> tuple[int, str]:
    """The firmware sample index of the time reference, and which reference it is.
    :raises ReplayOptionError: time-zero markers that disagree, or one outside the log's
    samples (every fire time would be measured from a point that is not first contact)."""
    first = content.first_counter or 0
    if content.t0_counter is None:
        return first, "first sample frame"
    if len(set(content.t0_counters)) > 1:
        raise ReplayOptionError(
            f"{path}: its TEST_EVENT time-zero frames disagree (sample counters "
            f"{', '.join(str(c) for c in dict.fromkeys(content.t0_counters))}): which one is "
            "first contact is not known, so no time would be from it"
        )
    if content.t0_unwrapped is not None:
        t0 = content.t0_unwrapped
    else:  # the marker came before any sample frame: it is near the first one
        t0 = first + _signed16(content.t0_counter - first)
    if content.samples and not min(content.samples) <= t0 <= max(content.samples):
        raise ReplayOptionError(
            f"{path}: its TEST_EVENT time zero (sample counter {content.t0_counter}) is outside "
            f"the log's samples (counters {min(content.samples) & 0xFFFF} .. "
            f"{max(content.samples) & 0xFFFF}): the times would be from a point the log does "
            "not hold"
        )
    return t0, "time zero (TEST_EVENT frame)"


def log_pulse(content: LogContent, fs_hz: float, name: str, t0_index: int) -> Pulse | None:
    """The X acceleration the log's sample frames hold, in g by the DBC's scale, as a pulse with
    its time zero; None where the samples do not make a gapless stream from the reference."""
    if not content.samples or content.sample_conflicts:
        return None
    lo, hi = min(content.samples), max(content.samples)
    if hi - lo + 1 != len(content.samples) or not lo <= t0_index <= hi or hi - lo < 2:
        return None
    scale = database().get_message_by_frame_id(ID_SAMPLE).get_signal_by_name("AccelX").scale
    x_g = np.array([content.samples[c] for c in range(lo, hi + 1)], dtype=float) * scale
    return Pulse(x_g, fs_hz, PulseMeta(name=name, source="bus log"), t0_index=t0_index - lo)


def log_belt(content: LogContent) -> bool | None:
    """The driver's belt as the log's first readable VEHICLE_STATE frame says (None: no
    such frame)."""
    return _first_vehicle_signal(content, "BeltDriver")


def log_upfront(content: LogContent) -> bool | None:
    """Whether the log's first readable VEHICLE_STATE frame codes an upfront satellite (None:
    no such frame): what the module will take as its variant."""
    return _first_vehicle_signal(content, "UpfrontFitted")


def log_lateral(content: LogContent) -> dict[str, bool] | None:
    """The lateral channels the log's first readable VEHICLE_STATE frame codes (None: no such
    frame before the first sample frame)."""
    for item in _before_samples(content):
        m = item.msg
        if not m.is_extended_id and m.arbitration_id == ID_VEHICLE:
            try:
                return coding_from_vehicle(decode_message(ID_VEHICLE, bytes(m.data)))
            except FrameError:
                continue
    return None


def _before_samples(content: LogContent) -> list[Scheduled]:
    end = content.first_sample_pos
    return content.schedule if end is None else content.schedule[:end]


def _first_vehicle_signal(content: LogContent, name: str) -> bool | None:
    """The signal in the first readable VEHICLE_STATE frame before the first sample frame
    (the module takes its coding and belt before its first sample; a later frame codes
    nothing): None without one."""
    for item in _before_samples(content):
        m = item.msg
        if not m.is_extended_id and m.arbitration_id == ID_VEHICLE:
            try:
                return bool(int(decode_message(ID_VEHICLE, bytes(m.data)).get(name, 0)))
            except FrameError:
                continue
    return None


def replay_log(
    path: str | Path,
    bus_config: dict,
    cal: Calibration,
    realtime: bool = True,
    speed: float = 1.0,
    secoc_key: bytes | None = None,
    settle_s: float = 5.0,
    belted: bool | None = None,
    node: bool = True,
    edr_out: str | None = None,
    log_path: str | None = None,
) -> dict:
    """Replay ``path`` into a node on the bus (or, ``node=False``, to an ``acu node``
    elsewhere); the result has the keys of a pulse replay's. ``belted`` None: the belt status
    the log's VEHICLE_STATE frames carry (unbelted when it has none), as the module would read
    it from the bus. ``edr_out``: the node's EDR image; ``log_path``: log this replay too."""
    from .session import ReplayOptions, can_summary, play_into_module

    check_speed(speed)
    content = read_log(path)
    span = content.schedule[-1].due_s
    if realtime and span / speed > MAX_SPAN_S:
        raise ReplayOptionError(
            f"{path}: the log spans {span:.0f} s, over {MAX_SPAN_S:.0f} s at --speed {speed:g}: "
            "use --ignore-timestamps or a higher --speed"
        )
    gaps = np.diff([s.due_s for s in content.schedule])
    compressed = realtime and gaps.size > 10 and float(np.median(gaps)) < 1e-4
    if compressed:
        log.warning(
            "%s: its frames are %.0f us apart (a --fast replay's log?): its timestamps are not "
            "real time, so the replay's lateness says nothing about this host",
            path,
            float(np.median(gaps)) * 1e6,
        )
    in_log = log_belt(content)
    belt = in_log if belted is None else belted
    belt_source = (
        "--belted/--unbelted"
        if belted is not None
        else "the log's VEHICLE_STATE frame before its first sample"
    )
    if belt is None:
        belt, belt_source = False, "unbelted: no VEHICLE_STATE frame before the log's first sample"
    fd = any(s.msg.is_fd for s in content.schedule)
    cfg = dict(bus_config, fd=True) if fd else dict(bus_config)
    opts = ReplayOptions(
        realtime=realtime,
        speed=speed,
        secoc_key=secoc_key,
        log_path=log_path,
        node=node,
        edr_out=edr_out,
        settle_s=settle_s,
    )
    # the module steps every sample at its own rate: samples the log says were taken at
    # another rate would put the RTTF (from the log's rate) and the fire time (from the
    # module's) on two time bases
    fs = float(cal.module.fs_hz)
    if content.fs_hz is not None and abs(content.fs_hz - fs) > 0.5:
        raise ReplayOptionError(
            f"{path}: its TEST_EVENT frame says the samples are at {content.fs_hz:g} Hz; the "
            f"module samples at {fs:g} Hz (the calibration's module.fs_hz): replayed, every "
            "time would be off by their ratio"
        )
    t0, reference = time_zero_index(content, path)
    name = Path(path).name
    pulse = log_pulse(content, fs, name, t0)
    lat_coded = log_lateral(content) or {}
    lateral = lateral_active(lat_coded)
    x_silent = pulse is not None and lateral and not np.any(pulse.x_g)
    # a lateral replay's log holds X at 0 counts: no frontal RTTF (as acu run has none)
    rttf, rttf_note = None, None
    if content.sample_conflicts:
        rttf_note = (
            f"no RTTF: the log's sample frames give two X values for {content.sample_conflicts} "
            "sample counter(s) (two streams interleaved, or forged frames): no one pulse"
        )
    elif pulse is not None and not x_silent:
        s = summarise(pulse)
        rttf, rttf_note = s["rttf_ms"], s.get("rttf_note")
        why = cut_mid_crash(pulse, s) if edr_out and node else None
        if why:
            raise ReplayOptionError(
                f"--edr-out {edr_out}: not recorded: {path}: {why} An EDR "
                "record would hold a crash the log does not have; give the whole log"
            )
    out, can_out, stats = play_into_module(
        content.schedule,
        cal,
        cfg,
        opts,
        # the in-process module reads its belt from the log's VEHICLE_STATE as in the vehicle
        belted=belted if node else belt,
        t0=t0,
        name=name,
        rttf=rttf,
        fs=fs,
        timing_is_real=not compressed,
    )
    out["time_reference"] = reference
    out["rttf_note"] = rttf_note
    if node and belted is None:  # the module's own reading of the bus
        belt = out["belt"] == "belted"
        belt_source = (
            "the module's reading of the log's VEHICLE_STATE (taken before its first sample)"
        )
    out["belt"] = "belted" if belt else "unbelted"
    out["belt_source"] = belt_source
    # the in-process module's own coding; a module elsewhere's as the log codes it
    coded = out["upfront"] != "not fitted" if "upfront" in out else bool(log_upfront(content))
    if content.ufs_frames and not coded:
        log.warning(
            "%s holds %d upfront satellite frames but no VEHICLE_STATE frame codes a satellite: "
            "the module runs central-only",
            path,
            content.ufs_frames,
        )
    out["upfront_source"] = (
        f"the log's VEHICLE_STATE frames code a satellite; {content.ufs_frames} UFS frames"
        if coded
        else f"not coded in the log's VEHICLE_STATE frames ({content.ufs_frames} UFS frames)"
    )
    if content.lat_frames and not lateral:
        log.warning(
            "%s holds %d lateral sensor frames but no VEHICLE_STATE frame codes a side "
            "satellite or a gyro: the lateral module does not run",
            path,
            content.lat_frames,
        )
    out["lateral_source"] = (
        f"the log's VEHICLE_STATE frames code "
        f"{', '.join(c for c, on in lat_coded.items() if on)}; {content.lat_frames} LAT frames"
        + (f", {content.door_frames} door frames" if content.door_frames else "")
        if lateral
        else f"no lateral sensors coded in the log's VEHICLE_STATE frames "
        f"({content.lat_frames} LAT frames)"
    )
    out["rttf_source"] = (
        "none: the log's X samples are all 0 (a lateral replay: X held at 0 g)"
        if x_silent
        else "the log's samples, in g by the DBC"
        if pulse is not None
        else "none: the log's samples are not a gapless stream through the time reference"
    )
    out["can"] = can_summary(bus_config, opts, fd, stats, can_out)
    out["can"]["log_frames_skipped"] = content.skipped
    out["can"]["log_span_s"] = round(span, 6)
    out["can"]["log_timing_real"] = not compressed
    if content.t0_counter is None:
        log.info("%s has no TEST_EVENT time-zero frame: times are from its first sample", path)
    return out
