"""``acu show PULSE``: peak, delta-V, occupant free flight and RTTF (and, with
``--algorithms``, every discrimination path against its threshold; with ``--approximations``,
the book's pulse approximations with their kinematic errors)."""

from __future__ import annotations

import json

from sensing.analysis import summarise, summarise_lateral

from .run import add_input_arguments, load_input_pulse


def register(sub) -> None:
    p = sub.add_parser("show", help="kinematics and RTTF of a library pulse or a crash-test file")
    p.add_argument(
        "pulse", help="library name (see `acu pulses`) or a file (.csv, EV5, .mme, .tdms)"
    )
    p.add_argument("--cfc", type=float, default=60.0, help="channel frequency class (default 60)")
    p.add_argument("--json", action="store_true", help="the result as JSON on stdout")
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="write acceleration, delta-V and RTTF to FILE (.png .svg .pdf; default: none)",
    )
    p.add_argument("--algorithms", action="store_true", help="each path's metric and the decision")
    p.add_argument(
        "--calibration",
        metavar="FILE.toml",
        help="calibration for --algorithms (default: the shipped one)",
    )
    p.add_argument("--belted", action="store_true", help="belted thresholds for --algorithms")
    p.add_argument(
        "--approximations",
        action="store_true",
        help="the pulse approximations (ASW, ESW, TESW, TWA, BSA, half sine, haversine: Huang "
        "ch. 2) fitted at --cfc, their parameters and kinematic errors",
    )
    add_input_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from acu.outputs import check_figure_path

    check_figure_path("--plot", args.plot)
    pulse = load_input_pulse(args, "show")
    if "x" not in pulse.channel_names:
        return _show_lateral(args, pulse)
    summary = summarise(pulse, args.cfc)
    if args.algorithms:
        from acu.algorithms_view import algorithms_report

        summary["algorithms"] = algorithms_report(
            pulse, args.calibration, args.belted, args.plot, cfc=args.cfc
        )
    elif args.plot:
        from acu.plots import plot_pulse

        plot_pulse(pulse, summary, args.plot, cfc=args.cfc)
    if args.approximations:
        from sensing.approximations import approximations_report

        summary["approximations"] = approximations_report(pulse, args.cfc)
        if summary.get("record_note"):
            summary["approximations"]["caution"] = (
                "caution: the record ends mid-crash: each approximation is fitted to the "
                "record's end as the crash's (its delta-V, crush and centroid)"
            )
    if args.json:
        print(json.dumps(summary, indent=1))
        return 0
    print(format_summary(summary))
    if args.algorithms:
        print(format_algorithms(summary["algorithms"]))
    if args.approximations:
        print(format_approximations(summary["approximations"]))
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0


def _show_lateral(args, pulse) -> int:
    """A pulse without X (a side impact, a rollover): its lateral figures and, with
    ``--algorithms``, the lateral module's decision (``acu run``'s lines)."""
    from sensing.errors import InputOptionError

    if args.approximations:
        raise InputOptionError(
            f"--approximations are of the longitudinal pulse, and {pulse.meta.name} has no X "
            f"channel (channels: {', '.join(pulse.channel_names)})"
        )
    summary = summarise_lateral(pulse, args.cfc)
    if args.plot:
        from acu.plots import plot_lateral_pulse

        plot_lateral_pulse(pulse, summary, args.plot, cfc=args.cfc)
    if args.algorithms:
        from firmware_model.runner import run_pulse
        from sensing.calibration import load_calibration

        cal = load_calibration(args.calibration)
        run = run_pulse(pulse, cal, belted=args.belted, trace=True)
        summary["algorithms"] = run.to_json("fast").get("lateral")
        if run.lateral is not None:
            from firmware_model.lateral import to_lateral_int_calibration
            from firmware_model.lateral.ratios import lateral_ratios

            summary["algorithms"]["ratios"] = lateral_ratios(
                run.lateral_trace, to_lateral_int_calibration(cal), run.lateral.fitted
            )
    if args.json:
        print(json.dumps(summary, indent=1))
        return 0
    print(format_lateral_summary(summary))
    if args.algorithms and summary["algorithms"] is not None:
        from .run import print_lateral

        print_lateral(summary["algorithms"], lambda v: "-" if v is None else f"{v:.1f}")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0


