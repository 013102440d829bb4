"""The calibration: every threshold and window of the discrimination algorithm, in one object.

Read from and written to TOML; validated on load, a bad value names its dotted key
(``thresholds.unbelted.mwa_table_g``). The firmware model reads the same file and converts it to
integer thresholds once, at load.

Every field is declared once, below, with its unit, range and doc (``sensing.calschema``); its
default is the shipped TOML's value (``Calibration() == load_calibration()``). ``acu calibration
show`` prints the lot. Sections: ``module``, ``offset``, ``wakeup``, one per crash path (the
registry ``sensing.paths``: ``mwa``, ``red``, ``few``, ``bit``, ``sts``, ``ufs``), ``guard``, ``safing``,
``stages``, ``side``, ``door`` and ``rollover`` (the lateral module: side impact, door pressure and rollover,
``firmware_model.lateral``), and ``thresholds.unbelted`` / ``thresholds.belted`` (the belt-status-dependent
thresholds, named after their path: ``mwa_table_g``, ``red_e0_j_per_kg``, ...).
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import tomli_w

from .calschema import (
    SHIPPED,
    FieldSpec,
    check_section,
    coerce,
    field_specs,
    flag,
    param,
    shipped,
    shipped_table,
    typed,
)
from .errors import CalibrationError
from .kinematics import G0

BELTS = ("unbelted", "belted")


@dataclass(frozen=True)
@shipped("module")
class Module:
    fs_hz: float = param("Hz", 500.0, 20_000.0, "module sample rate of the algorithm")
    range_g: float = param("g", 10.0, 1000.0, "accelerometer full scale (+/-)")
    bits: int = param("bit", 8, 16, "ADC resolution")


@dataclass(frozen=True)
@shipped("offset")
class Offset:
    # alpha = 1/256 by default: derived from the Kalman steady state (sensing.kalman)
    gain_shift: int = param("-", 2, 16, "offset tracker gain while asleep: alpha = 2**-gain_shift")


@dataclass(frozen=True)
@shipped("wakeup")
class Wakeup:
    threshold_g: float = param("g", 1.0, 20.0, "corrected sample that wakes the algorithm")
    max_awake_ms: float = param("ms", 20.0, 1000.0, "awake this long without a fire: reset")
    quiet_g: float = param("g", 0.0, 20.0, "|MWA| below this counts as quiet")
    quiet_ms: float = param("ms", 1.0, 500.0, "quiet this long without a fire: reset")


MWA_MAX_POINTS = 32
# 1 km/h: Part 563's delta-V resolution, and above the coarsest module's delta-V count (0.55 km/h
# at 500 Hz, 8 bit, 1000 g)
MWA_MIN_STEP_KMH = 1.0


@dataclass(frozen=True)
@shipped("mwa")
class Mwa:
    enabled: bool = flag("the moving-window-average path takes part in the fire decision")
    window_ms: float = param("ms", 1.0, 50.0, "length of the trailing average")
    # 0 (at rest) up to 200 km/h, beyond any crash's delta-V
    dv_breakpoints_kmh: tuple[float, ...] = param(
        "km/h", 0.0, 200.0, "delta-V points of the threshold table (thresholds are per belt)"
    )


@dataclass(frozen=True)
@shipped("red")
class Red:
    enabled: bool = flag("the residual-energy path takes part in the fire decision")


@dataclass(frozen=True)
@shipped("few")
class Few:
    enabled: bool = flag("the Fourier-equivalent-wave path takes part in the fire decision")
    window_ms: float = param("ms", 2.0, 64.0, "sliding window of the sine-series fit")
    n_terms: int = param("-", 1, 8, "sine terms of the fit")
    require_soft_then_stiff: bool = flag("also require the sign pattern a_1 > 0, a_2 < 0")


@dataclass(frozen=True)
@shipped("bit")
class Bit:
    enabled: bool = flag("the electronic ball-in-tube path takes part in the fire decision")


@dataclass(frozen=True)
@shipped("sts")
class Sts:
    """Soft-then-stiff (stiffening) path: the ``window_ms`` average has stayed at or above
    ``sts_plateau_g`` for ``plateau_ms``, ending ``gap_ms`` ago, and the ``short_ms`` average
    now reaches ``sts_stiff_g``, while delta-V is still below ``sts_max_dv_kmh``.

    Where the upfront satellite judges (fitted, healthy, ``ufs`` on) the short average must also
    have risen ``sts_rise_g`` above the plateau window's newest average (the ``window_ms`` mean
    ``gap_ms`` ago): a stiffening the satellite cannot see (the bumper under a trailer's bed, the fascia round a pole) comes
    as a step, while a front crushing progressively into a barrier ramps up, and that ramp is
    the satellite's to judge (its hit latched for ``ufs.hold_ms``). Without a satellite, with it
    faulted or its path off, the central paths judge the ramp too: the rise is not asked."""

    enabled: bool = flag("the soft-then-stiff path takes part in the fire decision")
    window_ms: float = param("ms", 0.5, 50.0, "average whose minimum is the plateau level")
    plateau_ms: float = param("ms", 0.5, 100.0, "how long the plateau must have lasted")
    gap_ms: float = param("ms", 0.0, 50.0, "how long ago the plateau window ends")
    short_ms: float = param("ms", 0.5, 50.0, "short average compared with sts_stiff_g")


@dataclass(frozen=True)
@shipped("ufs")
class Ufs:
    """Upfront-satellite path: the satellite's delta-V over the trailing ``window_ms`` (the
    crush zone's velocity change: large and early when the front meets a stiff obstacle at
    speed) reaches ``ufs_dv_kmh`` while the central delta-V has reached ``ufs_min_dv_kmh`` (the
    body itself is slowing: a deer or a curb hitting the front end alone is not a crash). Runs
    only with a fitted, healthy satellite; the other paths are the central-only calibration.

    A hit (a trusted satellite sample whose window reached ``ufs_dv_kmh``) stays latched for
    ``hold_ms``: the crush zone's shock comes first, often before the body's deceleration has
    woken the module, and the body's delta-V confirms it milliseconds later."""

    enabled: bool = flag("the upfront-satellite path takes part in the fire decision")
    window_ms: float = param("ms", 0.5, 50.0, "window of the satellite's delta-V")
    hold_ms: float = param("ms", 0.5, 100.0, "how long a satellite hit stays latched")


