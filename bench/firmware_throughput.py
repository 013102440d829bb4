"""Benchmark: firmware engines on the pulse library, one core.

* ``reference_us_per_sample``: the integer reference engine (pure Python), all paths on and
  the upfront satellite fitted, over every library pulse (target <= 10 us, i.e. >= 50x real
  time at 2 kHz);
* ``fast_samples_per_s``: the numba engine on one long stream with the satellite (target >=
  5,000,000); ``fast_central_only_samples_per_s``: the same stream without it;
* ``batch_1000_s``: 1,000 library pulses of 300 ms through the fast engine (target < 1 s);
* ``all_paths_*``: every path on, the frontal engine and the lateral module (side and
  rollover, all seven lateral channels fitted) on the side and rollover libraries: the reference
  (target <= 10 us per sample) and the fast engines (target >= 2,000,000 samples/s). The
  reference figure twice: ``all_paths_reference_us_per_sample``, a bound no single input reaches
  (the frontal engine's cost on frontal crashes plus the lateral module's on side impacts and
  rollovers), and ``all_paths_reference_whole_library_us_per_sample``, both engines on every
  pulse of the three libraries: an average over every crash mode (83 % of its samples side and
  rollover, where the frontal engine mostly sleeps), not the real-time figure; and per crash
  mode, ``all_paths_reference_frontal_library_us_per_sample`` and ``..._lateral_library_...``:
  both engines on the frontal library, then on the side and rollover libraries (the frontal
  one is the costlier: there the frontal engine is awake and the lateral module runs beside it);
* baseline in the same run: ``float_reference_us_per_sample``, the numpy floating-point
  reference decision (``sensing.discriminator``) on the same pulses.

Every reference figure is the median of ``PASSES`` passes over its pulses (the first pass, which
warms the interpreter's caches, is printed beside the frontal one).
Last line: a JSON object.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from firmware_model.engine import ReferenceEngine  # noqa: E402
from firmware_model.fast import FastEngine  # noqa: E402
from firmware_model.intcal import to_int_calibration  # noqa: E402
from firmware_model.lateral import (  # noqa: E402
    FastLateralEngine,
    LateralEngine,
    to_lateral_int_calibration,
)
from firmware_model.lateral.engine import CHANNELS  # noqa: E402
from firmware_model.runner import (  # noqa: E402
    lateral_streams,
    sample_for_module,
    stream_of,
    upfront_of,
)
from sensing.analysis import get_pulse, lateral_library_names  # noqa: E402
from sensing.calibration import load_calibration  # noqa: E402
from sensing.discriminator import discriminate_sampled  # noqa: E402
from sensing.library import LIBRARY  # noqa: E402

FS = 2000.0
PASSES = 5  # the reference figures are each the median of this many passes


def main() -> None:
    cal = load_calibration()
    ic = to_int_calibration(cal)
    sampled = [sample_for_module(e.pulse(), cal) for e in LIBRARY.values()]
    n_total = sum(sp.n_samples for sp in sampled)

    def reference_pass() -> None:
        for sp in sampled:
            ReferenceEngine(ic).run(*stream_of(sp), counts_u=upfront_of(sp))

    ref_s, ref_first_s = _median_pass_s(reference_pass)
    ref_us, ref_first_us = ref_s / n_total * 1e6, ref_first_s / n_total * 1e6

    def float_pass() -> None:
        for sp in sampled:
            discriminate_sampled(sp, cal)

    float_us = _median_pass_s(float_pass)[0] / n_total * 1e6

    fast = FastEngine(ic)
    fast.run(sampled[0].counts[0][:10])  # compile / load the cache
    long_x = np.concatenate([sp.counts[0] for sp in sampled] * 20)
    long_u = np.concatenate([upfront_of(sp) for sp in sampled] * 20)
    best = min(_time(lambda: fast.run(long_x, counts_u=long_u)) for _ in range(5))
    fast_sps = long_x.size / best
    best_c = min(_time(lambda: fast.run(long_x)) for _ in range(5))
    fast_central_sps = long_x.size / best_c

    n300 = int(0.3 * FS)
    pool = [stream_of(sp) for sp in sampled]
    ups = [upfront_of(sp) for sp in sampled]
    streams = [
        (pool[i % len(pool)][0][:n300], None, ups[i % len(pool)][:n300]) for i in range(1000)
    ]
    fast.run_many(streams[:2])
    batch_s = min(_time(lambda: fast.run_many(streams)) for _ in range(3))

    lateral_sampled = [sample_for_module(get_pulse(n), cal) for n in lateral_library_names()]
    lat = _lateral(cal, ic, ref_us, fast_sps, lateral_sampled)
    lat.update(_whole_library(cal, ic, sampled + lateral_sampled))
    # per crash mode: the same module on one library at a time (the worst one is what a module
    # with every path on costs in the crash mode that costs most)
    for mode, sps in (("frontal", sampled), ("lateral", lateral_sampled)):
        part = _whole_library(cal, ic, sps)
        lat[f"all_paths_reference_{mode}_library_us_per_sample"] = part[
            "all_paths_reference_whole_library_us_per_sample"
        ]
    out = {
        **lat,
        "reference_us_per_sample": round(ref_us, 3),
        "reference_first_pass_us_per_sample": round(ref_first_us, 3),
        "passes": PASSES,
        "reference_realtime_factor_2khz": round(1e6 / FS / ref_us, 1),
        "fast_samples_per_s": round(fast_sps),
        "fast_realtime_factor_2khz": round(fast_sps / FS),
        "fast_central_only_samples_per_s": round(fast_central_sps),
        "batch_1000_s": round(batch_s, 4),
        "batch_1000_realtime_factor_2khz": round(1000 * 0.3 / batch_s),
        "float_reference_us_per_sample": round(float_us, 3),
        "samples_in_library": n_total,
    }
    print(
        f"reference engine : {ref_us:.2f} us/sample ({out['reference_realtime_factor_2khz']}x real time; target <= 10 us; "
        f"median of {PASSES} passes, the first {ref_first_us:.2f})"
    )
    print(f"float reference  : {float_us:.2f} us/sample (numpy baseline)")
    print(
        f"fast engine      : {fast_sps / 1e6:.2f} M samples/s ({out['fast_realtime_factor_2khz']}x real time; target >= 5 M)"
    )
    print(f"  central-only   : {fast_central_sps / 1e6:.2f} M samples/s")
    print(f"1000 x 300 ms    : {batch_s:.3f} s (target < 1 s)")
    print(
        f"all paths (frontal + side + rollover, every lateral channel fitted), "
        f"{lat['lateral_samples']} samples of the side and rollover libraries:"
    )
    print(
        f"  reference      : {lat['all_paths_reference_us_per_sample']:.2f} us/sample "
        f"(frontal, awake, {ref_us:.2f} + lateral {lat['all_paths_lateral_us']:.2f}; "
        "target <= 10 us)"
    )
    print(
        f"  reference, average over every library pulse through both engines "
        f"({lat['whole_library_samples']} samples): "
        f"{lat['all_paths_reference_whole_library_us_per_sample']:.2f} us/sample "
        f"(frontal {lat['whole_library_frontal_us']:.2f} + lateral "
        f"{lat['whole_library_lateral_us']:.2f}; an average: the real-time figure is the "
        "bound above)"
    )
    print(
        "  reference, per crash mode (both engines, every path on): frontal library "
        f"{lat['all_paths_reference_frontal_library_us_per_sample']:.2f} us/sample, side and "
        f"rollover libraries {lat['all_paths_reference_lateral_library_us_per_sample']:.2f} "
        "(target <= 10 us)"
    )
    print(
        f"  fast           : {lat['all_paths_fast_samples_per_s'] / 1e6:.2f} M samples/s "
        f"(frontal {fast_sps / 1e6:.2f} M then lateral {lat['lateral_fast_samples_per_s'] / 1e6:.2f} M; "
        "target >= 2 M)"
    )
    print(json.dumps(out))


def _lateral(cal, ic, frontal_ref_us: float, frontal_fast_sps: float, sampled: list) -> dict:
    """Every path on. The reference figure is the worst case of a module running both: the
    frontal engine's cost per sample on the frontal library (awake, satellite fitted:
    ``frontal_ref_us``) plus the lateral module's with all seven lateral channels fitted on the
    side and rollover libraries (``sampled``; a channel a pulse lacks is fed as zeros, still
    computed). The fast figure likewise: the frontal kernel on the frontal library
    (``frontal_fast_sps``) and the lateral kernel on a long stream of the lateral libraries,
    one after the other."""
    lic = to_lateral_int_calibration(cal)
    fitted = {c: True for c in CHANNELS}
    runs = [(stream_of(sp), _lateral_inputs(sp), sp.n_samples) for sp in sampled]
    n_total = sum(r[2] for r in runs)

    def frontal_pass() -> None:
        for (cx, cy), _, _ in runs:
            ReferenceEngine(ic).run(cx, cy)

    def lateral_pass() -> None:
        for _, full, _ in runs:
            LateralEngine(lic, fitted).run(full)

    frontal_us = _median_pass_s(frontal_pass)[0] / n_total * 1e6
    lateral_us = _median_pass_s(lateral_pass)[0] / n_total * 1e6
    long = {c: np.concatenate([r[1][c] for r in runs] * 10) for c in CHANNELS}
    long_x = np.concatenate([r[0][0] for r in runs] * 10)
    long_y = long["y"]
    fast_lat = FastLateralEngine(lic, fitted)
    fast_lat.run({c: v[:10] for c, v in long.items()})  # compile / load the cache
    fast = FastEngine(ic)
    fast.run(long_x[:10], long_y[:10])
    lat_s = min(_time(lambda: fast_lat.run(long)) for _ in range(5))
    front_s = min(_time(lambda: fast.run(long_x, long_y)) for _ in range(5))
    m = long_x.size
    return {
        "all_paths_reference_us_per_sample": round(frontal_ref_us + lateral_us, 3),
        "frontal_on_lateral_pulses_us": round(frontal_us, 3),
        "all_paths_lateral_us": round(lateral_us, 3),
        "all_paths_fast_samples_per_s": round(1.0 / (1.0 / frontal_fast_sps + lat_s / m)),
        "fast_on_lateral_pulses_samples_per_s": round(m / (lat_s + front_s)),
        "lateral_fast_samples_per_s": round(m / lat_s),
        "lateral_samples": n_total,
    }


def _whole_library(cal, ic, sampled: list) -> dict:
    """Every pulse of the frontal, side and rollover libraries (``sampled``) through both
    reference engines, as one module with every path on: the upfront satellite and all seven
    lateral channels fitted, a channel a pulse lacks fed as the zero-g code (computed all the
    same). Per sample: the two engines' time over the libraries' samples."""
    lic = to_lateral_int_calibration(cal)
    fitted = {c: True for c in CHANNELS}
    runs = []
    for sp in sampled:
        n = sp.n_samples
        u = upfront_of(sp)
        runs.append(
            (stream_of(sp), np.zeros(n, np.int64) if u is None else u, _lateral_inputs(sp), n)
        )
    n_total = sum(r[3] for r in runs)

    def frontal_pass() -> None:
        for (cx, cy), u, _, _ in runs:
            ReferenceEngine(ic).run(cx, cy, counts_u=u)

    def lateral_pass() -> None:
        for _, _, full, _ in runs:
            LateralEngine(lic, fitted).run(full)

    frontal_s = _median_pass_s(frontal_pass)[0]
    lateral_s = _median_pass_s(lateral_pass)[0]
    return {
        "all_paths_reference_whole_library_us_per_sample": round(
            (frontal_s + lateral_s) / n_total * 1e6, 3
        ),
        "whole_library_frontal_us": round(frontal_s / n_total * 1e6, 3),
        "whole_library_lateral_us": round(lateral_s / n_total * 1e6, 3),
        "whole_library_samples": n_total,
    }


def _lateral_inputs(sp) -> dict:
    """The seven lateral channels' codes of a sampled pulse; a channel it lacks (every one but
    Y for a frontal pulse) as the zero-g code."""
    lat = lateral_streams(sp)
    streams = lat[0] if lat is not None else {"y": stream_of(sp)[1]}
    n = sp.n_samples
    return {
        c: np.zeros(n, np.int64) if streams.get(c) is None else np.asarray(streams[c], np.int64)
        for c in CHANNELS
    }


def _median_pass_s(fn, passes: int | None = None) -> tuple[float, float]:
    """(median, first) wall time of ``passes`` calls of ``fn``: the host is shared and stalls
    for tens of ms, and the first pass pays for warming caches a module running all day has
    warm; both are printed."""
    times = [_time(fn) for _ in range(passes or PASSES)]
    return statistics.median(times), times[0]


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


if __name__ == "__main__":
    main()
