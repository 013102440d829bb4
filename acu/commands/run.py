"""``acu run PULSE``: the emulated module's decision on a library pulse or a crash-test file."""

from __future__ import annotations

import json
import sys

from acu.matrix.run import before_time_zero_note
from acu.outputs import OutputOptionError, check_figure_path, check_suffix, sample_time
from firmware_model.runner import ENGINES, TRACE_SUFFIXES, run_pulse, write_trace
from sensing.analysis import cut_mid_crash, get_pulse
from sensing.calibration import load_calibration
from sensing.errors import PulseFormatError
from sensing.io import reporting_warnings
from sensing.io.common import AXES, POLARITIES


def add_input_arguments(
    p, channel_flags: tuple[str, ...] = ("--channel", "--input-channel")
) -> None:
    """How a crash-test file is read: shared by ``run``, ``show`` and ``replay`` (where
    ``--channel`` is python-can's bus channel, so only ``--input-channel`` names a file's)."""
    g = p.add_argument_group("input file")
    g.add_argument(
        *channel_flags,
        dest="input_channel",
        metavar="NAME",
        action="append",
        help="the file's channel to use (CSV column, EV5 curve, MME code, TDMS group/channel, "
        "MDF4 channel); repeat it for more channels (an EV5 or MME channel adds curves of the "
        "same test); pair with --as-axis to map it (default: the file's X channel, and each "
        "other module input the file's names and codes give: Y, Z, ufs, sat_left, sat_right, "
        "roll_rate_dps, door_left, door_right)",
    )
    g.add_argument(
        "--as-axis",
        choices=AXES,
        action="append",
        help="run the --channel as this module input whatever the file says it is "
        "(default: the axis, location and quantity the file gives it)",
    )
    g.add_argument(
        "--units",
        metavar="UNIT",
        help="units of the acceleration when the file does not say (g, m/s^2) (default: the "
        "file's own; an error where it has none)",
    )
    g.add_argument(
        "--polarity",
        choices=POLARITIES,
        help="j211: the file is in SAE J211 axes, deceleration negative X, Y to the right, Z "
        "down (NHTSA, ISO-MME, DIAdem, asammdf): X, Y and Z are negated on import; "
        "decel-positive: the project's axes, X deceleration positive, Y to the left, Z up "
        "(default: what the format records)",
    )


def load_input_pulse(args, command: str, read_as: str | None = None):
    """``get_pulse`` with the input options, showing the importers' warnings on stderr.
    ``read_as`` is added to a file error, to say how the file was taken (``acu replay``)."""
    show = lambda m: print(f"acu {command}: warning: {m}", file=sys.stderr)  # noqa: E731
    try:
        with reporting_warnings(show):
            return get_pulse(
                args.pulse,
                channel=getattr(args, "input_channel", None),
                as_axis=getattr(args, "as_axis", None),
                units=getattr(args, "units", None),
                polarity=getattr(args, "polarity", None),
            )
    except PulseFormatError as e:
        if read_as:
            e.args = (f"{e} ({read_as})",)
        raise


def input_line(pulse) -> str | None:
    """One line on how the input was read, when it is not the file's plain channels in g: a
    mapping, a unit conversion, the lateral axes' signs, an input left out."""
    m = pulse.meta
    keys = (
        "mapped to",
        "converted to",
        "--polarity",
        "SAE J211 Y is positive",
        "recorded sign kept",
        " input: ",
        "X channels: ",
        "the record starts at time zero",
        "the analysis does not filter it again",  # sensing.io.filter_class: a stated CFC
        "its band is unknown",
        "time zero falls between samples",
    )
    said = [n for n in m.notes if any(k in n for k in keys)]
    if not said:
        return None
    return "  input: " + "; ".join(said)


def check_output_options(args) -> None:
    """Suffixes before any work: a typo is an error now, not after the run."""
    check_suffix("--trace", args.trace, TRACE_SUFFIXES)
    if args.trace_raw and not (args.trace and args.trace.lower().endswith(".csv")):
        raise OutputOptionError("--trace-raw: needs a --trace FILE.csv (MDF4 keeps both)")
    check_figure_path("--plot", args.plot)