@dataclass(frozen=True)
@shipped("guard")
class Guard:
    enabled: bool = flag("the curve-length abuse guard may block a fire")
    window_ms: float = param("ms", 1.0, 100.0, "window of the excess curve length")
    kappa_g_per_ms: float = param("g/ms", 0.05, 100.0, "slope scale D of a curve segment")


@dataclass(frozen=True)
@shipped("safing")
class Safing:
    bias_g: float = param("g", 0.0, 20.0, "bias of the safing integrator")
    dv_kmh: float = param("km/h", 0.1, 30.0, "integrator level that arms safing")
    dwell_ms: float = param("ms", 1.0, 500.0, "safing stays armed this long after")


@dataclass(frozen=True)
@shipped("stages")
class Stages:
    stage2_dv_kmh: float = param("km/h", 1.0, 200.0, "delta-V that fires the second stage")
    stage2_window_ms: float = param("ms", 1.0, 500.0, "second stage only this long after first")
    pretensioner_dv_kmh: float = param("km/h", 0.5, 100.0, "delta-V that fires the pretensioner")


@dataclass(frozen=True)
@shipped("side")
class Side:
    """Side-impact path, per side: the struck side's B-pillar satellite, read inboard-positive
    (the left one's -Y, the right one's +Y), reaches ``dv_kmh`` of delta-V over the trailing
    ``window_ms``, while safing is armed: the central Y sensor has read at least ``safing_g``
    inboard for that side within ``safing_dwell_ms``. Fires that side's thorax bag and curtain.
    The satellites' offsets track while the path is asleep (no satellite at ``wake_g`` for
    ``awake_ms``)."""

    enabled: bool = flag("the side-impact path may fire the side bags and curtains")
    window_ms: float = param("ms", 0.5, 50.0, "window of the satellite's delta-V")
    dv_kmh: float = param("km/h", 0.5, 100.0, "satellite window delta-V that fires its side")
    safing_g: float = param("g", 0.2, 40.0, "central Y inboard level that arms the side's safing")
    safing_dwell_ms: float = param("ms", 1.0, 500.0, "safing stays armed this long after")
    wake_g: float = param("g", 0.5, 100.0, "satellite level that wakes the side path")
    awake_ms: float = param("ms", 5.0, 1000.0, "the side path stays awake this long after")


