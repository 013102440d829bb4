"""The book's crash-pulse approximations (Huang, *Vehicle Crash Mechanics*, ch. 2), in closed form.

A test pulse is conditioned as ``sensing.analysis.summarise`` does (bias removal, CFC60) and
reduced to four features, all from time zero (first contact):

* ``v0``: the impact speed, when the pulse states it and its delta-V reaches it; otherwise the
  maximum delta-V (a moving partner, an abuse event, a file without a speed: the rebound is then
  inside it, and said so in ``PulseFeatures.v0_basis``);
* ``tm``: the time of dynamic crush, where the delta-V first reaches ``v0`` (the vehicle stops
  against the barrier; ``sensing.kinematics.dynamic_crush``);
* ``C``: the dynamic crush, ``x(tm) = v0 tm - integral_0^tm dv dt`` (the vehicle's largest
  displacement relative to the barrier);
* ``tc``: the centroid time of the pulse up to ``tm``, ``integral t a dt / integral a dt``.

Integrating ``t a`` by parts gives ``integral_0^tm t a dt = v0 tm - integral_0^tm dv dt = C``, so
**``C = v0 tc``**: a shape with the test's delta-V that stops at its own end matches the crush
exactly when it matches the centroid time. Each fit below is that identity and a line or a
quadratic:

* ``asw``, average square wave: ``v0/tm`` for ``tm``; matches v0 and tm (its crush is
  ``v0 tm/2``);
* ``esw``, equivalent square wave: ``v0^2/(2C)`` for ``2C/v0``; matches v0 and C;
* ``tesw``, tipped equivalent square wave: ``a0 + (a1 - a0) t/tm`` on ``0..tm``; v0, C, tm;
* ``twa``, trapezoidal wave approximation: a ramp from 0 to A over ``te``, then A to ``tm``;
  v0, C, tm;
* ``bsa``, bi-slope approximation: 0 up to a peak A at ``tp``, down to 0 at ``tm``; v0, C, tm;
* ``halfsine``: ``A sin(pi t/T)``, ``T = 2C/v0`` (a symmetric pulse's centroid is its middle),
  ``A = pi v0/(2T)``; v0 and C;
* ``haversine``: ``A (1 - cos(2 pi t/T))/2``, ``T = 2C/v0``, ``A = 2 v0/T``; v0 and C.

Sources. The book's text is not at hand (see ``../shared/domain.md``). Its chapter 2 divides
the approximations into those with a non-zero initial deceleration (ASW, ESW, TESW) and those
with a zero one (the Fourier equivalent wave, the *Trapezoidal* Wave Approximation, the
Bi-Slope Approximation, the basic harmonic pulses): that list is from the chapter's opening in a
public copy. The conditions of ASW, ESW, TESW and the harmonic pulses are those the project's
issue 15 states for the book. The book's own equations for TWA and BSA could not be confirmed:
the shapes here are the simplest zero-initial ones that match v0, C and tm in closed form, and
are **(convention)**:

* TWA: ``a = A t/te`` for ``t < te``, ``A`` up to ``tm``. From ``A (tm - te/2) = v0`` and
  ``A (tm^2/2 - te^2/6) = C``: ``te^2 - 3 tc te + 3 tm (2 tc - tm) = 0``, the smaller root
  ``te = 6 tm (2 tc - tm) / (3 tc + sqrt(3 (3 tc - 2 tm)(tc - 2 tm)))``, ``A = v0/(tm - te/2)``.
  It exists for ``tm/2 <= tc <= 2 tm/3``.
* BSA: a triangle, ``A = 2 v0/tm``, peak time ``tp = 3 tc - tm`` (a triangle's centroid is the
  mean of its corners), rise slope ``A/tp``, fall slope ``-A/(tm - tp)``. It exists for
  ``tm/3 <= tc <= 2 tm/3``.

TESW, from ``(a0 + a1) tm/2 = v0`` and ``tm^2 (a0/6 + a1/3) = C``: ``a0 = 4 v0/tm - 6 C/tm^2``,
``a1 = 6 C/tm^2 - 2 v0/tm``. It needs ``a1 >= 0`` (``tc >= tm/3``): with ``a1 < 0`` the shape's
delta-V passes v0 before ``tm`` and its crush is no longer C. A pulse more back-loaded than a
rising triangle (``tc > 2 tm/3``: the library's pole and underride pulses) gets ``a0 < 0``, a
shape that still matches all three (its delta-V dips, then rises to v0 at ``tm`` and not before);
it is kept, and shows as a negative ``initial_g``.

A pulse outside a shape's range is an ``ApproximationError`` that says so. Deceleration is in g
(positive), times in ms and speeds in km/h in every public name; the closed forms work in SI.
Approximations are sampled as ``sensing.pulse.Pulse`` with the library's 20 ms lead-in; the
harmonic sled pulses of the book's 2.4.14 (``halfsine:SPEED_KMH:DURATION_MS``) come from here too.
"""

