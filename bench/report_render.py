"""Benchmark: the matrix page's case figures, drawn for the whole default matrix. Baseline in
the same run: the same figures each drawn on a new ``CaseFigure`` (a new matplotlib figure per
case, what the redraw-once design avoids). Median of 3 runs each. Last line: JSON."""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from acu import plots  # noqa: E402
from acu.matrix import report  # noqa: E402
from acu.matrix.run import resolve_calibration, run_matrix  # noqa: E402
from acu.matrix.spec import load_spec  # noqa: E402

RUNS = 3


def fresh_figure_each(results: list[dict], details: list[dict]) -> None:
    for r, d in zip(results, details, strict=True):
        drawer = plots.CaseFigure()
        try:
            drawer.render(
                r["name"],
                r["verdict"],
                d["kinematics"],
                d["wakeup_ms"],
                r["ttf_ms"],
                r["required_ms"],
                r["required_ms"] == r.get("rttf_ms"),
            )
        finally:
            drawer.close()


def median_s(fn) -> float:
    times = []
    for _ in range(RUNS):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    spec = load_spec()
    cal = resolve_calibration(spec, None)
    results = run_matrix(spec, cal)
    details = report.case_details(spec, cal, results)
    n = len(results)
    ours = median_s(lambda: report.matrix_figures(spec, cal, results, details))
    base = median_s(lambda: fresh_figure_each(results, details))
    print(
        f"{n} cases, matrix_figures (one figure redrawn): {ours:.2f} s, {ours / n * 1000:.0f} ms/case"
    )
    print(
        f"baseline, a new figure per case (case panels only): {base:.2f} s, {base / n * 1000:.0f} ms/case"
    )
    print(
        json.dumps(
            {"cases": n, "matrix_figures_s": round(ours, 3), "new_figure_each_s": round(base, 3)}
        )
    )


if __name__ == "__main__":
    main()
