"""NHTSA "EV5 ASCII X-Y" channel files (``vNNNNN.CCC``) with the test header ``vNNNNN.EV5``.

A channel file holds two tab-separated columns: time in s (zero at first contact) and the value
in the curve's units. The header is ``|``-separated, in sections (``----- TEST -----`` ...).
Fields used, by 0-based position:

* TEST: 1 title, 7 test type, 14 test speed (km/h);
* INSTRUMENTATION: 0 vehicle number, 1 curve number, 2 sensor type (AC = accelerometer, AV =
  angular velocity, PR = pressure), 3 occupant position (NA for a vehicle sensor), 4 attachment
  code, 5 axis (XG/YG/ZG global, XL/YL/ZL local), 7 units, 13 the speed of that vehicle, 14/15
  first and last sample index, 16 sample interval in microseconds, 19 comment.

NHTSA data follows SAE J211 (X forward, Y right, Z down): X, Y and Z accelerations are negated
on import into the project's axes (``sensing.io.common``; ``polarity="decel-positive"`` keeps the
signs), a roll rate is kept. The axis code says which input a curve may feed: a Y curve is never
run as X unless mapped explicitly. A curve whose comment places it on the left or right B-pillar
is that side's satellite (its Y), one on the radiator support or crush zone the upfront
satellite (its X); a curve on an occupant (a dummy) feeds no input unless mapped. Other curves
of the same vehicle are added by number (``channel=["145", "146"]``: ``--channel 146``), read
from their files beside the first. A unit other than g (``M/S**2``) is converted, and said in the
notes.

A pressure curve (sensor type PR, or a curve whose comment says pressure or whose unit is a
pressure) in the left or right front door is that door's pressure sensor, ``door_left`` /
``door_right``: its attachment and comment words name the door, one side (LEFT/LH, RIGHT/RH, FL,
FR) and no rear (``LEFT FRONT DOOR PRESSURE``), by ``sensing.io.common.word_placement``'s rule;
a rear door's, a door's on no side (DRIVER DOOR is not read as a side), an occupant's and a
pressure anywhere else feed no input. Its unit must be a pressure (kPa, Pa, hPa, mbar, bar, psi;
other than kPa converted, and said in the notes): a pressure curve without one is refused naming
the curve, as are a value beyond 500 kPa and an absolute pressure (kPa above ambient are read). A
pressure has no direction: it is never negated.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import PulseAxisError, PulseFormatError
from ..pulse import Pulse, PulseMeta
from .common import (
    STRUCTURE_WORDS,
    RawChannel,
    assemble_pulse,
    is_pressure_unit,
    names_file,
    parse_float,
    resolve_pressure_units,
    resolve_rate_units,
    resolve_units,
    word_placement,
)

_SECTION = re.compile(r"^-{3,}\s*(\w+)\s*-{3,}\s*$")


@dataclass(frozen=True)
class Ev5Curve:
    vehicle: int
    curve: int
    sensor_type: str
    attachment: str
    axis: str
    units: str
    first_index: int
    last_index: int
    interval_us: float
    comment: str
    speed_kmh: float | None
    occupant: str = "NA"


@dataclass(frozen=True)
class Ev5Header:
    path: Path
    test_number: str
    title: str
    test_type: str
    speed_kmh: float | None
    curves: dict[int, Ev5Curve]
    vehicles: dict[int, list[str]]
    configuration: str = ""  # the TEST line's configuration (VTB: into a barrier, VTV, ...)


def read_ev5_header(path: str | Path) -> Ev5Header:
    path = Path(path)
    try:
        lines = path.read_text(encoding="latin-1").splitlines()
    except OSError as e:
        raise PulseFormatError(path, f"cannot read EV5 header: {e.strerror}") from None
    section = None
    test: list[str] | None = None
    curves: dict[int, Ev5Curve] = {}
    vehicles: dict[int, list[str]] = {}
    test_number = ""
    for lineno, line in enumerate(lines, start=1):
        m = re.search(r"Test Number:\s*(\d+)", line)
        if m:
            test_number = m.group(1).lstrip("0") or "0"
        sm = _SECTION.match(line.strip())
        if sm:
            section = sm.group(1).upper()
            continue
        if not line.strip() or line.startswith("#"):
            continue
        f = line.split("|")
        if section == "TEST":
            if len(f) < 15:
                raise PulseFormatError(path, f"TEST line has {len(f)} fields, 15 expected", lineno)
            test = f
        elif section == "VEHICLE" and f[0].strip().isdigit():
            vehicles[int(f[0])] = f
        elif section == "INSTRUMENTATION":
            if len(f) < 17:
                raise PulseFormatError(
                    path, f"INSTRUMENTATION line has {len(f)} fields, at least 17 expected", lineno
                )
            try:
                c = Ev5Curve(
                    vehicle=int(f[0]),
                    curve=int(f[1]),
                    sensor_type=f[2].strip(),
                    attachment=f[4].strip(),
                    axis=f[5].strip(),
                    units=f[7].strip(),
                    first_index=int(f[14]),
                    last_index=int(f[15]),
                    interval_us=float(f[16]),
                    comment=f[19].strip() if len(f) > 19 else "",
                    speed_kmh=_opt_float(f[13]),
                    occupant=f[3].strip() or "NA",
                )
            except ValueError as e:
                raise PulseFormatError(path, f"bad INSTRUMENTATION field: {e}", lineno) from None
            if not c.interval_us > 0 or c.last_index <= c.first_index:  # NaN too
                raise PulseFormatError(
                    path, "sample interval or index range is not positive", lineno
                )
            curves[c.curve] = c
    if test is None:
        raise PulseFormatError(path, "no TEST section")
    if not curves:
        raise PulseFormatError(path, "no INSTRUMENTATION section")
    return Ev5Header(
        path=path,
        test_number=test_number or path.stem.lstrip("v").lstrip("0"),
        title=test[1].strip(),
        test_type=test[7].strip(),
        configuration=test[8].strip(),
        speed_kmh=_opt_float(test[14]),
        curves=curves,
        vehicles=vehicles,
    )


# The VEHICLE section's field of the vehicle's own speed (NHTSA's VEHSPD, km/h)
VEHICLE_SPEED_FIELD = 41


def vehicle_speed_kmh(header: Ev5Header, curve: Ev5Curve) -> float | None:
    """The speed of the curve's vehicle at impact: the VEHICLE section's own (0 for a struck
    vehicle at rest), else the curve's initial velocity, else the test's. A 0.0 was taken for
    "none" and the test's closing speed put in its place: the parked Taurus of test 7292 read
    113.4 km/h in `acu show` and in its EDR (helper 32)."""
    row = header.vehicles.get(curve.vehicle)
    if row is not None and len(row) > VEHICLE_SPEED_FIELD:
        v = _opt_float(row[VEHICLE_SPEED_FIELD])
        if v is not None and math.isfinite(v) and v >= 0:
            return v
    return curve.speed_kmh if curve.speed_kmh is not None else header.speed_kmh


def _opt_float(s: str) -> float | None:
    try:
        return float(s)
    except ValueError:
        return None


def header_path_for(channel_path: Path) -> Path:
    """``v10146.093`` -> ``v10146.EV5`` in the same folder (either case of the suffix)."""
    for suffix in (".EV5", ".ev5"):
        p = channel_path.with_suffix(suffix)
        if p.exists():
            return p
    raise PulseFormatError(
        channel_path, f"no EV5 header {channel_path.with_suffix('.EV5').name} beside it"
    )


def _read_channel(path: Path, curve: Ev5Curve) -> tuple[np.ndarray, np.ndarray]:
    try:
        text = path.read_text(encoding="latin-1")
    except OSError as e:
        raise PulseFormatError(path, f"cannot read: {e.strerror}") from None
    t_v = _fast_parse(text)
    if t_v is not None:
        t, v = t_v
        n = t.size
    else:
        t, v, n = _slow_parse(text, path)
    return _check_channel(path, curve, text, t, v, n)


def _fast_parse(text: str) -> tuple[np.ndarray, np.ndarray] | None:
    """C-speed parse of a well-formed file; None sends it to the line-by-line parser, which
    names the file and line of whatever is wrong."""
    try:
        flat = np.array(text.split(), dtype=float)
    except ValueError:
        return None
    lines = text.count("\n") + (0 if text.endswith("\n") else 1)
    if flat.size % 2 or flat.size != 2 * lines or not np.all(np.isfinite(flat)):
        return None
    pairs = flat.reshape(-1, 2)
    return pairs[:, 0].copy(), pairs[:, 1].copy()


def _slow_parse(text: str, path: Path) -> tuple[np.ndarray, np.ndarray, int]:
    rows = text.splitlines()
    t = np.empty(len(rows))
    v = np.empty(len(rows))
    n = 0
    for lineno, row in enumerate(rows, start=1):
        if not row.strip():
            continue
        cells = row.split()
        if len(cells) != 2:
            raise PulseFormatError(path, f"{len(cells)} column(s) where 2 expected", lineno)
        t[n] = parse_float(cells[0], path, lineno, "time")
        v[n] = parse_float(cells[1], path, lineno, "value")
        n += 1
    return t, v, n


def _check_channel(path: Path, curve: Ev5Curve, text: str, t: np.ndarray, v: np.ndarray, n: int):
    expected = curve.last_index - curve.first_index + 1
    if n != expected:
        raise PulseFormatError(
            path,
            f"{n} samples where the header promises {expected} "
            f"(indices {curve.first_index}..{curve.last_index}): truncated or padded file",
            n,
        )
    if not text.endswith("\n"):
        raise PulseFormatError(path, "file does not end with a newline (truncated?)", n)
    t, v = t[:n], v[:n]
    dt = curve.interval_us * 1e-6
    want = (curve.first_index + np.arange(n)) * dt
    bad = np.flatnonzero(np.abs(t - want) > 0.5 * dt)
    if bad.size:
        k = int(bad[0])
        raise PulseFormatError(
            path, f"time {t[k]!r} s does not match the header's grid ({want[k]:.6g} s)", k + 1
        )
    return t, v


def ev5_axis(code: str) -> str | None:
    """``XG``/``XL`` -> "x" and so on; None for a code that is not an axis."""
    a = code.strip()[:1].lower()
    return a if a in ("x", "y", "z") else None


_B_PILLAR = re.compile(r"\bB[- ]?PILLAR\b|\bBPIL", re.IGNORECASE)
_UPFRONT = re.compile(r"RADIATOR|UPFRONT|CRUSH[- ]ZONE", re.IGNORECASE)
_DOOR = re.compile(r"\bDOOR\b", re.IGNORECASE)
_LEFT = re.compile(r"\bLEFT\b|\bLH\b|\bDRIVER", re.IGNORECASE)
_RIGHT = re.compile(r"\bRIGHT\b|\bRH\b|\bPASSENGER", re.IGNORECASE)


def _words(curve: Ev5Curve) -> list[str]:
    """The curve's attachment code and comment as lower-case words (``word_placement``'s)."""
    return re.findall(r"[a-z]+|[0-9]+", f"{curve.attachment} {curve.comment}".lower())


def ev5_location(curve: Ev5Curve) -> str | None:
    """Where the curve's sensor sits, as ``RawChannel.location`` (see the module docstring)."""
    occ = curve.occupant.strip()
    if occ.isdigit() and int(occ) > 0:
        return "other"  # on a dummy (01 driver, 02 passenger): an occupant's, not the vehicle's
    if ev5_quantity(curve) == "pressure":
        # NHTSA's attachment codes for a door's cavity could not be confirmed (the test reference
        # guide's code tables were not at hand): the curve's own words place it, by the rule the
        # CSV and MDF4 names follow; words that do not name one front door feed no input
        return word_placement(_words(curve), None, False, pressure=True)[1]
    text = f"{curve.attachment} {curve.comment}"
    if _B_PILLAR.search(text):
        left, right = bool(_LEFT.search(text)), bool(_RIGHT.search(text))
        if left != right:
            return "bpillar_left" if left else "bpillar_right"
        return "other"  # a B-pillar the comment does not place on a side
    if _UPFRONT.search(text):
        return "ufs"
    if curve.attachment.upper() == "ENGN":
        return "other"  # the engine block moves apart from the body in a crash
    if _DOOR.search(text) and not set(_words(curve)) & STRUCTURE_WORDS:
        return "other"  # a door's accelerometer moves with the door, not with the module
    return None


