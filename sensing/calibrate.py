"""The procedure that produced the default calibration: a reproducible coordinate search, scored
against the margin requirement, with a leave-one-family-out check of how far it generalises.

Cases (``calibration_cases``): every library pulse with a must-fire or must-not-fire class, the
graded speeds, the multi-mass families (``sensing.multimass_library``) and the NHTSA 10146
channels (when ``../shared/data/nhtsa`` is there); may-fire carries no requirement. Each case is
also scored at a robustness corner and carries a **family** (the single-mass kind, the multi-mass
vehicle family, ``nhtsa``). Score of a case, against the requirement (0 = exactly met):

* must-fire: ``(RTTF - TTF - required) / 10 ms`` with ``required = max(2 ms, 10 % of RTTF)``
  (a miss counts as -10 plus how close the paths came);
* must-not-fire: ``(0.8 - closeness) / 0.3``, where closeness is the largest ratio of a path's
  metric to its threshold at any sample where safing was armed and the guard open: every path
  must stay below 80 % of its threshold (a fire counts as below -4.3).

The search maximises (-nominal shortfalls, -corner shortfalls, total shortfall, smallest, mean):
for each parameter in turn it tries multiplicative steps and keeps any that improves the score,
until a full round changes nothing, then from seeded perturbations. The belted thresholds start
at the unbelted ones raised by ``BELTED_FACTOR`` and are then searched on the belted classes
(``sensing.library.expected_class_belted``) with the shared parameters frozen.

``leave_one_family_out`` repeats the unbelted search without one family and scores that family
with what it found: a family the calibration only passes because it was fitted to it shows here.

Run ``python -m sensing.calibrate OUT.toml [--report MD] [--lofo]``: it prints the margins and
writes the calibration (and the report as Markdown, ``docs/calibration.md``).
"""

from __future__ import annotations

import sys
import time
import typing
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from .analysis import summarise
from .calibration import Calibration, Thresholds, crash_paths, key_spec
from .discriminator import Decision, discriminate_sampled, module_model
from .kinematics import MPH
from .library import BEV_FACTOR, LIBRARY, expected_class, expected_class_belted, hash_name
from .pulse import Pulse
from .sensor import SampledPulse, sample

BELTED_FACTOR = 1.25
STEPS = (0.5, 0.8, 0.9, 0.97, 1.03, 1.1, 1.25, 2.0)

# ---- the requirement --------------------------------------------------------------------------
# A must-fire case must fire this much before its RTTF: 10 % of RTTF covers the spread of real
# vehicles around the pulse the case stands for, 2 ms the module's own latency (one MWA update,
# the firing loop) on the severest pulses, whose RTTF is short.
REQUIRED_MIN_MS = 2.0
REQUIRED_RTTF_SHARE = 0.10
# A must-not-fire case must keep every path below this share of its threshold.
NOT_FIRE_RATIO = 0.8
# Belted: only must-fire cases of at least this barrier-equivalent speed are held to the margin
# (US NCAP is a belted 35 mph test); slower belted must-fire cases must fire by RTTF.
BELTED_MARGIN_BEV_KMH = 30 * MPH * 3.6


def required_margin_ms(rttf_ms: float) -> float:
    """The RTTF - TTF a must-fire case needs: ``max(2 ms, 10 % of RTTF)``."""
    return max(REQUIRED_MIN_MS, REQUIRED_RTTF_SHARE * rttf_ms)


# ---- what is searched -------------------------------------------------------------------------


def _is_float_field(hint) -> bool:
    if hint is float:
        return True
    args = typing.get_args(hint)
    return typing.get_origin(hint) is tuple and all(a in (float, Ellipsis) for a in args)


def threshold_params(th: Thresholds) -> tuple[str, ...]:
    """Every float (or tuple-of-floats, item by item) field of ``Thresholds``: a path added to
    the registry with its ``<path>_...`` thresholds is searched without editing this module.
    Nothing is excluded: every threshold bounds a path's metric or the guard, and its range in
    the schema (``key_spec``) bounds the move."""
    hints = typing.get_type_hints(Thresholds)
    out: list[str] = []
    for f in fields(Thresholds):
        if not _is_float_field(hints[f.name]):
            continue  # an integer or a flag is not moved by multiplicative steps
        v = getattr(th, f.name)
        out += [f"{f.name}[{i}]" for i in range(len(v))] if isinstance(v, tuple) else [f.name]
    return tuple(out)


SEARCHED = threshold_params(Thresholds())
# thresholds that make a fire easier when raised (the others make it harder)
_EASIER_WHEN_RAISED: set[str] = {"sts_max_dv_kmh", "guard_base_g", "guard_slope_g_per_kmh"}
# scales of other thresholds: the belted start scales those already (scaling both would count
# the belt twice)
_NOT_BELT_SCALED: set[str] = {"mwa_sat_scale"}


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


# ---- cases ------------------------------------------------------------------------------------


@dataclass
class Case:
    name: str
    expected: str
    sampled: SampledPulse
    rttf_ms: float | None
    family: str = ""
    # must-fire: the RTTF - TTF the case needs (0: fire by RTTF); unused otherwise
    required_ms: float = 0.0
    corner: bool = False
    base: str = ""  # the nominal case's name (a corner's ``name`` ends in ``@corner``)
    fallback: bool = False  # a central-only copy (``<name>@central``, ``<name>@central@corner``)

    def __post_init__(self) -> None:
        self.base = self.base or self.name.removesuffix("@corner")


