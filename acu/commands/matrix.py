"""``acu matrix [SPEC]``: a must-fire / must-not-fire matrix with a verdict per case.

Exit status: 0 nothing failed; 1 a verdict failed (late, thin: fired by the required time with less than the matrix's
margin, missed, inadvertent); 2 bad input or
environment (a spec or calibration error naming the key, a bad option, Dask missing or the
scheduler unreachable, an ``--out`` folder that cannot be written)."""

from __future__ import annotations

import json
import sys

from acu.matrix import options
from acu.matrix.report import FALLBACK_NOTE, write_reports
from acu.matrix.run import resolve_calibration, run_matrix, summary
from acu.matrix.spec import load_spec
from acu.outputs import sample_time
from can_replay.bus import add_bus_arguments, bus_config, bus_options_given
from can_replay.errors import ReplayOptionError


def register(sub) -> None:
    p = sub.add_parser(
        "matrix", help="run a must-fire / must-not-fire matrix (default: the shipped one)"
    )
    p.add_argument("spec", nargs="?", help="matrix TOML (default: the shipped default matrix)")
    p.add_argument(
        "--calibration",
        metavar="FILE.toml",
        help="overrides the spec's calibration (default: the spec's, else the shipped one)",
    )
    p.add_argument(
        "--over-can", action="store_true", help="through the replayer and node on a CAN bus"
    )
    add_bus_arguments(p)
    p.add_argument(
        "--workers",
        type=options.workers,
        default=1,
        help=f"local worker processes, 1 .. {options.MAX_WORKERS}",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler, e.g. tcp://host:8786 (needs pip install acu-emulator[dask]; "
        "default: none, run locally)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help="write JSON, Markdown, HTML and JUnit reports here (default: none)",
    )
    p.add_argument("--no-figures", action="store_true", help="HTML without figures (faster)")
    p.add_argument("--json", action="store_true", help="the result as JSON on stdout")
    p.set_defaults(func=run)


def run(args) -> int:
    given = bus_options_given(args)
    if given and not args.over_can:
        # the matrix runs the engine in process unless --over-can: a bus named for nothing
        # read as a matrix run over CAN (helper 36)
        raise ReplayOptionError(
            f"{', '.join(given)}: bus options are for --over-can; without it the matrix runs "
            "the firmware in process, on no bus"
        )
    spec = load_spec(args.spec)
    cal = resolve_calibration(spec, args.calibration)
    for s in spec.skipped:
        print(f"skipped: {s}", file=sys.stderr)
    bus = bus_config(args) if args.over_can else None
    results = run_matrix(
        spec,
        cal,
        workers=args.workers,
        scheduler=args.scheduler,
        over_can=args.over_can,
        bus=bus,
        progress=not args.json and sys.stderr.isatty(),
    )
    summ = summary(results)
    mode = "over-can" if args.over_can else ("dask" if args.scheduler else "fast-engine")
    if args.out:
        paths = write_reports(args.out, spec, cal, results, summ, mode, figures=not args.no_figures)
    if args.json:
        keys = ("name", "expected", "deployed", "fallback_decided", "ttf_ms", "rttf_ms")
        keys += ("margin_ms", "verdict")
        print(
            json.dumps(
                {
                    "cases": [
                        {k: r[k] for k in keys}
                        | {"required_ms": r["required_ms"], "kind": r["kind"]}
                        for r in results
                    ],
                    "summary": summ,
                },
                indent=1,
                default=float,
            )
        )
    else:
        f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
        # margins to 0.01 ms: a thin case's margin and its need (2.153 and 2.215) both read
        # "2.2" at 0.1 (helper 30)
        f2 = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
        print(
            f"{'case':22s} {'expected':14s} {'TTF':>6s} {'req.':>6s} {'margin':>7s} "
            f"{'needed':>6s}  verdict"
        )
        for r in results:
            print(
                f"{r['name']:22s} {r['expected']:14s} {sample_time(r['ttf_ms']):>6s} "
                f"{f(r['required_ms']):>6s} "
                f"{f2(r['margin_ms']):>7s} {f2(r.get('required_margin_ms')):>6s}  {r['verdict']}"
                + (" (fired by the central-only fallback)" if r.get("fallback_decided") else "")
            )
        v = summ["verdicts"]
        print(
            f"\n{summ['cases']} cases ({mode}): "
            + ", ".join(f"{k} {n}" for k, n in sorted(v.items()))
            + ("" if summ["passed"] else f"; FAILED: {', '.join(summ['failed'])}")
        )
        for r in results:
            if r.get("unjudged_note"):
                fix = (
                    "check the record's time zero"
                    if r["ttf_ms"] is not None and r["ttf_ms"] < 0
                    else "give the case required_ms, or a record that runs on"
                )
                print(
                    f"unjudged {r['name']}: {r['unjudged_note']}: its timing cannot be judged "
                    f"({fix})"
                )
        if any(r.get("fallback_decided") for r in results):
            print(f"note: fired by the central-only fallback: {FALLBACK_NOTE}")
        if args.out:
            print(
                f"report written to {paths['html']} (also {paths['markdown'].name}, {paths['json'].name}, {paths['junit'].name})"
            )
    return 0 if summ["passed"] else 1