@dataclass(frozen=True)
@shipped("door")
class Door:
    """Door-pressure path, per side, where a door pressure sensor is fitted: the door cavity's
    pressure rising by ``rise_kpa`` within ``window_ms`` (the outer skin pushed in fast: a
    crash, not a slow push, a ball or a slam's flex), with the pressure itself that far above
    ambient, on trusted samples only (the window's oldest too), for ``hold_ms`` on end (a glitch
    is one sample), arms it for ``dwell_ms``; armed, it fires
    that side's thorax bag and curtain once the same side's B-pillar satellite confirms: its
    window delta-V (the side path's window) has reached ``sat_dv_kmh``. Two independent
    sensors agree, so the central Y is not asked (it reads a pole crash too late). The doors'
    offsets (the ambient pressure) track while the side path sleeps."""

    enabled: bool = flag("the door-pressure path may fire the side bags and curtains")
    window_ms: float = param("ms", 0.5, 10.0, "window of the door pressure's rise")
    rise_kpa: float = param("kPa", 0.5, 50.0, "pressure rise within the window that arms it")
    hold_ms: float = param(
        "ms", 0.5, 5.0, "the rise, and a pressure of as much above ambient, hold this long"
    )
    dwell_ms: float = param("ms", 1.0, 100.0, "the path stays armed this long after")
    sat_dv_kmh: float = param("km/h", 0.1, 100.0, "satellite window delta-V that confirms")


@dataclass(frozen=True)
@shipped("rollover")
class Rollover:
    """Rollover path: the roll angle integrated from the roll rate (its offset tracked at rest,
    the angle leaking away with ``angle_leak_s``: a gyro drifts) against the energy criterion of
    the rigid vehicle (the primer: critical roll rate p_c(phi) from track, CG height and roll
    gyration, times ``rate_margin``, at least ``rate_floor_dps``), or the angle reaching
    ``angle_fire_deg`` while still rolling; safing: lateral or vertical acceleration off rest
    within ``safing_dwell_ms``. Fires both curtains and the rollover pretensioners."""

    enabled: bool = flag("the rollover path may fire the curtains and pretensioners")
    track_m: float = param("m", 0.8, 3.0, "track width T of the vehicle")
    cg_height_m: float = param("m", 0.2, 2.0, "CG height H of the vehicle")
    roll_gyration_m: float = param("m", 0.1, 2.0, "roll radius of gyration K about the CG")
    rate_margin: float = param("-", 0.5, 3.0, "fire above rate_margin * p_c(phi)")
    rate_floor_dps: float = param("deg/s", 0.0, 300.0, "never fire below this roll rate")
    min_angle_deg: float = param(
        "deg", 0.0, 30.0, "never fire below this roll angle (a fall-back's landing, gyro drift)"
    )
    angle_fire_deg: float = param("deg", 10.0, 80.0, "roll angle that fires while rolling on")
    angle_leak_s: float = param("s", 0.5, 60.0, "time constant of the roll angle's leak")
    leak_below_dps: float = param(
        "deg/s", 0.5, 100.0, "the angle leaks only while the roll rate is below this"
    )
    rest_dps: float = param("deg/s", 0.1, 50.0, "roll rate below which the vehicle may be at rest")
    rest_g: float = param("g", 0.01, 2.0, "Y and Z off their offsets below this at rest")
    rest_ms: float = param("ms", 1.0, 5000.0, "at rest this long: the gyro's offset tracks")
    safing_y_g: float = param("g", 0.05, 20.0, "lateral level that arms rollover safing")
    safing_z_g: float = param("g", 0.05, 20.0, "vertical change that arms rollover safing")
    safing_dwell_ms: float = param("ms", 10.0, 10_000.0, "rollover safing stays armed this long")


