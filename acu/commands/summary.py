"""``acu summary``: the pulse library summarised (JSON + Markdown) into ``--out``."""

from __future__ import annotations

import json
from pathlib import Path

from sensing.analysis import summarise
from sensing.library import LIBRARY


def register(sub) -> None:
    p = sub.add_parser("summary", help="summarise the whole pulse library into a report folder")
    p.add_argument("--out", default="out", help="report folder (default out/)")
    p.set_defaults(func=run)


def run(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = [summarise(e.pulse()) for e in LIBRARY.values()]
    (out / "library_summary.json").write_text(json.dumps(rows, indent=1))
    md = ["| pulse | expected | peak g | delta-V max km/h | RTTF ms |", "|---|---|---|---|---|"]
    for r in rows:
        rttf = "-" if r["rttf_ms"] is None else f"{r['rttf_ms']:.1f}"
        md.append(
            f"| {r['name']} | {r['expected']} | {r['peak_g']:.1f} | {r['delta_v_max_kmh']:.1f} | {rttf} |"
        )
    (out / "library_summary.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    print(f"\nreport written to {out / 'library_summary.md'} and {out / 'library_summary.json'}")
    return 0