from __future__ import annotations

import logging
import math
import numbers
from dataclasses import asdict, dataclass, field, fields
from typing import ClassVar

import numpy as np

from .conditioning import RestedX, x_from_rest
from .errors import AcuError, InputOptionError
from .kinematics import G0, delta_v, dynamic_crush, required_time_to_fire, value_at_ms
from .library import DURATION_MS, FS_LIBRARY_HZ, LEAD_IN_MS, expected_class
from .pulse import Pulse, PulseMeta

log = logging.getLogger(__name__)

DV_TIMES_MS = (10, 15, 20, 30)  # the delta-V figures summarise reports
TAIL_MS = 50.0  # at least this much rest after an approximation's end
SPEED_MAX_KMH = 300.0  # the matrix spec's range for a speed
SLED_DURATION_MAX_MS = 1000.0
EDGE = 1e-9  # relative slack at the ends of a shape's range (a centroid of exactly tm/3 is one)
# a sampled shape's trapezoidal delta-V must be its own within this: a shape of a few samples
# is not the shape (a square's last sample adds half a sample of area: 1 % from 50 samples)
SAMPLED_DV_RTOL = 0.01
MIN_SAMPLES_PER_SHAPE = 50  # and it spans this many samples at least (5 ms at 10 kHz)


class ApproximationError(AcuError, ValueError):
    """An approximation that cannot be made: an unknown kind, a number that is not a finite
    positive value, or a pulse whose features the shape cannot match (one line, names it)."""


# ---- the features a fit matches ---------------------------------------------------------------


@dataclass(frozen=True)
class PulseFeatures:
    """What the approximations match, from the conditioned pulse (SI units)."""

    name: str
    v0_mps: float
    crush_m: float
    tm_s: float
    tc_s: float
    fs_hz: float
    cfc: float | None
    v0_basis: str  # "impact speed" or "maximum delta-V"
    accel_g: np.ndarray = field(repr=False, compare=False)  # conditioned, from time zero
    # the same from the rest before time zero: the source's figures (``summarise``'s)
    rest: RestedX | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "v0_kmh": self.v0_mps * 3.6,
            "v0_basis": self.v0_basis,
            "dynamic_crush_mm": self.crush_m * 1000.0,
            "t_dynamic_crush_ms": self.tm_s * 1000.0,
            "centroid_ms": self.tc_s * 1000.0,
            "cfc": self.cfc,
        }


def pulse_features(pulse: Pulse, cfc: float | None = 60) -> PulseFeatures:
    """v0, dynamic crush, its time and the centroid time of ``pulse``'s X channel after
    conditioning it as ``summarise`` does (``cfc=None``: no filter).

    :raises ApproximationError: the pulse has no delta-V, or no positive crush, to match.
    """
    rest = x_from_rest(pulse, cfc)
    a, fs = rest.from_time_zero, pulse.fs_hz
    dv = delta_v(a, fs)
    speed = pulse.meta.impact_speed_kmh
    if speed and dv.max() >= speed / 3.6:
        v0, basis = speed / 3.6, "impact speed"
    else:
        v0, basis = float(dv.max()), "maximum delta-V"
    name = pulse.meta.name
    if not v0 > 0:
        raise ApproximationError(f"{name}: no delta-V to approximate (maximum {v0 * 3.6:.2f} km/h)")
    crush_m, tm = dynamic_crush(a, fs, v0)  # never None: dv reaches v0 by the choice above
    if not (crush_m > 0 and tm > 0):
        raise ApproximationError(
            f"{name}: no dynamic crush to approximate ({crush_m * 1e3:.1f} mm)"
        )
    t = np.arange(a.size) / fs
    inside = t < tm
    tt = np.append(t[inside], tm)
    aa = np.append(a[inside], np.interp(tm, t, a))
    tc = float(np.trapezoid(tt * aa, tt) / np.trapezoid(aa, tt))
    return PulseFeatures(name, v0, float(crush_m), float(tm), tc, fs, cfc, basis, a, rest)


# ---- the shapes -------------------------------------------------------------------------------


