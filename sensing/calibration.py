"""The calibration: every threshold and window of the discrimination algorithm, in one object.

Read from and written to TOML; validated on load, a bad value names its dotted key
(``thresholds.unbelted.mwa_base_g``). The firmware model reads the same file and converts it to
integer thresholds once, at load.

Layout (units in the names)::

    [module]      fs_hz, range_g, bits                    the sensor/ADC the algorithm runs on
    [offset]      gain_shift                              offset tracker while asleep: alpha = 2**-shift
    [wakeup]      threshold_g, max_awake_ms, quiet_g, quiet_ms
    [mwa]         enabled, window_ms, dv_breakpoints_kmh (the threshold table's delta-V points)
    [red]         enabled
    [few]         enabled, window_ms, n_terms, require_soft_then_stiff
    [bit]         enabled
    [sts]         enabled, window_ms, plateau_ms, gap_ms, short_ms (the soft-then-stiff path)
    [guard]       enabled, window_ms, kappa_g_per_ms
    [safing]      bias_g, dv_kmh, dwell_ms
    [stages]      stage2_dv_kmh, stage2_window_ms, pretensioner_dv_kmh
    [thresholds.unbelted] / [thresholds.belted]   the belt-status-dependent thresholds:
                  mwa_table_g (g at each breakpoint: a velocity-dependent threshold table),
                  red_slope_g, red_e0_j_per_kg,
                  few_prd_kw_per_kg_s, few_min_dv_kmh,
                  bit_bias_g, bit_dv_kmh,
                  sts_plateau_g, sts_stiff_g, sts_max_dv_kmh,
                  guard_base_g, guard_slope_g_per_kmh
"""

from __future__ import annotations

import hashlib
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from importlib import resources
from pathlib import Path

import tomli_w

from .errors import CalibrationError

BELTS = ("unbelted", "belted")
CRASH_PATHS = ("mwa", "red", "few", "bit", "sts")  # the sections with an ``enabled`` switch


@dataclass(frozen=True)
class Module:
    fs_hz: float = 2000.0
    range_g: float = 120.0
    bits: int = 12


@dataclass(frozen=True)
class Offset:
    gain_shift: int = 8  # alpha = 1/256: derived from the Kalman steady state (sensing.kalman)


@dataclass(frozen=True)
class Wakeup:
    threshold_g: float = 3.0
    max_awake_ms: float = 150.0
    quiet_g: float = 1.0
    quiet_ms: float = 20.0


MWA_BREAKPOINTS_KMH = (0.0, 2.0, 4.0, 6.0, 8.0, 12.0, 16.0)
MWA_MAX_POINTS = 32
# 1 km/h: Part 563's delta-V resolution, and above the coarsest module's delta-V count (0.55 km/h
# at 500 Hz, 8 bit, 1000 g)
MWA_MIN_STEP_KMH = 1.0


@dataclass(frozen=True)
class Mwa:
    enabled: bool = True
    window_ms: float = 10.0
    # the delta-V points of the threshold table; the thresholds (g) are per belt status
    dv_breakpoints_kmh: tuple[float, ...] = MWA_BREAKPOINTS_KMH


@dataclass(frozen=True)
class Red:
    enabled: bool = True


@dataclass(frozen=True)
class Few:
    enabled: bool = True
    window_ms: float = 16.0
    n_terms: int = 4
    require_soft_then_stiff: bool = False


@dataclass(frozen=True)
class Bit:
    enabled: bool = True


@dataclass(frozen=True)
class Sts:
    """Soft-then-stiff (stiffening) path: the ``window_ms`` average has stayed at or above
    ``sts_plateau_g`` for ``plateau_ms``, ending ``gap_ms`` ago, and the ``short_ms`` average
    now reaches ``sts_stiff_g``, while delta-V is still below ``sts_max_dv_kmh``."""

    enabled: bool = True
    window_ms: float = 4.0
    plateau_ms: float = 8.0
    gap_ms: float = 1.0
    short_ms: float = 0.5


@dataclass(frozen=True)
class Guard:
    enabled: bool = True
    window_ms: float = 10.0
    kappa_g_per_ms: float = 1.0


@dataclass(frozen=True)
class Safing:
    bias_g: float = 1.0
    dv_kmh: float = 0.8
    dwell_ms: float = 50.0


@dataclass(frozen=True)
class Stages:
    stage2_dv_kmh: float = 30.0
    stage2_window_ms: float = 40.0
    pretensioner_dv_kmh: float = 5.0


