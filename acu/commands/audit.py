"""``acu audit [SPEC] --out DIR``: timing audit of every deployment of a matrix."""

from __future__ import annotations

import json
from pathlib import Path

from acu.matrix.audit import audit, audit_markdown
from acu.matrix.run import resolve_calibration, run_matrix
from acu.matrix.spec import load_spec
from can_replay.bus import add_bus_arguments, bus_config


def register(sub) -> None:
    p = sub.add_parser(
        "audit", help="timing audit: TTF against required time, first path, latency budget"
    )
    p.add_argument("spec", nargs="?")
    p.add_argument("--calibration", metavar="FILE.toml")
    p.add_argument("--over-can", action="store_true", help="adds the latency budget on the bus")
    add_bus_arguments(p)
    p.add_argument("--out", metavar="DIR", required=True)
    p.set_defaults(func=run)


def run(args) -> int:
    spec = load_spec(args.spec)
    cal = resolve_calibration(spec, args.calibration)
    results = run_matrix(
        spec, cal, over_can=args.over_can, bus=bus_config(args) if args.over_can else None
    )
    a = audit(results)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "audit.json").write_text(json.dumps(a, indent=1, default=float))
    (out / "audit.md").write_text(audit_markdown(a))
    print(audit_markdown(a))
    print(f"audit written to {out / 'audit.md'} and {out / 'audit.json'}")
    return 0