def single_mass_family(kind: str) -> str:
    """The LOFO family of a single-mass library kind (every misuse shape is ``abuse``)."""
    return "abuse" if kind.startswith("abuse") else kind


def multimass_family(kind: str) -> str:
    """``multimass/<family>[/<loading>]`` -> ``mm-<family>``: a front- or rear-loaded variant is
    its vehicle family's; ``multimass/vehicle-to-vehicle`` and ``multimass/fit`` are their own."""
    return "mm-" + kind.split("/")[1]


def _requirement(kind: str, kmh: float, belted: bool) -> tuple[str, bool]:
    """(expected class, held to the margin requirement) of a ``kind`` at ``kmh``."""
    if not belted:
        exp = expected_class(kind, kmh)
        return exp, exp == "must-fire"
    exp = expected_class_belted(kind, kmh)
    bev = kmh * BEV_FACTOR.get(kind, 0.0)
    return exp, exp == "must-fire" and bev >= BELTED_MARGIN_BEV_KMH - 0.01


def _case(name, expected, held, sp, p, family, corner=False) -> Case:
    rttf = summarise(p)["rttf_ms"]
    req = required_margin_ms(rttf) if expected == "must-fire" and held and rttf is not None else 0.0
    return Case(name, expected, sp, rttf, family, req, corner)


# The corner each case is also scored at, so the calibration keeps its verdicts across the
# variation `acu sweep` draws (sensor gain +/-5 %, 0..0.3 g rms noise, speed +/-5 %, front
# stiffness +/-10 %): a must-fire case slower, softer and under-read; a must-not-fire case faster,
# stiffer and over-read. Both with 0.3 g rms of noise (seeded by the case name). The speed moves
# only where the case keeps its class and its requirement (the requirement belongs to the speed:
# 8.4 mph is no longer must-not-fire, 19 mph into a pole no longer must-fire); the other
# variations always apply. A multi-mass or real test has no speed or stiffness knob here: its
# corner is the sensor's only.
CORNER = {"gain": 0.05, "speed": 0.05, "stiffness": 0.10, "noise_g_rms": 0.3}


def _corner_case(
    cal: Calibration,
    name: str,
    expected: str,
    make: Callable[..., Pulse],
    crash: bool,
    kind: str = "",
    kmh: float = 0.0,
    family: str = "",
    belted: bool = False,
    held: bool = True,
) -> Case:
    sign = -1.0 if expected == "must-fire" else 1.0
    kw = {}
    if crash:
        speed = 1 + sign * CORNER["speed"]
        if _requirement(kind, kmh * speed, belted) != (expected, held):
            speed = 1.0
        kw = {"speed": speed, "stiffness": 1 + sign * CORNER["stiffness"]}
    p = make(**kw)
    model = module_model(cal, gain=1 + sign * CORNER["gain"], noise_g_rms=CORNER["noise_g_rms"])
    sp = sample(p, model, rng=np.random.default_rng(hash_name(name)))
    return _case(f"{name}@corner", expected, held, sp, p, family, corner=True)


def _fixed(p: Pulse) -> Callable[..., Pulse]:
    return lambda **_: p


# Real crash tests added to the calibration set when the data folder is present: NHTSA 10146
# (NCAP 57 km/h rigid barrier, air bags deployed in the test) is a must-fire by any standard.
NHTSA_MUST_FIRE = ("v10146.093", "v10146.094")
NHTSA_KMH = 57.0


def nhtsa_cases(
    cal: Calibration, folder: Path | None = None, corners: bool = True, belted: bool = False
) -> list[Case]:
    from .io import load_pulse, nhtsa_dir

    folder = folder or nhtsa_dir()
    out = []
    for name in NHTSA_MUST_FIRE:
        path = folder / name
        if path.exists():
            p = load_pulse(path)
            exp, held = _requirement("frontal", NHTSA_KMH, belted)
            sp = sample(p, module_model(cal))
            out.append(_case(p.meta.name, exp, held, sp, p, "nhtsa"))
            if corners:  # a real test has one speed: the corner is the sensor's only
                out.append(
                    _corner_case(cal, p.meta.name, exp, _fixed(p), False, family="nhtsa", held=held)
                )
    return out


def multimass_cases(
    cal: Calibration, corners: bool = True, belted: bool = False, names=None
) -> list[Case]:
    """The multi-mass entries with a requirement (``names``: a subset, for studies)."""
    from .multimass_library import MULTIMASS

    model = module_model(cal)
    out = []
    for e in MULTIMASS.values():
        if names is not None and e.name not in names:
            continue
        bev = e.bev_kmh  # its own share of the closing speed in a two-car crash
        exp, held = _requirement("frontal", bev, belted)
        if expected_class("frontal", bev) != e.expected:
            # the library judged this entry itself (the 7292 fits): that holds belted too
            exp, held = e.expected, e.expected == "must-fire"
        if exp == "may-fire":
            continue
        fam = multimass_family(e.kind)
        p = e.make()
        out.append(_case(e.name, exp, held, sample(p, model), p, fam))
        if corners:
            out.append(_corner_case(cal, e.name, exp, _fixed(p), False, family=fam, held=held))
    return out


