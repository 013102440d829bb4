"""The CDR-style report of an EDR image: text, JSON (``events``) and a self-contained HTML page.

Every report lists the state of the header and of each slot (``valid``, ``corrupt copy``,
``both copies corrupt``, ``only copy corrupt``, ``unsupported version``, ``erased``: see
``firmware_model.edr.storage``), marks an event shown from a copy that may be older than an
unreadable one, and says "DATA LOST" where a record cannot be read. Reading never writes.
``exit_status`` gives ``acu edr show`` its status: 0 intact, 1 data lost.

Signs: the record (and the JSON's ``delta_v_long_kmh``) stores longitudinal delta-V as this
project's crash-analysis convention has it, deceleration positive (positive for a frontal). The
HTML page reports it as CDR reports do, as the vehicle's velocity change: negative for a frontal
(``DELTA_V_CONVENTION`` says so on the page). Lateral delta-V is shown as recorded. Speeds and
delta-V are given in mph and km/h (mph = km/h / 1.609344).

The lateral event (record format 5: side impact, door pressure and rollover, where the module has the lateral
module): what set time zero, the lateral channels coded and their faults, each lateral output's
time to deploy (thorax bag and curtain per side, rollover pretensioners) and the path that fired
it, the roll direction and the vehicle roll angle at 10 Hz from -1.0 to +6.0 s (Part 563
Table II), the points from the one after the gyro reached its rail marked lower bounds. Sides are the vehicle's left and right (the driver's side is the left one in a
left-hand-drive vehicle); the maximum lateral delta-V and its time are the record's lateral
maximum.

What the record does not hold, the report says so instead of inventing it: the module records one
set of stage times (its deployment command, not one per seat), no resultant maximum delta-V and no
calibration hash. The ignition cycle count at download comes from the download (``acu edr read``
writes it beside the image, ``IMAGE.download.json``) or ``acu edr show --ignition-at-download``;
the calibration named on the page is the one given with ``acu edr show --calibration``.
"""

from __future__ import annotations

import base64
import datetime as dt
import hashlib
import io
import json
import logging
from pathlib import Path

from acu.outputs import sample_time
from acu.version import tool_version
from firmware_model.edr.record import (
    FLAG_COMPLETE,
    FLAG_DEPLOYMENT,
    FLAG_LOCKED,
    FLAG_MEMORY_FULL,
    FLAG_MULTI,
    FLAG_R160,
    NO_TIME,
    NOT_RECORDED,
    ROLL_DIRECTIONS,
    ROLL_NO_RAIL,
    ROLL_PRE,
    SPEED_NOT_AVAILABLE,
    T0_CAUSES,
    EventRecord,
)
from firmware_model.edr.recorder import decode_fault_bits
from firmware_model.edr.storage import (
    ERASED,
    SLOT_STATES,
    VALID,
    CopyState,
    Header,
    analyse_image,
    read_image_file,
)
from firmware_model.errors import EdrStorageError
from firmware_model.lateral import LATERAL_OUTPUTS
from sensing.errors import AcuError

log = logging.getLogger(__name__)

KMH_PER_MPH = 1.609344  # 1 mph = 0.44704 m/s = 1.609344 km/h (exact)
TEMPLATES = Path(__file__).with_name("templates")
DELTA_V_CONVENTION = (
    "Longitudinal delta-V is reported as the vehicle's velocity change along its X axis (forward "
    "positive), as CDR reports show it: negative for a frontal impact. The record stores it "
    "deceleration positive (the JSON's delta_v_long_kmh, max_delta_v_long_kmh), so the values "
    "here are the recorded ones negated. Lateral delta-V is shown as recorded: the velocity "
    "change along the module's Y axis, in the sign of its Y input."
)


def mph(kmh: float | None) -> float | None:
    return None if kmh is None else kmh / KMH_PER_MPH


def whole_kmh(v: float) -> str:
    """A recorded 0.1 km/h value to the whole km/h, half away from zero (Python's ``round``
    rounds half to even: 12.5 printed 12 and 13.5 14, against the JSON's 12.5 and 13.5)."""
    w = (round(abs(v) * 10) + 5) // 10  # v holds tenths: the whole tenths, then half up
    return f"{-w if v < 0 else w}"


def _mph2(kmh: float | None) -> float | None:
    return None if kmh is None else round(kmh / KMH_PER_MPH, 2)


class EdrReportError(AcuError):
    """A report cannot be made as asked (an input that contradicts the image)."""


def _ms(samples: int, fs: int) -> float | None:
    return None if samples == NO_TIME else 1000.0 * samples / fs


def _kmh(v: int) -> float | None:
    return None if v == NOT_RECORDED else v / 10.0


ROLL_PERIOD_MS = 100  # the roll angle's 10 Hz (record.ROLL_POINTS from -1.0 s)
OUTPUT_NAMES = {  # the lateral outputs as a CDR report names them
    "thorax_left": "side air bag (thorax), left",
    "curtain_left": "side curtain air bag, left",
    "thorax_right": "side air bag (thorax), right",
    "curtain_right": "side curtain air bag, right",
    "roll_pretensioners": "rollover pretensioners",
}


def _index_name(names: tuple[str, ...], i: int) -> str:
    return names[i] if 0 <= i < len(names) else f"unknown ({i})"


