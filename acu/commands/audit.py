"""``acu audit [SPEC] --out DIR``: timing audit of every deployment of a matrix."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from acu.matrix.audit import audit, audit_html, audit_markdown
from acu.matrix.report import report_meta
from acu.matrix.run import resolve_calibration, run_matrix
from acu.matrix.spec import load_spec
from can_replay.bus import add_bus_arguments, bus_config, bus_options_given
from can_replay.errors import ReplayOptionError


# python-can's bus options say what they do, not their default: ours come from python-can's
# configuration (file or CAN_* environment), else the virtual bus with the interface's own rates
def register(sub) -> None:
    p = sub.add_parser(
        "audit", help="timing audit: TTF against required time, first path, latency budget"
    )
    p.add_argument("spec", nargs="?", help="matrix TOML (default: the shipped default matrix)")
    p.add_argument(
        "--calibration",
        metavar="FILE.toml",
        help="overrides the spec's calibration (default: the spec's, else the shipped one)",
    )
    p.add_argument(
        "--over-can",
        action="store_true",
        help="through the replayer and node on a CAN bus, adding the latency budget, each case "
        "paced at the module rate (default: the fast engine, no bus)",
    )
    p.add_argument(
        "--fast-replay",
        action="store_true",
        help="with --over-can: replay as fast as the node takes frames (quicker; the latencies "
        "then include frames queued ahead of the node, not the module's own; default: paced)",
    )
    add_bus_arguments(p)
    p.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="write audit.json, audit.md and audit.html here (required, no default)",
    )
    p.add_argument(
        "--no-figures",
        action="store_true",
        help="audit.html without its figure (default: with it)",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    given = bus_options_given(args) + (["--fast-replay"] if args.fast_replay else [])
    if given and not args.over_can:
        # without --over-can the audit runs the engine in process (helper 36: ignored)
        raise ReplayOptionError(
            f"{', '.join(given)}: for --over-can; without it the audit runs the firmware in "
            "process, on no bus"
        )
    spec = load_spec(args.spec)
    cal = resolve_calibration(spec, args.calibration)
    for s in spec.skipped:  # as acu matrix says them: an optional case absent is not silent
        print(f"skipped: {s}", file=sys.stderr)
    results = run_matrix(
        spec,
        cal,
        over_can=args.over_can,
        bus=bus_config(args) if args.over_can else None,
        paced=not args.fast_replay,
        progress=sys.stderr.isatty(),
    )
    a = audit(results)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mode = "fast-engine"
    if args.over_can:
        mode = (
            "over-can (fast replay: latencies include queueing)"
            if args.fast_replay
            else ("over-can (paced at the module rate)")
        )
    meta = report_meta(spec, cal, mode)
    (out / "audit.json").write_text(
        json.dumps({"meta": meta, **a}, indent=1, default=float), encoding="utf-8"
    )
    (out / "audit.md").write_text(audit_markdown(a), encoding="utf-8")
    (out / "audit.html").write_text(
        audit_html(a, meta, figures=not args.no_figures), encoding="utf-8"
    )
    print(audit_markdown(a))
    print(f"audit written to {out / 'audit.md'}, {out / 'audit.json'} and {out / 'audit.html'}")
    return 1 if a["failed"] else 0
