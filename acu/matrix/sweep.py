"""Robustness sweep: Monte Carlo around each case of a matrix.

Per sample (seeded by the case's name and the sample index, so a local and a Dask run, and a
spec that skips an optional case, draw the same): sensor gain (uniform +/-5 %), offset (+/-0.5 g), white noise (0..0.3 g rms), mounting angle about the
vertical axis (0..5 deg: the longitudinal channel sees cos of it, plus sin of it of the lateral),
and, for library pulses, impact speed (+/-5 %) and front stiffness (+/-10 %), for a library
abuse pulse its own random draw (the rough road's vibration, the hammer blows' timing: a new
seed per sample, unless the case's params name one). ``threshold_scale``
adds a grid: every crash-path threshold scaled by each factor. Side and rollover cases
(``acu.matrix.lateral``) get the sensor variations and a gyro offset (``_lateral_sample``). The result per case: the fire
probability and the distribution of the margin to the required time; a case is *fragile* where
its expected outcome is not met in every sample.
"""

from __future__ import annotations

import math
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from sensing.calibration import Calibration
from sensing.errors import AcuError

from .lateral import file_case_verdict, is_lateral
from .run import _progress, case_pulse
from .spec import Case, MatrixSpec


class SweepError(AcuError, ValueError):
    """Sweep arguments that cannot give a meaningful result."""


VARIATION = {
    "gain": 0.05,
    "offset_g": 0.5,
    "noise_g": 0.3,
    "angle_deg": 5.0,
    "speed": 0.05,
    "stiffness": 0.10,
}


GYRO_OFFSET_DPS = 3.0  # the primer: a roll-rate sensor's offset is a few deg/s
GYRO_DRIFT_DPS = 1.0  # what it drifts by after the module last learned it at rest
GYRO_NOISE_DPS = 0.3


def case_seed(name: str) -> int:
    """A case's own seed: its name, hashed stably (CRC-32 of its UTF-8; Python's ``hash()``
    changes with every process). Seeding by the case's index among those that ran made an
    optional case skipped before it (NHTSA data absent) change every later case's samples
    (helper 36)."""
    return zlib.crc32(name.encode("utf-8"))


def draw(case_name: str, sample_index: int) -> dict:
    """Sample ``sample_index``'s variations of the case named ``case_name``: the same on every
    machine, worker and run, whatever other cases the spec has or skips."""
    rng = np.random.default_rng([2026, case_seed(case_name), sample_index])
    v = VARIATION
    return {
        "gain": 1 + rng.uniform(-v["gain"], v["gain"]),
        "offset_g": rng.uniform(-v["offset_g"], v["offset_g"]),
        "noise_g": rng.uniform(0, v["noise_g"]),
        "angle_deg": rng.uniform(0, v["angle_deg"]),
        "speed": 1 + rng.uniform(-v["speed"], v["speed"]),
        "stiffness": 1 + rng.uniform(-v["stiffness"], v["stiffness"]),
        "seed": int(rng.integers(0, 2**31 - 1)),
        # drawn after the others, so adding them left every earlier draw as it was
        "gyro_offset_dps": rng.uniform(-GYRO_OFFSET_DPS, GYRO_OFFSET_DPS),
        "gyro_drift_dps": rng.uniform(-GYRO_DRIFT_DPS, GYRO_DRIFT_DPS),
        "gyro_noise_dps": rng.uniform(0.0, GYRO_NOISE_DPS),
        # an abuse pulse's own random draw (the library's rough road is one 1 s draw of its
        # vibration: 4 of 10 other draws of the same model fired the module before the STS
        # rough-road gate, and ``acu sweep`` saw none because it swept the one draw)
        "abuse_seed": int(rng.integers(0, 1 << 16)),
    }