# graded speeds beyond the named library entries (the default matrix runs them too), so the
# calibration is not fitted to the named speeds alone
GRADED_SPEEDS_MPH = {"frontal": (18, 22, 28), "pole": (35,), "odb40": (30,), "angular30": (25,)}


def single_mass_cases(cal: Calibration, corners: bool = True, belted: bool = False) -> list[Case]:
    """The single-mass library and its graded speeds (``GRADED_SPEEDS_MPH``)."""
    makers = []
    for e in LIBRARY.values():
        crash = not e.kind.startswith("abuse")

        def make(speed=1.0, stiffness=1.0, e=e, crash=crash, v=e.speed_kmh):
            return e.pulse(speed_kmh=v * speed, stiffness=stiffness) if crash else e.pulse()

        makers.append((e.name, make, crash, e.kind, e.speed_kmh))
    for kind, speeds in GRADED_SPEEDS_MPH.items():
        base = next(e for e in LIBRARY.values() if e.kind == kind)
        for mph in speeds:
            kmh = round(mph * MPH * 3.6, 2)

            def make(speed=1.0, stiffness=1.0, base=base, kmh=kmh):
                return base.pulse(speed_kmh=kmh * speed, stiffness=stiffness)

            makers.append((f"{kind}-{mph}mph", make, True, kind, kmh))
    model = module_model(cal)
    cases = []
    for name, make, crash, kind, kmh in makers:
        exp, held = _requirement(kind, kmh, belted) if crash else ("must-not-fire", False)
        if exp == "may-fire":
            continue
        fam = single_mass_family(kind)
        p = make()
        cases.append(_case(name, exp, held, sample(p, model), p, fam))
        if corners:
            cases.append(_corner_case(cal, name, exp, make, crash, kind, kmh, fam, belted, held))
    return cases


def library_cases(
    cal: Calibration,
    with_nhtsa: bool = True,
    corners: bool = True,
    multimass: bool = True,
    belted: bool = False,
) -> list[Case]:
    """The calibration's case set: single-mass library, multi-mass library, NHTSA tests (those
    only when the data folder is present), each with its corner unless ``corners`` is false;
    ``belted``: the belted classes and requirements."""
    cases = single_mass_cases(cal, corners, belted)
    if multimass:
        cases += multimass_cases(cal, corners, belted)
    if with_nhtsa:
        cases += nhtsa_cases(cal, corners=corners, belted=belted)
    return cases + central_only_cases(cases)


def central_only_cases(cases: list[Case]) -> list[Case]:
    """The central-only fallback (issue 15): every case with a satellite, again without it.

    * a nominal must-fire case (``<name>@central``) must fire by its RTTF (no margin);
    * a must-not-fire case and its corner (``<name>@central``, ``<name>@central@corner``) must
      not fire. Where the satellite judges, the MWA table is scaled up and the STS path asks
      its rise (``sensing.paths.satellite_judges``): the fallback's own, lower calibration can
      fire a case the module with its satellite keeps quiet, so these are run, not assumed.

    The fallback is held to the verdict only (no margin, no ratio): the score counts its hard
    failures in a tier of their own (``score_margins``)."""
    out = []
    for c in cases:
        if c.sampled.upfront is None:
            continue
        sp = replace(c.sampled, upfront=None)
        if c.expected == "must-fire" and not c.corner:
            name = f"{c.name}@central"
        elif c.expected == "must-not-fire":
            name = f"{c.base}@central" + ("@corner" if c.corner else "")
        else:
            continue
        out.append(Case(name, c.expected, sp, c.rttf_ms, c.family, 0.0, c.corner, c.base, True))
    return out


def closeness(d: Decision, th: Thresholds, cal: Calibration) -> float:
    """Largest metric/threshold ratio of any enabled path where it could have fired."""
    peaks = path_closeness(d, th, cal)
    return max((r for r, _ in peaks.values()), default=0.0)


# the paths ``path_closeness`` measures (a path added through the registry has no entry)
CLOSENESS_PATHS = ("mwa", "red", "few", "bit", "sts", "ufs")


