"""Benchmark: the default matrix through the fast engine with 1 and 2 worker processes, a
10,000-sample robustness sweep, and the matrix over the virtual CAN bus. Baseline in the same
run: the 1-worker figure against which the 2-worker scaling is read. Last line: JSON."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from acu.matrix.run import resolve_calibration, run_matrix  # noqa: E402
from acu.matrix.spec import load_spec, spec_from_dict  # noqa: E402
from acu.matrix.sweep import run_sweep  # noqa: E402


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def main() -> None:
    spec = load_spec()
    cal = resolve_calibration(spec, None)
    run_matrix(spec, cal)  # warm: numba cache, imports
    n = len(spec.cases)
    t1, r1 = timed(lambda: run_matrix(spec, cal, workers=1))
    t2, r2 = timed(lambda: run_matrix(spec, cal, workers=2))
    assert r1 == r2
    # the first 40 generated cases, with the keys a library case takes (a file's polarity and
    # optional flag are refused on them)
    keys = ("name", "pulse", "expected", "belt", "params")
    lib = spec_from_dict(
        {
            "case": [
                {k: v for k, v in c.to_dict().items() if k in keys and v not in (None, {})}
                for c in spec.cases
                if c.pulse
            ][:40]
        }
    )
    per_case = 10_000 // len(lib.cases)
    ts, rows = timed(lambda: run_sweep(lib, cal, per_case, workers=2))
    tc, rc = timed(
        lambda: run_matrix(
            spec, cal, over_can=True, bus={"interface": "virtual", "channel": "bench"}
        )
    )
    out = {
        "cases": n,
        "cases_per_s_1_worker": round(n / t1, 1),
        "cases_per_s_2_workers": round(n / t2, 1),
        "sweep_samples": len(rows),
        "sweep_10000_s": round(ts * 10_000 / len(rows), 2),
        "sweep_workers": 2,
        "over_can_cases_per_s": round(n / tc, 2),
        "over_can_same_verdicts": [a["verdict"] for a in r1] == [b["verdict"] for b in rc],
    }
    print(
        f"matrix: {n} cases, {out['cases_per_s_1_worker']} cases/s on 1 worker, {out['cases_per_s_2_workers']} on 2"
    )
    print(
        f"sweep: {len(rows)} samples in {ts:.1f} s on 2 workers ({out['sweep_10000_s']} s per 10,000)"
    )
    print(
        f"over CAN (virtual): {out['over_can_cases_per_s']} cases/s, same verdicts: {out['over_can_same_verdicts']}"
    )
    print(json.dumps(out))


if __name__ == "__main__":
    main()