def format_lateral_summary(s: dict) -> str:
    chans = ", ".join(f"{k} = channel {v}" for k, v in s["axis"]["channels"].items())
    lines = [
        f"{s['name']}  ({s['source']}, {s['fs_hz']:g} Hz, CFC{_f(s['cfc'], 'g')}; no X channel)",
        f"  impact speed      {_f(s['speed_kmh'])} km/h   expected: {s['expected'] or 'unknown'}",
        f"  inputs            {chans or ', '.join(s['channels'])}",
    ]
    for name, a in s["accel"].items():
        line = f"  {name:<17s} peak {a['peak_g']:+.1f} g at {a['t_peak_ms']:.1f} ms"
        if "delta_v_kmh_at_ms" in a:
            dv = a["delta_v_kmh_at_ms"]
            line += (
                f"; delta-V {a['delta_v_max_kmh']:+.1f} km/h at {a['t_delta_v_max_ms']:.1f} ms "
                f"(5/10/20 ms: {' / '.join(_signed(dv[k]) for k in ('5', '10', '20'))})"
            )
        lines.append(line)
    if "roll" in s:
        r = s["roll"]
        lines.append(
            f"  roll rate         peak {r['peak_rate_dps']:+.1f} deg/s at {r['t_peak_rate_ms']:.1f}"
            f" ms; roll angle {r['max_angle_deg']:+.1f} deg at {r['t_max_angle_ms']:.1f} ms"
        )
    for name, d in s.get("door", {}).items():
        lines.append(
            f"  {name:<17s} peak {d['peak_kpa']:+.1f} kPa at {d['t_peak_ms']:.1f} ms; largest rise"
            f" {d['max_rise_1ms_kpa']:.1f} kPa in 1 ms, at {d['t_max_rise_ms']:.1f} ms"
        )
    extra = []
    if "struck_side" in s:
        extra.append(f"struck {s['struck_side']}")
    if "stability_angle_deg" in s:
        extra.append(f"theta_c {s['stability_angle_deg']:.1f} deg")
    if "required_time_ms" in s:
        extra.append(f"required time {s['required_time_ms']:.1f} ms")
    if extra:
        lines.append(f"  model             {'; '.join(extra)}")
    lines.append("  signs             Y positive to the left, Z up, roll positive right side down")
    for note in s.get("filter_notes", []):
        lines.append(f"  filter            {note}")
    for note in s.get("input_notes", []):
        lines.append(f"  input             {note}")
    return "\n".join(lines)


def _f(v, fmt: str = ".1f", none: str = "-") -> str:
    return none if v is None else format(v, fmt)


def format_summary(s: dict) -> str:
    dv = s["delta_v_kmh_at_ms"]
    lines = [
        f"{s['name']}  ({s['source']}, {s['fs_hz']:g} Hz, CFC{_f(s['cfc'], 'g')})",
        f"  impact speed      {_f(s['speed_kmh'])} km/h   expected: {s['expected'] or 'unknown'}",
        f"  axis              {_axis_text(s)}",
        f"  peak              {s['peak_g']:.1f} g at {s['t_peak_ms']:.1f} ms",
        f"  delta-V max       {s['delta_v_max_kmh']:.1f} km/h at {s['t_delta_v_max_ms']:.1f} ms",
        "  delta-V at 10/15/20/30 ms  "
        + " / ".join(_f(dv[k]) for k in ("10", "15", "20", "30"))
        + " km/h"
        + (
            ""
            if None not in dv.values()
            else f" (- past the record's end at {s['record_end_ms']:.1f} ms)"
        ),
        f"  occupant travel   {s['occupant_displacement_max_mm']:.0f} mm max (unbelted free "
        f"flight to the record's end, {s['record_end_ms']:.1f} ms)",
        f"  RTTF (5 in - 30 ms)  {_f(s['rttf_ms'])} ms"
        + (f": {s['rttf_note'].removeprefix('no RTTF: ')}" if s.get("rttf_note") else ""),
    ]
    if s.get("record_note"):
        lines.append(f"  {s['record_note']}")
    if s.get("dynamic_crush_mm") is not None:
        lines.append(
            f"  dynamic crush     {s['dynamic_crush_mm']:.0f} mm at {s['t_dynamic_crush_ms']:.1f} ms"
        )
    if s["polarity_inverted"]:
        lines.append(
            "  polarity          X negated on import (file records deceleration as negative)"
        )
    for note in s.get("filter_notes", []):
        lines.append(f"  filter            {note}")
    said = (
        "converted to g",
        "mapped to",
        "starts at time zero",
        "its band is unknown",
        "time zero falls between samples",
    )
    for note in s.get("input_notes", []):
        if any(k in note for k in said):
            lines.append(f"  input             {note}")
    return "\n".join(lines)


def _axis_text(s: dict) -> str:
    ax = s.get("axis") or {}
    chans = ax.get("channels") or {}
    if not chans:
        return f"X longitudinal (file axis {ax.get('file_axis') or 'X'})"
    inputs = ", ".join(f"{k.upper()} = channel {v}" for k, v in chans.items())
    how = "mapped by --as-axis" if ax.get("source") == "user" else "as the file gives it"
    return f"{inputs} (file axis {ax.get('file_axis') or '?'}, {how})"