# How each belt threshold moves when the grid scales "every threshold" by f (f > 1: harder to
# fire). A level a path's metric must reach, or a delta-V it must exceed, is multiplied; a
# delta-V it must stay below is divided. Not scaled: mwa_sat_scale (it multiplies the scaled
# table) and the guard's limits (a plausibility bound on samples, not a level to reach).
SCALED_UP = (
    "mwa_table_g",
    "red_slope_g",
    "red_e0_j_per_kg",
    "few_prd_kw_per_kg_s",
    "few_min_dv_kmh",
    "bit_bias_g",
    "bit_dv_kmh",
    "sts_plateau_g",
    "sts_stiff_g",
    "sts_rise_g",
    "ufs_dv_kmh",
    "ufs_min_dv_kmh",
)
SCALED_DOWN = ("sts_max_dv_kmh",)
NOT_SCALED = ("mwa_sat_scale", "guard_base_g", "guard_slope_g_per_kmh")


def _scaled(th, f: float, held: list[str], belt: str):
    from sensing.calibration import MWA_SWITCH_OFF_G, key_spec

    def one(key: str, v: float, g: float) -> float:
        spec = key_spec(key)
        out = min(spec.hi, max(spec.lo, v * g))
        if out != v * g:
            held.append(f"thresholds.{belt}.{key} {v * g:.4g} held at {out:g}")
        return out

    kw = {k: one(k, getattr(th, k), f) for k in SCALED_UP if k != "mwa_table_g"}
    kw |= {k: one(k, getattr(th, k), 1.0 / f) for k in SCALED_DOWN}
    # the table's switch-off entries stay switched off (x0.9 made 40 g a 36 g threshold)
    kw["mwa_table_g"] = tuple(
        v if v >= MWA_SWITCH_OFF_G else one(f"mwa_table_g[{i}]", v, f)
        for i, v in enumerate(th.mwa_table_g)
    )
    return replace(th, **kw)


def scaled_thresholds(cal: Calibration, f: float) -> Calibration:
    """Every frontal fire threshold of both belts scaled by ``f`` (``SCALED_UP``,
    ``SCALED_DOWN``), each held within its schema range (``threshold_scale_limits`` says
    which were)."""
    return scaled_thresholds_held(cal, f)[0]


def scaled_thresholds_held(cal: Calibration, f: float) -> tuple[Calibration, list[str]]:
    held: list[str] = []
    out = replace(
        cal,
        unbelted=_scaled(cal.unbelted, f, held, "unbelted"),
        belted=_scaled(cal.belted, f, held, "belted"),
    )
    return out, held


def threshold_scale_limits(cal: Calibration, f: float) -> list[str]:
    """The thresholds a factor could not scale fully (held at their schema bound): x10 on an
    MWA table of 11.8 g is 40 g, about x3.4, and a sweep must say so rather than report the
    x10 it did not run."""
    held = scaled_thresholds_held(cal, f)[1]
    lat = scaled_lateral(cal, f)
    for key, v, got in (
        ("side.dv_kmh", cal.side.dv_kmh, lat.side.dv_kmh),
        ("door.rise_kpa", cal.door.rise_kpa, lat.door.rise_kpa),
        ("door.sat_dv_kmh", cal.door.sat_dv_kmh, lat.door.sat_dv_kmh),
        ("rollover.rate_margin", cal.rollover.rate_margin, lat.rollover.rate_margin),
    ):
        if got != v * f:
            held.append(f"{key} {v * f:.4g} held at {got:g}")
    return held


