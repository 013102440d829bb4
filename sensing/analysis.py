"""One place that turns a pulse into the figures users ask for first."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .approximations import approximation_pulse, is_approximation_name
from .conditioning import (
    PRETRIGGER_WINDOW_MS,
    RestedX,
    condition,
    filter_notes,
    remove_pretrigger_bias,
    x_from_rest,
)
from .errors import InputOptionError, PulseDataError, PulseFormatError, UnknownPulseError
from .filters import CFC_CLASSES
from .io import load_pulse
from .kinematics import (
    cumulative_integral,
    delta_v,
    dynamic_crush,
    value_at_ms,
)
from .library import LIBRARY, library_pulse
from .pulse import Pulse
from .sensor import DOOR_CHANNELS


def get_pulse(
    spec: str | Path,
    *,
    channel: str | Sequence[str] | None = None,
    as_axis: str | Sequence[str] | None = None,
    units: str | None = None,
    polarity: str | None = None,
    **options,
) -> Pulse:
    """A library name (``frontal-30mph``) or a path to a crash-test file.

    ``channel``/``as_axis``/``units``/``polarity`` say how to read a file (``--channel``,
    ``--as-axis``, ``--units``, ``--polarity``; see ``sensing.io.load_pulse``); a library pulse
    has nothing to map, and is an error with any of them.
    ``approx:KIND:SOURCE`` and ``SHAPE:SPEED_KMH:DURATION_MS``: see ``sensing.approximations``;
    ``mm-...``: the multi-mass model's pulses (``sensing.multimass_library``).
    """
    s = str(spec)
    given = {
        k: v
        for k, v in dict(channel=channel, as_axis=as_axis, units=units, polarity=polarity).items()
        if v not in (None, [], ())
    }
    if s in LIBRARY:
        if given:
            opts = ", ".join("--" + k.replace("_", "-") for k in given)
            raise InputOptionError(
                f"{opts}: only for a crash-test file, not the library pulse {s!r}"
            )
        return library_pulse(s, **options)
    if is_approximation_name(s):  # approx:KIND:SOURCE, halfsine:SPEED_KMH:DURATION_MS, ...
        return approximation_pulse(s, **given, **options)
    if s.startswith("mm-"):  # the multi-mass model's named pulses
        from .multimass_library import multimass_pulse

        if given or options:
            opts = ", ".join("--" + k.replace("_", "-") for k in {**given, **options})
            raise InputOptionError(f"{opts}: only for a crash-test file, not the pulse {s!r}")
        return multimass_pulse(s)
    if s.startswith(("side-", "roll-")):  # the lateral module's library (side, rollover)
        if given or options:
            opts = ", ".join("--" + k.replace("_", "-") for k in {**given, **options})
            raise InputOptionError(f"{opts}: only for a crash-test file, not the pulse {s!r}")
        return lateral_library_pulse(s)
    options.update(given)
    p = Path(s)
    if p.exists():
        return load_pulse(p, **options)
    if p.suffix or "/" in s:
        raise PulseFormatError(p, "no such file")
    raise UnknownPulseError(f"{s!r} is neither a library pulse nor a file; see `acu pulses`")


def lateral_library_pulse(name: str) -> Pulse:
    """A side pulse (``side-...``, in the module's vehicle frame) or a rollover pulse
    (``roll-...``)."""
    if name.startswith("side-"):
        from .lateral_pulses import vehicle_frame
        from .side_impact import side_pulse

        return vehicle_frame(side_pulse(name))
    from .rollover_library import rollover_pulse

    return rollover_pulse(name)


def lateral_library_names() -> list[str]:
    from .rollover_library import ROLLOVER_LIBRARY
    from .side_impact import SIDE_LIBRARY

    return [*SIDE_LIBRARY, *ROLLOVER_LIBRARY]


def _identity(pulse: Pulse, cfc: float | None) -> dict:
    """What a summary says the pulse is, before its figures. :raises PulseDataError: fewer
    than 2 samples from time zero (no figure can be computed)."""
    if pulse.n_samples - pulse.t0_index < 2:
        raise PulseDataError(
            f"{pulse.meta.name}: {pulse.n_samples - pulse.t0_index} sample(s) from time zero "
            f"(sample {pulse.t0_index} of {pulse.n_samples}): at least 2 are needed"
        )
    m = pulse.meta
    return {
        "name": m.name,
        "kind": m.kind,
        "source": m.source,
        "fs_hz": pulse.fs_hz,
        "speed_kmh": m.impact_speed_kmh,
        "expected": m.expected,
        "cfc": cfc,
        "filter_notes": [*filter_notes(pulse, cfc), *_class_note(cfc)],
    }


def _class_note(cfc: float | None) -> list[str]:
    """A CFC the user asked that is no J211 / ISO 6487 class: said (``--cfc 1`` ran unsaid)."""
    if cfc is None or cfc in CFC_CLASSES:
        return []
    classes = ", ".join(str(c) for c in CFC_CLASSES)
    return [
        f"CFC{cfc:g} is no SAE J211 / ISO 6487 channel class ({classes}): the figures are the "
        "J211 filter design's at that class, not a standard's"
    ]


def summarise(pulse: Pulse, cfc: float | None = 60) -> dict:
    """Peak, delta-V, occupant free flight and RTTF of the longitudinal channel.

    The pulse is conditioned first (pre-trigger bias removed, CFC ``cfc``; the library's pulses
    have no bias and are filtered the same way so that every figure is computed alike).
    Times are ms from the crash's time zero.
    """
    ident = _identity(pulse, cfc)
    rest = x_from_rest(pulse, cfc)
    a, fs = rest.from_time_zero, pulse.fs_hz
    # from the rest before time zero (``conditioning.x_from_rest``): what the filter moved
    # before time zero is in them
    dv, d = rest.delta_v_mps(), rest.displacement_m()
    rttf = rest.rttf_s()
    # the largest excursion, signed: a rear impact (read decel-positive, as its user said)
    # showed "peak 0.0 g, delta-V max 0.0 km/h" for -12.6 g and -30 km/h (helper 38)
    k_peak = int(np.argmax(a)) if a.max() >= -a.min() else int(np.argmin(a))
    k_dv = int(np.argmax(dv)) if dv.max() >= -dv.min() else int(np.argmin(dv))
    out = {
        **ident,
        "polarity_inverted": pulse.meta.polarity_inverted,
        # which of the file's channels feeds each module input, and who said so
        "axis": {
            "file_axis": pulse.meta.axis,
            "channels": dict(zip(pulse.channel_names, pulse.meta.source_channels, strict=False)),
            "source": pulse.meta.axis_source,
        },
        "input_notes": list(pulse.meta.notes),
        "peak_g": float(a[k_peak]),
        "t_peak_ms": 1000.0 * k_peak / fs,
        "delta_v_max_kmh": float(dv[k_dv] * 3.6),
        "t_delta_v_max_ms": 1000.0 * k_dv / fs,
        "delta_v_kmh_at_ms": {str(ms): value_at_ms(dv * 3.6, fs, ms) for ms in (10, 15, 20, 30)},
        "occupant_displacement_max_mm": float(d.max() * 1000.0),
        "rttf_ms": None if rttf is None else 1000.0 * rttf,
        "record_end_ms": 1000.0 * (a.size - 1) / fs,
        "record_end_g": float(a[-1]),  # CFC60
        # and its mean over the last 5 ms: a crash going on holds its level there, a vibration
        # (rough road) or a crash's ringing does not
        "record_end_5ms_g": float(np.mean(a[-max(1, int(round(0.005 * fs))) :])),
    }
    spread = offset_spread(pulse)
    if rttf is None:
        out["rttf_note"] = _no_rttf_note(out, float(a[-1]))
        if spread is not None:
            out.update(_rttf_with_a_higher_offset(rest, out["rttf_note"], *spread))
    else:
        if spread is not None:
            out.update(_rttf_range(rest, rttf, *spread))
        if pulse.meta.no_pretrigger:
            out.update(_unknown_offset_range(rest, rttf))
        cut = cut_mid_crash(pulse, out)
        if cut is not None:
            # with an RTTF nothing said so: a 56 km/h crash cut at 60 ms read 36.7 km/h as
            # its delta-V max and a crush at the record's end (helper 38)
            out["record_note"] = (
                f"caution: {cut} The delta-V max, occupant travel and dynamic crush are the "
                "record's, not the crash's"
            )
    if pulse.meta.impact_speed_kmh:
        crush = dynamic_crush(a, fs, pulse.meta.impact_speed_kmh / 3.6)
        out["dynamic_crush_mm"] = None if crush is None else 1000.0 * crush[0]
        out["t_dynamic_crush_ms"] = None if crush is None else 1000.0 * crush[1]
    return out


# a record that ends with the pulse still above this (g, CFC60) was cut short mid-crash
STILL_CRASHING_G = 2.0


# The pre-trigger bias is the mean over this much before time zero
# (``conditioning.remove_pretrigger_bias``); a record with less says how far its RTTF depends
# on it
BIAS_WINDOW_MS = PRETRIGGER_WINDOW_MS
# An RTTF range narrower than this (ms) is not worth a note: a tenth of a 2 kHz module's sample
RTTF_RANGE_NOTE_MS = 0.05


def offset_spread(pulse: Pulse) -> tuple[float, int, float | None] | None:
    """How well the X offset is known, for a record with less than ``BIAS_WINDOW_MS`` of its
    own data before time zero: (pre-trigger ms, samples in the bias window, the standard error
    of their mean in g: None for a single sample); None for a record with the whole window (or
    none at all: an importer's rest lead has no offset to estimate)."""
    n_full = int(round(BIAS_WINDOW_MS * pulse.fs_hz / 1000.0))
    n = pulse.t0_index
    if n >= n_full or n == 0 or "x" not in pulse.channel_names:
        return None
    pre = pulse.accel_g[pulse.channel_names.index("x"), :n]
    se = float(np.std(pre, ddof=1) / np.sqrt(effective_samples(pre))) if n > 1 else None
    return 1000.0 * n / pulse.fs_hz, n, se


# An offset a record without pre-trigger data may carry unseen, for the RTTF's sensitivity (g)
UNSEEN_OFFSET_G = 1.0


def _unknown_offset_range(rest: RestedX, rttf_s: float) -> dict:
    """A record with no sample before time zero: its offset is taken as 0 g, unseen. The RTTF
    with ``UNSEEN_OFFSET_G`` either way says how far it depends on that (a 1 g offset through a
    30 mph half-sine moved it 1.7 ms early, and the delta-V 22 % high; helper 38)."""
    ends = _rttf_with_offsets(rest, UNSEEN_OFFSET_G)
    shown = ["no RTTF" if e is None else f"{1000.0 * e:.1f}" for e in ends]
    return {
        "rttf_range_ms": [None if e is None else 1000.0 * e for e in ends],
        "rttf_note": (
            f"caution: no sample before time zero in the record: its offset cannot be read and "
            f"is taken as 0 g; with {UNSEEN_OFFSET_G:g} g more or less deceleration the RTTF is "
            f"{shown[1]} / {shown[0]} ms"
        ),
    }


def effective_samples(x: np.ndarray) -> float:
    """Independent samples' worth of ``x`` for its mean, AR(1) noise: n (1 - r) / (1 + r) with r
    its lag-1 autocorrelation (floored at 0; at most n, at least 1). A sensor's noise is not
    white at 10 kHz: n alone made the offset's standard error too small by half."""
    n = x.size
    if n < 3:
        return float(n)
    d = x - x.mean()
    den = float(d @ d)
    r = 0.0 if den == 0.0 else max(0.0, float(d[1:] @ d[:-1]) / den)
    return float(min(n, max(1.0, n * (1.0 - r) / (1.0 + r))))


def _rttf_range(rest: RestedX, rttf_s: float, pre_ms: float, n: int, se_g: float | None) -> dict:
    """The RTTF with the offset removed 3 standard errors either way (a constant passes the CFC
    filter unchanged, so the conditioned pulse is shifted), and a note when that range is wide
    enough to matter or one sample cannot give it."""
    if se_g is None:
        return {
            "rttf_range_ms": None,
            "rttf_note": (
                f"caution: one sample ({pre_ms:.2f} ms) before time zero: the offset removed "
                "is that sample, and how far the RTTF depends on it cannot be told (the bias "
                f"window is {BIAS_WINDOW_MS:g} ms)"
            ),
        }
    delta = 3.0 * se_g
    raw = _rttf_with_offsets(rest, delta)
    if raw[0] is None:
        # the lower offset leaves the occupant short of 127 mm: the range is open, never the
        # nominal RTTF written for its end (helper 38: 66.0-69.0 ms for an RTTF that may not be)
        hi = 1000.0 * raw[1]
        return {
            "rttf_range_ms": [hi, None],
            "rttf_note": (
                f"caution: only {pre_ms:.1f} ms ({n} samples) before time zero: the offset "
                f"removed is their mean, known to {delta:.2f} g (3 standard errors); with it "
                f"{delta:.2f} g lower the occupant never travels 127 mm in the record (no "
                f"RTTF), with it higher the RTTF is {hi:.1f} ms: whether this crash needs a "
                f"fire at all depends on it ({BIAS_WINDOW_MS:g} ms of pre-trigger data fix it)"
            ),
        }
    ends = [1000.0 * e for e in raw]
    lo, hi = min(ends), max(ends)
    out: dict = {"rttf_range_ms": [lo, hi]}
    if hi - lo >= RTTF_RANGE_NOTE_MS:
        out["rttf_note"] = (
            f"caution: only {pre_ms:.1f} ms ({n} samples) before time zero: the offset removed "
            f"is their mean, known to {delta:.2f} g (3 standard errors), which moves the RTTF "
            f"over {lo:.1f}-{hi:.1f} ms: a margin is only as good as that "
            f"({BIAS_WINDOW_MS:g} ms of pre-trigger data fix it)"
        )
    return out


def _rttf_with_a_higher_offset(
    rest: RestedX, note: str, pre_ms: float, n: int, se_g: float | None
) -> dict:
    """The mirror of an open range: no RTTF as read, one with the offset 3 standard errors
    higher (helper 38: 66.9 ms, unsaid): the range open below and ``note`` with a caution;
    nothing where that offset gives none either (or one sample gives no standard error)."""
    if se_g is None:
        return {}
    delta = 3.0 * se_g
    e = rest.shifted(delta).rttf_s()  # only the higher offset can give an RTTF
    if e is None:
        return {}
    return {
        "rttf_range_ms": [1000.0 * e, None],
        "rttf_note": note
        + (
            f"; caution: only {pre_ms:.1f} ms before time zero, the offset known to "
            f"{delta:.2f} g (3 standard errors): with it that much higher the RTTF is "
            f"{1000.0 * e:.1f} ms, so whether this crash needs a fire depends on it"
        ),
    }


def _rttf_with_offsets(rest: RestedX, delta_g: float) -> list[float | None]:
    """The RTTF (s; None: none) with ``delta_g`` less and more deceleration (a constant offset
    passes the CFC filter unchanged, so the conditioned pulse is shifted)."""
    return [rest.shifted(s * delta_g).rttf_s() for s in (-1.0, 1.0)]


def cut_mid_crash(pulse: Pulse, summary: dict | None = None) -> str | None:
    """Why the record's X ends mid-crash (its CFC60 level at the end, and its mean over the
    last 5 ms, at or beyond ``STILL_CRASHING_G`` with one sign), None when it ends at rest or has no X. What follows the data is not
    known: an EDR record, which the module keeps capturing after the data end, would show a
    crash the data do not have. ``summary``: the pulse's ``summarise``, where one is at hand."""
    if "x" not in pulse.channel_names:
        return None
    s = summary or summarise(pulse)
    end, held = s["record_end_g"], s["record_end_5ms_g"]
    if min(abs(end), abs(held)) < STILL_CRASHING_G or end * held < 0:
        return None
    return (
        f"the record ends {s['record_end_ms']:.1f} ms after time zero with the pulse still at "
        f"{end:.1f} g ({held:.1f} g over its last 5 ms, CFC60; {STILL_CRASHING_G:g} g or more "
        f"held is a crash going on): a record cut short mid-crash?"
    )


def _no_rttf_note(s: dict, a_end_g: float) -> str:
    """Why a pulse has no RTTF: its record ends before the occupant travels 127 mm (an abuse
    event that never moves the occupant so far, or a record cut short mid-crash)."""
    mm = s["occupant_displacement_max_mm"]
    shown = f"{mm:.1f}" if mm >= 126.5 else f"{mm:.0f}"  # never "127 mm of 127 mm"
    note = (
        f"no RTTF: the record ends {s['record_end_ms']:.1f} ms after time zero with the "
        f"occupant's free flight at {shown} mm of 127 mm"
    )
    if abs(a_end_g) >= STILL_CRASHING_G:
        note += f", the pulse still at {a_end_g:.1f} g there (a record cut short mid-crash?)"
    return note


LATERAL_ACCEL = ("y", "z", "sat_left", "sat_right")


def summarise_lateral(pulse: Pulse, cfc: float | None = 60) -> dict:
    """The lateral channels' figures (``acu show`` of a side or rollover pulse): per
    acceleration (Y, Z, the B-pillar satellites: bias removed, CFC ``cfc``) its largest
    magnitude (signed, g) and, but for Z (a vertical specific force in a roll integrates gravity,
    not a velocity change), its delta-V (signed km/h, the project's axes: Y positive to the
    left) at 5 / 10 / 20 ms and at most; the roll rate's peak (deg/s, bias removed, unfiltered:
    the gyro's own band is the sensor model's) and the roll angle integrated from time zero (deg); each door
    pressure's peak and largest rise within 1 ms (kPa, unfiltered). Times are
    ms from the crash's time zero; the model's own figures (required time, theta_c, the struck
    side) where the pulse carries them."""
    fs, t0 = pulse.fs_hz, pulse.t0_index
    ident = _identity(pulse, cfc)
    p = condition(pulse, cfc)
    out: dict = {
        **ident,
        "channels": list(pulse.channel_names),
        "axis": {
            "channels": dict(zip(pulse.channel_names, pulse.meta.source_channels, strict=False)),
            "source": pulse.meta.axis_source,
        },
        "input_notes": list(pulse.meta.notes),
        "accel": {},
    }
    for name in LATERAL_ACCEL:
        if name not in pulse.channel_names:
            continue
        a = p.channel(name)[t0:]
        k = int(np.argmax(np.abs(a)))
        out["accel"][name] = {"peak_g": float(a[k]), "t_peak_ms": 1000.0 * k / fs}
        if name == "z":
            continue
        dv = delta_v(a, fs) * 3.6
        kv = int(np.argmax(np.abs(dv)))
        out["accel"][name] |= {
            "delta_v_max_kmh": float(dv[kv]),
            "t_delta_v_max_ms": 1000.0 * kv / fs,
            "delta_v_kmh_at_ms": {str(ms): value_at_ms(dv, fs, ms) for ms in (5, 10, 20)},
        }
    if "roll_rate_dps" in pulse.channel_names:
        # bias removed as the accelerometers' (a gyro's zero-rate offset integrates to an angle
        # growing with time: 4 deg/s is 0.4 deg per 100 ms), unfiltered
        rest = remove_pretrigger_bias(pulse)
        rate = np.asarray(rest.channel("roll_rate_dps"), dtype=float)[t0:]
        angle = cumulative_integral(rate, fs)
        k, ka = int(np.argmax(np.abs(rate))), int(np.argmax(np.abs(angle)))
        out["roll"] = {
            "peak_rate_dps": float(rate[k]),
            "t_peak_rate_ms": 1000.0 * k / fs,
            "max_angle_deg": float(angle[ka]),
            "t_max_angle_ms": 1000.0 * ka / fs,
        }
    for name in DOOR_CHANNELS:
        if name not in pulse.channel_names:
            continue
        # unfiltered, as the gyro: the pressure sensor's own band is the sensor model's
        d = np.asarray(pulse.channel(name), dtype=float)[t0:]
        n = max(1, int(round(0.001 * fs)))
        rise = d[n:] - d[:-n] if d.size > n else np.zeros(1)
        k, kr = int(np.argmax(d)), int(np.argmax(rise))
        out.setdefault("door", {})[name] = {
            "peak_kpa": float(d[k]),
            "t_peak_ms": 1000.0 * k / fs,
            "max_rise_1ms_kpa": float(rise[kr]),
            "t_max_rise_ms": 1000.0 * (kr + n) / fs,
        }
    for key in ("required_time_ms", "stability_angle_deg", "struck_side", "roll_direction"):
        if key in pulse.extra and pulse.extra[key] is not None:
            v = pulse.extra[key]
            out[key] = v if isinstance(v, str) else float(v)
    return out