# 40 g: a threshold above what any crash averages over a window is a switch-off, not a threshold
MWA_SWITCH_OFF_G = 40.0


@dataclass(frozen=True)
@shipped("thresholds.unbelted")
class Thresholds:
    """The belt-dependent thresholds; each is named after its path (``<path>_...``)."""

    mwa_table_g: tuple[float, ...] = param(
        "g",
        0.5,
        MWA_SWITCH_OFF_G,
        "MWA threshold at each breakpoint, linear in between, constant beyond",
    )
    # the central-only table is the fallback's; a judging satellite takes the ramps it sees
    mwa_sat_scale: float = param(
        "x", 1.0, 4.0, "MWA table times this where the upfront satellite judges"
    )
    red_slope_g: float = param("g", 0.0, 40.0, "RED line slope k: fires when dv^2/2 - k d >= e0")
    red_e0_j_per_kg: float = param("J/kg", 0.01, 50.0, "RED line offset e0")
    # from 10: the library's pothole reaches 12 kW/(kg s) and its rough road 27, crashes of 30
    # mph and more 880-1500; the shipped 145-154 written in MW/(kg s) (0.145) read 1000 times
    # low and fired every 8 mph crash (helper 29)
    few_prd_kw_per_kg_s: float = param("kW/(kg s)", 10.0, 10_000.0, "FEW power-rate threshold")
    few_min_dv_kmh: float = param("km/h", 0.0, 100.0, "FEW fires only above this delta-V")
    bit_bias_g: float = param("g", 0.0, 40.0, "eBIT integrator bias")
    bit_dv_kmh: float = param("km/h", 0.1, 40.0, "eBIT integrator level that fires")
    sts_plateau_g: float = param("g", 0.0, 40.0, "STS plateau level to reach")
    sts_stiff_g: float = param("g", 0.5, 40.0, "STS short average to reach")
    # the path judges the early part of an event only
    sts_max_dv_kmh: float = param("km/h", 0.1, 200.0, "STS fires only below this delta-V")
    sts_rise_g: float = param(
        "g", 0.0, 40.0, "STS short average's rise over the plateau's newest average (satellite)"
    )
    ufs_dv_kmh: float = param("km/h", 0.5, 200.0, "upfront satellite's window delta-V to reach")
    ufs_min_dv_kmh: float = param("km/h", 0.0, 100.0, "UFS fires only above this central delta-V")
    guard_base_g: float = param("g", 0.0, 10_000.0, "guard limit at zero delta-V")
    guard_slope_g_per_kmh: float = param("g/(km/h)", 0.0, 1000.0, "guard limit slope")


def _shipped_belted() -> Thresholds:
    table = shipped_table("thresholds.belted")
    return Thresholds(**{k: typed(a, table[k]) for k, a in Thresholds.__annotations__.items()})


def _section(cls):
    return field(default_factory=cls, metadata={"section": True})