def run_sweep_batch(items: list[tuple[dict, int, int, float]], cal_dict: dict) -> list[dict]:
    """Items: (case dict, case index, sample index, threshold scale). One picklable task. The
    draws are seeded by the case's name (``draw``), the index only orders the results."""
    from firmware_model.fast import FastEngine
    from firmware_model.intcal import to_int_calibration
    from firmware_model.lateral import to_lateral_int_calibration
    from firmware_model.runner import run_lateral, stream_of, upfront_of
    from sensing.analysis import summarise
    from sensing.calibration import calibration_from_dict
    from sensing.discriminator import module_model
    from sensing.sensor import sample

    from .run import verdict

    base = calibration_from_dict(cal_dict)
    engines: dict = {}
    lics: dict = {}
    out = []
    for cd, _ci, si, scale in items:
        case = Case(**cd)
        d = draw(case.name, si)
        from sensing.library import LIBRARY

        # speed and stiffness are the library generator's inputs; a multi-mass pulse or an
        # approximation is swept over the sensor and mounting variations only
        if case.pulse is not None and case.pulse in LIBRARY:
            kw = dict(case.params)
            if not LIBRARY[case.pulse].kind.startswith("abuse"):
                kw["speed_kmh"] = kw.get("speed_kmh", LIBRARY[case.pulse].speed_kmh) * d["speed"]
                kw["stiffness"] = kw.get("stiffness", 1.0) * d["stiffness"]
            elif "seed" not in kw:  # a spec that names its draw keeps it
                kw["seed"] = d["abuse_seed"]
            p = case_pulse(replace(case, params=kw))
        else:
            p = case_pulse(case)
        if is_lateral(case.pulse):
            key = (case.belt, 1.0)
            if key not in engines:
                engines[key] = FastEngine(to_int_calibration(base, case.belt == "belted"))
            out.append(_lateral_sample(case, p, base, d, si, scale, lics, engines[key]))
            continue
        # the required time is the vehicle's: from its own X, before the module's mounting
        # angle rotates what the sensor reads (from the rotated X it moved 25.04 .. 25.68 ms
        # with the angle for one vehicle motion, helper 36)
        rttf = summarise(p)["rttf_ms"]
        th = math.radians(d["angle_deg"])
        acc = p.accel_g.copy()
        y = p.y_g if p.y_g is not None else np.zeros(p.n_samples)
        acc[0] = p.x_g * math.cos(th) + y * math.sin(th)
        p = p.with_accel(acc)
        key = (case.belt, scale)
        if key not in engines:
            cal = scaled_thresholds(base, scale) if scale != 1.0 else base
            engines[key] = FastEngine(to_int_calibration(cal, case.belt == "belted"))
        model = module_model(base, gain=d["gain"], offset_g=d["offset_g"], noise_g_rms=d["noise_g"])
        sp = sample(p, model, rng=np.random.default_rng(d["seed"]))
        cx, cy = stream_of(sp)
        r = engines[key].run(cx, cy, t0_index=sp.t0_index, counts_u=upfront_of(sp))
        req = case.required_ms if case.required_ms is not None else rttf
        ttf = r.ttf_ms
        deployed, v = r.deployed, verdict(case.expected, r.deployed, ttf, req)
        if case.expected == "must-not-fire":
            # a file with side sensors: the lateral module runs on them (as in ``acu matrix``)
            if "lat" not in lics:
                lics["lat"] = to_lateral_int_calibration(base)
            got = run_lateral(sp, lics["lat"])
            lat_fired = got is not None and got[0].deployed
            deployed, v = file_case_verdict(case.expected, deployed, v, lat_fired)
        out.append(
            {
                "case": case.name,
                "sample": si,
                "scale": scale,
                "deployed": deployed,
                "ttf_ms": ttf,
                "required_ms": req,
                "margin_ms": None if ttf is None or req is None else req - ttf,
                "verdict": v,
                **{k: d[k] for k in VARIATION},
            }
        )
    return out


def scaled_lateral(cal: Calibration, f: float) -> Calibration:
    """The lateral module's thresholds scaled by ``f`` (the side delta-V, the door path's
    pressure rise and its satellite confirmation, the rollover rate margin), clipped to their
    ranges."""
    side = replace(cal.side, dv_kmh=min(100.0, max(0.5, cal.side.dv_kmh * f)))
    door = replace(
        cal.door,
        rise_kpa=min(50.0, max(0.5, cal.door.rise_kpa * f)),
        sat_dv_kmh=min(100.0, max(0.1, cal.door.sat_dv_kmh * f)),
    )
    roll = replace(cal.rollover, rate_margin=min(3.0, max(0.5, cal.rollover.rate_margin * f)))
    return replace(cal, side=side, door=door, rollover=roll)