def register(sub) -> None:
    p = sub.add_parser("run", help="run the fixed-point firmware on a pulse")
    p.add_argument("pulse", help="library name or crash-test file")
    p.add_argument("--calibration", metavar="FILE.toml", help="default: the shipped calibration")
    belt = p.add_mutually_exclusive_group()
    belt.add_argument("--belted", action="store_true", help="belted thresholds")
    belt.add_argument(
        "--unbelted",
        action="store_true",
        help="unbelted thresholds (the default: "
        "the 5 in - 30 ms rule is an unbelted-occupant criterion)",
    )
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default="fast",
        help="the bit-identical fast (numba) or reference (Python) engine (default: %(default)s)",
    )
    p.add_argument("--json", action="store_true", help="the result as JSON on stdout")
    p.add_argument(
        "--trace",
        metavar="FILE",
        help="write every internal signal per sample: .csv in physical units (g, km/h, mm, "
        "ms) with a units row, or .mf4 (MDF4 channels with units and conversions from the "
        "firmware's integers; needs the mf4 extra) (default: none)",
    )
    p.add_argument(
        "--trace-raw",
        action="store_true",
        help="a .csv trace holds the firmware's integers instead (units row: unit per LSB)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="figure of the run (.png or .svg): acceleration, delta-V, occupant displacement "
        "with the 127 mm line, wake-up, safing, each path against its threshold, fire and "
        "RTTF (default: none)",
    )
    p.add_argument(
        "--edr-out",
        metavar="IMAGE",
        help="record the event into an EDR image (created or appended) (default: none)",
    )
    p.add_argument(
        "--r160", action="store_true", help="EDR: also record UN R160 post-crash acceleration"
    )
    p.add_argument(
        "--precrash",
        choices=("part563", "2024"),
        default="part563",
        help="EDR pre-crash buffer: 5 s at 2 Hz, or 20 s at 10 Hz (2024 amendment) "
        "(default: %(default)s)",
    )
    add_input_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    check_output_options(args)
    cal = load_calibration(args.calibration)
    pulse = load_input_pulse(args, "run")
    if args.edr_out:
        refuse_edr_of_a_cut_record(pulse, args.edr_out)
    want_trace = bool(args.trace or args.plot)
    r = run_pulse(pulse, cal, belted=args.belted, engine=args.engine, trace=want_trace)
    if args.trace:
        try:
            args.trace = str(write_trace(r, args.trace, raw=args.trace_raw))
        except ImportError:
            raise OutputOptionError(
                f"--trace {args.trace}: MDF4 needs asammdf: pip install 'acu-emulator[mf4]'"
            ) from None
    if args.edr_out:
        from acu.edr_report import edr_snapshot, recording_outcome
        from firmware_model.edr import EdrStore
        from firmware_model.runner import record_pulse

        edr_before = edr_snapshot(args.edr_out)
        record_pulse(
            pulse,
            cal,
            EdrStore(args.edr_out),
            belted=args.belted,
            r160=args.r160,
            precrash=args.precrash,
        )
    out = r.to_json(args.engine)
    # which calibration decided: a result kept for an audit must name it (helper 36)
    out["calibration"] = {"name": cal.name, "sha256": cal.sha256()}
    if args.plot:
        from acu.run_plot import plot_run

        plot_run(r, args.plot, out)
    if args.edr_out:  # what the recording did: a full memory stores nothing
        out["edr"] = recording_outcome(args.edr_out, edr_before)
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    lat = out.get("lateral")
    deployed = out["deployed"] or bool(lat and lat["deployed"])
    print(
        f"{out['pulse']}: {'DEPLOY' if deployed else 'no deploy'} ({out['belt']}, {args.engine} engine)"
    )
    if pulse.meta.source_channels and "x" in pulse.channel_names:
        print(f"  X input: {out['x_input']}")
    if input_line(pulse):
        print(input_line(pulse))
    if lat is not None:
        print_lateral(lat, f)
        print(f"  frontal ({out['x_input']}): {'DEPLOY' if out['deployed'] else 'no deploy'}")
    g = sample_time  # times on the sample grid
    print(
        f"  first stage {g(out['ttf_ms'])} ms from time zero, {g(out['ttf_wakeup_ms'])} ms from wake-up"
        f"; RTTF {f(out['rttf_ms'])} ms; margin {f(out['margin_ms'])} ms"
    )
    if out.get("rttf_note"):
        print(f"  {out['rttf_note']}")
    if out["ttf_ms"] is not None and out["ttf_ms"] < 0:
        print(f"  caution: {before_time_zero_note(out['ttf_ms'])}")
    print("  stages: " + ", ".join(f"{k} {g(v)}" for k, v in out["stages"].items()))
    print("  paths:  " + ", ".join(f"{k} {g(v['t_ms'])}" for k, v in out["paths"].items()))
    print(f"  safing armed at {g(out['safing']['t_ms'])} ms; wake-up at {g(out['wakeup_ms'])} ms")
    if "sensing" in out:
        print(f"  sensing: {out['sensing']}")
        caution = fallback_caveat(out)
        if caution:
            print(caution)
    for fl in out["faults"]:
        if fl["channel"] == "u":
            print(
                f"  FAULT u (upfront satellite): {fl['fault']} at {f(fl['t_ms'])} ms "
                "(the UFS path never fired on it: central-only from there)"
            )
        else:
            print(f"  FAULT {fl['channel']}: {fl['fault']} at {f(fl['t_ms'])} ms (never fired on)")
    if args.trace:
        print(f"  trace written to {args.trace}")
    if args.plot:
        print(f"  figure written to {args.plot}")
    if args.edr_out:
        print(f"  {out['edr']['message']}")
    return 0