def format_algorithms(a: dict) -> str:
    lines = [
        f"  decision ({a['belt']}): {'DEPLOY' if a['deployed'] else 'no deploy'}"
        f"   first stage {_f(a['ttf_ms'])} ms, RTTF {_f(a['rttf_ms'])} ms"
    ]
    for name, p in a["paths"].items():
        lines.append(f"    path {name:14s} {_path_text(p)}")
    sf = a["safing"]
    lines.append(
        f"    safing              {'armed at ' + _f(sf['t_ms']) + ' ms' if sf['armed'] else 'not armed'}"
    )
    if a.get("abuse_blocked_ms"):
        lines.append(f"    abuse guard blocked {a['abuse_blocked_ms']:.1f} ms in all")
    for st, t in a["stages"].items():
        lines.append(f"    stage {st:13s} {_f(t)} ms")
    if "sensing" in a:
        lines.append(f"    sensing             {a['sensing']}")
    return "\n".join(lines)


def _path_text(p: dict) -> str:
    """A frontal path's line: when it crossed, or how near it came (where a fire was possible:
    safing armed, the guard open)."""
    held = ""
    if p.get("held_by"):  # the STS rough-road gate held the event
        held = f"; held {p['held_ms']:.1f} ms by the rough-road gate ({', '.join(p['held_by'])})"
        if p.get("ungated_ratio") is not None:
            at = "" if p.get("ungated_t_ms") is None else f" at {p['ungated_t_ms']:.1f} ms"
            held += f"; open, it came to {p['ungated_ratio']:.2f} of its threshold{at}"
    if p["fired"]:
        return f"crossed at {_f(p['t_ms'])} ms{held}"
    if p.get("enabled") is False:
        return "not crossed: off in this calibration"
    if "closest_ratio" not in p:
        return "not crossed"  # a path the closeness has no measure for
    r = p["closest_ratio"]
    if r is None:
        return "not crossed: no sample with safing armed and the guard open"
    if held and r == 0.0 and p.get("closest_t_ms") is None:  # held wherever it could fire
        return "not crossed" + held
    at = "" if p.get("closest_t_ms") is None else f" at {p['closest_t_ms']:.1f} ms"
    return f"not crossed: at most {r:.2f} of its threshold{at}{held}"


def _signed(v, fmt: str = "+.1f") -> str:
    return "-" if v is None else format(v, fmt)


def format_approximations(r: dict) -> str:
    """The approximations as a table: parameters, what each matches, and its errors
    (approximation - pulse) in delta-V at 10/15/20/30 ms, dynamic crush, its time and RTTF."""
    f, src = r["features"], r["source"]
    dv = src["delta_v_kmh_at_ms"]
    lines = [f"  {r['caution']}"] if r.get("caution") else []
    lines += [
        f"  approximations (Huang ch. 2), fitted at CFC{_f(f['cfc'], 'g', ' none')}: "
        f"v0 {f['v0_kmh']:.1f} km/h ({f['v0_basis']}), dynamic crush {f['dynamic_crush_mm']:.0f} mm "
        f"at {f['t_dynamic_crush_ms']:.1f} ms, centroid {f['centroid_ms']:.1f} ms",
        "    pulse:  delta-V at 10/15/20/30 ms "
        + " / ".join(_f(dv[k]) for k in ("10", "15", "20", "30"))
        + f" km/h, RTTF {_f(src['rttf_ms'])} ms",
        f"    {'kind':9s} {'parameters':44s} {'matches':14s} "
        f"{'dV err 10/15/20/30 km/h':25s} {'crush mm':>8s} {'tm ms':>6s} {'RTTF ms':>7s}",
    ]
    for kind, row in r["approximations"].items():
        if "error" in row:
            lines.append(f"    {kind:9s} {'cannot match: ' + row['error']}")
            continue
        e = row["errors"]
        dve = "/".join(_signed(e["delta_v_kmh_at_ms"][k]) for k in ("10", "15", "20", "30"))
        matches = " ".join({"delta_v": "v0", "crush": "C", "stop": "tm"}[m] for m in row["matches"])
        lines.append(
            f"    {kind:9s} {row['description']:44s} {matches:14s} {dve:25s} "
            f"{_signed(e['dynamic_crush_mm'], '+.0f'):>8s} {_signed(e['t_dynamic_crush_ms']):>6s} "
            f"{_signed(e['rttf_ms']):>7s}"
        )
    return "\n".join(lines)