def path_closeness(d: Decision, th: Thresholds, cal: Calibration) -> dict[str, tuple[float, int]]:
    """Each enabled path's largest metric/threshold ratio where it could have fired (safing
    armed, awake, the guard open) and the sample it was at (an index into the decision's
    traces; -1 where the path's own gate held at every such sample): 1 is the threshold. No
    entry for a disabled path, and none at all where no sample allowed a fire."""
    t = d.traces
    ok = (t["armed"] > 0) & (t["awake"] > 0)
    ok &= ~(t["guard_excess_g"] > t["guard_limit_g"]) if cal.guard.enabled else True
    if not ok.any():
        return {}
    at = np.flatnonzero(ok)
    dvk = t["dv_kmh"][ok]
    out: dict[str, tuple[float, int]] = {}

    def peak(name: str, r: np.ndarray, where: np.ndarray | None = None) -> None:
        if where is not None:
            if not where.any():
                out[name] = (0.0, -1)
                return
            r = np.where(where, r, -np.inf)
        k = int(np.argmax(r))
        out[name] = (float(r[k]), int(at[k]))

    if cal.mwa.enabled:
        peak("mwa", t["mwa_g"][ok] / t["mwa_thr_g"][ok])
    if cal.red.enabled:
        peak(
            "red",
            (0.5 * (dvk / 3.6) ** 2)
            / (th.red_e0_j_per_kg + th.red_slope_g * 9.80665 * t["d_mm"][ok] / 1000),
        )
    if cal.few.enabled:
        gate = np.clip(dvk / max(th.few_min_dv_kmh, 1e-6), 0, 1)
        peak("few", t["prd_kw_per_kg_s"][ok] * gate / th.few_prd_kw_per_kg_s)
    if cal.bit.enabled:
        peak("bit", t["bit_kmh"][ok] / th.bit_dv_kmh)
    judges = "corr_u_g" in t and cal.ufs.enabled  # the float reference has no satellite faults
    if cal.sts.enabled:
        r_stiff = t["sts_short_g"][ok] / th.sts_stiff_g
        r_pl = t["sts_plateau_g"][ok] / th.sts_plateau_g if th.sts_plateau_g > 0 else np.inf
        r = np.minimum(r_stiff, r_pl)
        if judges and th.sts_rise_g > 0:  # the rise is asked too
            r = np.minimum(r, t["sts_rise_g"][ok] / th.sts_rise_g)
        # where the rough-road gate holds the event the path cannot decide (as its own dv gate)
        peak("sts", r, (dvk < th.sts_max_dv_kmh) & (t["sts_held"][ok] == 0))
        if out["sts"][0] < 0.0:  # a plateau below zero is as far as 0 (the search's scoring)
            out["sts"] = (0.0, out["sts"][1])
    if judges and np.isfinite(t["ufs_dv_kmh"][ok]).any():
        gate = np.clip(dvk / max(th.ufs_min_dv_kmh, 1e-6), 0, 1)
        # the latched window (a hit before the wake-up included) against the gate now
        held = np.maximum(t["ufs_held_kmh"][ok], t["ufs_dv_kmh"][ok])
        peak("ufs", held * gate / th.ufs_dv_kmh)
    return out


def _case_margin(c: Case, d: Decision, th: Thresholds, cal: Calibration) -> float:
    """The normalised margin of one case against its requirement (>= 0: met)."""
    if c.expected == "must-fire":
        if d.deployed:
            return (c.rttf_ms - d.ttf_ms - c.required_ms) / 10.0
        # graded: how close the paths came (ratio 1 = at threshold)
        return -10.0 + min(closeness(d, th, cal), 1.0)
    # the central-only fallback is held to no fire: its margin runs to the threshold itself
    limit = 1.0 if c.fallback else NOT_FIRE_RATIO
    m = (limit - closeness(d, th, cal)) / 0.3
    return min(m, -1.0 / 0.3) - 1.0 if d.deployed else m


def margins(
    cal: Calibration, cases: list[Case], belted: bool = False
) -> list[tuple[str, float, Decision]]:
    """(name, normalised margin against the requirement, decision) of every case."""
    th = cal.thresholds(belted)
    out = []
    for c in cases:
        d = discriminate_sampled(c.sampled, cal, belted)
        out.append((c.name, _case_margin(c, d, th, cal), d))
    return out


Score = tuple[int, int, int, int, int, float, float, float]


def score_margins(
    ms: np.ndarray,
    corner: np.ndarray,
    hard: np.ndarray | None = None,
    fallback: np.ndarray | None = None,
) -> Score:
    """(-nominal hard failures, -corner hard failures, -central-only fallback failures,
    -nominal shortfalls, -corner shortfalls, total shortfall, smallest, mean margin), compared
    as a tuple: a hard failure (a must-not-fire case that fires, a must-fire case late or
    missed) is never bought with margins (a first search that counted them alike made
    rough-road and pothole fire to gain thin margins); the module with its satellite comes
    before its central-only fallback (a fallback fire is not bought with a misuse fire in
    normal operation); no corner is bought with a nominal case. The fallback cases count only
    in their own tier."""
    ms = np.asarray(ms, dtype=float)
    corner = np.asarray(corner, dtype=bool)
    hard = np.zeros(ms.size, bool) if hard is None else np.asarray(hard, dtype=bool)
    fb = np.zeros(ms.size, bool) if fallback is None else np.asarray(fallback, dtype=bool)
    main = ~fb
    return (
        -int(np.sum(hard & ~corner & main)),
        -int(np.sum(hard & corner & main)),
        -int(np.sum(hard & fb)),
        -int(np.sum((ms < 0) & ~corner & main)),
        -int(np.sum((ms < 0) & corner & main)),
        float(np.sum(np.minimum(ms[main], 0.0))),
        float(ms[main].min(initial=np.inf)),
        float(ms[main].mean()) if main.any() else 0.0,
    )


def hard_failure(c: Case, d: Decision) -> bool:
    """A verdict failure, margins aside: fired when it must not, or late / missed."""
    if c.expected == "must-not-fire":
        return d.deployed
    if c.expected == "must-fire":
        return not d.deployed or (c.rttf_ms is not None and d.ttf_ms > c.rttf_ms)
    return False