@dataclass(frozen=True)
class Thresholds:
    # MWA threshold (g) at each of mwa.dv_breakpoints_kmh, linear in between, constant beyond
    mwa_table_g: tuple[float, ...] = (14.0, 13.0, 10.5, 7.5, 8.5, 10.0, 11.0)
    red_slope_g: float = 8.0
    red_e0_j_per_kg: float = 3.0
    few_prd_kw_per_kg_s: float = 60.0
    few_min_dv_kmh: float = 3.0
    bit_bias_g: float = 5.0
    bit_dv_kmh: float = 6.0
    sts_plateau_g: float = 2.0
    sts_stiff_g: float = 12.0
    sts_max_dv_kmh: float = 10.0  # the path judges the early part of an event only
    guard_base_g: float = 60.0
    guard_slope_g_per_kmh: float = 5.0


@dataclass(frozen=True)
class Calibration:
    name: str = "unnamed"
    module: Module = field(default_factory=Module)
    offset: Offset = field(default_factory=Offset)
    wakeup: Wakeup = field(default_factory=Wakeup)
    mwa: Mwa = field(default_factory=Mwa)
    red: Red = field(default_factory=Red)
    few: Few = field(default_factory=Few)
    bit: Bit = field(default_factory=Bit)
    sts: Sts = field(default_factory=Sts)
    guard: Guard = field(default_factory=Guard)
    safing: Safing = field(default_factory=Safing)
    stages: Stages = field(default_factory=Stages)
    unbelted: Thresholds = field(default_factory=Thresholds)
    belted: Thresholds = field(default_factory=Thresholds)

    def thresholds(self, belted: bool) -> Thresholds:
        return self.belted if belted else self.unbelted

    def samples(self, ms: float) -> int:
        """A duration in ms as a whole number of module samples (at least 1)."""
        return max(1, int(round(ms * self.module.fs_hz / 1000.0)))

    def delay_samples(self, ms: float) -> int:
        """A delay in ms as a whole number of module samples (0 allowed)."""
        return int(round(ms * self.module.fs_hz / 1000.0))

    # ---- TOML -------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = asdict(self)
        out = {"name": d.pop("name")}
        out["thresholds"] = {"unbelted": d.pop("unbelted"), "belted": d.pop("belted")}
        out.update(d)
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

    def only_paths(self, *paths: str) -> Calibration:
        """This calibration with only the named crash paths enabled (to study one path)."""
        unknown = set(paths) - set(CRASH_PATHS)
        if unknown:
            raise ValueError(f"unknown paths {sorted(unknown)} (known: {', '.join(CRASH_PATHS)})")
        return replace(
            self, **{p: replace(getattr(self, p), enabled=p in paths) for p in CRASH_PATHS}
        )


_SECTIONS = {
    "module": Module,
    "offset": Offset,
    "wakeup": Wakeup,
    "mwa": Mwa,
    "red": Red,
    "few": Few,
    "bit": Bit,
    "sts": Sts,
    "guard": Guard,
    "safing": Safing,
    "stages": Stages,
}

# (minimum, maximum) for numeric fields; a value outside is a CalibrationError naming the key
_RANGES = {
    "module.fs_hz": (500.0, 20_000.0),
    "module.range_g": (10.0, 1000.0),
    "module.bits": (8, 16),
    "offset.gain_shift": (2, 16),
    "wakeup.threshold_g": (1.0, 20.0),
    "wakeup.max_awake_ms": (20.0, 1000.0),
    "wakeup.quiet_g": (0.0, 20.0),
    "wakeup.quiet_ms": (1.0, 500.0),
    "mwa.window_ms": (1.0, 50.0),
    # delta-V points of the MWA table: 0 (at rest) up to 200 km/h, beyond any crash's delta-V
    "mwa.dv_breakpoints_kmh": (0.0, 200.0),
    "few.window_ms": (2.0, 64.0),
    "few.n_terms": (1, 8),
    "sts.window_ms": (0.5, 50.0),
    "sts.plateau_ms": (0.5, 100.0),
    "sts.gap_ms": (0.0, 50.0),
    "sts.short_ms": (0.5, 50.0),
    "guard.window_ms": (1.0, 100.0),
    "guard.kappa_g_per_ms": (0.05, 100.0),
    "safing.bias_g": (0.0, 20.0),
    "safing.dv_kmh": (0.1, 30.0),
    "safing.dwell_ms": (1.0, 500.0),
    "stages.stage2_dv_kmh": (1.0, 200.0),
    "stages.stage2_window_ms": (1.0, 500.0),
    "stages.pretensioner_dv_kmh": (0.5, 100.0),
}
_THRESHOLD_RANGES = {
    # 40 g: a threshold above what any crash averages over a window is a switch-off, not a threshold
    "mwa_table_g": (0.5, 40.0),
    "red_slope_g": (0.0, 40.0),
    "red_e0_j_per_kg": (0.01, 50.0),
    "few_prd_kw_per_kg_s": (0.1, 10_000.0),
    "few_min_dv_kmh": (0.0, 100.0),
    "bit_bias_g": (0.0, 40.0),
    "bit_dv_kmh": (0.1, 40.0),
    "sts_plateau_g": (0.0, 40.0),
    "sts_stiff_g": (0.5, 40.0),
    "sts_max_dv_kmh": (0.1, 200.0),
    "guard_base_g": (0.0, 10_000.0),
    "guard_slope_g_per_kmh": (0.0, 1000.0),
}


