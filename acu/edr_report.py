"""The CDR-style report of an EDR image: text, JSON (``events``) and a self-contained HTML page.

Every report lists the state of the header and of each slot (``valid``, ``corrupt copy``,
``both copies corrupt``, ``only copy corrupt``, ``unsupported version``, ``erased``: see
``firmware_model.edr.storage``), marks an event shown from a copy that may be older than an
unreadable one, and says "DATA LOST" where a record cannot be read. Reading never writes.
``exit_status`` gives ``acu edr show`` its status: 0 intact, 1 data lost.
"""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

from firmware_model.edr.record import (
    FLAG_COMPLETE,
    FLAG_DEPLOYMENT,
    FLAG_LOCKED,
    FLAG_MEMORY_FULL,
    FLAG_MULTI,
    NO_TIME,
    NOT_RECORDED,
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


def _ms(samples: int, fs: int) -> float | None:
    return None if samples == NO_TIME else 1000.0 * samples / fs


def _kmh(v: int) -> float | None:
    return None if v == NOT_RECORDED else v / 10.0


def event_json(r: EventRecord, ignition_at_download: int | None = None) -> dict:
    fs = r.fs_hz
    return {
        "event_number": r.event_number,
        "event_id": r.event_id,
        "locked": r.has(FLAG_LOCKED),
        "deployment": r.has(FLAG_DEPLOYMENT),
        "complete": r.has(FLAG_COMPLETE),
        "memory_full_at_capture": r.has(FLAG_MEMORY_FULL),
        "multi_event": r.has(FLAG_MULTI),
        "time_from_event_1_ms": None if r.t_from_event1_ms == NO_TIME else r.t_from_event1_ms,
        "delta_v_long_kmh": [_kmh(v) for v in r.dv_long_dkmh],
        "delta_v_lat_kmh": [_kmh(v) for v in r.dv_lat_dkmh],
        "max_delta_v_long_kmh": r.max_dv_long_dkmh / 10.0,
        "time_max_delta_v_ms": 1000.0 * r.t_max_dv_long / fs,
        "max_delta_v_lat_kmh": r.max_dv_lat_dkmh / 10.0,
        "time_max_delta_v_lat_ms": 1000.0 * r.t_max_dv_lat / fs,
        "time_to_pretensioner_ms": _ms(r.t_pretensioner, fs),
        "time_to_first_stage_ms": _ms(r.t_first, fs),
        "time_to_second_stage_ms": _ms(r.t_second, fs),
        "precrash": {
            "period_ms": r.precrash_period_ms,
            "t_s": [
                round(-(len(r.precrash_speed) - 1 - i) * r.precrash_period_ms / 1000.0, 2)
                for i in range(len(r.precrash_speed))
            ],
            "speed_kmh": [v / 100.0 for v in r.precrash_speed],
            "accelerator_pct": [v / 2.0 for v in r.precrash_accel],
            "service_brake": list(r.precrash_brake),
        },
        "belt_driver_buckled_at_minus_1s": bool(r.belt_driver),
        "belt_passenger_buckled_at_minus_1s": bool(r.belt_passenger),
        "warning_lamp_at_minus_1s": bool(r.warning_lamp),
        "faults_during_event": decode_fault_bits(r.fault_bits),
        "ignition_cycles_at_crash": r.ignition_at_crash,
        "ignition_cycles_at_download": ignition_at_download,
        "r160_accel_g_500hz": list(r.r160_accel_g),
        "wake_sample": r.wake_sample,
    }


def _copy_json(i: int, c: CopyState) -> dict:
    return {"copy": "AB"[i], "state": c.state, "seq": c.seq, "detail": c.detail}


def image_report(path: str | Path) -> dict:
    """The report of an image file, read-only (a missing file is an ``EdrStorageError``).

    Besides the events: ``header`` and ``slots`` give every copy's state (``SLOT_STATES``);
    an event carries ``slot``, ``copy`` and ``newest_copy`` (False: the slot's other copy is
    unreadable and may be newer than what is shown); ``data_lost`` is True when a record cannot be
    read or may not be the newest, and ``problems`` says so in words."""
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
            e = event_json(s.record)
            e.update(slot=n, copy="AB"[s.copy], newest_copy=s.newest)
            events.append(e)
    if h.state not in (VALID, ERASED):
        problems.append(f"header: {h.state}: {h.detail}")
    events.sort(key=lambda e: e["event_id"])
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
    "synthetic (cruising at the impact speed).",
    "A record flagged incomplete holds what was written when the event triggered: the end-of-capture "
    "write did not happen (power loss before the end of the capture) or, where the slot state says "
    "so, its copy is unreadable.",
    "Each slot holds two copies (A/B); a copy that fails its CRC is never shown. Where a slot's other "
    "copy is unreadable, the copy shown may be an older write: the report says so.",
]