def score(cal: Calibration, cases: list[Case], belted: bool = False) -> Score:
    """The search's objective on ``cases`` (see ``score_margins``)."""
    res = margins(cal, cases, belted)
    return score_margins(
        np.array([m for _, m, _ in res]),
        np.array([c.corner for c in cases]),
        np.array([hard_failure(c, d) for c, (_, _, d) in zip(cases, res, strict=True)]),
        np.array([c.fallback for c in cases]),
    )


def with_belted(cal: Calibration) -> Calibration:
    """The belted start point: every unbelted threshold made harder by ``BELTED_FACTOR``."""
    b = cal.unbelted
    for f in threshold_params(b):
        if f in _NOT_BELT_SCALED:
            continue
        v = get_param(b, f)
        lo, hi = key_spec(f).range
        raised = v / BELTED_FACTOR if f.split("[")[0] in _EASIER_WHEN_RAISED else v * BELTED_FACTOR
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
    ("ufs", "window_ms"),
    ("ufs", "hold_ms"),
)
# Where the search may move the shared parameters: narrower than what the loader accepts, to
# keep the result within engineering practice (an unconstrained search woke the algorithm at
# 8.6 g and averaged the MWA over 50 ms, which no module does: the EDR's time zero and the
# non-deployment records depend on an early wake-up). The safing gives no misuse immunity of
# its own: at its floor (1 g) it arms on the door slam, hammer, pothole, curb strike, rough
# road, undercarriage and deer pulses, at 0.8 km/h as at 0.3; the paths' thresholds and the
# guard keep them quiet.
SEARCH_BOUNDS = {
    "safing.bias_g": (1.0, 5.0),
    # the safing confirms that the body decelerates; it does not discriminate (the paths do).
    # Where the crush zone stops before the body moves (the front-loaded 16 mph multi-mass
    # pulses: the satellite's hit at 12.5 ms, the tunnel at 0.4 km/h then) a floor of 0.8 km/h
    # armed it 2 ms after the hit and left the fire 0.3 ms before its RTTF
    "safing.dv_kmh": (0.3, 5.0),
    "wakeup.threshold_g": (1.0, 3.0),
    "mwa.window_ms": (1.0, 20.0),
    "few.window_ms": (4.0, 32.0),
    "sts.plateau_ms": (4.0, 20.0),
    "sts.window_ms": (1.0, 10.0),
    # the satellite's stop lasts a few ms; a longer window only dilutes it
    "ufs.window_ms": (1.0, 10.0),
    # a latch longer than the crush zone's stop-to-body delay confirms unrelated later events
    "ufs.hold_ms": (2.0, 30.0),
    # a plateau is crash loading, not braking (up to about 1 g, which the offset tracker only
    # absorbs over a few hundred ms)
    "sts_plateau_g": (1.5, 20.0),
    "sts_max_dv_kmh": (2.0, 40.0),
    # with the satellite judging the central paths still carry what it cannot see (underride):
    # at most twice the fallback's MWA table
    "mwa_sat_scale": (1.0, 2.0),
}
# The MWA threshold table is kept non-increasing in delta-V (the classic velocity-dependent
# threshold: high where only abuse lives, lower as the event proves itself); an unconstrained
# search cut single-breakpoint notches into it, which made the decision fragile in the sweep.
# windows move in whole module samples (0.5 ms at 2 kHz)
_SAMPLE_QUANTISED = {
    "ufs.window_ms",
    "ufs.hold_ms",
    "mwa.window_ms",
    "few.window_ms",
    "sts.plateau_ms",
    "sts.window_ms",
}


def _path_of(threshold: str) -> str | None:
    """The crash path (or ``guard``) a threshold belongs to, by its ``<path>_`` prefix."""
    for p in (*crash_paths(), "guard"):
        if threshold.startswith(p + "_"):
            return p
    return None


def _params(cal: Calibration, belt: str = "unbelted") -> list[str]:
    # a disabled path's thresholds change neither its decision nor its closeness: moving them
    # would only cost evaluations
    th = [
        n
        for n in threshold_params(getattr(cal, belt))
        if (p := _path_of(n)) is None or cal.section(p).enabled
    ]
    shared = [f"{a}.{b}" for a, b in SHARED] if belt == "unbelted" else []
    return [*th, *shared]


def _get(cal: Calibration, name: str, belt: str = "unbelted") -> float:
    if "." in name:
        sec, f = name.split(".")
        return getattr(getattr(cal, sec), f)
    return get_param(getattr(cal, belt), name)


def _set(cal: Calibration, name: str, value: float, belt: str = "unbelted") -> Calibration:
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
    if belt == "belted":  # the belt switches to harder thresholds, never to an easier one
        u = get_param(cal.unbelted, name)
        lo, hi = (lo, min(hi, u)) if base in _EASIER_WHEN_RAISED else (max(lo, u), hi)
    th = getattr(cal, belt)
    if base == "mwa_table_g":
        i, table = int(name[:-1].split("[")[1]), th.mwa_table_g
        hi = min(hi, table[i - 1]) if i > 0 else hi
        lo = max(lo, table[i + 1]) if i + 1 < len(table) else lo
    return replace(cal, **{belt: set_param(th, name, min(max(value, lo), hi))})


def monotone_table(cal: Calibration, belt: str = "unbelted") -> Calibration:
    """The start point with its MWA table made non-increasing (running minimum)."""
    th = getattr(cal, belt)
    table = tuple(float(v) for v in np.minimum.accumulate(th.mwa_table_g))
    return replace(cal, **{belt: replace(th, mwa_table_g=table)})