def refuse_edr_of_a_cut_record(pulse, edr_out: str) -> None:
    """``--edr-out`` of a record that ends mid-crash is an error: the module keeps capturing
    after the data end (fed the last sample, or nothing on a bus), so its record would show a
    delta-V, faults and events the data do not have (helper 29: NHTSA 10146 cut at 100 ms
    recorded 77.9 km/h at 300 ms, an x stuck fault and a second event; the test's own maximum is
    66.4 km/h at 107.5 ms)."""
    why = cut_mid_crash(pulse)
    if why:
        raise OutputOptionError(
            f"--edr-out {edr_out}: not recorded: {why} An EDR record would hold a crash the data "
            "do not have; give the whole record"
        )


def fallback_caveat(out: dict) -> str | None:
    """The line that qualifies a frontal fire the central-only fallback decided
    (``FirmwareResult.fallback_decided``: no satellite fitted, or its fault latched at or before
    the fire): the shipped fallback calibration fires crashes that must not fire it (README:
    Known limits), so its DEPLOY is not the verdict of the module with its satellite."""
    if not out.get("fallback_decided"):
        return None
    return (
        "  caution: decided by the central-only fallback calibration, which also fires some "
        "low-speed crashes the module with its satellite keeps quiet (docs/calibration.md, "
        "the @central rows)"
    )


def print_lateral(lat: dict, f) -> None:
    """The lateral module's lines of ``acu run``: side path per side, rollover, outputs."""
    req = lat.get("required_ms")
    fitted = ", ".join(c for c, v in lat["fitted"].items() if v) or "none"
    print(f"  lateral module (channels: {fitted}):")
    for side in ("left", "right"):
        t = lat["side"][side]
        line = f"    side path {side}: {'fired at ' + f(t) + ' ms' if t is not None else 'no fire'}"
        if lat["fitted"].get(f"door_{side}"):
            t = lat["door"][side]
            line += f"; door path: {'fired at ' + f(t) + ' ms' if t is not None else 'no fire'}"
        print(line)
    t = lat["rollover_ms"]
    roll = f"fired at {f(t)} ms, rolling {lat['roll_direction']}" if t is not None else "no fire"
    print(f"    rollover path: {roll}; largest roll angle {lat['max_roll_deg']:.1f} deg")
    if req is not None:
        from acu.matrix.lateral import event_time_ms

        mine = event_time_ms(lat, lat.get("struck_side"))
        margin = None if mine is None else req - mine
        print(f"    required time {f(req)} ms (the pulse's model); margin {f(margin)} ms")
    fired = [
        f"{o} {f(v)} ({lat['fired_by'][o]})" for o, v in lat["outputs"].items() if v is not None
    ]
    print("    outputs: " + (", ".join(fired) if fired else "none"))
    if "ratios" in lat:  # acu show --algorithms: how close each path came
        names = {"side_left": "side left", "side_right": "side right", "door_left": "door left"}
        names |= {"door_right": "door right", "rollover": "rollover (rate)"}
        parts = [f"{names[k]} {v:.2f}" for k, v in lat["ratios"].items() if v is not None]
        print("    largest metric / threshold: " + ", ".join(parts))
    for fl in lat["faults"]:
        print(f"    FAULT {fl['channel']}: {fl['fault']} at {f(fl['t_ms'])} ms (never fired on)")