@dataclass(frozen=True)
class Calibration:
    name: str = SHIPPED["name"]
    module: Module = _section(Module)
    offset: Offset = _section(Offset)
    wakeup: Wakeup = _section(Wakeup)
    # the crash paths' sections, in the order of the path registry (sensing.paths)
    mwa: Mwa = _section(Mwa)
    red: Red = _section(Red)
    few: Few = _section(Few)
    bit: Bit = _section(Bit)
    sts: Sts = _section(Sts)
    ufs: Ufs = _section(Ufs)
    guard: Guard = _section(Guard)
    safing: Safing = _section(Safing)
    stages: Stages = _section(Stages)
    side: Side = _section(Side)
    door: Door = _section(Door)
    rollover: Rollover = _section(Rollover)
    unbelted: Thresholds = field(default_factory=Thresholds)
    belted: Thresholds = field(default_factory=_shipped_belted)
    # sections of registered paths that have no field above ((name, section) pairs): a path
    # added through the registry alone; empty for the shipped paths (and absent from the TOML)
    extra_paths: tuple = field(default_factory=lambda: _extra_defaults())

    def thresholds(self, belted: bool) -> Thresholds:
        return self.belted if belted else self.unbelted

    def section(self, name: str):
        """A table by name: a field, or a registered path's section kept in ``extra_paths``."""
        if name in _FIELD_SECTIONS:
            return getattr(self, name)
        for n, sec in self.extra_paths:
            if n == name:
                return sec
        raise KeyError(name)

    def samples(self, ms: float) -> int:
        """A duration in ms as a whole number of module samples (at least 1)."""
        return max(1, int(round(ms * self.module.fs_hz / 1000.0)))

    def delay_samples(self, ms: float) -> int:
        """A delay in ms as a whole number of module samples (0 allowed)."""
        return int(round(ms * self.module.fs_hz / 1000.0))

    # ---- TOML -------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("extra_paths")
        out = {"name": d.pop("name")}
        out["thresholds"] = {"unbelted": d.pop("unbelted"), "belted": d.pop("belted")}
        out.update(d)
        for n, sec in self.extra_paths:
            out[n] = asdict(sec)
        return out

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())

    def save(self, path: str | Path) -> None:
        Path(path).write_text(self.to_toml())

    def sha256(self) -> str:
        """Hash of the canonical TOML: what a report quotes to identify the calibration."""
        return hashlib.sha256(self.to_toml().encode()).hexdigest()

    def with_threshold(self, belt: str, **changes) -> Calibration:
        return replace(self, **{belt: replace(getattr(self, belt), **changes)})

    def with_section(self, name: str, sec) -> Calibration:
        if name in _FIELD_SECTIONS:
            return replace(self, **{name: sec})
        extra = tuple((n, sec if n == name else s) for n, s in self.extra_paths)
        return replace(self, extra_paths=extra)

    def only_paths(self, *paths: str) -> Calibration:
        """This calibration with only the named crash paths enabled (to study one path)."""
        names = crash_paths()
        unknown = set(paths) - set(names)
        if unknown:
            raise ValueError(f"unknown paths {sorted(unknown)} (known: {', '.join(names)})")
        cal = self
        for p in names:
            cal = cal.with_section(p, replace(cal.section(p), enabled=p in paths))
        return cal


_FIELD_SECTIONS = {
    f.name: f.default_factory for f in fields(Calibration) if f.metadata.get("section")
}


def crash_paths() -> tuple[str, ...]:
    """The crash paths' names, in registry order (the sections with an ``enabled`` switch)."""
    from .paths import path_names  # the registry imports this module's section classes

    return path_names()


def _extra_defaults() -> tuple:
    from .paths import registered

    return tuple((p.name, p.section()) for p in registered() if p.name not in _FIELD_SECTIONS)


def sections() -> dict[str, type]:
    """Every table but the thresholds, in file order, with its section class."""
    from .paths import registered

    out = dict(_FIELD_SECTIONS)
    for p in registered():
        if p.name in out and out[p.name] is not p.section:
            raise TypeError(f"path {p.name}: Calibration.{p.name} is not its section class")
        out.setdefault(p.name, p.section)
    return out


def schema() -> dict[str, FieldSpec]:
    """Every key of a calibration file, dotted, with its unit, range and doc."""
    out = {}
    for name, cls in sections().items():
        out |= {f"{name}.{k}": s for k, s in field_specs(cls).items()}
    for belt in BELTS:
        out |= {f"thresholds.{belt}.{k}": s for k, s in field_specs(Thresholds).items()}
    return out