def _ratio(r: float, bounds: tuple[float, float]) -> str:
    """``r`` to 3 decimals, or as many more (up to 9) as it takes not to print as a bound it
    misses ("0.500 of the time ...; needs 0.500 .. 0.667" for 0.49995)."""
    for digits in range(3, 10):
        text = f"{r:.{digits}f}"
        if all(text != f"{b:.{digits}f}" for b in bounds):
            return text
    return repr(r)


def _number(owner: str, key: str, v: float, *, positive: bool = True) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
        raise ApproximationError(f"{owner}: {key} must be a finite number, got {v!r}")
    if positive and not v > 0:
        raise ApproximationError(f"{owner}: {key} must be > 0, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class Approximation:
    """A closed-form pulse on ``0 <= t <= duration_ms``, zero after.

    Subclasses give the parameters (g, ms), ``_shape(t_s)`` in m/s^2, the closed-form moments
    ``integral a dt`` (m/s) and ``integral t a dt`` (m), and ``fit`` from ``PulseFeatures``.
    """

    kind: ClassVar[str]
    title: ClassVar[str]
    matches: ClassVar[tuple[str, ...]]  # of "delta_v", "crush", "stop"

    def __post_init__(self) -> None:
        for f in fields(self):
            _number(self.kind, f.name, getattr(self, f.name), positive=f.name not in _SIGNED)

    @property
    def duration_s(self) -> float:
        return self.duration_ms / 1000.0

    def _shape(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def moments(self) -> tuple[float, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def delta_v_mps(self) -> float:
        return self.moments()[0]

    @property
    def centroid_s(self) -> float:
        m0, m1 = self.moments()
        return m1 / m0

    @property
    def crush_m(self) -> float:
        """Dynamic crush at impact speed ``delta_v_mps``: ``integral t a dt`` (the shape's
        delta-V rises to v0 at its end and not before, which every fit here ensures)."""
        return self.moments()[1]

    def accel_g(self, t_s: np.ndarray) -> np.ndarray:
        """The closed form at times ``t_s`` (s from time zero), g; 0 outside ``[0, T]``."""
        t = np.asarray(t_s, dtype=float)
        inside = (t >= 0) & (t <= self.duration_s * (1 + 1e-12))
        return np.where(inside, self._shape(np.clip(t, 0.0, self.duration_s)), 0.0) / G0

    def pulse(
        self,
        fs_hz: float = FS_LIBRARY_HZ,
        *,
        lead_in_ms: float = LEAD_IN_MS,
        duration_ms: float | None = None,
        meta: PulseMeta | None = None,
    ) -> Pulse:
        """Sampled at ``fs_hz`` after ``lead_in_ms`` of rest, for ``duration_ms`` from time zero
        (default the library's 300 ms, or the shape and 50 ms of rest if longer).

        A sample that falls on the shape's end takes its final level, so that the trapezoidal
        delta-V of a shape whose end is on the grid reaches ``delta_v_mps`` exactly there (and
        the trapezoid to the next, zero sample adds half a sample's area after it).
        """
        fs = _number(self.kind, "fs_hz", fs_hz)
        lead = _number(self.kind, "lead_in_ms", lead_in_ms, positive=False)
        if lead < 0:
            raise ApproximationError(f"{self.kind}: lead_in_ms must be >= 0, got {lead_in_ms!r}")
        span = max(DURATION_MS, self.duration_ms + TAIL_MS) if duration_ms is None else duration_ms
        if _number(self.kind, "duration_ms", span) < self.duration_ms:
            raise ApproximationError(
                f"{self.kind}: duration_ms {span:g} is shorter than the shape ({self.duration_ms:g} ms)"
            )
        n = int(round(span * fs / 1000.0))
        t = np.arange(n) / fs
        a = self.accel_g(t)
        # the grid must resolve the shape: a 0.001 ms half-sine sampled to all zeros, a 0.01 ms
        # square to 280 km/h, each under its name's 56 km/h (helper 38)
        got = float(np.trapezoid(a, dx=1.0 / fs)) * G0
        few = self.duration_ms * fs / 1000.0 < MIN_SAMPLES_PER_SHAPE
        if few or abs(got - self.delta_v_mps) > SAMPLED_DV_RTOL * self.delta_v_mps:
            raise ApproximationError(
                f"{self.kind} of {self.duration_ms:g} ms sampled at {fs:g} Hz "
                f"({self.duration_ms * fs / 1000.0:.3g} samples) has a delta-V of "
                f"{got * 3.6:.2f} km/h for its {self.delta_v_mps * 3.6:.2f}: too short for the "
                f"grid (a shape needs {MIN_SAMPLES_PER_SHAPE} samples, "
                f"{MIN_SAMPLES_PER_SHAPE * 1000.0 / fs:g} ms, and its delta-V within "
                f"{SAMPLED_DV_RTOL:.0%})"
            )
        n_lead = int(round(lead * fs / 1000.0))
        if meta is None:
            meta = PulseMeta(
                name=f"{self.kind}-{self.delta_v_mps * 3.6:.4g}kmh-{self.duration_ms:.4g}ms",
                source=f"approximation:{self.kind}",
                kind=f"approximation/{self.kind}",
                impact_speed_kmh=self.delta_v_mps * 3.6,
                axis="X",
                notes=(self.describe(),),
            )
        return Pulse(np.concatenate([np.zeros(n_lead), a]), fs, meta, t0_index=n_lead)

    def params(self) -> dict:
        return {"kind": self.kind, **asdict(self)}

    def describe(self) -> str:  # pragma: no cover - abstract
        raise NotImplementedError

    @classmethod
    def fit(cls, f: PulseFeatures) -> Approximation:  # pragma: no cover - abstract
        raise NotImplementedError


_SIGNED = {"initial_g", "final_g"}  # TESW's ends may be negative (see the module docstring)


@dataclass(frozen=True)
class SquareWave(Approximation):
    level_g: float
    duration_ms: float

    kind: ClassVar[str] = "square"
    title: ClassVar[str] = "square wave"
    matches: ClassVar[tuple[str, ...]] = ("delta_v",)

    def _shape(self, t):
        return np.full_like(t, self.level_g * G0)

    def moments(self):
        A, T = self.level_g * G0, self.duration_s
        return A * T, A * T * T / 2

    def describe(self) -> str:
        return f"{self.level_g:.2f} g for {self.duration_ms:.1f} ms"

    @classmethod
    def from_delta_v(cls, v0_mps: float, duration_s: float) -> SquareWave:
        return cls(v0_mps / duration_s / G0, duration_s * 1000.0)


@dataclass(frozen=True)
class ASW(SquareWave):
    """Average square wave: the mean deceleration up to the time of dynamic crush."""

    kind: ClassVar[str] = "asw"
    title: ClassVar[str] = "average square wave"
    matches: ClassVar[tuple[str, ...]] = ("delta_v", "stop")

    @classmethod
    def fit(cls, f: PulseFeatures) -> ASW:
        return cls(f.v0_mps / f.tm_s / G0, f.tm_s * 1000.0)


@dataclass(frozen=True)
class ESW(SquareWave):
    """Equivalent square wave: the square wave of the same delta-V and dynamic crush."""

    kind: ClassVar[str] = "esw"
    title: ClassVar[str] = "equivalent square wave"
    matches: ClassVar[tuple[str, ...]] = ("delta_v", "crush")

    @classmethod
    def fit(cls, f: PulseFeatures) -> ESW:
        return cls(f.v0_mps**2 / (2 * f.crush_m) / G0, 2 * f.crush_m / f.v0_mps * 1000.0)


@dataclass(frozen=True)
class TESW(Approximation):
    """Tipped equivalent square wave: linear from ``initial_g`` to ``final_g`` over the time of
    dynamic crush, with the test's delta-V and crush."""

    initial_g: float
    final_g: float
    duration_ms: float

    kind: ClassVar[str] = "tesw"
    title: ClassVar[str] = "tipped equivalent square wave"
    matches: ClassVar[tuple[str, ...]] = ("delta_v", "crush", "stop")

    def _shape(self, t):
        a0, a1 = self.initial_g * G0, self.final_g * G0
        return a0 + (a1 - a0) * t / self.duration_s

    def moments(self):
        a0, a1, T = self.initial_g * G0, self.final_g * G0, self.duration_s
        return (a0 + a1) * T / 2, T * T * (a0 / 6 + a1 / 3)

    def describe(self) -> str:
        return f"{self.initial_g:.2f} g -> {self.final_g:.2f} g over {self.duration_ms:.1f} ms"

    @classmethod
    def fit(cls, f: PulseFeatures) -> TESW:
        v0, C, tm = f.v0_mps, f.crush_m, f.tm_s
        a1 = 6 * C / tm**2 - 2 * v0 / tm
        if a1 < -EDGE * v0 / tm:
            raise ApproximationError(
                f"{f.name}: no TESW: the centroid ({C / v0 * 1e3:.1f} ms) is before a third of "
                f"the time of dynamic crush ({tm * 1e3:.1f} ms); its delta-V would pass v0 early"
            )
        return cls((4 * v0 / tm - 6 * C / tm**2) / G0, max(a1, 0.0) / G0, tm * 1000.0)


@dataclass(frozen=True)
class TWA(Approximation):
    """Trapezoidal wave approximation **(convention)**: a ramp from zero to ``level_g`` over
    ``rise_ms``, then the level up to the time of dynamic crush (see the module docstring)."""

    level_g: float
    rise_ms: float
    duration_ms: float

    kind: ClassVar[str] = "twa"
    title: ClassVar[str] = "trapezoidal wave approximation"
    matches: ClassVar[tuple[str, ...]] = ("delta_v", "crush", "stop")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.rise_ms > self.duration_ms:
            raise ApproximationError(
                f"twa: rise_ms {self.rise_ms:g} beyond duration_ms {self.duration_ms:g}"
            )

    def _shape(self, t):
        te = self.rise_ms / 1000.0
        return self.level_g * G0 * np.minimum(t / te, 1.0)

    def moments(self):
        A, te, T = self.level_g * G0, self.rise_ms / 1000.0, self.duration_s
        return A * (T - te / 2), A * (T * T / 2 - te * te / 6)

    def describe(self) -> str:
        return f"0 -> {self.level_g:.2f} g in {self.rise_ms:.1f} ms, level to {self.duration_ms:.1f} ms"

    @classmethod
    def fit(cls, f: PulseFeatures) -> TWA:
        v0, tm = f.v0_mps, f.tm_s
        tc = f.crush_m / v0
        if not tm / 2 * (1 - EDGE) <= tc <= 2 * tm / 3 * (1 + EDGE):
            raise ApproximationError(
                f"{f.name}: no TWA: the centroid is {_ratio(tc / tm, (0.5, 2 / 3))} of the time "
                "of dynamic crush; a ramp-and-level shape needs 0.500 .. 0.667"
            )
        # the smaller root of te^2 - 3 tc te + 3 tm (2 tc - tm) = 0, written without cancellation
        disc = max(3 * (3 * tc - 2 * tm) * (tc - 2 * tm), 0.0)
        te = 6 * tm * max(2 * tc - tm, 0.0) / (3 * tc + math.sqrt(disc))
        te = min(max(te, 0.0), tm)
        level = v0 / (tm - te / 2)
        # a ramp shorter than a microsecond is a square wave: keep the division in _shape finite
        return cls(level / G0, max(te * 1000.0, 1e-3), tm * 1000.0)


@dataclass(frozen=True)
class BSA(Approximation):
    """Bi-slope approximation **(convention)**: zero to ``peak_g`` at ``peak_ms`` on one slope,
    back to zero at the time of dynamic crush on the other (see the module docstring)."""

    peak_g: float
    peak_ms: float
    duration_ms: float

    kind: ClassVar[str] = "bsa"
    title: ClassVar[str] = "bi-slope approximation"
    matches: ClassVar[tuple[str, ...]] = ("delta_v", "crush", "stop")

    def __post_init__(self) -> None:
        for key in ("peak_g", "duration_ms"):
            _number(self.kind, key, getattr(self, key))
        tp = _number(self.kind, "peak_ms", self.peak_ms, positive=False)
        if not 0 <= tp <= self.duration_ms:
            raise ApproximationError(f"bsa: peak_ms {tp:g} outside 0 .. {self.duration_ms:g}")

    @property
    def rise_slope_g_per_ms(self) -> float | None:
        return self.peak_g / self.peak_ms if self.peak_ms > 0 else None  # None: a vertical rise

    @property
    def fall_slope_g_per_ms(self) -> float | None:
        fall = self.duration_ms - self.peak_ms
        return -self.peak_g / fall if fall > 0 else None

    def _shape(self, t):
        A, tp, T = self.peak_g * G0, self.peak_ms / 1000.0, self.duration_s
        rise = A * t / tp if tp > 0 else np.full_like(t, A)
        fall = A * (T - t) / (T - tp) if T > tp else np.full_like(t, A)
        return np.where(t < tp, rise, fall)

    def moments(self):
        A, tp, T = self.peak_g * G0, self.peak_ms / 1000.0, self.duration_s
        m0 = A * T / 2
        return m0, m0 * (tp + T) / 3

    def params(self) -> dict:
        return {
            **super().params(),
            "rise_slope_g_per_ms": self.rise_slope_g_per_ms,
            "fall_slope_g_per_ms": self.fall_slope_g_per_ms,
        }

    def describe(self) -> str:
        return (
            f"0 -> {self.peak_g:.2f} g at {self.peak_ms:.1f} ms -> 0 at {self.duration_ms:.1f} ms"
        )

    @classmethod
    def fit(cls, f: PulseFeatures) -> BSA:
        v0, tm = f.v0_mps, f.tm_s
        tc = f.crush_m / v0
        if not tm / 3 * (1 - EDGE) <= tc <= 2 * tm / 3 * (1 + EDGE):
            raise ApproximationError(
                f"{f.name}: no BSA: the centroid is {_ratio(tc / tm, (1 / 3, 2 / 3))} of the time "
                "of dynamic crush; a triangle needs 0.333 .. 0.667"
            )
        return cls(2 * v0 / tm / G0, min(max(3 * tc - tm, 0.0), tm) * 1000.0, tm * 1000.0)


@dataclass(frozen=True)
class Halfsine(Approximation):
    """``peak_g sin(pi t/T)``: with the test's delta-V and crush, ``T = 2C/v0`` (a symmetric
    pulse's centroid is its middle)."""

    peak_g: float
    duration_ms: float

    kind: ClassVar[str] = "halfsine"
    title: ClassVar[str] = "half sine"
    matches: ClassVar[tuple[str, ...]] = ("delta_v", "crush")

    def _shape(self, t):
        return self.peak_g * G0 * np.sin(np.pi * t / self.duration_s)

    def moments(self):
        A, T = self.peak_g * G0, self.duration_s
        return 2 * A * T / np.pi, A * T * T / np.pi

    def describe(self) -> str:
        return f"{self.peak_g:.2f} g peak, {self.duration_ms:.1f} ms"

    @classmethod
    def from_delta_v(cls, v0_mps: float, duration_s: float) -> Halfsine:
        return cls(np.pi * v0_mps / (2 * duration_s) / G0, duration_s * 1000.0)

    @classmethod
    def fit(cls, f: PulseFeatures) -> Halfsine:
        return cls.from_delta_v(f.v0_mps, 2 * f.crush_m / f.v0_mps)


@dataclass(frozen=True)
class Haversine(Halfsine):
    """``peak_g (1 - cos(2 pi t/T))/2``, the same conditions as the half sine."""

    kind: ClassVar[str] = "haversine"
    title: ClassVar[str] = "haversine"

    def _shape(self, t):
        return self.peak_g * G0 * 0.5 * (1 - np.cos(2 * np.pi * t / self.duration_s))

    def moments(self):
        A, T = self.peak_g * G0, self.duration_s
        return A * T / 2, A * T * T / 4

    @classmethod
    def from_delta_v(cls, v0_mps: float, duration_s: float) -> Haversine:
        return cls(2 * v0_mps / duration_s / G0, duration_s * 1000.0)


KINDS: dict[str, type[Approximation]] = {
    c.kind: c for c in (ASW, ESW, TESW, TWA, BSA, Halfsine, Haversine)
}
# closed-form sled pulses SHAPE:SPEED_KMH:DURATION_MS (the book's 2.4.14 harmonic pulses)
SLED_SHAPES: dict[str, type[SquareWave | Halfsine]] = {
    "square": SquareWave,
    "halfsine": Halfsine,
    "haversine": Haversine,
}


def fit(kind: str, source: Pulse | PulseFeatures, cfc: float | None = 60) -> Approximation:
    """The approximation ``kind`` (one of ``KINDS``) of a pulse or of its features.

    :raises ApproximationError: an unknown kind, or features the shape cannot match.
    """
    try:
        cls = KINDS[kind]
    except KeyError:
        raise ApproximationError(f"no approximation {kind!r}; one of: {', '.join(KINDS)}") from None
    f = source if isinstance(source, PulseFeatures) else pulse_features(source, cfc)
    return cls.fit(f)


# ---- kinematic errors -------------------------------------------------------------------------


def _figures(
    a_g: np.ndarray,
    fs_hz: float,
    v0_mps: float,
    crush: tuple[float, float] | None = None,
    rest: RestedX | None = None,
) -> dict:
    """delta-V at 10/15/20/30 ms, dynamic crush and its time, RTTF: ``summarise``'s figures,
    from the same ``sensing.kinematics`` functions. ``crush`` given: the source's; else where
    the delta-V first reaches ``v0_mps`` (or its own maximum, if sampling left it a little
    short: a shape whose end falls between samples loses up to half a sample's area).
    ``rest`` given (the source's): its delta-V and RTTF integrate from the rest before time
    zero, as ``summarise``'s do."""
    dv = delta_v(a_g, fs_hz) if rest is None else rest.delta_v_mps()
    if crush is None:
        crush = dynamic_crush(a_g, fs_hz, min(v0_mps, float(dv.max())))
    rttf = required_time_to_fire(a_g, fs_hz) if rest is None else rest.rttf_s()
    return {
        "delta_v_kmh_at_ms": {str(ms): value_at_ms(dv * 3.6, fs_hz, ms) for ms in DV_TIMES_MS},
        "delta_v_kmh": float(np.interp(crush[1], np.arange(dv.size) / fs_hz, dv)) * 3.6,
        "dynamic_crush_mm": 1000.0 * float(crush[0]),
        "t_dynamic_crush_ms": 1000.0 * float(crush[1]),
        "rttf_ms": None if rttf is None else 1000.0 * rttf,
    }


def _diff(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a - b


def kinematic_errors(approx: Approximation, f: PulseFeatures) -> dict:
    """The approximation's figures (sampled at the source's rate, not filtered again: it models
    the conditioned pulse) and their differences from the source's (approximation - source)."""
    mine = _figures(approx.pulse(f.fs_hz).from_time_zero(), f.fs_hz, approx.delta_v_mps)
    theirs = source_figures(f)
    err = {
        "delta_v_kmh_at_ms": {
            k: _diff(mine["delta_v_kmh_at_ms"][k], v)
            for k, v in theirs["delta_v_kmh_at_ms"].items()
        },
        **{
            k: _diff(mine[k], theirs[k])
            for k in ("delta_v_kmh", "dynamic_crush_mm", "t_dynamic_crush_ms", "rttf_ms")
        },
    }
    return {"figures": mine, "errors": err}


def source_figures(f: PulseFeatures) -> dict:
    return _figures(f.accel_g, f.fs_hz, f.v0_mps, (f.crush_m, f.tm_s), f.rest)


def approximations_report(pulse: Pulse, cfc: float | None = 60) -> dict:
    """Every approximation of ``pulse``: parameters, matched features and kinematic errors;
    a shape that cannot match the pulse says why (``"error"``). JSON-ready."""
    f = pulse_features(pulse, cfc)
    out = {"features": f.to_dict(), "source": source_figures(f), "approximations": {}}
    for kind, cls in KINDS.items():
        row: dict = {"title": cls.title, "matches": list(cls.matches)}
        try:
            approx = cls.fit(f)
        except ApproximationError as e:
            row["error"] = str(e)
        else:
            row["parameters"] = approx.params()
            row["description"] = approx.describe()
            row.update(kinematic_errors(approx, f))
        out["approximations"][kind] = row
    return out


# ---- pulse names: approx:KIND:SOURCE and SHAPE:SPEED_KMH:DURATION_MS ---------------------------


@dataclass(frozen=True)
class ApproximationName:
    """A parsed pulse name: ``approx:KIND:SOURCE`` (the approximation of a library pulse or a
    file) or ``SHAPE:SPEED_KMH:DURATION_MS`` (a closed-form sled pulse)."""

    text: str
    kind: str
    source: str | None = None
    speed_kmh: float | None = None
    duration_ms: float | None = None

    @property
    def pulse_kind(self) -> str:
        return f"approximation/{self.kind}" if self.source is not None else f"sled/{self.kind}"


def is_approximation_name(name: object) -> bool:
    """Whether ``name`` asks for an approximation or a sled pulse (``parse_name`` checks it)."""
    if not isinstance(name, str):
        return False
    head = name.split(":", 1)[0]
    return ":" in name and (head == "approx" or head in SLED_SHAPES)


def _positive(text: str, what: str, raw: str, highest: float) -> float:
    try:
        # Python's float() also takes "5_6" (56) and " 56 ": a name is its plain digits
        v = None if (raw != raw.strip() or "_" in raw) else float(raw)
    except ValueError:
        v = None
    if v is None or not math.isfinite(v) or not 0 < v <= highest:
        raise ApproximationError(
            f"{text!r}: {what} must be a number > 0 and <= {highest:g}, got {raw!r}"
        )
    return v


def parse_name(text: str) -> ApproximationName:
    """Check a name without loading anything (a matrix spec can validate with it).

    :raises ApproximationError: an unknown kind or shape, a missing part, a number that is not
        finite and positive (speeds up to 300 km/h, durations up to 1000 ms).
    """
    head, _, rest = text.partition(":")
    if head == "approx":
        kind, sep, source = rest.partition(":")
        if kind not in KINDS:
            raise ApproximationError(
                f"{text!r}: no approximation {kind!r}; approx:KIND:PULSE with KIND one of "
                f"{', '.join(KINDS)}"
            )
        if not sep or not source.strip():
            raise ApproximationError(f"{text!r}: no source pulse; approx:{kind}:PULSE")
        return ApproximationName(text, kind, source=source)
    if head not in SLED_SHAPES:
        raise ApproximationError(
            f"{text!r}: not an approximation name (approx:KIND:PULSE or "
            f"{'|'.join(SLED_SHAPES)}:SPEED_KMH:DURATION_MS)"
        )
    parts = rest.split(":")
    if len(parts) != 2:
        raise ApproximationError(
            f"{text!r}: a sled pulse is {head}:SPEED_KMH:DURATION_MS, e.g. {head}:48.3:100"
        )
    speed = _positive(text, "the speed (km/h)", parts[0], SPEED_MAX_KMH)
    duration = _positive(text, "the duration (ms)", parts[1], SLED_DURATION_MAX_MS)
    return ApproximationName(text, head, speed_kmh=speed, duration_ms=duration)


def sled_pulse(
    shape: str, speed_kmh: float, duration_ms: float, name: str | None = None, **sampling
) -> Pulse:
    """The closed-form sled pulse ``shape`` (``square``, ``halfsine``, ``haversine``) with a
    delta-V of ``speed_kmh`` over ``duration_ms``; ``sampling`` goes to ``Approximation.pulse``.
    Its expected class is the library's for a rigid barrier at that speed **(convention)**."""
    approx = SLED_SHAPES[shape].from_delta_v(speed_kmh / 3.6, duration_ms / 1000.0)
    meta = PulseMeta(
        name=name or f"{shape}:{speed_kmh:g}:{duration_ms:g}",
        source=f"sled:{shape}",
        kind=f"sled/{shape}",
        impact_speed_kmh=speed_kmh,
        expected=expected_class("frontal", speed_kmh),
        axis="X",
        notes=(approx.describe(), "expected class: a rigid barrier at this delta-V (convention)"),
    )
    return approx.pulse(meta=meta, **sampling)


SAMPLING_OPTIONS = {"fs_hz", "lead_in_ms", "duration_ms"}


def approximation_pulse(
    text: str,
    *,
    channel=None,
    as_axis=None,
    units=None,
    polarity=None,
    cfc: float | None = 60,
    **options,
) -> Pulse:
    """The pulse a name stands for (``sensing.analysis.get_pulse`` calls this).

    ``approx:KIND:SOURCE``: the source is read with ``get_pulse`` (library name or file; the input
    options go to it), fitted at ``cfc`` and sampled at its rate. ``SHAPE:SPEED:DURATION``: the
    sled pulse; it takes only ``fs_hz``, ``lead_in_ms``, ``duration_ms``.
    """
    name = parse_name(text)
    if name.source is None:
        given = {
            k: v
            for k, v in dict(
                channel=channel, as_axis=as_axis, units=units, polarity=polarity
            ).items()
            if v not in (None, [], ())
        }
        if given:
            opts = ", ".join("--" + k.replace("_", "-") for k in given)
            raise InputOptionError(
                f"{opts}: only for a crash-test file, not the sled pulse {text!r}"
            )
        unknown = set(options) - SAMPLING_OPTIONS
        if unknown:
            raise ApproximationError(
                f"{text!r}: a sled pulse takes only {', '.join(sorted(SAMPLING_OPTIONS))}, "
                f"not {', '.join(sorted(unknown))}"
            )
        return sled_pulse(name.kind, name.speed_kmh, name.duration_ms, text, **options)
    from .analysis import get_pulse  # analysis imports this module: resolve at call time

    src = get_pulse(
        name.source, channel=channel, as_axis=as_axis, units=units, polarity=polarity, **options
    )
    f = pulse_features(src, cfc)
    approx = KINDS[name.kind].fit(f)
    log.info("%s: %s fitted to %s (%s)", text, approx.describe(), src.meta.name, f.v0_basis)
    meta = PulseMeta(
        name=text,
        source=f"approximation:{name.kind} of {src.meta.source or src.meta.name}",
        kind=name.pulse_kind,
        impact_speed_kmh=f.v0_mps * 3.6,
        expected=src.meta.expected,
        sensor_location=src.meta.sensor_location,
        axis="X",
        notes=(
            approx.describe(),
            f"fitted to {src.meta.name} ({'no filter' if cfc is None else f'CFC{cfc:g}'}): v0 "
            f"{f.v0_mps * 3.6:.1f} km/h ({f.v0_basis}), crush {f.crush_m * 1e3:.0f} mm, "
            f"tm {f.tm_s * 1e3:.1f} ms",
        ),
    )
    return approx.pulse(src.fs_hz, meta=meta)