def ev5_quantity(curve: Ev5Curve) -> str | None:
    """The curve's quantity: its sensor type AC an acceleration, AV an angular rate, PR a
    pressure. PR (as ISO/TS 13499's pressure dimension) could not be confirmed in NHTSA's own
    code list (the test reference guide's tables were not at hand), so a curve of type OT
    (other) whose comment says pressure, and a curve whose unit is a pressure, are read as one
    too (a load cell's comment saying "press" is not). None: none of these (a load cell, a
    displacement: the reader refuses the curve)."""
    kind = curve.sensor_type.upper()
    if kind in ("AC", "AV"):
        return "accel" if kind == "AC" else "rate"
    if kind == "PR" or is_pressure_unit(curve.units):
        return "pressure"
    # word_placement's own pressure words (as a CSV header's or an MDF4 name's)
    if kind == "OT" and word_placement(_words(curve), None, False)[2] == "pressure":
        return "pressure"
    return None


def load_ev5(
    path: str | Path,
    lateral: str | Path | None = None,
    channel: str | Sequence[str] | None = None,
    as_axis: str | Sequence[str] | None = None,
    units: str | None = None,
    polarity: str | None = None,
) -> Pulse:
    """Load an EV5 channel (optionally with a lateral channel of the same test).

    Each curve's axis is the header's axis code: the module's X input takes only an X curve
    unless ``channel``/``as_axis`` map one (``--channel 146 --as-axis x``). Units other than g
    (``M/S**2``) are converted and the conversion said in ``meta.notes``.
    """
    path = Path(path)
    if not path.is_file():
        raise PulseFormatError(path, "no such file")
    header = read_ev5_header(header_path_for(path))
    curve = _curve_for(path, header)
    _check_sensor(path, curve)
    t, v = _read_channel(path, curve)
    fs = 1e6 / curve.interval_us
    t0 = -curve.first_index
    if not 0 <= t0 < t.size:
        raise PulseFormatError(path, "time zero is outside the data")
    notes: list[str] = []
    channels = [_raw(path, header, curve, v, units, notes)]
    extra = [Path(lateral)] if lateral is not None else []
    named = [channel] if isinstance(channel, str) else list(channel or [])
    if named and not as_axis and not any(channels[0].matches(n) for n in named):
        # --channel adds curves to the file's own (an EV5 file is one curve)
        channel = [channels[0].label, *named]
    for name in named:
        if any(c.matches(name) for c in channels) or any(names_file(p, name) for p in extra):
            continue
        extra.append(_beside(path, header, curve, name))
    for lpath in extra:
        lcurve = _curve_for(lpath, header)
        _check_sensor(lpath, lcurve)
        lt, lv = _read_channel(lpath, lcurve)
        if lt.size != t.size or not np.allclose(lt, t):
            raise PulseFormatError(
                lpath, f"curve {lcurve.curve} is on another time base than curve {curve.curve}"
            )
        channels.append(_raw(lpath, header, lcurve, lv, units, notes))
    speed = vehicle_speed_kmh(header, curve)
    meta = PulseMeta(
        name=f"nhtsa-{header.test_number}-{curve.curve:03d}",
        source=str(path),
        kind="crash-test",
        test_number=header.test_number,
        vehicle=f"vehicle {curve.vehicle}: {header.title}",
        sensor_location=f"{curve.attachment} {curve.comment}".strip(),
        axis=curve.axis,
        impact_speed_kmh=speed,
        units_in=curve.units,
        test_type=header.configuration or None,
    )
    try:
        return assemble_pulse(
            path,
            channels,
            fs,
            t0,
            meta,
            file_polarity="j211",
            polarity=polarity,
            channel=channel,
            as_axis=as_axis,
            units_explicit=units is not None,
            notes=notes,
            polarity_note="X negated on import: NHTSA records deceleration as negative X",
        )
    except PulseAxisError as e:
        curves = [
            c
            for c in header.curves.values()
            if c.sensor_type == "AC" and ev5_axis(c.axis) == "x" and c.vehicle == curve.vehicle
        ]
        if not curves or "no X channel" not in str(e):
            raise
        beside = [f"{path.stem}{path.suffix[0]}{c.curve:03d}" for c in curves]
        beside = [b for b in beside if (path.parent / b).is_file()]
        xs = beside or [str(c.curve) for c in curves]
        where = "beside it" if beside else "in the header (curves)"
        raise PulseAxisError(
            path,
            f"{str(e).split(': ', 1)[1]}; X accelerometers of vehicle {curve.vehicle} "
            f"{where}: {', '.join(xs[:8])}" + (" ..." if len(xs) > 8 else ""),
        ) from None