def _descend(best: Calibration, best_score, cases, max_rounds: int, belt: str = "unbelted"):
    belted = belt == "belted"
    for _ in range(max_rounds):
        changed = False
        for name in _params(best, belt):
            for step in STEPS:
                trial = _set(best, name, _get(best, name, belt) * step, belt)
                s = score(trial, cases, belted)
                if s > best_score:
                    best, best_score, changed = trial, s, True
        if not changed:
            break
    return best, best_score


def _fmt(s: Score) -> str:
    return (
        f"failed {-s[0]} nominal, {-s[1]} corner, {-s[2]} central-only; short {-s[3]} nominal, "
        f"{-s[4]} corner, total {s[5]:.3f}, min {s[6]:.3f}, mean {s[7]:.3f}"
    )


def _search(
    start: Calibration,
    cases: list[Case],
    max_rounds: int,
    restarts: int,
    seed: int,
    log: Callable[[str], None],
    belt: str,
) -> tuple[Calibration, Score]:
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    belted = belt == "belted"
    start = monotone_table(start, belt)
    best, best_score = _descend(start, score(start, cases, belted), cases, max_rounds, belt)
    log(f"{belt} descent: {_fmt(best_score)} ({time.perf_counter() - t0:.0f} s)")
    for r in range(restarts):
        trial = best
        for name in _params(best, belt):
            factor = float(np.exp(rng.uniform(-0.29, 0.29)))
            trial = _set(trial, name, _get(trial, name, belt) * factor, belt)
        cand, cand_score = _descend(trial, score(trial, cases, belted), cases, max_rounds, belt)
        if cand_score > best_score:
            best, best_score = cand, cand_score
        log(f"{belt} restart {r + 1}: {_fmt(best_score)} ({time.perf_counter() - t0:.0f} s)")
    return best, best_score


def search(
    start: Calibration,
    cases: list[Case],
    max_rounds: int = 6,
    restarts: int = 6,
    seed: int = 2026,
    log: Callable[[str], None] = print,
    belted_cases: list[Case] | None = None,
    belted_restarts: int | None = None,
) -> Calibration:
    """Coordinate descent from ``start``, then ``restarts`` seeded random perturbations of the
    best point (each parameter scaled by a factor in [0.75, 1.33]) each followed by descent;
    the best result wins. The belted thresholds start at ``with_belted`` of the result and, given
    ``belted_cases``, are searched the same way with every shared parameter frozen (the belt
    switches thresholds only). Deterministic for a given seed."""
    best, _ = _search(start, cases, max_rounds, restarts, seed, log, "unbelted")
    best = with_belted(best)
    if belted_cases:
        r = restarts if belted_restarts is None else belted_restarts
        best, _ = _search(best, belted_cases, max_rounds, r, seed + 1, log, "belted")
    return best


# ---- leave one family out ---------------------------------------------------------------------

# Misuse is not a vehicle family: the abuse shapes are what every calibration must reject, not a
# population to generalise to, so they stay in every LOFO search and are never held out.
LOFO_SKIP = ("abuse",)
# LOFO search effort. Measured here (2 cores shared, one search process): one score of the full
# case set (164 cases with the NHTSA data) takes about 0.1 s, a round of descent 27 parameters x
# 8 steps = 216 of them (about 21 s); the full search (6 rounds, 6 restarts) took 692 s unbelted,
# its descent from the shipped start converging in 101 s (5 rounds), each restart 60-120 s, and
# the restarts moved the score only in its total and mean; the belted search (2 restarts) about
# 3 min. LOFO runs one search per family (12 with the NHTSA data): at full effort that is 2.3 h.
# Descent alone, capped at 4 rounds, is 12 x 4 x ~19 s = 15 min (each training set is a family
# smaller), within 20 minutes with headroom for the other user of the machine.
LOFO_ROUNDS = 4
LOFO_RESTARTS = 0


@dataclass
class LofoResult:
    family: str
    calibration: Calibration
    held_out: list[tuple[Case, Decision, float]]  # the family's cases, decision, margin
    seconds: float


def lofo_families(cases: list[Case]) -> list[str]:
    """The families LOFO holds out, in case order (every one but ``LOFO_SKIP``)."""
    return [f for f in dict.fromkeys(c.family for c in cases) if f not in LOFO_SKIP]


def leave_one_family_out(
    start: Calibration,
    cases: list[Case],
    max_rounds: int = LOFO_ROUNDS,
    restarts: int = LOFO_RESTARTS,
    seed: int = 2026,
    log: Callable[[str], None] = print,
    families: list[str] | None = None,
) -> dict[str, LofoResult]:
    """For each family (``lofo_families`` unless given): the unbelted search on every other
    family's cases, then the held-out family's cases scored with what it found. Deterministic
    for a seed (each search starts from ``start`` with the same seed)."""
    out = {}
    for fam in families or lofo_families(cases):
        t0 = time.perf_counter()
        train = [c for c in cases if c.family != fam]
        held = [c for c in cases if c.family == fam]
        cal, _ = _search(start, train, max_rounds, restarts, seed, lambda _: None, "unbelted")
        held_out = [(c, d, m) for c, (_, m, d) in zip(held, margins(cal, held), strict=True)]
        r = out[fam] = LofoResult(fam, cal, held_out, time.perf_counter() - t0)
        worst = min((m for _, _, m in held_out), default=float("nan"))
        log(f"LOFO {fam}: {len(held)} held out, worst margin {worst:.3f} ({r.seconds:.0f} s)")
    return out