def _lateral_sample(
    case: Case, p, base: Calibration, d: dict, si: int, scale: float, lics: dict, frontal
) -> dict:
    """One sample of a side or rollover case: the sensor variations (gain, offset, noise on
    every accelerometer, satellites included; the gain on the gyro too), a gyro start-up offset of up to +/-
    GYRO_OFFSET_DPS (the primer: a few deg/s; the module learns it at power-up), a residual
    drift of up to +/- GYRO_DRIFT_DPS that appears at time zero (unlearned: the module is not
    at rest then) and gyro noise up to GYRO_NOISE_DPS rms; the mounting angle and the speed are
    frontal variations and are not applied (the lateral pulses have no X channel, no speed
    input). ``frontal``: the frontal engine, which must stay quiet."""
    from firmware_model.lateral import to_lateral_int_calibration
    from firmware_model.runner import stream_of
    from sensing.discriminator import module_model
    from sensing.sensor import GYRO_CHANNEL, sample

    from .lateral import lateral_decision, lateral_run, lateral_verdict
    from .run import verdict

    if GYRO_CHANNEL in p.channel_names:
        acc = p.accel_g.copy()
        g = acc[p.channel_names.index(GYRO_CHANNEL)]
        g *= d["gain"]  # the sensitivity tolerance, as the accelerometers'
        g += d["gyro_offset_dps"]
        g[p.t0_index :] += d["gyro_drift_dps"]
        noise = np.random.default_rng(d["seed"] + 1).normal(0.0, d["gyro_noise_dps"], g.size)
        g += noise
        p = p.with_accel(acc)
    if scale not in lics:
        lics[scale] = to_lateral_int_calibration(
            scaled_lateral(base, scale) if scale != 1.0 else base
        )
    model = module_model(base, gain=d["gain"], offset_g=d["offset_g"], noise_g_rms=d["noise_g"])
    sp = sample(p, model, rng=np.random.default_rng(d["seed"]))
    lat = lateral_run(sp, lics[scale])
    cx, cy = stream_of(sp)
    dec = lateral_decision(p, lat, frontal.run(cx, cy, t0_index=sp.t0_index).deployed)
    ttf, req = dec["ttf_ms"], dec["required_ms"]
    if case.required_ms is not None:
        req = case.required_ms
    v = lateral_verdict(verdict(case.expected, dec["deployed"], ttf, req), dec)
    return {
        "case": case.name,
        "sample": si,
        "scale": scale,
        "deployed": dec["deployed"],
        "ttf_ms": ttf,
        "required_ms": req,
        "margin_ms": None if ttf is None or req is None else req - ttf,
        "verdict": v,
        **{k: d[k] for k in VARIATION},
        **{k: d[k] for k in ("gyro_offset_dps", "gyro_drift_dps", "gyro_noise_dps")},
    }