def _check_sensor(path: Path, curve: Ev5Curve) -> None:
    if ev5_quantity(curve) is None:
        raise PulseFormatError(
            path,
            f"curve {curve.curve} is a {curve.sensor_type}, not an accelerometer (AC), "
            f"an angular rate sensor (AV) or a pressure (PR)",
        )


def _beside(path: Path, header: Ev5Header, curve: Ev5Curve, name: str) -> Path:
    """The file of curve ``name`` (a number or a file name) of the same vehicle beside ``path``."""
    n = Path(name.strip()).name
    number = n.rsplit(".", 1)[-1]
    if not number.isdigit() or int(number) not in header.curves:
        listing = ", ".join(str(c) for c in sorted(header.curves)[:12])
        raise PulseAxisError(
            path,
            f"no curve {name!r} in the header {header.path.name} (curves: {listing}"
            + (" ..." if len(header.curves) > 12 else "")
            + ")",
        )
    other = header.curves[int(number)]
    if other.vehicle != curve.vehicle:
        raise PulseAxisError(
            path,
            f"curve {other.curve} is vehicle {other.vehicle}'s, curve {curve.curve} vehicle "
            f"{curve.vehicle}'s: a pulse is one vehicle's",
        )
    for suffix in (f"{other.curve:03d}", str(other.curve)):
        p = path.with_suffix("." + suffix)
        if p.is_file():
            return p
    raise PulseFormatError(
        path.with_suffix(f".{other.curve:03d}"),
        f"no file for curve {other.curve} beside {path.name}",
    )