def key_spec(key: str) -> FieldSpec:
    """The spec of a dotted key (``mwa.window_ms``, ``thresholds.belted.red_slope_g``) or of a
    threshold by its bare name (``red_slope_g``, ``mwa_table_g[2]``)."""
    key = key.split("[")[0]
    if "." not in key:
        return field_specs(Thresholds)[key]
    return schema()[key]


def calibration_from_dict(data: dict) -> Calibration:
    if not isinstance(data, dict):
        raise CalibrationError("<root>", "must be a table")
    secs = sections()
    allowed = {"name", "thresholds", *secs}
    for k in data:
        if k not in allowed:
            raise CalibrationError(k, f"unknown section (known: {', '.join(sorted(allowed))})")
    kw = {"name": coerce("name", data.get("name", "unnamed"), "")}
    extra = []
    for name, cls in secs.items():
        if name not in data:
            raise CalibrationError(name, "section missing")
        sec = check_section(cls, data[name], name)
        if name in _FIELD_SECTIONS:
            kw[name] = sec
        else:
            extra.append((name, sec))
    th = data.get("thresholds")
    if not isinstance(th, dict):
        raise CalibrationError("thresholds", "section missing")
    for k in th:
        if k not in BELTS:
            raise CalibrationError(
                f"thresholds.{k}", f"unknown belt status (known: {', '.join(BELTS)})"
            )
    for belt in BELTS:
        if belt not in th:
            raise CalibrationError(f"thresholds.{belt}", "section missing")
        kw[belt] = check_section(Thresholds, th[belt], f"thresholds.{belt}")
    cal = Calibration(**kw, extra_paths=tuple(extra))
    _check_across(cal)
    return cal


def _check_across(cal: Calibration) -> None:
    """The rules between fields (each field's own range is checked by its section)."""
    bp = cal.mwa.dv_breakpoints_kmh
    if len(bp) > MWA_MAX_POINTS:
        raise CalibrationError(
            "mwa.dv_breakpoints_kmh", f"{len(bp)} points; at most {MWA_MAX_POINTS}"
        )
    if any(b2 <= b1 for b1, b2 in zip(bp, bp[1:], strict=False)):
        raise CalibrationError("mwa.dv_breakpoints_kmh", "must increase strictly")
    if any(b2 - b1 < MWA_MIN_STEP_KMH for b1, b2 in zip(bp, bp[1:], strict=False)):
        # closer points fall on one integer delta-V count in the firmware (a zero-width segment)
        raise CalibrationError(
            "mwa.dv_breakpoints_kmh", f"points must be at least {MWA_MIN_STEP_KMH} km/h apart"
        )
    for belt in BELTS:
        if len(getattr(cal, belt).mwa_table_g) != len(bp):
            raise CalibrationError(
                f"thresholds.{belt}.mwa_table_g", f"needs {len(bp)} values, one per breakpoint"
            )
    if cal.few.window_ms * cal.module.fs_hz / 1000.0 < 2 * cal.few.n_terms:
        raise CalibrationError("few.window_ms", "window holds too few samples for n_terms")
    _check_reach(cal)
    _check_lateral(cal)
    names = crash_paths()
    if not any(cal.section(p).enabled for p in names):
        # a module that can never deploy; Calibration.only_paths() still builds one for studies
        raise CalibrationError(
            ", ".join(f"{p}.enabled" for p in names),
            "every crash path is disabled: the module could never deploy; enable at least one",
        )


def largest_reading(range_g: float, bits: int) -> float:
    """The largest value a ``bits``-bit sensor of +/-``range_g`` full scale reads: its top
    count (2**(bits-1) - 1) times its LSB, one LSB short of the full scale (a level between
    the two is as unreachable as one beyond)."""
    return ((1 << (bits - 1)) - 1) * 2.0 * range_g / (1 << bits)


def window_reach_kmh(range_g: float, bits: int, n: int, fs_hz: float) -> float:
    """The largest delta-V (km/h) a window sum of ``n`` samples at ``fs_hz`` reads: every
    sample at the sensor's largest reading."""
    return largest_reading(range_g, bits) * G0 * n / fs_hz * 3.6


