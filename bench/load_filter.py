"""Benchmark: load a 350 ms, 10 kHz crash channel and CFC60-filter it.

Target (issue 2): under 20 ms. Baseline measured in the same run: ``numpy.loadtxt`` plus
``scipy.signal.filtfilt`` on the same file (no validation, no header). Uses NHTSA 10146 ch 093
when ../shared/data/nhtsa is present, else a synthetic EV5 file of the same size.
Last line: a JSON object.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy import signal

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sensing import cfc_filter, load_pulse  # noqa: E402
from sensing.filters import cfc_coefficients  # noqa: E402


def channel_file() -> Path:
    real = ROOT.parent / "shared" / "data" / "nhtsa" / "v10146.093"
    if real.exists():
        return real
    tmp = Path(tempfile.mkdtemp())
    (tmp / "v00001.EV5").write_text(
        "----- TEST -----\nV5|SYNTH|P|D|L|C|R|NCA|VTB|CON|DRY|22|OTH|OTH|56.0\n"
        "----- INSTRUMENTATION -----\n1|1|AC|NA|TUNL|XG|SEC|G'S|1|M|D|1|1|56|-500|2999|100|AM|P|X\n"
    )
    rng = np.random.default_rng(0)
    rows = "".join(f"{(k - 500) * 1e-4:.6f}\t{rng.normal():.6f}\n" for k in range(3500))
    (tmp / "v00001.001").write_text(rows)
    return tmp / "v00001.001"


def best_ms(fn, repeat: int = 30) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1000)
    return min(times), statistics.median(times)


def main() -> None:
    path = channel_file()

    def ours():
        p = load_pulse(path)
        cfc_filter(p.x_g, p.fs_hz, 60)

    b, a = None, None
    a0, a1, a2, b1, b2 = cfc_coefficients(10_000, 60)
    b, a = [a0, a1, a2], [1, -b1, -b2]

    def baseline():
        d = np.loadtxt(path)
        signal.filtfilt(b, a, d[:, 1])

    ours()
    o_min, o_med = best_ms(ours)
    b_min, b_med = best_ms(baseline)
    print(f"file: {path}")
    print(
        f"acu load_pulse + cfc_filter : best {o_min:.2f} ms, median {o_med:.2f} ms (target < 20 ms)"
    )
    print(f"numpy.loadtxt + filtfilt    : best {b_min:.2f} ms, median {b_med:.2f} ms (baseline)")
    print(
        json.dumps(
            {
                "load_filter_ms_median": round(o_med, 3),
                "load_filter_ms_best": round(o_min, 3),
                "baseline_loadtxt_filtfilt_ms_median": round(b_med, 3),
                "target_ms": 20,
            }
        )
    )


if __name__ == "__main__":
    main()
