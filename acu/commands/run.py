"""``acu run PULSE``: the emulated module's decision on a library pulse or a crash-test file."""

from __future__ import annotations

import json

from firmware_model.runner import ENGINES, run_pulse, write_trace_csv
from sensing.analysis import get_pulse
from sensing.calibration import load_calibration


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
    p.add_argument("--engine", choices=ENGINES, default="fast")
    p.add_argument("--json", action="store_true")
    p.add_argument("--trace", metavar="FILE.csv", help="write every internal signal per sample")
    p.add_argument(
        "--edr-out",
        metavar="IMAGE",
        help="record the event into an EDR image (created or appended)",
    )
    p.add_argument(
        "--r160", action="store_true", help="EDR: also record UN R160 post-crash acceleration"
    )
    p.add_argument(
        "--precrash",
        choices=("part563", "2024"),
        default="part563",
        help="EDR pre-crash buffer: 5 s at 2 Hz, or 20 s at 10 Hz (2024 amendment)",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    cal = load_calibration(args.calibration)
    pulse = get_pulse(args.pulse)
    r = run_pulse(pulse, cal, belted=args.belted, engine=args.engine, trace=bool(args.trace))
    if args.trace:
        write_trace_csv(r, args.trace)
    if args.edr_out:
        from firmware_model.edr import EdrStore
        from firmware_model.runner import record_pulse

        record_pulse(
            pulse,
            cal,
            EdrStore(args.edr_out),
            belted=args.belted,
            r160=args.r160,
            precrash=args.precrash,
        )
    out = r.to_json(args.engine)
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    print(
        f"{out['pulse']}: {'DEPLOY' if out['deployed'] else 'no deploy'} ({out['belt']}, {args.engine} engine)"
    )
    print(
        f"  first stage {f(out['ttf_ms'])} ms from time zero, {f(out['ttf_wakeup_ms'])} ms from wake-up"
        f"; RTTF {f(out['rttf_ms'])} ms; margin {f(out['margin_ms'])} ms"
    )
    print("  stages: " + ", ".join(f"{k} {f(v)}" for k, v in out["stages"].items()))
    print("  paths:  " + ", ".join(f"{k} {f(v['t_ms'])}" for k, v in out["paths"].items()))
    print(f"  safing armed at {f(out['safing']['t_ms'])} ms; wake-up at {f(out['wakeup_ms'])} ms")
    for fl in out["faults"]:
        print(f"  FAULT {fl['channel']}: {fl['fault']} at {f(fl['t_ms'])} ms (never fired on)")
    if args.trace:
        print(f"  trace written to {args.trace}")
    if args.edr_out:
        print(f"  EDR image written to {args.edr_out} (acu edr show {args.edr_out})")
    return 0