def _raw(
    path: Path, header: Ev5Header, curve: Ev5Curve, v: np.ndarray, units: str | None, notes: list
) -> RawChannel:
    quantity = ev5_quantity(curve)
    what = f"curve {curve.curve}"
    if quantity == "rate":
        scale, unit, note = resolve_rate_units(curve.units, header.path, what)
    elif quantity == "pressure":
        scale, unit, note = resolve_pressure_units(curve.units, header.path, what)
    else:
        scale, unit, note = resolve_units(curve.units, units, header.path, what)
    if note:
        notes.append(note)
    return RawChannel(
        label=str(curve.curve),
        axis=None if quantity == "pressure" else ev5_axis(curve.axis),  # a pressure has none
        values_g=v * scale,
        units=unit,
        line_of=lambda k: k + 1,
        aliases=(f"{curve.curve:03d}", path.name, f"{curve.curve} ({curve.axis})"),
        location=ev5_location(curve),
        quantity=quantity or "accel",
    )


def _curve_for(path: Path, header: Ev5Header) -> Ev5Curve:
    try:
        number = int(path.suffix.lstrip("."))
    except ValueError:
        raise PulseFormatError(path, "channel file suffix is not a curve number") from None
    if number not in header.curves:
        raise PulseFormatError(path, f"curve {number} is not in the header {header.path.name}")
    return header.curves[number]