def _central_levels(cal: Calibration) -> list[tuple[str, float]]:
    """(key, g) of every level the central accelerometer must read for something to happen,
    the belt-dependent ones under their ``thresholds.<belt>`` keys. The MWA table's switch-off
    value (``MWA_SWITCH_OFF_G``) is meant to be unreachable."""
    levels = [("wakeup.threshold_g", cal.wakeup.threshold_g), ("safing.bias_g", cal.safing.bias_g)]
    for belt in BELTS:
        th = getattr(cal, belt)
        pre = f"thresholds.{belt}"
        if cal.mwa.enabled:
            levels += [
                (f"{pre}.mwa_table_g[{i}]", v)
                for i, v in enumerate(th.mwa_table_g)
                if v < MWA_SWITCH_OFF_G
            ]
        if cal.bit.enabled:
            levels.append((f"{pre}.bit_bias_g", th.bit_bias_g))
        if cal.sts.enabled:
            levels += [
                (f"{pre}.sts_plateau_g", th.sts_plateau_g),
                (f"{pre}.sts_stiff_g", th.sts_stiff_g),
            ]
            if cal.ufs.enabled:
                # the rise is over the plateau's newest average, itself at least sts_plateau_g:
                # the short average must read plateau + rise (asked only where the satellite
                # judges, so only with the UFS path on)
                levels.append(
                    (f"{pre}.sts_plateau_g + {pre}.sts_rise_g", th.sts_plateau_g + th.sts_rise_g)
                )
    if cal.side.enabled:
        levels.append(("side.safing_g", cal.side.safing_g))
    if cal.rollover.enabled:
        # Z is read as a change from its rest offset: checked against the full scale of a
        # sensor at rest at 0 g, the conservative side of gravity's 1 g
        levels += [
            ("rollover.safing_y_g", cal.rollover.safing_y_g),
            ("rollover.safing_z_g", cal.rollover.safing_z_g),
        ]
    return levels


def _check_reach(cal: Calibration) -> None:
    """Every level the central accelerometer and the upfront satellite must read, against what
    they can read, as ``_check_lateral`` does for the side: a level the sensor cannot reach
    switches its path (or the wake-up, or the safing) off without saying so (helper 29:
    module.range_g = 10 passed, and MWA and eBIT never fired; helper 36: a 0.5 ms UFS window
    cannot reach 11.1 km/h at the satellite's 480 g, and the UFS path was silently off)."""
    from .sensor import UPFRONT_SENSOR

    m = cal.module
    top_g = largest_reading(m.range_g, m.bits)
    for key, v in _central_levels(cal):
        if v >= top_g:
            raise CalibrationError(
                f"module.range_g, {key}",
                f"{v:g} g is not below the central accelerometer's largest reading "
                f"{top_g:.4g} g ({m.range_g:g} g full scale, module.range_g, {m.bits} bit): "
                "it could never be reached",
            )
    if not cal.ufs.enabled:
        return
    n = cal.samples(cal.ufs.window_ms)
    u = UPFRONT_SENSOR
    reach_kmh = window_reach_kmh(u.range_g, u.bits, n, m.fs_hz)
    for belt in BELTS:
        v = getattr(cal, belt).ufs_dv_kmh
        if v >= reach_kmh:
            raise CalibrationError(
                f"ufs.window_ms, thresholds.{belt}.ufs_dv_kmh",
                f"{v:g} km/h is beyond what the upfront satellite can read in {n} samples "
                f"(ufs.window_ms {cal.ufs.window_ms:g}): {reach_kmh:.2f} km/h at its "
                f"{u.range_g:g} g, {u.bits} bit full scale; the UFS path could never fire",
            )


# K / T: a box of the track's width T and a height h of 0.2-1.3 T gives 0.29-0.52; with margin
ROLL_GYRATION_PER_TRACK = (0.2, 0.7)