def _roll_json(r: EventRecord) -> dict | None:
    """The 10 Hz roll angle: each point's time from the EDR time zero (the points lie on the
    module's 100 ms grid, ``roll_offset`` samples apart from it), in deg."""
    if not r.roll_ddeg:
        return None
    fs = r.fs_hz
    deg = [None if v == NOT_RECORDED else v / 10.0 for v in r.roll_ddeg]
    t_s = [
        round((i - ROLL_PRE) * ROLL_PERIOD_MS / 1000.0 - r.roll_offset / fs, 4)
        for i in range(len(deg))
    ]
    known = [(abs(v), v, t) for v, t in zip(deg, t_s, strict=True) if v is not None]
    peak = max(known, default=None)
    bound = r.roll_rail if r.roll_rail != ROLL_NO_RAIL and r.roll_rail < len(deg) else None
    return {
        "period_ms": ROLL_PERIOD_MS,
        "t_s": t_s,
        "deg": deg,
        "points": len(deg),
        "zero_point_before_t0_ms": 1000.0 * r.roll_offset / fs,
        "max_abs_deg": None if peak is None else peak[1],
        "t_max_abs_s": None if peak is None else peak[2],
        # from this point on |angle| is a lower bound: the gyro was on its rail (None: never)
        "lower_bound_from_point": bound,
        "lower_bound_from_s": None if bound is None else t_s[bound],
    }


def lateral_json(r: EventRecord) -> dict | None:
    """The record's lateral event (None: the module has no lateral module)."""
    if not r.lat_fitted:
        return None
    times = {o: _ms(t, r.fs_hz) for o, t in zip(LATERAL_OUTPUTS, r.t_lateral, strict=True)}
    fired_by = {
        o: None
        if times[o] is None
        else "rollover"
        if r.lat_by_roll >> i & 1
        else "door"
        if r.lat_by_door >> i & 1
        else "side"
        for i, o in enumerate(LATERAL_OUTPUTS)
    }
    return {
        "channels": r.lateral_channels,
        "faults": r.lateral_faulted,
        "time_to_deploy_ms": times,
        "fired_by": fired_by,
        "deployed": any(t is not None for t in times.values()),
        "roll_direction": _index_name(ROLL_DIRECTIONS, r.roll_direction),
        "roll_angle": _roll_json(r),
    }


def event_json(r: EventRecord, ignition_at_download: int | None = None) -> dict:
    fs = r.fs_hz
    dv_long = [_kmh(v) for v in r.dv_long_dkmh]
    dv_lat = [_kmh(v) for v in r.dv_lat_dkmh]
    return {
        "event_number": r.event_number,
        "event_id": r.event_id,
        "locked": r.has(FLAG_LOCKED),
        "deployment": r.has(FLAG_DEPLOYMENT),
        "complete": r.has(FLAG_COMPLETE),
        "memory_full_at_capture": r.has(FLAG_MEMORY_FULL),
        "multi_event": r.has(FLAG_MULTI),
        "time_from_event_1_ms": None if r.t_from_event1_ms == NO_TIME else r.t_from_event1_ms,
        "delta_v_long_kmh": dv_long,
        "delta_v_lat_kmh": dv_lat,
        "max_delta_v_long_kmh": r.max_dv_long_dkmh / 10.0,
        "time_max_delta_v_ms": 1000.0 * r.t_max_dv_long / fs,
        "max_delta_v_lat_kmh": r.max_dv_lat_dkmh / 10.0,
        "time_max_delta_v_lat_ms": 1000.0 * r.t_max_dv_lat / fs,
        "time_to_pretensioner_ms": _ms(r.t_pretensioner, fs),
        "time_to_first_stage_ms": _ms(r.t_first, fs),
        "time_to_second_stage_ms": _ms(r.t_second, fs),
        # the sensing: the upfront satellite during the event and its path's time
        "upfront_satellite": r.upfront_status,
        "sensing": r.sensing,
        "time_to_ufs_path_ms": _ms(r.t_ufs, fs),
        "time_zero_cause": _index_name(T0_CAUSES, r.t0_cause),
        # the lateral module's event (side impact, rollover): None without a lateral module
        "lateral": lateral_json(r),
        "precrash": {
            "period_ms": r.precrash_period_ms,
            "t_s": [
                round(-(len(r.precrash_speed) - 1 - i) * r.precrash_period_ms / 1000.0, 2)
                for i in range(len(r.precrash_speed))
            ],
            # None: not available (the module had no speed)
            "speed_kmh": [
                None if v == SPEED_NOT_AVAILABLE else v / 100.0 for v in r.precrash_speed
            ],
            "accelerator_pct": [v / 2.0 for v in r.precrash_accel],
            "service_brake": list(r.precrash_brake),
        },
        "belt_driver_buckled_at_minus_1s": bool(r.belt_driver),
        "belt_passenger_buckled_at_minus_1s": bool(r.belt_passenger),
        "warning_lamp_at_minus_1s": bool(r.warning_lamp),
        "faults_during_event": decode_fault_bits(r.fault_bits)
        + ([f"u {r.upfront_status.removeprefix('faulted: ')}"] if r.upfront == 2 else [])
        + [f"lateral {f}" for f in r.lateral_faulted],
        "ignition_cycles_at_crash": r.ignition_at_crash,
        "ignition_cycles_at_download": ignition_at_download,
        "r160_recorded": r.has(FLAG_R160),
        "r160_accel_g_500hz": list(r.r160_accel_g),
        # Y positive to the left, as the record's lateral delta-V
        "r160_lat_accel_g_500hz": list(r.r160_lat_g),
        "wake_sample": r.wake_sample,
        # added for the CDR-style report (same signs as the km/h keys above)
        "delta_v_long_mph": [_mph2(v) for v in dv_long],
        "delta_v_lat_mph": [_mph2(v) for v in dv_lat],
        "max_delta_v_long_mph": _mph2(r.max_dv_long_dkmh / 10.0),
        "max_delta_v_lat_mph": _mph2(r.max_dv_lat_dkmh / 10.0),
        "max_delta_v_resultant_kmh": None,  # not recorded by this module
        "stage_times_per_seat": False,  # one set of stage times: the module's deployment command
    }