# ---- report -----------------------------------------------------------------------------------


@dataclass
class Outcome:
    """A case's result in the units of the requirement, for the report."""

    shown: str  # "+5.2 ms", "missed", "ratio 0.72", "FIRED (ratio 1.00)"
    verdict: str  # "meets", "short of margin", "late", "missed", "FIRED"

    @property
    def meets(self) -> bool:
        return self.verdict == "meets"


def outcome(c: Case, d: Decision, cal: Calibration, belted: bool = False) -> Outcome:
    if c.expected == "must-fire":
        if not d.deployed:
            return Outcome("missed", "missed")
        m = c.rttf_ms - d.ttf_ms
        verdict = "meets" if m >= c.required_ms else ("short of margin" if m >= 0 else "late")
        return Outcome(f"{m:+.1f} ms", verdict)
    r = closeness(d, cal.thresholds(belted), cal)
    if d.deployed:
        return Outcome(f"FIRED (ratio {r:.2f})", "FIRED")
    if c.fallback:  # held to the verdict only (``central_only_cases``)
        return Outcome(f"ratio {r:.2f}", "meets")
    return Outcome(f"ratio {r:.2f}", "meets" if r < NOT_FIRE_RATIO else "short of margin")


def _required(c: Case) -> str:
    if c.expected == "must-fire":
        return f"{c.required_ms:.1f} ms" if c.required_ms else "by RTTF"
    return "no fire" if c.fallback else f"ratio < {NOT_FIRE_RATIO:.2f}"


def _verdict(nominal: Outcome, corner: Outcome | None) -> str:
    parts = [] if nominal.meets else [nominal.verdict]
    if corner is not None and not corner.meets:
        parts.append(f"corner {corner.verdict}")
    return ", ".join(parts) or "meets"


def _rows(cal: Calibration, cases: list[Case], belted: bool, held: dict[str, Outcome] | None):
    """One row per nominal case (its corner beside it) and the lists of shortfalls."""
    res = {
        c.name: outcome(c, d, cal, belted)
        for c, (_, _, d) in zip(cases, margins(cal, cases, belted), strict=True)
    }
    rows, short = [], []
    for c in cases:
        if c.corner:
            continue
        nominal, corner = res[c.name], res.get(f"{c.name}@corner")
        v = _verdict(nominal, corner)
        if v != "meets":
            short.append(f"{c.name} ({v})")
        rttf = "-" if c.rttf_ms is None else f"{c.rttf_ms:.1f}"
        cols = [c.name, c.family, c.expected, rttf, _required(c), nominal.shown]
        cols.append(corner.shown if corner else "-")
        if held is not None:
            h, hc = held.get(c.name), held.get(f"{c.name}@corner")
            shown = " / ".join(o.shown for o in (h, hc) if o)
            cols.append(f"{shown} ({_verdict(h, hc)})" if h else "-")
        cols.append(v if v == "meets" else f"**{v}**")
        rows.append("| " + " | ".join(cols) + " |")
    return rows, short


