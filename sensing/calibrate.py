"""The procedure that produced the default calibration: a reproducible coordinate search.

Cases: every library pulse with a must-fire or must-not-fire class (may-fire carries no
requirement), sampled through the module's sensor model, unbelted. Score of a calibration: the
smallest normalised margin over all cases,

* must-fire: ``(RTTF - TTF) / 10 ms`` (a miss counts as -10, i.e. -100 ms);
* must-not-fire: ``(1 - closeness) / 0.3``, where closeness is the largest ratio of a path's metric
  to its threshold at any sample where safing was armed and the guard open (a fire counts as -1);

and the search maximises it (ties broken by the mean margin): for each threshold in turn it
tries multiplicative steps and keeps any that improves the score, until a full round changes
nothing. Belted thresholds are the unbelted ones raised by ``BELTED_FACTOR`` (a belted occupant
is held back by the belt; the library has no separate belted ground truth).

Run ``python -m sensing.calibrate [OUT.toml] [--report MD]``; it prints the margins and writes
the file (and the margins as Markdown).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .analysis import summarise
from .calibration import Calibration, Thresholds, key_spec
from .discriminator import Decision, discriminate_sampled, module_model
from .library import LIBRARY
from .sensor import SampledPulse, sample

BELTED_FACTOR = 1.25
STEPS = (0.5, 0.8, 0.9, 0.97, 1.03, 1.1, 1.25, 2.0)
SEARCHED = (
    *(f"mwa_table_g[{i}]" for i in range(7)),
    "red_slope_g",
    "red_e0_j_per_kg",
    "few_prd_kw_per_kg_s",
    "few_min_dv_kmh",
    "bit_bias_g",
    "bit_dv_kmh",
    "sts_plateau_g",
    "sts_stiff_g",
    "sts_max_dv_kmh",
    "guard_base_g",
    "guard_slope_g_per_kmh",
)
# thresholds that make a fire easier when raised (the others make it harder)
_EASIER_WHEN_RAISED: set[str] = {"sts_max_dv_kmh"}


def get_param(th: Thresholds, name: str) -> float:
    if "[" in name:
        base, idx = name[:-1].split("[")
        return getattr(th, base)[int(idx)]
    return getattr(th, name)


def set_param(th: Thresholds, name: str, value: float) -> Thresholds:
    if "[" in name:
        base, idx = name[:-1].split("[")
        table = list(getattr(th, base))
        table[int(idx)] = value
        return replace(th, **{base: tuple(table)})
    return replace(th, **{name: value})


@dataclass
class Case:
    name: str
    expected: str
    sampled: SampledPulse
    rttf_ms: float | None


# Real crash tests added to the calibration set when the data folder is present: NHTSA 10146
# (NCAP 57 km/h rigid barrier, air bags deployed in the test) is a must-fire by any standard.
NHTSA_MUST_FIRE = ("v10146.093", "v10146.094")


def nhtsa_cases(cal: Calibration, folder: Path | None = None, corners: bool = True) -> list[Case]:
    from .io import load_pulse, nhtsa_dir

    folder = folder or nhtsa_dir()
    out = []
    for name in NHTSA_MUST_FIRE:
        path = folder / name
        if path.exists():
            p = load_pulse(path)
            rttf = summarise(p)["rttf_ms"]
            out.append(Case(p.meta.name, "must-fire", sample(p, module_model(cal)), rttf))
            if corners:  # a real test has one speed: the corner is the sensor's only
                out.append(_corner_case(cal, p.meta.name, "must-fire", lambda p=p, **_: p, False))
    return out


# graded speeds beyond the named library entries (the default matrix runs them too), so the
# calibration is not fitted to the named speeds alone
GRADED_SPEEDS_MPH = {"frontal": (18, 22, 28), "pole": (35,), "odb40": (30,), "angular30": (25,)}


# The corner each case is also scored at, so the calibration keeps its verdicts across the
# variation `acu sweep` draws (sensor gain +/-5 %, 0..0.3 g rms noise, speed +/-5 %, front
# stiffness +/-10 %): a must-fire case slower, softer and under-read; a must-not-fire case faster,
# stiffer and over-read. Both with 0.3 g rms of noise (seeded by the case name). The speed moves
# only where the case keeps its class (the requirement belongs to the speed: 8.4 mph is no longer
# must-not-fire, 19 mph into a pole no longer must-fire); the other variations always apply.
CORNER = {"gain": 0.05, "speed": 0.05, "stiffness": 0.10, "noise_g_rms": 0.3}


def _corner_case(
    cal: Calibration, name: str, expected: str, make, crash: bool, kind: str = "", kmh: float = 0.0
) -> Case:
    from .library import expected_class, hash_name

    sign = -1.0 if expected == "must-fire" else 1.0
    kw = {}
    if crash:
        speed = 1 + sign * CORNER["speed"]
        if expected_class(kind, kmh * speed) != expected:
            speed = 1.0
        kw = {"speed": speed, "stiffness": 1 + sign * CORNER["stiffness"]}
    p = make(**kw)
    model = module_model(cal, gain=1 + sign * CORNER["gain"], noise_g_rms=CORNER["noise_g_rms"])
    sp = sample(p, model, rng=np.random.default_rng(hash_name(name)))
    return Case(f"{name}@corner", expected, sp, summarise(p)["rttf_ms"])


def library_cases(cal: Calibration, with_nhtsa: bool = True, corners: bool = True) -> list[Case]:
    from .kinematics import MPH
    from .library import expected_class

    cases = []
    model = module_model(cal)
    makers = []
    for e in LIBRARY.values():
        if e.expected == "may-fire":
            continue
        crash = not e.kind.startswith("abuse")
        speed = e.speed_kmh

        def make(speed=1.0, stiffness=1.0, e=e, crash=crash, v=speed):
            return e.pulse(speed_kmh=v * speed, stiffness=stiffness) if crash else e.pulse()

        makers.append((e.name, e.expected, make, crash, e.kind, speed))
    for kind, speeds in GRADED_SPEEDS_MPH.items():
        base = next(e for e in LIBRARY.values() if e.kind == kind)
        for mph in speeds:
            kmh = round(mph * MPH * 3.6, 2)
            exp = expected_class(kind, kmh)
            if exp != "may-fire":

                def make(speed=1.0, stiffness=1.0, base=base, kmh=kmh):
                    return base.pulse(speed_kmh=kmh * speed, stiffness=stiffness)

                makers.append((f"{kind}-{mph}mph", exp, make, True, kind, kmh))
    for name, exp, make, crash, kind, kmh in makers:
        p = make()
        cases.append(Case(name, exp, sample(p, model), summarise(p)["rttf_ms"]))
        if corners:
            cases.append(_corner_case(cal, name, exp, make, crash, kind, kmh))
    return cases + (nhtsa_cases(cal, corners=corners) if with_nhtsa else [])


def closeness(d: Decision, th: Thresholds, cal: Calibration) -> float:
    """Largest metric/threshold ratio of any enabled path where it could have fired."""
    t = d.traces
    ok = (t["armed"] > 0) & (t["awake"] > 0)
    ok &= ~(t["guard_excess_g"] > t["guard_limit_g"]) if cal.guard.enabled else True
    if not ok.any():
        return 0.0
    dvk = t["dv_kmh"][ok]
    ratios = []
    if cal.mwa.enabled:
        ratios.append(np.max(t["mwa_g"][ok] / t["mwa_thr_g"][ok]))
    if cal.red.enabled:
        ratios.append(
            np.max(
                (0.5 * (dvk / 3.6) ** 2)
                / (th.red_e0_j_per_kg + th.red_slope_g * 9.80665 * t["d_mm"][ok] / 1000)
            )
        )
    if cal.bit.enabled:
        ratios.append(np.max(t["bit_kmh"][ok]) / th.bit_dv_kmh)
    if cal.few.enabled:
        gate = np.clip(dvk / max(th.few_min_dv_kmh, 1e-6), 0, 1)
        ratios.append(np.max(t["prd_kw_per_kg_s"][ok] * gate) / th.few_prd_kw_per_kg_s)
    if cal.sts.enabled:
        r_stiff = t["sts_short_g"][ok] / th.sts_stiff_g
        r_pl = t["sts_plateau_g"][ok] / th.sts_plateau_g if th.sts_plateau_g > 0 else np.inf
        gate = dvk < th.sts_max_dv_kmh
        ratios.append(np.max(np.minimum(r_stiff, r_pl)[gate], initial=0.0))
    return float(max(ratios)) if ratios else 0.0


def margins(
    cal: Calibration, cases: list[Case], belted: bool = False
) -> list[tuple[str, float, Decision]]:
    th = cal.thresholds(belted)
    out = []
    for c in cases:
        d = discriminate_sampled(c.sampled, cal, belted)
        if c.expected == "must-fire":
            if d.deployed:
                m = (c.rttf_ms - d.ttf_ms) / 10.0
            else:  # graded: how close the paths came (ratio 1 = at threshold)
                m = -10.0 + min(closeness(d, th, cal), 1.0)
        else:
            m = (1.0 - closeness(d, th, cal)) / 0.3
            if d.deployed:
                m = min(m, -1.0 / 0.3) - 1.0
        out.append((c.name, m, d))
    return out


def score(cal: Calibration, cases: list[Case]) -> tuple[int, int, float, float, float]:
    """(-failures, -corner failures, -total shortfall, smallest margin, mean margin): compared
    as a tuple, so no corner is ever bought with a nominal case."""
    res = margins(cal, cases)
    ms = np.array([m for _, m, _ in res])
    corner = np.array(["@corner" in name for name, _, _ in res])
    return (
        -int(np.sum((ms < 0) & ~corner)),
        -int(np.sum((ms < 0) & corner)),
        float(np.sum(np.minimum(ms, 0.0))),
        float(ms.min()),
        float(ms.mean()),
    )


def with_belted(cal: Calibration) -> Calibration:
    b = cal.unbelted
    for f in SEARCHED:
        v = get_param(b, f)
        lo, hi = key_spec(f).range
        raised = v / BELTED_FACTOR if f in _EASIER_WHEN_RAISED else v * BELTED_FACTOR
        b = set_param(b, f, round(min(max(raised, lo), hi), 4))
    return replace(cal, belted=b)


# shared (belt-independent) parameters the search also moves: (section, field)
SHARED = (
    ("safing", "bias_g"),
    ("safing", "dv_kmh"),
    ("wakeup", "threshold_g"),
    ("mwa", "window_ms"),
    ("few", "window_ms"),
    ("sts", "plateau_ms"),
    ("sts", "window_ms"),
)
# Where the search may move the shared parameters: narrower than what the loader accepts, to
# keep the result within engineering practice (an unconstrained search woke the algorithm at
# 8.6 g and averaged the MWA over 50 ms, which no module does: the EDR's time zero and the
# non-deployment records depend on an early wake-up, and safing must ignore a door slam).
SEARCH_BOUNDS = {
    "safing.bias_g": (1.0, 5.0),
    "safing.dv_kmh": (0.8, 5.0),
    "wakeup.threshold_g": (1.0, 3.0),
    "mwa.window_ms": (1.0, 20.0),
    "few.window_ms": (4.0, 32.0),
    "sts.plateau_ms": (4.0, 20.0),
    "sts.window_ms": (1.0, 10.0),
    # a plateau is crash loading, not braking (up to about 1 g, which the offset tracker only
    # absorbs over a few hundred ms)
    "sts_plateau_g": (1.5, 20.0),
    "sts_max_dv_kmh": (2.0, 40.0),
}
# The MWA threshold table is kept non-increasing in delta-V (the classic velocity-dependent
# threshold: high where only abuse lives, lower as the event proves itself); an unconstrained
# search cut single-breakpoint notches into it, which made the decision fragile in the sweep.
# windows move in whole module samples (0.5 ms at 2 kHz)
_SAMPLE_QUANTISED = {"mwa.window_ms", "few.window_ms", "sts.plateau_ms", "sts.window_ms"}


def _params(cal: Calibration) -> list[str]:
    return [*SEARCHED, *(f"{a}.{b}" for a, b in SHARED)]


def _get(cal: Calibration, name: str) -> float:
    if "." in name:
        sec, f = name.split(".")
        return getattr(getattr(cal, sec), f)
    return get_param(cal.unbelted, name)


def _set(cal: Calibration, name: str, value: float) -> Calibration:
    value = float(round(value, 4))
    if "." in name:
        sec, f = name.split(".")
        lo, hi = SEARCH_BOUNDS.get(name) or key_spec(name).range
        if name in _SAMPLE_QUANTISED:
            step_ms = 1000.0 / cal.module.fs_hz
            value = max(round(value / step_ms), 2) * step_ms
        return replace(cal, **{sec: replace(getattr(cal, sec), **{f: min(max(value, lo), hi)})})
    base = name.split("[")[0]
    lo, hi = SEARCH_BOUNDS.get(base) or key_spec(base).range
    if base == "mwa_table_g":
        i, table = int(name[:-1].split("[")[1]), cal.unbelted.mwa_table_g
        hi = min(hi, table[i - 1]) if i > 0 else hi
        lo = max(lo, table[i + 1]) if i + 1 < len(table) else lo
    return replace(cal, unbelted=set_param(cal.unbelted, name, min(max(value, lo), hi)))


def monotone_table(cal: Calibration) -> Calibration:
    """The start point with its MWA table made non-increasing (running minimum)."""
    table = tuple(float(v) for v in np.minimum.accumulate(cal.unbelted.mwa_table_g))
    return replace(cal, unbelted=replace(cal.unbelted, mwa_table_g=table))


def _descend(best: Calibration, best_score, cases, max_rounds: int):
    for _ in range(max_rounds):
        changed = False
        for name in _params(best):
            for step in STEPS:
                trial = _set(best, name, _get(best, name) * step)
                s = score(trial, cases)
                if s > best_score:
                    best, best_score, changed = trial, s, True
        if not changed:
            break
    return best, best_score


def search(
    start: Calibration,
    cases: list[Case],
    max_rounds: int = 6,
    restarts: int = 6,
    seed: int = 2026,
    log=print,
) -> Calibration:
    """Coordinate descent from ``start``, then ``restarts`` seeded random perturbations of the
    best point (each parameter scaled by a factor in [0.75, 1.33]) each followed by descent;
    the best result wins. Deterministic for a given seed."""
    rng = np.random.default_rng(seed)
    start = monotone_table(start)
    best, best_score = _descend(start, score(start, cases), cases, max_rounds)
    log(
        f"descent: failures {-best_score[0]} (corners {-best_score[1]}), "
        f"min margin {best_score[3]:.3f}, mean {best_score[4]:.3f}"
    )
    for r in range(restarts):
        trial = best
        for name in _params(best):
            trial = _set(trial, name, _get(trial, name) * float(np.exp(rng.uniform(-0.29, 0.29))))
        cand, cand_score = _descend(trial, score(trial, cases), cases, max_rounds)
        if cand_score > best_score:
            best, best_score = cand, cand_score
        log(
            f"restart {r + 1}: failures {-best_score[0]} (corners {-best_score[1]}), "
            f"min margin {best_score[3]:.3f}, mean {best_score[4]:.3f}"
        )
    return with_belted(best)


def margin_report(cal: Calibration, cases: list[Case]) -> str:
    """Markdown: every calibration case with its decision and margin (what the search reached)."""
    th = cal.thresholds(False)
    lines = [
        f"# Default calibration: margins on its cases (sha256 {cal.sha256()[:16]})",
        "",
        "Produced by `python -m sensing.calibrate --report docs/calibration.md` (unbelted).",
        "Must-fire margin: RTTF - TTF in ms. Must-not-fire margin: 1 - the largest ratio of",
        "a path's metric to its threshold where safing was armed and the guard open.",
        "",
        "| case | expected | TTF ms | RTTF ms | margin | paths crossed by the fire |",
        "|---|---|---|---|---|---|",
    ]
    for c in cases:
        d = discriminate_sampled(c.sampled, cal, False)
        first = [
            p for p, k in d.paths.items() if k is not None and d.deployed and k <= d.fire_index
        ]
        if c.expected == "must-fire":
            m = "missed" if not d.deployed else f"{c.rttf_ms - d.ttf_ms:+.1f} ms"
        else:
            m = f"{1.0 - closeness(d, th, cal):+.3f}" + (" FIRED" if d.deployed else "")
        ttf = "-" if d.ttf_ms is None else f"{d.ttf_ms:.1f}"
        rttf = "-" if c.rttf_ms is None else f"{c.rttf_ms:.1f}"
        lines.append(
            f"| {c.name} | {c.expected} | {ttf} | {rttf} | {m} | {', '.join(first) or '-'} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m sensing.calibrate", description=__doc__)
    ap.add_argument("out", nargs="?", default="default_calibration.toml")
    ap.add_argument("--report", help="also write the margins as Markdown to this file")
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    start = Calibration(name="default")
    cases = library_cases(start)
    cal = search(start, cases)
    cal = replace(cal, name="default")
    for name, m, d in margins(cal, cases):
        print(f"  {name:20s} margin {m:7.3f}  ttf {d.ttf_ms}")
    cal.save(args.out)
    print(f"written {args.out}")
    if args.report:
        Path(args.report).write_text(margin_report(cal, cases))
        print(f"written {args.report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
