"""The coverage gate of ``make test``: line AND branch coverage of each gated file, from the
``.coverage`` data that ``pytest --cov --cov-branch`` wrote.

    python tools/coverage_gate.py [--data .coverage] [--min 95]

Gated: every module of ``firmware_model/paths``, ``firmware_model/engine.py``,
``firmware_model/frontend.py``, the lateral module's ``firmware_model/lateral/engine.py``,
``can_replay/node.py`` and its lateral receiver ``can_replay/lateral_rx.py``. Each file is judged on its own (a
well-covered file cannot hide a poorly covered one in a total); a gated file that was never
imported fails too. Exit status 0 when every file passes, 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GATED = (
    "firmware_model/paths/*.py",
    "firmware_model/engine.py",
    "firmware_model/frontend.py",
    "firmware_model/lateral/engine.py",
    "can_replay/node.py",
    "can_replay/lateral_rx.py",
)


def gated_files(root: Path = ROOT) -> list[Path]:
    out: list[Path] = []
    for pattern in GATED:
        out.extend(sorted(root.glob(pattern)))
    return out


def figures(data_file: str, files: list[Path]) -> dict[str, dict]:
    """Per measured file: coverage's own JSON summary (num_statements, covered_lines,
    num_branches, covered_branches), keyed by the path relative to the repository."""
    import json
    import tempfile

    from coverage import Coverage

    cov = Coverage(data_file=data_file)
    cov.load()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "coverage.json"
        try:
            cov.json_report(morfs=[str(f) for f in files], outfile=str(out))
        except Exception as e:  # coverage.exceptions.NoDataError and kin: nothing measured
            print(f"coverage gate: {e}", file=sys.stderr)
            return {}
        report = json.loads(out.read_text())
    result = {}
    for name, entry in report["files"].items():
        p = Path(name)
        p = p if p.is_absolute() else ROOT / p
        result[str(p.resolve().relative_to(ROOT))] = entry["summary"]
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=".coverage", help="coverage data file (default .coverage)")
    ap.add_argument("--min", type=float, default=95.0, help="percent, line and branch each")
    args = ap.parse_args(argv)
    files = gated_files()
    measured = figures(args.data, files)
    failed = []
    print(f"{'file':40s} {'lines':>12s} {'branches':>12s}")
    for path in files:
        rel = path.relative_to(ROOT)
        fig = measured.get(str(rel))
        if fig is None:
            print(f"{str(rel):40s} {'not measured':>12s}")
            failed.append(str(rel))
            continue
        stmts, run = fig["num_statements"], fig["covered_lines"]
        br, taken = fig.get("num_branches", 0), fig.get("covered_branches", 0)
        line_pct = 100.0 * run / stmts if stmts else 100.0
        br_pct = 100.0 * taken / br if br else 100.0
        ok = line_pct >= args.min and br_pct >= args.min
        mark = "" if ok else f"   < {args.min:g} %"
        print(
            f"{str(rel):40s} {line_pct:7.1f} % {run:>3d}/{stmts:<3d}"
            f"{br_pct:6.1f} % {taken:>3d}/{br:<3d}{mark}"
        )
        if not ok:
            failed.append(str(rel))
    if failed:
        print(
            f"coverage gate: {len(failed)} file(s) under {args.min:g} %: {', '.join(failed)}",
            file=sys.stderr,
        )
        return 1
    print(f"coverage gate: every gated file at or above {args.min:g} % (lines and branches)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