def edr_snapshot(path: str | Path) -> Header | None:
    """The image's header counts before a recording; None when there is no image yet."""
    p = Path(path)
    if not p.exists():
        return None
    return analyse_image(read_image_file(p), str(p)).header.header


def recording_outcome(path: str | Path, before: Header | None) -> dict:
    """What a recording did to the image at ``path`` (counts ``before`` from ``edr_snapshot``):
    ``stored`` and a one-line ``message``. A full memory says the event was NOT recorded, rather
    than "image written" as if it had been."""
    st = analyse_image(read_image_file(path), str(path))
    b = before or Header()
    h = st.header.header
    if h.events_not_recorded_full > b.events_not_recorded_full:
        n = h.events_not_recorded_full - b.events_not_recorded_full
        return {
            "stored": False,
            "message": f"EDR memory full: this event was NOT recorded (every slot holds a locked "
            f"record); {path} counts {n} more event(s) not recorded "
            f"({h.events_not_recorded_full} in all)",
        }
    new = [
        (i, s.record)
        for i, s in enumerate(st.slots, start=1)
        if s.record is not None and s.record.event_id > b.events_seen
    ]
    if new:
        i, r = max(new, key=lambda t: t[1].event_id)
        over = ", overwriting the oldest non-deployment record" if r.has(FLAG_MEMORY_FULL) else ""
        return {
            "stored": True,
            "message": f"EDR record written to {path} (slot {i}, event id {r.event_id}"
            f"{over}; acu edr show {path})",
        }
    if h.events_seen > b.events_seen:
        return {
            "stored": False,
            "message": f"EDR event counted in {path} but its record cannot be read back "
            f"(acu edr show {path})",
        }
    return {
        "stored": False,
        "message": f"no EDR record: the event did not trigger the recorder (nothing added to {path})",
    }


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
        f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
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
            f"  max delta-V {e['max_delta_v_long_kmh']:.1f} km/h at {e['time_max_delta_v_ms']:.1f} ms{so_far}"
        )
        lines.append(
            "  delta-V (km/h) at 0..250 ms every 10 ms: "
            + " ".join("-" if v is None else f"{round(v):.0f}" for v in e["delta_v_long_kmh"])
        )
        pc = e["precrash"]
        lines.append(
            f"  pre-crash speed km/h ({pc['t_s'][0] if pc['t_s'] else 0} .. 0 s): "
            + " ".join(f"{v:.0f}" for v in pc["speed_kmh"])
        )
        lines.append(
            f"  belt driver at -1 s: {'buckled' if e['belt_driver_buckled_at_minus_1s'] else 'unbuckled'}; "
            f"warning lamp: {'on' if e['warning_lamp_at_minus_1s'] else 'off'}; ignition cycles at crash {e['ignition_cycles_at_crash']}"
        )
        lines.append(f"  faults during the event: {', '.join(e['faults_during_event']) or 'none'}")
    return "\n".join(lines)


def _state_table(rep: dict) -> str:
    rows = [("header", rep["header"]["state"], "", rep["header"]["detail"])]
    for s in rep["slots"]:
        rows.append(
            (
                f"slot {s['slot']}",
                s["state"],
                ""
                if s["event_id"] is None
                else f"event id {s['event_id']}, copy {s['shown_copy']}",
                s["detail"],
            )
        )
    body = "".join(
        f"<tr class='{'' if st in (VALID, ERASED) else 'bad'}'><td>{html.escape(a)}</td>"
        f"<td>{html.escape(st)}</td><td>{html.escape(c)}</td><td>{html.escape(d)}</td></tr>"
        for a, st, c, d in rows
    )
    lost = (
        "<p class='bad'><b>DATA LOST:</b> " + html.escape("; ".join(rep["problems"])) + "</p>"
        if rep["data_lost"]
        else ""
    )
    return (
        "<h2>Image state</h2><table><tr><th>part</th><th>state</th><th>shown</th><th>detail</th></tr>"
        + body
        + "</table>"
        + lost
    )


