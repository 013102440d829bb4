"""The CDR-style report of an EDR image: text, JSON (``events``) and a self-contained HTML page."""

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
from firmware_model.edr.storage import EdrStore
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
        "ignition_cycles_at_crash": r.ignition_at_crash,
        "ignition_cycles_at_download": ignition_at_download,
        "r160_accel_g_500hz": list(r.r160_accel_g),
        "wake_sample": r.wake_sample,
    }


def image_report(path: str | Path) -> dict:
    store = EdrStore(path)
    image = store.read_image()
    h = store.header(image)
    slots = store.slots(image)
    events = sorted((s.record for s in slots if s.record is not None), key=lambda r: r.event_id)
    return {
        "image": str(path),
        "events_seen": h.events_seen,
        "events_not_recorded_memory_full": h.events_not_recorded_full,
        "incomplete_copies": [s.incomplete_copies for s in slots],
        "events": [event_json(r) for r in events],
        "data_limitations": LIMITATIONS,
    }


LIMITATIONS = [
    "Delta-V is integrated from the module's own accelerometer (central tunnel) from the EDR time zero "
    "(algorithm wake-up); it is not the vehicle's barrier-equivalent velocity.",
    "Values after the end of the event + 30 ms are not recorded (shown as -).",
    "Pre-crash data come from the vehicle-signal frames the module received; in offline runs they are "
    "synthetic (cruising at the impact speed).",
    "Records flagged incomplete were cut short (power loss before the end of the capture).",
]


def text_report(rep: dict) -> str:
    lines = [
        f"EDR image {rep['image']}: {len(rep['events'])} record(s); events seen {rep['events_seen']}, "
        f"not recorded (memory full) {rep['events_not_recorded_memory_full']}"
    ]
    for e in rep["events"]:
        f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
        lines.append(
            f"\nEvent {e['event_number']} (id {e['event_id']}): {'DEPLOYMENT' if e['deployment'] else 'non-deployment'}"
            f", {'locked' if e['locked'] else 'unlocked'}, {'complete' if e['complete'] else 'INCOMPLETE'}"
        )
        lines.append(
            f"  time to first stage {f(e['time_to_first_stage_ms'])} ms, second {f(e['time_to_second_stage_ms'])} ms, "
            f"pretensioner {f(e['time_to_pretensioner_ms'])} ms"
        )
        lines.append(
            f"  max delta-V {e['max_delta_v_long_kmh']:.1f} km/h at {e['time_max_delta_v_ms']:.1f} ms"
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
    return "\n".join(lines)


def html_report(rep: dict, path: str | Path) -> None:
    from acu.plots import plt

    parts = [
        f"<html><head><meta charset='utf-8'><title>EDR report</title><style>"
        "body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}td,th{border:1px solid #999;padding:2px 6px}"
        f"</style></head><body><h1>EDR report</h1><p>Image {html.escape(rep['image'])}; events seen {rep['events_seen']}; "
        f"not recorded (memory full) {rep['events_not_recorded_memory_full']}</p>"
    ]
    for e in rep["events"]:
        parts.append(f"<h2>Event {e['event_number']} (id {e['event_id']})</h2>")
        parts.append(
            "<h3>System status at the event</h3><table>"
            + "".join(
                f"<tr><th>{k}</th><td>{v}</td></tr>"
                for k, v in (
                    ("deployment", e["deployment"]),
                    ("locked", e["locked"]),
                    ("complete file", e["complete"]),
                    ("multi-event", e["multi_event"]),
                    ("time from event 1 (ms)", e["time_from_event_1_ms"]),
                    ("belt driver at -1 s", e["belt_driver_buckled_at_minus_1s"]),
                    ("warning lamp at -1 s", e["warning_lamp_at_minus_1s"]),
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


__all__ = ["EdrStorageError", "event_json", "html_report", "image_report", "text_report"]