def _coerce(key: str, value, default):
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise CalibrationError(key, f"must be true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise CalibrationError(key, f"must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise CalibrationError(key, f"must be a number, got {value!r}")
        try:
            v = float(value)
        except OverflowError:  # an int beyond any float (from a dict; TOML caps at 64 bits)
            raise CalibrationError(key, f"must be finite, got {value!r}") from None
        if v != v or v in (float("inf"), float("-inf")):
            raise CalibrationError(key, "must be finite")
        return v
    if isinstance(default, tuple):
        if not isinstance(value, list | tuple) or not value:
            raise CalibrationError(key, f"must be a non-empty list of numbers, got {value!r}")
        return tuple(_coerce(f"{key}[{i}]", v, 0.0) for i, v in enumerate(value))
    if isinstance(default, str):
        if not isinstance(value, str):
            raise CalibrationError(key, f"must be a string, got {value!r}")
        return value
    raise CalibrationError(key, "unsupported type")  # pragma: no cover


def _numeric(default) -> bool:
    if isinstance(default, tuple):
        return True
    return isinstance(default, int | float) and not isinstance(default, bool)


def _section(cls, data, prefix: str, ranges: dict):
    if not isinstance(data, dict):
        raise CalibrationError(prefix, "must be a table")
    known = {f.name: f for f in fields(cls)}
    for k in data:
        if k not in known:
            raise CalibrationError(f"{prefix}.{k}", f"unknown key (known: {', '.join(known)})")
    defaults = cls()
    values = {}
    for name in known:
        key = f"{prefix}.{name}"
        if name not in data:
            raise CalibrationError(key, "missing")
        default = getattr(defaults, name)
        v = _coerce(key, data[name], default)
        lo_hi = ranges.get(key) or ranges.get(name)
        if lo_hi is None and _numeric(default):
            # every number must have a range: a field without one is never checked (that is how
            # mwa.dv_breakpoints_kmh went unchecked); fail here rather than accept anything
            raise CalibrationError(key, "no range defined for this numeric key (a bug)")
        for item in v if isinstance(v, tuple) else (v,):
            if lo_hi and not (lo_hi[0] <= item <= lo_hi[1]):
                raise CalibrationError(key, f"{item} is outside {lo_hi[0]} .. {lo_hi[1]}")
        values[name] = v
    return cls(**values)


def calibration_from_dict(data: dict) -> Calibration:
    if not isinstance(data, dict):
        raise CalibrationError("<root>", "must be a table")
    allowed = {"name", "thresholds", *_SECTIONS}
    for k in data:
        if k not in allowed:
            raise CalibrationError(k, f"unknown section (known: {', '.join(sorted(allowed))})")
    kw = {"name": _coerce("name", data.get("name", "unnamed"), "")}
    for name, cls in _SECTIONS.items():
        if name not in data:
            raise CalibrationError(name, "section missing")
        kw[name] = _section(cls, data[name], name, _RANGES)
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
        kw[belt] = _section(Thresholds, th[belt], f"thresholds.{belt}", _THRESHOLD_RANGES)
    cal = Calibration(**kw)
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
    if not any(getattr(cal, p).enabled for p in CRASH_PATHS):
        # a module that can never deploy; Calibration.only_paths() still builds one for studies
        raise CalibrationError(
            ", ".join(f"{p}.enabled" for p in CRASH_PATHS),
            "every crash path is disabled: the module could never deploy; enable at least one",
        )
    return cal


def loads_calibration(text: str, source: str = "<string>") -> Calibration:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise CalibrationError("<file>", f"{source}: not valid TOML: {e}") from None
    return calibration_from_dict(data)


def load_calibration(path: str | Path | None = None) -> Calibration:
    """Load a calibration TOML; ``None`` loads the default shipped in the package."""
    if path is None:
        text = resources.files("sensing").joinpath("data/default_calibration.toml").read_text()
        return loads_calibration(text, "default_calibration.toml")
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise CalibrationError("<file>", f"cannot read {p}: {e}") from None
    return loads_calibration(text, str(p))