def margin_report(
    cal: Calibration,
    cases: list[Case],
    belted_cases: list[Case] | None = None,
    lofo: dict[str, LofoResult] | None = None,
    notes: list[str] | None = None,
) -> str:
    """Markdown for ``docs/calibration.md``: every case against the requirement (nominal, its
    corner and, when LOFO ran, held out), the per-family LOFO summary and the belted table."""
    held = None
    if lofo is not None:
        held = {
            c.name: outcome(c, d, r.calibration) for r in lofo.values() for c, d, _ in r.held_out
        }
    rows, short = _rows(cal, cases, False, held)
    n_corner_only = sum("(corner" in s for s in short)
    lines = [
        f"# Default calibration: margins against the requirement (sha256 {cal.sha256()[:16]})",
        "",
        "Produced by `python -m sensing.calibrate` (`sensing/calibrate.py`); rerun",
        "`python -m sensing.calibrate OUT.toml --report docs/calibration.md --lofo` after a change",
        "to the library, a path or the search.",
        "",
        "**Requirement.** A must-fire case fires at least `max(2 ms, 10 % of RTTF)` before its",
        "RTTF (margin = RTTF - TTF, in ms). A must-not-fire case keeps every path's metric below",
        f"{NOT_FIRE_RATIO:.0%} of its threshold wherever safing was armed and the guard open",
        "(ratio = the largest metric/threshold). Each case is also run at its robustness corner",
        "(must-fire: 5 % slower where the class allows, 10 % softer, under-read 5 %; must-not-fire",
        "the other way; both with 0.3 g rms noise; multi-mass and NHTSA cases: the sensor only).",
        "May-fire cases carry no requirement and are not listed. A `<case>@central` row is",
        "the central-only fallback (the upfront satellite faulted or not fitted), held to the",
        "verdict: a must-fire case fires by its RTTF, a must-not-fire case does not fire.",
        "",
        "## Summary",
        "",
        f"{len(rows)} unbelted cases (with their corners: {len(cases)}); "
        f"{len(short)} miss the requirement somewhere, {n_corner_only} of them at the corner only.",
        "",
    ]
    lines += [f"* {s}" for s in short] or ["* none"]
    lines += [""] + [f"{n}" for n in notes or []]
    head = "| case | family | expected | RTTF ms | required | nominal | corner |"
    sep = "|---|---|---|---|---|---|---|"
    if held is not None:
        head, sep = head + " held out (nominal / corner) |", sep + "---|"
    lines += ["", "## Unbelted cases", "", head + " verdict |", sep + "---|", *rows]
    if lofo is not None:
        lines += [
            "",
            "## Leave one family out",
            "",
            "Each family's cases (nominal and corner) scored with the calibration searched",
            "without them (abuse is never held out: misuse is not a vehicle family). The",
            "searches start from the same start point as the full one, which for the shipped",
            "start was itself fitted to the single-mass library: that part is not blind.",
            "",
            "| family | cases | must-fire fired by RTTF | must-not-fire kept quiet |"
            " meet the requirement | worst case | search s |",
            "|---|---|---|---|---|---|---|",
        ]
        for fam, r in lofo.items():
            outs = [(c, outcome(c, d, r.calibration), m) for c, d, m in r.held_out]
            mf = [o for c, o, _ in outs if c.expected == "must-fire"]
            mnf = [o for c, o, _ in outs if c.expected == "must-not-fire"]
            in_time = sum(o.verdict in ("meets", "short of margin") for o in mf)
            quiet = sum(o.verdict != "FIRED" for o in mnf)
            meets = sum(o.meets for _, o, _ in outs)
            wc, wo, _ = min(outs, key=lambda t: t[2])
            lines.append(
                f"| {fam} | {len(outs)} | {in_time}/{len(mf)} | {quiet}/{len(mnf)} | "
                f"{meets}/{len(outs)} | {wc.name}: {wo.shown} | {r.seconds:.0f} |"
            )
    if belted_cases:
        brows, bshort = _rows(cal, belted_cases, True, None)
        lines += [
            "",
            "## Belted",
            "",
            "Belted classes (`sensing.library.expected_class_belted`): barrier-equivalent",
            "<= 8 mph must-not-fire, >= 16 mph must-fire (pole: 20 mph, as unbelted), may-fire",
            "in between. Must-fire cases of >= 30 mph BEV are held to the margin requirement",
            "(US NCAP is a belted 35 mph test); slower ones must fire by RTTF.",
            "",
            f"{len(brows)} belted cases; {len(bshort)} miss the requirement somewhere:",
            "",
        ]
        lines += [f"* {s}" for s in bshort] or ["* none"]
        lines += [
            "",
            "| case | family | expected | RTTF ms | required | nominal | corner | verdict |",
            "|---|---|---|---|---|---|---|---|",
            *brows,
        ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    import argparse

    from .calibration import load_calibration

    ap = argparse.ArgumentParser(prog="python -m sensing.calibrate", description=__doc__)
    ap.add_argument("out", nargs="?", default="default_calibration.toml")
    ap.add_argument("--report", help="also write the report as Markdown to this file")
    ap.add_argument("--lofo", action="store_true", help="also run leave-one-family-out")
    ap.add_argument("--start", help="start calibration TOML (default: the shipped one)")
    ap.add_argument(
        "--evaluate", action="store_true", help="no search: report the start calibration as is"
    )
    ap.add_argument("--max-rounds", type=int, default=6)
    ap.add_argument("--restarts", type=int, default=6)
    ap.add_argument("--belted-restarts", type=int, default=2)
    ap.add_argument("--seed", type=int, default=2026)
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    start = load_calibration(args.start)
    cases = library_cases(start)
    belted_cases = library_cases(start, belted=True)
    notes = []
    t0 = time.perf_counter()
    if args.evaluate:
        cal = start
        notes.append(f"No search: {args.start or 'the shipped calibration'} as it is.")
    else:
        cal = search(
            start,
            cases,
            args.max_rounds,
            args.restarts,
            args.seed,
            belted_cases=belted_cases,
            belted_restarts=args.belted_restarts,
        )
        cal = replace(cal, name="default")
        notes.append(
            f"Search: {args.max_rounds} rounds, {args.restarts} restarts "
            f"({args.belted_restarts} belted), seed {args.seed}: "
            f"{time.perf_counter() - t0:.0f} s."
        )
    print(f"unbelted: {_fmt(score(cal, cases))}")
    print(f"belted:   {_fmt(score(cal, belted_cases, True))}")
    if not args.evaluate:  # before LOFO: a long LOFO run that dies must not lose the search
        cal.save(args.out)
        print(f"written {args.out}")
    lofo = None
    if args.lofo:
        t1 = time.perf_counter()
        lofo = leave_one_family_out(start, cases, seed=args.seed)
        notes.append(
            f"LOFO: {len(lofo)} families, {LOFO_ROUNDS} rounds, {LOFO_RESTARTS} restarts: "
            f"{time.perf_counter() - t1:.0f} s."
        )
    if args.report:
        Path(args.report).write_text(margin_report(cal, cases, belted_cases, lofo, notes))
        print(f"written {args.report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