def run_sweep(
    spec: MatrixSpec,
    cal: Calibration,
    samples: int,
    workers: int = 1,
    scheduler: str | None = None,
    threshold_scale: tuple[float, ...] = (1.0,),
    batch: int = 200,
    progress: bool = False,
) -> list[dict]:
    """Every case x threshold scale x sample; ``progress``: a tqdm bar on stderr (per batch)."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        # 0 samples would "pass" every case without running one
        raise SweepError(f"samples must be a positive integer, got {samples!r}")
    for f in threshold_scale:
        if isinstance(f, bool) or not isinstance(f, int | float) or not (0 < f < math.inf):
            raise SweepError(f"threshold scale factors must be finite and > 0, got {f!r}")
    items = [
        (c.to_dict(), ci, si, f)
        for ci, c in enumerate(spec.cases)
        for f in threshold_scale
        for si in range(samples)
    ]
    if progress:  # about 50 steps for the bar, whatever the size of the sweep
        batch = max(1, min(batch, math.ceil(len(items) / 50)))
    batches = [items[i : i + batch] for i in range(0, len(items), batch)]
    cal_dict = cal.to_dict()
    if scheduler:
        from .run import connect_scheduler

        with connect_scheduler(scheduler) as client:
            parts = client.gather(
                client.map(run_sweep_batch, batches, [cal_dict] * len(batches), pure=False)
            )
    elif workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            it = ex.map(run_sweep_batch, batches, [cal_dict] * len(batches))
            parts = list(_progress(it, len(batches), progress, "batches"))
    else:
        it = (run_sweep_batch(b, cal_dict) for b in batches)
        parts = list(_progress(it, len(batches), progress, "batches"))
    return [r for part in parts for r in part]


def sweep_summary(spec: MatrixSpec, rows: list[dict]) -> list[dict]:
    out = []
    exp = {c.name: c.expected for c in spec.cases}
    for c in spec.cases:
        for scale in sorted({r["scale"] for r in rows}):
            rs = [r for r in rows if r["case"] == c.name and r["scale"] == scale]
            if not rs:
                continue
            fired = np.mean([r["deployed"] for r in rs])
            m = np.array([r["margin_ms"] for r in rs if r["margin_ms"] is not None])
            bad = sum(r["verdict"] in ("late", "missed", "inadvertent", "unjudged") for r in rs)
            out.append(
                {
                    "case": c.name,
                    "expected": exp[c.name],
                    "threshold_scale": scale,
                    "samples": len(rs),
                    "fire_probability": float(fired),
                    "failures": int(bad),
                    "margin_ms_p5": None if m.size == 0 else float(np.percentile(m, 5)),
                    "margin_ms_p50": None if m.size == 0 else float(np.percentile(m, 50)),
                    "margin_ms_p95": None if m.size == 0 else float(np.percentile(m, 95)),
                    "fragile": bool(bad) and exp[c.name] != "may-fire",
                }
            )
    return out


# A must-fire case may be late (or missed) in at most this share of its samples; a must-not-fire
# one may fire in none (issue 15's rule for `acu sweep --samples 200` on the default matrix)
LATE_SHARE_LIMIT = 0.02


def sweep_failures(summary: list[dict]) -> list[str]:
    """The cases whose samples break the sweep's rule (``LATE_SHARE_LIMIT``; ``acu sweep``
    exits 1 on one), each as 'case: why'. Judged at the calibration's own thresholds (scale 1)
    where the grid has them; a grid without scale 1 is judged at every scale."""
    scales = {s["threshold_scale"] for s in summary}
    judged = [s for s in summary if s["threshold_scale"] == 1.0 or 1.0 not in scales]
    out = []
    for s in judged:
        share = s["failures"] / s["samples"] if s["samples"] else 0.0
        scale = "" if s["threshold_scale"] == 1.0 else f" at x{s['threshold_scale']:g}"
        if s["expected"] == "must-not-fire" and s["failures"]:
            out.append(f"{s['case']}{scale}: fired in {s['failures']} of {s['samples']} samples")
        elif s["expected"] == "must-fire" and share > LATE_SHARE_LIMIT:
            out.append(
                f"{s['case']}{scale}: late or missed in {s['failures']} of {s['samples']} "
                f"samples ({100 * share:.1f} % > {100 * LATE_SHARE_LIMIT:g} %)"
            )
    return out


def _label(case: str, scale: float, scales: int) -> str:
    from acu.plots import plain

    return plain(case if scales == 1 else f"{case} x{scale:g}", 40)


def fire_probability_figure(summ: list[dict]) -> bytes:
    """Fire probability per case (and threshold scale), a bar each, coloured by what the case
    expects; a fragile case's label in red, a probability strictly between 0 and 1 written."""
    from acu.plots import DPI, plt, png

    n = len(summ)
    scales = len({s["threshold_scale"] for s in summ})
    colors = {"must-fire": "tab:green", "must-not-fire": "tab:blue", "may-fire": "0.6"}
    fig, ax = plt.subplots(figsize=(8.0, 1.4 + 0.17 * n), dpi=DPI)
    y = np.arange(n)
    p = [s["fire_probability"] for s in summ]
    ax.barh(y, p, color=[colors[s["expected"]] for s in summ], height=0.7)
    ax.set_yticks(y, [_label(s["case"], s["threshold_scale"], scales) for s in summ], fontsize=7)
    for tick, s in zip(ax.get_yticklabels(), summ, strict=True):
        if s["fragile"]:
            tick.set_color("tab:red")
    for k, v in enumerate(p):
        if 0 < v < 1:
            ax.text(v + 0.01, k, f"{v:.2f}", va="center", fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0, 1)
    ax.set_xlabel("fire probability over the samples")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colors.values()]
    ax.legend(
        handles,
        [f"expected {k}" for k in colors],
        fontsize=7,
        loc="lower center",
        bbox_to_anchor=(0.5, 1.0),
        ncol=3,
        frameon=False,
    )
    ax.grid(True, axis="x", lw=0.3)
    ax.set_title("Fire probability per case (red label: fragile)", fontsize=10, pad=18)
    fig.tight_layout()
    return png(fig)