def _copy_json(i: int, c: CopyState) -> dict:
    return {"copy": "AB"[i], "state": c.state, "seq": c.seq, "detail": c.detail}


def download_record_path(image: str | Path) -> Path:
    """Where ``acu edr read`` notes what it learnt at the download, beside the image."""
    return Path(f"{image}.download.json")


def _sha256_file(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_download_record(image: str | Path, info: dict) -> Path:
    """Save the download's facts beside the image (module identification, ignition cycles at
    download, time) with the image's sha256, so that a record never describes another image."""
    p = download_record_path(image)
    rec = dict(
        info,
        downloaded_utc=dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        image_sha256=_sha256_file(image),
    )
    p.write_text(json.dumps(rec, indent=1) + "\n")
    return p


def read_download_record(image: str | Path) -> dict | None:
    """The download record beside ``image``; None when there is none, it cannot be read or it
    describes other bytes than the image's (a warning says which: the report then says the count
    at download is not known)."""
    p = download_record_path(image)
    if not p.is_file():
        return None
    try:
        rec = json.loads(p.read_text(encoding="utf-8"))
        same = isinstance(rec, dict) and rec.get("image_sha256") == _sha256_file(image)
    except (OSError, UnicodeDecodeError, ValueError) as e:
        log.warning("%s: download record ignored: %s", p, e)
        return None
    if not same:
        log.warning("%s: download record ignored: it describes another image", p)
        return None
    ign = rec.get("ignition_cycles_at_download")
    if not (isinstance(ign, int) and not isinstance(ign, bool) and 0 <= ign <= 0xFFFF):
        log.warning("%s: download record ignored: no ignition cycle count", p)
        return None
    keep = ("module", "ignition_cycles_at_download", "downloaded_utc")
    return {k: rec[k] for k in keep if k in rec}


def image_report(
    path: str | Path,
    *,
    ignition_at_download: int | None = None,
    calibration=None,
    calibration_source: str | None = None,
) -> dict:
    """The report of an image file, read-only (a missing file is an ``EdrStorageError``).

    Besides the events: ``header`` and ``slots`` give every copy's state (``SLOT_STATES``);
    an event carries ``slot``, ``copy`` and ``newest_copy`` (False: the slot's other copy is
    unreadable and may be newer than what is shown); ``data_lost`` is True when a record cannot be
    read or may not be the newest, and ``problems`` says so in words.

    ``ignition_at_download`` (else the download record beside the image, else unknown) goes into
    every event; ``calibration`` (a ``Calibration``, the one the user names: the record stores
    none) is named with its sha256 under ``calibration``; ``tool_version`` names this tool."""
    download = read_download_record(path)
    if ignition_at_download is None and download is not None:
        ignition_at_download = download["ignition_cycles_at_download"]
    image = read_image_file(path)
    st = analyse_image(image, str(path))
    h = st.header
    slots, events, problems = [], [], []
    for n, s in enumerate(st.slots, start=1):
        slots.append(
            {
                "slot": n,
                "state": s.state,
                "copies": [_copy_json(i, c) for i, c in enumerate(s.copies)],
                "shown_copy": None if s.copy < 0 else "AB"[s.copy],
                "newest": s.newest,
                "event_id": None if s.record is None else s.record.event_id,
                "detail": s.detail,
            }
        )
        if s.state not in (VALID, ERASED):
            problems.append(f"slot {n}: {s.state}: {s.detail}")
        if s.record is not None:
            e = event_json(s.record, ignition_at_download)
            e.update(slot=n, copy="AB"[s.copy], newest_copy=s.newest)
            events.append(e)
    if h.state not in (VALID, ERASED):
        problems.append(f"header: {h.state}: {h.detail}")
    events.sort(key=lambda e: e["event_id"])
    at_crash = [
        e["ignition_cycles_at_crash"] for e in events if e["ignition_cycles_at_crash"] is not None
    ]
    if ignition_at_download is not None and at_crash and ignition_at_download < max(at_crash):
        # the count only goes up: a download before the event it holds is a wrong number
        raise EdrReportError(
            f"ignition cycles at download {ignition_at_download} is below the "
            f"{max(at_crash)} an event in the image was recorded at"
        )
    known = any(c.state == VALID for c in h.copies)
    return {
        "image": str(path),
        "header": {
            "state": h.state,
            "copies": [_copy_json(i, c) for i, c in enumerate(h.copies)],
            "newest": h.newest,
            "detail": h.detail,
        },
        # unknown (None), not 0, when no header copy can be read
        "events_seen": h.header.events_seen if known or h.state == ERASED else None,
        "events_not_recorded_memory_full": (
            h.header.events_not_recorded_full if known or h.state == ERASED else None
        ),
        "slots": slots,
        "incomplete_copies": [s.incomplete_copies for s in st.slots],
        "events": events,
        "data_lost": st.data_lost,
        "problems": problems,
        "data_limitations": LIMITATIONS,
        # added for the CDR-style report
        "tool": "acu",
        "tool_version": tool_version(),
        "calibration": None
        if calibration is None
        else {
            "name": calibration.name,
            "sha256": calibration.sha256(),
            "source": calibration_source or "given by the user",
        },
        "calibration_in_record": False,  # the record stores no calibration identification
        "download": download,
        "ignition_cycles_at_download": ignition_at_download,
        "delta_v_sign_convention": DELTA_V_CONVENTION,
    }


def exit_status(rep: dict) -> int:
    """``acu edr show``: 0 every record shown is the newest and nothing written is unreadable;
    1 data lost (a slot whose record cannot be read, e.g. both copies of a locked deployment
    record corrupt or of an unsupported version, or a record or the header shown from a copy that
    may be older than an unreadable one). Errors reading the image (missing, wrong size, not an
    EDR image, unsupported image version) are exit status 2, raised before any report."""
    return 1 if rep["data_lost"] else 0


LIMITATIONS = [
    "Delta-V is integrated from the module's own accelerometer (central tunnel) from the EDR time zero "
    "(algorithm wake-up); it is not the vehicle's barrier-equivalent velocity.",
    "Values after the end of the event + 30 ms are not recorded (shown as -).",
    "Pre-crash data come from the vehicle-signal frames the module received; in offline runs they are "
    "synthetic (cruising at the impact speed; speed not available when the input gives none).",
    "A record flagged incomplete holds what was written when the event triggered: the end-of-capture "
    "write did not happen (power loss before the end of the capture) or, where the slot state says "
    "so, its copy is unreadable.",
    "Each slot holds two copies (A/B); a copy that fails its CRC is never shown. Where a slot's other "
    "copy is unreadable, the copy shown may be an older write: the report says so.",
    "With the lateral module, lateral delta-V comes from its own central Y front end (offset tracked "
    "at rest only); the roll angle is the lateral module's integrated roll rate, on the module's "
    "100 ms grid (the 0 s point up to 100 ms before time zero: each point's time is given). Roll "
    "points after a power-down before +6.0 s are not recorded (shown as fewer points).",
]


def edr_snapshot(path: str | Path) -> Header | None:
    """The image's header counts before a recording; None when there is no image yet."""
    p = Path(path)
    if not p.exists():
        return None
    return analyse_image(read_image_file(p), str(p)).header.header


def recording_outcome(path: str | Path, before: Header | None) -> dict:
    """What a recording did to the image at ``path`` (counts ``before`` from ``edr_snapshot``):
    ``stored``, ``records`` (each record it added: slot and event id, a dolly rollover writes
    several) and a one-line ``message`` naming every one. A full memory says the events it could
    not keep were NOT recorded, rather than "image written" as if they had been."""
    st = analyse_image(read_image_file(path), str(path))
    b = before or Header()
    h = st.header.header
    new = sorted(
        (
            (i, s.record)
            for i, s in enumerate(st.slots, start=1)
            if s.record is not None and s.record.event_id > b.events_seen
        ),
        key=lambda t: t[1].event_id,
    )
    lost = h.events_not_recorded_full - b.events_not_recorded_full
    records = [{"slot": i, "event_id": r.event_id} for i, r in new]
    parts = []
    if new:
        each = "; ".join(
            f"slot {i}: event id {r.event_id}"
            + (", overwriting the oldest non-deployment record" if r.has(FLAG_MEMORY_FULL) else "")
            for i, r in new
        )
        what = "EDR record" if len(new) == 1 else f"{len(new)} EDR records"
        parts.append(f"{what} written to {path} ({each}; acu edr show {path})")
    if lost > 0:
        parts.append(
            f"EDR memory full: {lost} event(s) NOT recorded (every slot holds a locked record); "
            f"{path} counts {h.events_not_recorded_full} in all"
        )
    unread = h.events_seen - b.events_seen - len(new) - max(lost, 0)
    if unread > 0:
        parts.append(
            f"{unread} EDR event(s) counted in {path} but their records cannot be read back "
            f"(acu edr show {path})"
        )
    if not parts:
        parts.append(
            f"no EDR record: the event did not trigger the recorder (nothing added to {path})"
        )
    return {"stored": bool(new), "records": records, "message": "; ".join(parts)}


def _fmt_count(v) -> str:
    return "unknown" if v is None else str(v)


def _event_status(e: dict) -> str:
    if e["complete"]:
        return "complete"
    if not e["newest_copy"]:
        return "INCOMPLETE (an earlier write; the slot's newer copy is unreadable)"
    return "INCOMPLETE (the capture did not finish: power lost before its end)"


def text_report(rep: dict) -> str:
    lines = [
        f"EDR image {rep['image']}: {len(rep['events'])} record(s); events seen "
        f"{_fmt_count(rep['events_seen'])}, not recorded (memory full) "
        f"{_fmt_count(rep['events_not_recorded_memory_full'])}"
    ]
    hd = rep["header"]
    lines.append(f"header: {hd['state']}" + (f" ({hd['detail']})" if hd["detail"] else ""))
    for s in rep["slots"]:
        what = f", event id {s['event_id']} from copy {s['shown_copy']}" if s["event_id"] else ""
        lines.append(
            f"slot {s['slot']}: {s['state']}{what}" + (f" ({s['detail']})" if s["detail"] else "")
        )
    if rep["data_lost"]:
        lines.append("DATA LOST: " + "; ".join(rep["problems"]) + " (exit status 1)")
    for e in rep["events"]:
        f = sample_time  # the record's times are samples
        lines.append(
            f"\nEvent {e['event_number']} (id {e['event_id']}, slot {e['slot']} copy {e['copy']}): "
            f"{'DEPLOYMENT' if e['deployment'] else 'non-deployment'}"
            f", {'locked' if e['locked'] else 'unlocked'}, {_event_status(e)}"
        )
        if not e["newest_copy"]:
            lines.append(
                "  OLDER COPY: the slot's other copy is unreadable and may be newer; the values "
                "below are those of this earlier write, not necessarily the final record"
            )
        lines.append(
            f"  time to first stage {f(e['time_to_first_stage_ms'])} ms, second {f(e['time_to_second_stage_ms'])} ms, "
            f"pretensioner {f(e['time_to_pretensioner_ms'])} ms"
        )
        so_far = "" if e["complete"] else " (so far: record incomplete)"
        lines.append(
            f"  max delta-V {e['max_delta_v_long_kmh']:.1f} km/h ({mph(e['max_delta_v_long_kmh']):.1f} mph) "
            f"at {f(e['time_max_delta_v_ms'])} ms{so_far} (deceleration positive, as recorded); "
            f"lateral {e['max_delta_v_lat_kmh']:.1f} km/h at {f(e['time_max_delta_v_lat_ms'])} ms"
        )
        lines.append(
            "  delta-V (km/h) at 0..250 ms every 10 ms: "
            + " ".join("-" if v is None else whole_kmh(v) for v in e["delta_v_long_kmh"])
        )
        pc = e["precrash"]
        lines.append(
            f"  pre-crash speed km/h ({pc['t_s'][0] if pc['t_s'] else 0} .. 0 s): "
            + " ".join("n/a" if v is None else f"{v:.0f}" for v in pc["speed_kmh"])
        )
        lines.append(
            f"  belt driver at -1 s: {'buckled' if e['belt_driver_buckled_at_minus_1s'] else 'unbuckled'}; "
            f"warning lamp: {'on' if e['warning_lamp_at_minus_1s'] else 'off'}; ignition cycles at crash {e['ignition_cycles_at_crash']}, "
            f"at download {_fmt_count(e['ignition_cycles_at_download'])}"
        )
        lines.append(
            f"  sensing: {e['sensing']}; upfront satellite: {e['upfront_satellite']}; UFS path "
            + _ms_text(e["time_to_ufs_path_ms"], "not met")
        )
        lines.append(f"  time zero: {e['time_zero_cause']}")
        lines.extend(_lateral_text(e["lateral"]))
        lines.append(f"  faults during the event: {', '.join(e['faults_during_event']) or 'none'}")
    return "\n".join(lines)


def _lateral_text(lat: dict | None) -> list[str]:
    if lat is None:
        return ["  lateral module: not fitted"]
    t = lat["time_to_deploy_ms"]
    parts = [
        f"{o.replace('_', ' ')} "
        + ("-" if t[o] is None else f"{_num(t[o])} ms ({lat['fired_by'][o]} path)")
        for o in LATERAL_OUTPUTS
    ]
    out = [
        f"  lateral: sensors {', '.join(lat['channels'])}; roll direction {lat['roll_direction']}",
        "  lateral time to deploy: " + "; ".join(parts),
    ]
    out.append("  roll angle: " + _roll_text(lat["roll_angle"]))
    return out


def _roll_text(roll: dict | None) -> str:
    if roll is None:
        return "not recorded (no roll-rate sensor)"
    pts = " ".join("-" if v is None else f"{v:.0f}" for v in roll["deg"])
    peak = (
        ""
        if roll["max_abs_deg"] is None
        else f"; largest {roll['max_abs_deg']:.1f} deg at {roll['t_max_abs_s']:+.2f} s"
    )
    bound = (
        ""
        if roll.get("lower_bound_from_s") is None
        else f"; from {roll['lower_bound_from_s']:+.2f} s a lower bound (the roll-rate sensor "
        f"was on its rail: the vehicle rolled faster than it measures)"
    )
    return (
        f"{roll['points']} points at 10 Hz from {roll['t_s'][0]:+.2f} s (deg): {pts}{peak}{bound}"
    )


# ---- HTML: a CDR-style page rendered with jinja2 ---------------------------------------------
# Everything the template shows is a string built here: no Python True/False/None or identifier
# reaches the page, every value carries its unit (in its column header or beside it).

STAGES = (  # (event key, human name)
    ("pretensioner", "pretensioner"),
    ("first_stage", "first stage"),
    ("second_stage", "second stage"),
)
NOT_BY_MODULE = "not recorded by this module"


def _num(v: float | None, nd: int = 1, missing: str = "-") -> str:
    if v is None:
        return missing
    s = f"{v:.{nd}f}"
    return s[1:] if s.startswith("-") and float(s) == 0 else s  # never "-0.0"


def _neg(v: float | None) -> float | None:
    return None if v is None else -v


def _yes_no(b: bool) -> str:
    return "Yes" if b else "No"


def _ms_text(v: float | None, missing: str = "not recorded") -> str:
    return missing if v is None else f"{_num(v)} ms"


def _speed_pair(kmh: float | None, missing: str = "-") -> tuple[str, str]:
    """(mph, km/h), both to 0.1 as shown."""
    return _num(mph(kmh), missing=missing), _num(kmh, missing=missing)


def _png_uri(fig) -> str:
    from acu.plots import plt

    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _delta_v_figure(e: dict) -> str | None:
    from acu.plots import plt

    pts = [
        (10 * i, _neg(lo), la)
        for i, (lo, la) in enumerate(zip(e["delta_v_long_kmh"], e["delta_v_lat_kmh"], strict=True))
        if lo is not None or la is not None
    ]
    if not pts:
        return None
    fig, ax = plt.subplots(figsize=(7.2, 4.4))
    long_pts = [(t, v) for t, v, _ in pts if v is not None]
    lat_pts = [(t, v) for t, _, v in pts if v is not None]
    if long_pts:
        ax.plot(*zip(*long_pts, strict=True), "o-", color="tab:blue", ms=3.5, label="longitudinal")
    if lat_pts:
        ax.plot(*zip(*lat_pts, strict=True), "s-", color="tab:orange", ms=3, label="lateral")
    colours = {"pretensioner": "tab:green", "first_stage": "tab:red", "second_stage": "tab:purple"}
    for key, name in STAGES:
        t = e[f"time_to_{key}_ms"]
        if t is not None:
            ax.axvline(t, color=colours[key], ls="--", lw=1.2, label=f"{name} {_num(t)} ms")
    t_max = e["time_max_delta_v_ms"]
    ax.plot(
        [t_max],
        [_neg(e["max_delta_v_long_kmh"])],
        "v",
        color="black",
        ms=7,
        label=f"max longitudinal {_num(_neg(e['max_delta_v_long_kmh']))} km/h at {_num(t_max)} ms",
    )
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlim(0, 250)
    ax.set_xlabel("time from EDR time zero [ms]")
    ax.set_ylabel("delta-V [km/h]")
    sec = ax.secondary_yaxis("right", functions=(mph, lambda v: v * KMH_PER_MPH))
    sec.set_ylabel("delta-V [mph]")
    ax.grid(True, color="0.88")
    ax.set_title("Delta-V (longitudinal negative in a frontal: CDR sign)", fontsize=10)
    ax.legend(fontsize=7.5, loc="best")
    return _png_uri(fig)


def _r160_figure(e: dict) -> str | None:
    from acu.plots import plt

    a = e["r160_accel_g_500hz"]
    if not a:
        return None
    fig, ax = plt.subplots(figsize=(7.2, 2.6))
    ax.step(
        [2 * i for i in range(len(a))],
        a,
        where="post",
        color="tab:blue",
        lw=1.0,
        label="longitudinal (deceleration positive)",
    )
    lat = e.get("r160_lat_accel_g_500hz") or []
    if lat:
        ax.step(
            [2 * i for i in range(len(lat))],
            lat,
            where="post",
            color="tab:orange",
            lw=1.0,
            label="lateral (positive to the left)",
        )
        ax.legend(fontsize=7.5, loc="best")
    ax.set_xlim(0, 250)
    ax.set_xlabel("time from EDR time zero [ms]")
    ax.set_ylabel("acceleration [g]")
    ax.grid(True, color="0.88")
    return _png_uri(fig)


def _complete_text(e: dict) -> str:
    return "Yes" if e["complete"] else "No: " + _event_status(e)


def _count_text(v, missing: str) -> str:
    return missing if v is None else str(v)


def _event_view(e: dict, rep: dict) -> dict:
    dep = e["deployment"]
    badges = [
        ("DEPLOYMENT" if dep else "NON-DEPLOYMENT", "dep" if dep else "nondep"),
        ("locked" if e["locked"] else "unlocked", "neutral"),
        (
            "complete file" if e["complete"] else "INCOMPLETE FILE",
            "neutral" if e["complete"] else "bad",
        ),
    ]
    if not e["newest_copy"]:
        badges.append(("OLDER COPY", "bad"))
    ign_dl = e["ignition_cycles_at_download"]
    status = [
        ("Deployment event", _yes_no(dep)),
        ("Record locked (cannot be overwritten)", _yes_no(e["locked"])),
        ("Complete file recorded", _complete_text(e)),
        ("Multi-event: event number", str(e["event_number"])),
        (
            "Time from event 1",
            "not applicable (first event)"
            if e["time_from_event_1_ms"] is None
            else f"{e['time_from_event_1_ms']} ms",
        ),
        (
            "Stored over the oldest non-deployment record (memory full)",
            _yes_no(e["memory_full_at_capture"]),
        ),
        ("Ignition cycles at event", f"{e['ignition_cycles_at_crash']} cycles"),
        (
            "Ignition cycles at download",
            "not known (no download record)" if ign_dl is None else f"{ign_dl} cycles",
        ),
        ("Driver safety belt buckled at -1.0 s", _yes_no(e["belt_driver_buckled_at_minus_1s"])),
        (
            "Passenger safety belt buckled at -1.0 s",
            _yes_no(e["belt_passenger_buckled_at_minus_1s"]),
        ),
        ("Air bag warning lamp on at -1.0 s", _yes_no(e["warning_lamp_at_minus_1s"])),
        (
            "Diagnostic faults active during the event",
            ", ".join(e["faults_during_event"]) or "none",
        ),
        ("Sensing", e["sensing"]),
        ("Upfront satellite during the event", e["upfront_satellite"]),
        (
            "UFS path (upfront) condition met",
            _ms_text(e["time_to_ufs_path_ms"], "not met (or no satellite)"),
        ),
        ("EDR time zero (module sample)", f"sample {e['wake_sample']}"),
        ("EDR time zero set by", e["time_zero_cause"]),
        *_lateral_rows(e["lateral"]),
    ]
    so_far = "" if e["complete"] else " (so far: record incomplete)"
    lo_kmh = _neg(e["max_delta_v_long_kmh"])
    la_kmh = e["max_delta_v_lat_kmh"]
    maxima = [
        ("longitudinal", *_speed_pair(lo_kmh), _num(e["time_max_delta_v_ms"]) + so_far),
        ("lateral", *_speed_pair(la_kmh), _num(e["time_max_delta_v_lat_ms"]) + so_far),
    ]
    stages = [(name, _ms_text(e[f"time_to_{key}_ms"], "did not deploy")) for key, name in STAGES]
    dv_rows = []
    for i, (lo, la) in enumerate(zip(e["delta_v_long_kmh"], e["delta_v_lat_kmh"], strict=True)):
        dv_rows.append((str(10 * i), *_speed_pair(_neg(lo)), *_speed_pair(la)))
    pc = e["precrash"]
    pre_rows = [
        (_num(t, 1), *_speed_pair(v, "n/a"), _num(a, 1), "On" if b else "Off")
        for t, v, a, b in zip(
            pc["t_s"], pc["speed_kmh"], pc["accelerator_pct"], pc["service_brake"], strict=True
        )
    ]
    v0 = _speed_pair(pc["speed_kmh"][-1]) if pc["speed_kmh"] else None
    buckled = lambda b: "buckled" if b else "unbuckled"  # noqa: E731
    glance = [
        (
            "Event",
            "DEPLOYMENT" if dep else "non-deployment",
            "locked" if e["locked"] else "not locked",
        ),
        (
            "Max longitudinal delta-V",
            f"{_num(mph(lo_kmh))} mph",
            f"[{_num(lo_kmh)} km/h] at {_num(e['time_max_delta_v_ms'])} ms{so_far}",
        ),
        (
            "First stage",
            _ms_text(e["time_to_first_stage_ms"], "did not deploy"),
            "second stage " + _ms_text(e["time_to_second_stage_ms"], "did not deploy"),
        ),
        (
            "Speed at 0 s",
            "not recorded"
            if v0 is None
            else "not available"
            if pc["speed_kmh"][-1] is None
            else f"{v0[0]} mph",
            "" if v0 is None or pc["speed_kmh"][-1] is None else f"[{v0[1]} km/h]",
        ),
        (
            "Belts at -1.0 s",
            f"driver {buckled(e['belt_driver_buckled_at_minus_1s'])}",
            f"passenger {buckled(e['belt_passenger_buckled_at_minus_1s'])}",
        ),
    ]
    return {
        "title": f"Event {e['event_number']} (event id {e['event_id']}, slot {e['slot']}, copy {e['copy']})",
        "anchor": f"event-{e['event_id']}",
        "badges": badges,
        "sensing": e["sensing"],
        "older_copy": not e["newest_copy"],
        "glance": glance,
        "not_by_module": NOT_BY_MODULE,
        "status": status,
        "maxima": maxima,
        "stages": stages,
        "dv_rows": dv_rows,
        "dv_figure": _delta_v_figure(e),
        "precrash_heading": (
            f"Pre-crash data ({_num(pc['t_s'][0], 1)} to 0 s, every {pc['period_ms']} ms)"
            if pc["t_s"]
            else "Pre-crash data (none recorded)"
        ),
        "precrash_rows": pre_rows,
        "r160_figure": _r160_figure(e),
        "r160_text": "not recorded (the UN R160 option was off)"
        if not e["r160_accel_g_500hz"]
        else f"{len(e['r160_accel_g_500hz'])} points at 500 Hz, 1 g resolution, +/-50 g; peak "
        f"{max(e['r160_accel_g_500hz'])} g"
        + (
            f"; lateral peak {max(e['r160_lat_accel_g_500hz'], key=abs):+d} g (positive to the left)"
            if e.get("r160_lat_accel_g_500hz")
            else ""
        ),
    }


def _lateral_rows(lat: dict | None) -> list[tuple[str, str]]:
    """The lateral event in the status table (Part 563 Table II's side, curtain and
    pretensioner deployment times, roll angle)."""
    if lat is None:
        return [("Lateral module (side impact, rollover)", "not fitted")]
    rows = [("Lateral sensors fitted", ", ".join(lat["channels"]))]
    for o in LATERAL_OUTPUTS:
        t = lat["time_to_deploy_ms"][o]
        rows.append(
            (
                f"{OUTPUT_NAMES[o][0].upper()}{OUTPUT_NAMES[o][1:]}: time to deploy",
                "did not deploy" if t is None else f"{_num(t)} ms ({lat['fired_by'][o]} path)",
            )
        )
    rows.append(("Rollover direction", lat["roll_direction"]))
    rows.append(("Vehicle roll angle (10 Hz)", _roll_text(lat["roll_angle"])))
    rows.append(("Lateral channel faults during the event", ", ".join(lat["faults"]) or "none"))
    return rows


def _state_rows(rep: dict) -> list[dict]:
    rows = [
        {
            "part": "header",
            "state": rep["header"]["state"],
            "shown": "counts: events seen, not recorded",
            "copies": ", ".join(f"{c['copy']} {c['state']}" for c in rep["header"]["copies"]),
            "detail": rep["header"]["detail"] or "-",
        }
    ]
    for s in rep["slots"]:
        rows.append(
            {
                "part": f"slot {s['slot']}",
                "state": s["state"],
                "shown": "-"
                if s["event_id"] is None
                else f"event id {s['event_id']}, copy {s['shown_copy']}"
                + ("" if s["newest"] else " (may be older than the unreadable copy)"),
                "copies": ", ".join(f"{c['copy']} {c['state']}" for c in s["copies"]),
                "detail": s["detail"] or "-",
            }
        )
    for r in rows:
        r["bad"] = r["state"] not in (VALID, ERASED)
    return rows


def html_view(rep: dict) -> dict:
    """What the template shows: strings only."""
    cal = rep.get("calibration")
    dl = rep.get("download") or {}
    ign = rep.get("ignition_cycles_at_download")
    info = [
        ("EDR image", rep["image"]),
        ("Report generated", dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")),
        ("Reported with", f"acu (acu-emulator) {rep.get('tool_version') or tool_version()}"),
        (
            "Calibration",
            "not stored in the record (name one with acu edr show --calibration FILE)"
            if cal is None
            else f"{cal['name']} ({cal['source']}; the record stores none)",
        ),
        ("Calibration sha256", "-" if cal is None else cal["sha256"]),
        ("Module identification", dl.get("module") or "not known (no download record)"),
        ("Downloaded", dl.get("downloaded_utc") or "not known (no download record)"),
        ("Ignition cycles at download", "not known" if ign is None else f"{ign} cycles"),
        ("Records in the image", str(len(rep["events"]))),
        (
            "Events seen by the module",
            _count_text(rep["events_seen"], "unknown (header unreadable)"),
        ),
        (
            "Events not recorded (memory full)",
            _count_text(rep["events_not_recorded_memory_full"], "unknown (header unreadable)"),
        ),
    ]
    return {
        "tool": f"acu (acu-emulator) {rep.get('tool_version') or tool_version()}",
        "info": info,
        "states": _state_rows(rep),
        "data_lost": rep["data_lost"],
        "problems": "; ".join(rep["problems"]),
        "events": [_event_view(e, rep) for e in rep["events"]],
        "convention": rep.get("delta_v_sign_convention", DELTA_V_CONVENTION),
        "notes": [
            f"mph = km/h / {KMH_PER_MPH} (1 mph = 0.44704 m/s); both rounded to 0.1 as shown. "
            "The record's resolution is 0.1 km/h for delta-V (Part 563 asks 1 km/h) and 0.01 km/h "
            "for speed.",
            "Times are in ms from the EDR time zero: the algorithm's wake-up (or, when the "
            "algorithm was already awake, the first sample at which the longitudinal delta-V over "
            "20 ms exceeds 0.8 km/h). Pre-crash times are in s before it.",
            "Deployment times: the module records one set of stage times, those of its deployment "
            "command; they are shown in the driver column. Per-seat times of the passenger "
            "position are not recorded by this module; its belt status is.",
            "A dash (-) in a table is a value not recorded: after the end of the event + 30 ms, or "
            "a copy that was not written.",
        ],
        "limitations": rep["data_limitations"],
    }


def render_html(rep: dict) -> str:
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    return env.get_template("edr.html.j2").render(**html_view(rep))


def html_report(rep: dict, path: str | Path) -> None:
    """Write the CDR-style page (self-contained: figures as data: URIs, no external URL)."""
    Path(path).write_text(render_html(rep), encoding="utf-8")


__all__ = [
    "SLOT_STATES",
    "EdrStorageError",
    "edr_snapshot",
    "event_json",
    "exit_status",
    "html_report",
    "html_view",
    "image_report",
    "read_download_record",
    "render_html",
    "recording_outcome",
    "text_report",
    "tool_version",
    "write_download_record",
]