def html_report(rep: dict, path: str | Path) -> None:
    from acu.plots import plt

    parts = [
        f"<html><head><meta charset='utf-8'><title>EDR report</title><style>"
        "body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}td,th{border:1px solid #999;padding:2px 6px}"
        ".bad{color:#b00020;font-weight:bold}"
        f"</style></head><body><h1>EDR report</h1><p>Image {html.escape(rep['image'])}; events seen "
        f"{_fmt_count(rep['events_seen'])}; "
        f"not recorded (memory full) {_fmt_count(rep['events_not_recorded_memory_full'])}</p>",
        _state_table(rep),
    ]
    for e in rep["events"]:
        parts.append(
            f"<h2>Event {e['event_number']} (id {e['event_id']}, slot {e['slot']} copy {e['copy']})</h2>"
        )
        if not e["newest_copy"]:
            parts.append(
                "<p class='bad'>OLDER COPY: the slot's other copy is unreadable and may be newer; "
                "the values below are those of this earlier write, not necessarily the final "
                "record.</p>"
            )
        parts.append(
            "<h3>System status at the event</h3><table>"
            + "".join(
                f"<tr><th>{k}</th><td>{v}</td></tr>"
                for k, v in (
                    ("deployment", e["deployment"]),
                    ("locked", e["locked"]),
                    ("complete file", _event_status(e)),
                    ("multi-event", e["multi_event"]),
                    ("time from event 1 (ms)", e["time_from_event_1_ms"]),
                    ("belt driver at -1 s", e["belt_driver_buckled_at_minus_1s"]),
                    ("warning lamp at -1 s", e["warning_lamp_at_minus_1s"]),
                    ("faults during the event", ", ".join(e["faults_during_event"]) or "none"),
                    ("ignition cycles at crash", e["ignition_cycles_at_crash"]),
                )
            )
            + "</table>"
        )
        parts.append(
            "<h3>Deployment timing</h3><table><tr><th>stage</th><th>time from time zero (ms)</th></tr>"
            + "".join(
                f"<tr><td>{k}</td><td>{'-' if e[f'time_to_{k}_ms'] is None else e[f'time_to_{k}_ms']}</td></tr>"
                for k in ("pretensioner", "first_stage", "second_stage")
            )
            + "</table>"
        )
        parts.append(
            "<h3>Delta-V, longitudinal and lateral</h3><table><tr><th>ms</th>"
            + "".join(f"<th>{10 * i}</th>" for i in range(26))
            + "</tr><tr><td>long km/h</td>"
            + "".join(f"<td>{'-' if v is None else round(v)}</td>" for v in e["delta_v_long_kmh"])
            + "</tr><tr><td>lat km/h</td>"
            + "".join(f"<td>{'-' if v is None else round(v)}</td>" for v in e["delta_v_lat_kmh"])
            + "</tr></table>"
        )
        pc = e["precrash"]
        parts.append(
            "<h3>Pre-crash data</h3><table><tr><th>s</th><th>speed km/h</th><th>accelerator %</th><th>brake</th></tr>"
            + "".join(
                f"<tr><td>{t}</td><td>{s}</td><td>{a}</td><td>{b}</td></tr>"
                for t, s, a, b in zip(
                    pc["t_s"],
                    pc["speed_kmh"],
                    pc["accelerator_pct"],
                    pc["service_brake"],
                    strict=True,
                )
            )
            + "</table>"
        )
        fig, ax = plt.subplots(figsize=(6, 3))
        ms = [10 * i for i, v in enumerate(e["delta_v_long_kmh"]) if v is not None]
        ax.plot(ms, [v for v in e["delta_v_long_kmh"] if v is not None], "o-", label="longitudinal")
        ax.set_xlabel("ms from time zero")
        ax.set_ylabel("delta-V km/h")
        if e["time_to_first_stage_ms"] is not None:
            ax.axvline(e["time_to_first_stage_ms"], color="tab:red", ls="--", label="first stage")
        ax.legend()
        buf = io.BytesIO()
        fig.tight_layout()
        fig.savefig(buf, format="png", dpi=90)
        plt.close(fig)
        parts.append(
            f"<img alt='delta-V' src='data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}'>"
        )
    parts.append(
        "<h2>Data limitations</h2><ul>"
        + "".join(f"<li>{html.escape(x)}</li>" for x in rep["data_limitations"])
        + "</ul></body></html>"
    )
    Path(path).write_text("".join(parts))


__all__ = [
    "SLOT_STATES",
    "EdrStorageError",
    "edr_snapshot",
    "event_json",
    "exit_status",
    "html_report",
    "image_report",
    "recording_outcome",
    "text_report",
]
