"""``acu sweep SPEC --samples N``: Monte Carlo robustness of a calibration around each case."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from acu.matrix import options
from acu.matrix.mdtext import md_row
from acu.matrix.report import report_meta
from acu.matrix.run import resolve_calibration
from acu.matrix.spec import load_spec
from acu.matrix.sweep import (
    run_sweep,
    sweep_failures,
    sweep_html,
    sweep_summary,
    threshold_scale_limits,
)


def register(sub) -> None:
    p = sub.add_parser(
        "sweep", help="robustness sweep: sensor, mounting and crash variations per case"
    )
    p.add_argument("spec", nargs="?", help="matrix TOML (default: the shipped default matrix)")
    p.add_argument(
        "--samples",
        type=options.samples,
        default=20,
        help=f"samples per case and scale, 1 .. {options.MAX_SAMPLES} (default: %(default)s)",
    )
    p.add_argument(
        "--threshold-grid",
        metavar="F,F,...",
        type=options.scale_grid,
        help="also scale every frontal fire threshold (levels and delta-V gates times F, delta-V ceilings divided; each held within its calibration range, said when it is) and the lateral ones, e.g. 0.9,1,1.1 (each factor 0.1 .. 10; "
        "default: 1, the calibration as it is)",
    )
    p.add_argument(
        "--calibration",
        metavar="FILE.toml",
        help="overrides the spec's calibration (default: the spec's, else the shipped one)",
    )
    p.add_argument(
        "--workers",
        type=options.workers,
        default=1,
        help=f"local worker processes, 1 .. {options.MAX_WORKERS} (default: %(default)s)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler, e.g. tcp://host:8786 (needs pip install acu-emulator[dask]; "
        "default: none, local processes)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help="write sweep.json, sweep.md and sweep.html here (default: no files)",
    )
    p.add_argument(
        "--json", action="store_true", help="print the summary as JSON (default: a table)"
    )
    p.set_defaults(func=run)


def run(args) -> int:
    spec = load_spec(args.spec)
    cal = resolve_calibration(spec, args.calibration)
    for s in spec.skipped:  # as acu matrix says them: an optional case absent is not silent
        print(f"skipped: {s}", file=sys.stderr)
    grid = args.threshold_grid or (1.0,)
    rows = run_sweep(
        spec,
        cal,
        args.samples,
        workers=args.workers,
        scheduler=args.scheduler,
        threshold_scale=grid,
        progress=not args.json and sys.stderr.isatty(),
    )
    summ = sweep_summary(spec, rows)
    held = {f: threshold_scale_limits(cal, f) for f in grid if f != 1.0}
    held = {f: h for f, h in held.items() if h}
    fragile = [s for s in summ if s["fragile"]]
    failures = sweep_failures(summ)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        mode = "dask" if args.scheduler else "local"
        meta = report_meta(spec, cal, mode)
        (out / "sweep.json").write_text(
            json.dumps(
                {
                    "calibration_sha256": cal.sha256(),
                    "meta": meta,
                    "summary": summ,
                    "thresholds_held": {f"{f:g}": h for f, h in held.items()},
                    "failed": failures,
                    "samples": rows,
                },
                default=float,
            ),
            encoding="utf-8",
        )
        md = [
            "| case | expected | scale | P(fire) | failures | margin p5 / p50 / p95 ms | fragile |",
            "|---|---|---|---|---|---|---|",
        ]
        for s in summ:
            m = "/".join(
                "-" if s[k] is None else f"{s[k]:.1f}"
                for k in ("margin_ms_p5", "margin_ms_p50", "margin_ms_p95")
            )
            md.append(
                md_row(
                    s["case"],
                    s["expected"],
                    s["threshold_scale"],
                    f"{s['fire_probability']:.2f}",
                    s["failures"],
                    m,
                    "FRAGILE" if s["fragile"] else "",
                )
            )
        (out / "sweep.md").write_text("\n".join(md) + "\n", encoding="utf-8")
        (out / "sweep.html").write_text(
            sweep_html(spec, summ, rows, meta, args.samples), encoding="utf-8"
        )
    if args.json:
        out_json = {
            "summary": summ,
            "thresholds_held": {f"{f:g}": h for f, h in held.items()},
            "failed": failures,
        }
        print(json.dumps(out_json, indent=1, default=float))
    else:
        for s in summ:
            print(
                f"{s['case']:22s} {s['expected']:14s} x{s['threshold_scale']:<4} P(fire) {s['fire_probability']:.2f}"
                f"  failures {s['failures']:3d}{'  FRAGILE' if s['fragile'] else ''}"
            )
        print(
            f"\n{len(rows)} samples; fragile: {', '.join(dict.fromkeys(s['case'] for s in fragile)) or 'none'}"
        )
        for f, h in held.items():
            print(
                f"x{f:g}: {len(h)} threshold(s) held at their calibration range, scaled less "
                f"than x{f:g}: " + "; ".join(h)
            )
        print("FAILED: " + "; ".join(failures) if failures else "no case failed the sweep's rule")
    return 1 if failures else 0