def _check_lateral(cal: Calibration) -> None:
    """The side and rollover sections against the hardware and each other: a threshold no
    sensor can reach would switch a path off without saying so."""
    from .sensor import GYRO_SENSOR, SIDE_SENSOR

    sd, ro = cal.side, cal.rollover
    n = cal.samples(sd.window_ms)
    reach_kmh = SIDE_SENSOR.range_g * G0 * n / cal.module.fs_hz * 3.6
    if sd.dv_kmh >= reach_kmh:
        raise CalibrationError(
            "side.dv_kmh",
            f"{sd.dv_kmh} km/h is beyond what the satellite can read in {n} samples "
            f"({reach_kmh:.2f} km/h at its {SIDE_SENSOR.range_g:g} g full scale)",
        )
    door_reach_kmh = window_reach_kmh(SIDE_SENSOR.range_g, SIDE_SENSOR.bits, n, cal.module.fs_hz)
    if cal.door.enabled and cal.door.sat_dv_kmh >= door_reach_kmh:
        # the door path's confirmation is the side satellite's window sum over side.window_ms
        raise CalibrationError(
            "door.sat_dv_kmh",
            f"{cal.door.sat_dv_kmh:g} km/h is beyond what the side satellite can read in {n} "
            f"samples (side.window_ms {sd.window_ms:g}): {door_reach_kmh:.2f} km/h at its "
            f"{SIDE_SENSOR.range_g:g} g, {SIDE_SENSOR.bits} bit full scale; the door path could "
            "never fire",
        )
    if ro.rate_floor_dps >= GYRO_SENSOR.range_g:
        raise CalibrationError(
            "rollover.rate_floor_dps",
            f"{ro.rate_floor_dps} deg/s is not below the gyro's {GYRO_SENSOR.range_g:g} deg/s",
        )
    k_per_t = ro.roll_gyration_m / ro.track_m
    if not ROLL_GYRATION_PER_TRACK[0] <= k_per_t <= ROLL_GYRATION_PER_TRACK[1]:
        # a body's roll radius of gyration is about sqrt((T^2 + h^2) / 12) for a box of width
        # T and height h: 0.3-0.45 T for cars and SUVs; 0.6 m written in feet (1.97) passed
        # the 0.1-2.0 m range and halved the critical roll rate (helper 36)
        lo, hi = ROLL_GYRATION_PER_TRACK
        raise CalibrationError(
            "rollover.roll_gyration_m, rollover.track_m",
            f"K = {ro.roll_gyration_m:g} m is {k_per_t:.2f} times the track {ro.track_m:g} m; "
            f"a vehicle's roll radius of gyration is {lo:g} to {hi:g} times its track (a box of "
            "the track's width: sqrt((T^2 + h^2) / 12)); a length in feet or inches?",
        )
    theta_c_deg = math.degrees(math.atan(ro.track_m / (2.0 * ro.cg_height_m)))
    if ro.min_angle_deg >= ro.angle_fire_deg:
        raise CalibrationError(
            "rollover.min_angle_deg",
            f"{ro.min_angle_deg} deg is not below angle_fire_deg {ro.angle_fire_deg} deg",
        )
    if ro.angle_fire_deg >= theta_c_deg:
        # at the stability angle it is too late: the primer's required time
        raise CalibrationError(
            "rollover.angle_fire_deg",
            f"{ro.angle_fire_deg} deg is not below the vehicle's static stability angle "
            f"{theta_c_deg:.2f} deg (atan(T / 2H))",
        )


def loads_calibration(text: str, source: str = "<string>") -> Calibration:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise CalibrationError("<file>", f"{source}: not valid TOML: {e}") from None
    return calibration_from_dict(data)


def load_calibration(path: str | Path | None = None) -> Calibration:
    """Load a calibration TOML; ``None`` gives the default shipped in the package (the TOML
    parsed once at import, ``sensing.calschema.SHIPPED``, validated here)."""
    if path is None:
        return calibration_from_dict(SHIPPED)
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise CalibrationError("<file>", f"cannot read {p}: {e}") from None
    return loads_calibration(text, str(p))