def margin_distribution_figure(spec: MatrixSpec, rows: list[dict]) -> bytes | None:
    """The margin to the required time over the samples, a box per must-fire case (and scale);
    samples without a fire have no margin and are counted in the label. None when no
    must-fire sample fired."""
    import matplotlib

    from acu.plots import DPI, plt, png

    exp = {c.name: c.expected for c in spec.cases}
    scales = sorted({r["scale"] for r in rows})
    groups: dict[tuple, list[float]] = {}
    missed: dict[tuple, int] = {}
    for r in rows:
        if exp.get(r["case"]) != "must-fire":
            continue
        key = (r["case"], r["scale"])
        if r["margin_ms"] is None:
            missed[key] = missed.get(key, 0) + 1
        else:
            groups.setdefault(key, []).append(r["margin_ms"])
    if not groups:
        return None
    order = [(c.name, s) for c in spec.cases for s in scales if (c.name, s) in groups]
    labels = [
        _label(c, s, len(scales)) + (f" ({missed[(c, s)]} missed)" if (c, s) in missed else "")
        for c, s in order
    ]
    fig, ax = plt.subplots(figsize=(8.0, 1.2 + 0.2 * len(order)), dpi=DPI)
    # matplotlib 3.10 renamed vert=False (deprecated from 3.11) to orientation="horizontal"
    new = tuple(int(x) for x in matplotlib.__version__.split(".")[:2]) >= (3, 10)
    horizontal = {"orientation": "horizontal"} if new else {"vert": False}
    ax.boxplot([groups[k] for k in order], widths=0.6, flierprops=dict(ms=3), **horizontal)
    ax.set_yticks(np.arange(1, len(order) + 1), labels, fontsize=7)
    ax.invert_yaxis()
    ax.axvline(0, color="tab:red", ls="--", lw=1.2, label="0: late to the left")
    ax.set_xlabel("margin = required time - TTF [ms]")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(True, axis="x", lw=0.3)
    ax.set_title(
        "Must-fire margin over the samples (box: quartiles, whiskers 1.5 IQR)", fontsize=10
    )
    fig.tight_layout()
    return png(fig)


def sweep_html(
    spec: MatrixSpec, summ: list[dict], rows: list[dict], meta: dict, samples: int
) -> str:
    """The sweep as a self-contained HTML page (``acu sweep --out``: sweep.html)."""
    from acu.matrix.report import render
    from acu.plots import data_uri

    margins = margin_distribution_figure(spec, rows)
    return render(
        "sweep.html.j2",
        meta,
        summary=summ,
        samples=samples,
        n_rows=len(rows),
        variation=VARIATION,
        fire_figure=data_uri(fire_probability_figure(summ)) if summ else None,
        margin_figure=None if margins is None else data_uri(margins),
        title=f"ACU robustness sweep {meta['matrix']}",
    )
