"""Checks shared by the importers: numbers, time base, axes, polarity and units.

Every importer reads its channels into ``RawChannel`` (the file's label, the axis the file gives
it, the values in g with the file's signs) and hands them to ``assemble_pulse``, which applies the
one rule set: the module's X input takes only a channel the file calls X (Y only a Y channel)
unless the user maps one with ``channel=``/``as_axis=`` (``--channel``/``--as-axis``), polarity is
normalised once, every sample is bounded, and the result is checked for plausibility.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import InputOptionError, PulseAxisError, PulseFormatError, PulsePlausibilityError
from ..kinematics import G0
from ..pulse import Pulse, PulseMeta

log = logging.getLogger(__name__)

# Relative tolerance on the sample interval: files store time with few digits (e.g. 0.000080).
DT_RTOL = 0.02

# A vehicle accelerometer's range: crush-zone sensors have about 2000 g (domain primer), those in
# the compartment 750 g. A vehicle channel sample beyond it is not a measurement.
VEHICLE_BOUND_G = 2000.0

_MS2 = 1.0 / G0
UNIT_SCALE_TO_G = {
    "g": 1.0,
    "g's": 1.0,
    "gs": 1.0,
    "gn": 1.0,
    "g_n": 1.0,
    "m/s^2": _MS2,
    "m/s**2": _MS2,
    "m/s2": _MS2,
    "m/s²": _MS2,
    "m/(s*s)": _MS2,
    "m/(s^2)": _MS2,
    "m/sec^2": _MS2,
    "m/sec**2": _MS2,
    "m/sec2": _MS2,
    "ms^-2": _MS2,
    "ms-2": _MS2,
    "m*s^-2": _MS2,
    "mps2": _MS2,
    "mpss": _MS2,
    "ft/s^2": 0.3048 / G0,
    "ft/s**2": 0.3048 / G0,
    "ft/s2": 0.3048 / G0,
}

POLARITIES = ("j211", "decel-positive")
_POLARITY_SPELLINGS = {
    "j211": "j211",
    "sae-j211": "j211",
    "iso": "j211",
    "acceleration-positive": "j211",  # the CSV reader's older name for it
    "decel-positive": "decel-positive",
    "deceleration-positive": "decel-positive",
}
AXES = ("x", "y")


def unit_key(unit: str) -> str:
    return unit.strip().lower().replace(" ", "")


def unit_scale_to_g(unit: str, path: Path, line: int | None = None) -> float:
    key = unit_key(unit)
    if key not in UNIT_SCALE_TO_G:
        raise PulseFormatError(
            path, f"unit {unit!r} is not an acceleration unit ({sorted(UNIT_SCALE_TO_G)})", line
        )
    return UNIT_SCALE_TO_G[key]


def resolve_units(
    stated: str | None,
    option: str | None,
    path: Path,
    what: str,
    line: int | None = None,
) -> tuple[float, str, str | None]:
    """Scale to g for a channel whose file states ``stated`` (None: the file does not say) when
    the user gave ``option`` (``--units``). Returns (scale, unit used, note or None).

    A file's unit wins, and a ``--units`` that contradicts it is an error (one of the two is
    wrong, and the reader cannot tell which); a unit the reader cannot map is an error; a unit
    other than g is converted and the conversion said in a note, never done silently.
    """
    if option is not None:
        opt_scale = unit_scale_to_g(option, Path("--units"))
    if stated is not None and stated.strip():
        scale = unit_scale_to_g(stated, path, line)
        unit = stated.strip()
        if option is not None and not math.isclose(scale, opt_scale):
            # the user has looked at the data and says otherwise: their word wins, out loud
            where = f"{path}:{line}" if line is not None else str(path)
            log.warning(
                "%s: %s is in %r by the file; read as %r as --units says", where, what, unit, option
            )
            scale, unit = opt_scale, option
    elif option is not None:
        scale, unit = opt_scale, option
    else:
        return 1.0, "g", None
    note = None
    if not math.isclose(scale, 1.0):
        note = f"{what}: units {unit!r} converted to g (x {scale:.6g})"
    return scale, unit, note


def normalise_polarity(polarity: str | None) -> str | None:
    if polarity is None:
        return None
    key = str(polarity).strip().lower()
    if key not in _POLARITY_SPELLINGS:
        raise InputOptionError(f"--polarity {polarity!r}: must be one of {', '.join(POLARITIES)}")
    return _POLARITY_SPELLINGS[key]


def parse_float(text: str, path: Path, line: int, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise PulseFormatError(path, f"{what}: not a number: {text.strip()!r}", line) from None
    if not math.isfinite(v):
        raise PulseFormatError(path, f"{what}: {text.strip()!r} is not finite", line)
    return v


LineOf = Callable[[int], "int | None"]


def _line_fn(lines: Sequence[int] | LineOf | None) -> LineOf:
    if lines is None:
        return lambda k: None
    if callable(lines):
        return lines
    return lambda k: int(lines[k])


def check_time_base(t: np.ndarray, lines: Sequence[int] | LineOf | None, path: Path) -> float:
    """Check that time increases uniformly; return the sample rate in Hz. ``lines`` maps a sample
    index to its line in the file (a sequence or a function)."""
    line_of = _line_fn(lines)
    if t.size < 2:
        raise PulseFormatError(path, f"only {t.size} sample(s): at least 2 are needed")
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise PulseFormatError(
            path, f"time does not increase ({t[k - 1]!r} then {t[k]!r})", line_of(k)
        )
    dt = float(np.median(d))
    # in place: a long record's time base is checked without more full-length temporaries
    d -= dt
    np.abs(d, out=d)
    off = np.flatnonzero(d > DT_RTOL * dt)
    if off.size:
        k = int(off[0]) + 1
        raise PulseFormatError(
            path,
            f"non-uniform time base: step {t[k] - t[k - 1]:.9g} s where {dt:.9g} s expected",
            line_of(k),
        )
    # the rate from the whole span is more exact than one rounded step
    return (t.size - 1) / float(t[-1] - t[0])


def t0_index(t: np.ndarray, fs_hz: float, path: Path) -> int:
    """Index of the sample nearest time zero (first contact)."""
    if t[0] > 0.5 / fs_hz or t[-1] < 0:
        raise PulseFormatError(path, f"time zero is outside the data ({t[0]:.6g} .. {t[-1]:.6g} s)")
    return int(np.clip(round(-t[0] * fs_hz), 0, t.size - 1))


def t0_from_offset(t_first_s: float, dt_s: float, n: int, path: Path) -> int:
    """Index of time zero from the time of the first sample; an error unless it is in the data
    (and finite: ``round(inf)`` would raise a bare OverflowError)."""
    k = -t_first_s / dt_s
    if not math.isfinite(k) or not 0 <= round(k) < n:
        raise PulseFormatError(
            path, f"time zero is outside the data (first sample at {t_first_s:.6g} s, {n} samples)"
        )
    return int(round(k))


@dataclass(frozen=True)
class RawChannel:
    """One acceleration channel as the file gives it, before axis mapping and polarity."""

    label: str  # the file's name: CSV header, EV5 curve number, MME code, TDMS group/channel
    axis: str | None  # "x", "y", "z" from the file; None when the file does not say
    values_g: np.ndarray  # g, the file's signs
    units: str = "g"  # as the file (or --units) stated them
    line_of: LineOf | None = None  # sample index -> line in the file, for error messages
    aliases: tuple[str, ...] = ()  # other names --channel may use (column number, file number)

    def describe(self) -> str:
        return f"{self.label} ({(self.axis or '?').upper()})"

    def matches(self, name: str) -> bool:
        n = name.strip().lower()
        return n == self.label.lower() or n in (a.lower() for a in self.aliases)


def _as_list(v: str | Sequence[str] | None) -> list[str]:
    if v is None:
        return []
    if isinstance(v, str):
        return [v]
    return [str(x) for x in v]


def channel_list(channels: Sequence[RawChannel]) -> str:
    return ", ".join(c.describe() for c in channels) or "none"


def map_axes(
    path: Path,
    channels: Sequence[RawChannel],
    channel: str | Sequence[str] | None = None,
    as_axis: str | Sequence[str] | None = None,
) -> tuple[dict[str, RawChannel], bool]:
    """Choose the module's X (and Y) input among ``channels``: by the file's axes, or by the
    user's explicit mapping (``channel`` names paired in order with ``as_axis``). Returns
    ({axis: channel}, mapped_by_user). Raises ``PulseAxisError`` listing the channels."""
    names, axes = _as_list(channel), [a.strip().lower() for a in _as_list(as_axis)]
    for a in axes:
        if a not in AXES:
            raise InputOptionError(f"--as-axis {a!r}: must be one of {', '.join(AXES)}")
    listing = f"channels: {channel_list(channels)}"
    if axes:
        if not names:
            if len(channels) != 1 or len(axes) != 1:
                raise PulseAxisError(
                    path, f"--as-axis needs --channel NAME to say which channel ({listing})"
                )
            names = [channels[0].label]
        if len(names) != len(axes):
            raise InputOptionError(
                f"{len(names)} --channel but {len(axes)} --as-axis: give them in pairs"
            )
        if len(set(axes)) != len(axes):
            raise InputOptionError("--as-axis: each axis may be mapped once")
    picked: list[RawChannel] = []
    for n in names:
        hits = [c for c in channels if c.matches(n)]
        if not hits:
            raise PulseAxisError(path, f"no channel {n!r} ({listing})")
        picked.append(hits[0])
    chosen: dict[str, RawChannel] = {}
    if axes:
        for c, a in zip(picked, axes, strict=True):
            chosen[a] = c
        used = {id(c) for c in picked}
        # unmapped axes still come from the file, but never from a channel the user moved
        for a in AXES:
            if a not in chosen:
                same = [c for c in channels if c.axis == a and id(c) not in used]
                if len(same) == 1:
                    chosen[a] = same[0]
    else:
        pool = picked or list(channels)
        for a in AXES:
            same = [c for c in pool if c.axis == a]
            if len(same) > 1:
                raise PulseAxisError(
                    path,
                    f"{len(same)} {a.upper()} channels ({channel_list(same)}): "
                    f"choose one with --channel NAME",
                )
            if same:
                chosen[a] = same[0]
    if "x" not in chosen:
        hint = (
            "the module's X input takes only an X (longitudinal) channel; "
            "map one explicitly with --channel NAME --as-axis x"
        )
        raise PulseAxisError(path, f"no X channel ({listing}): {hint}")
    return chosen, bool(axes)


def check_bound(path: Path, ch: RawChannel, values_g: np.ndarray, t0: int, fs_hz: float) -> None:
    """A sample beyond ``VEHICLE_BOUND_G`` is an error naming the sample (index, time, line)."""
    over = np.flatnonzero(~(np.abs(values_g) <= VEHICLE_BOUND_G))
    if over.size:
        k = int(over[0])
        line = ch.line_of(k) if ch.line_of else None
        raise PulsePlausibilityError(
            path,
            f"channel {ch.label}: sample {k} (t = {1000.0 * (k - t0) / fs_hz:.3f} ms) is "
            f"{values_g[k]:.6g} g, beyond the {VEHICLE_BOUND_G:g} g range of a vehicle "
            f"accelerometer" + (f" ({over.size} samples in all)" if over.size > 1 else ""),
            line,
        )


def assemble_pulse(
    path: Path,
    channels: Sequence[RawChannel],
    fs_hz: float,
    t0: int,
    meta: PulseMeta,
    *,
    file_polarity: str,
    polarity: str | None = None,
    channel: str | Sequence[str] | None = None,
    as_axis: str | Sequence[str] | None = None,
    units_explicit: bool = False,
    notes: Sequence[str] = (),
    polarity_note: str | None = None,
) -> Pulse:
    """The one place a file's channels become the module's pulse (see the module docstring).

    ``file_polarity`` is what the format records ("j211": deceleration negative, as NHTSA,
    ISO-MME and IIHS data; "decel-positive"); ``polarity`` the user's override (``--polarity``).
    """
    from .plausibility import check_plausibility

    user_polarity = normalise_polarity(polarity)
    effective = user_polarity or file_polarity
    chosen, mapped = map_axes(path, channels, channel, as_axis)
    inverted = effective == "j211"
    negated = False
    rows, names, labels = [], [], []
    all_notes = list(notes)
    for a in AXES:
        if a not in chosen:
            continue
        c = chosen[a]
        v = np.asarray(c.values_g, dtype=float)
        check_bound(path, c, v, t0, fs_hz)
        if a == "x" and inverted and (c.axis in ("x", None) or user_polarity is not None):
            # J211: a vehicle slowing down reads negative X; the project's X is decel-positive.
            # Y keeps its recorded sign (the domain primer's convention), also when mapped to
            # the X input, unless --polarity says how to read it.
            v = -v
            negated = True
        rows.append(v)
        names.append(a)
        labels.append(c.label)
        if mapped or c.axis != a:
            all_notes.append(
                f"channel {c.label} (file axis {(c.axis or 'unknown').upper()}) "
                f"mapped to {a.upper()} by --as-axis"
            )
    if negated:
        all_notes.append(
            polarity_note
            or (
                "X negated on import: --polarity j211 (deceleration recorded as negative)"
                if user_polarity
                else "X negated on import: the file records deceleration as negative X (J211)"
            )
        )
    meta = replace(
        meta,
        polarity_inverted=negated,
        source_channels=tuple(labels),
        axis_source="user" if mapped else "file",
        notes=tuple(meta.notes) + tuple(all_notes),
    )
    accel = np.vstack(rows) if len(rows) > 1 else rows[0][np.newaxis, :]
    pulse = Pulse(accel, fs_hz, meta, t0_index=t0, channel_names=tuple(names))
    check_plausibility(
        pulse,
        path,
        polarity="j211" if negated else "decel-positive",  # how X was actually read
        polarity_explicit=user_polarity is not None,
        units_explicit=units_explicit,
    )
    return pulse
