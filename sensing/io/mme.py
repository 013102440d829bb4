"""ISO-MME (ISO/TS 13499) tests: ``TEST.mme`` plus ``Channel/TEST.chn`` and ``Channel/TEST.nnn``.

The test file and each channel file begin with header lines ``Name of the field :value`` (the
colon at a fixed column, with padding before it); a channel file's header is followed by one
value per line. Header fields used:

* test file: ``Test number``, ``Name of test object 1``, ``Velocity test object 1`` (m/s, per the
  standard), ``Type of the test``;
* channel: ``Channel code`` (16 characters, e.g. ``10VEHC000000ACXP``: position 15 is the
  direction), ``Name of the channel``, ``Unit``, ``Time of first sample`` (s),
  ``Sampling interval`` (s), ``Number of samples``, ``Direction``.

ISO-MME follows the SAE J211 sign convention (X forward, Y right, Z down): X, Y and Z
accelerations are negated on import into the project's axes, a roll rate is kept
(``sensing.io.common``). The direction (field, else channel code) decides which input a channel
feeds; a channel with neither is of unknown axis and is run only when mapped explicitly. The
channel code places it (ISO/TS 13499: position 2 the seat position, 0 for the vehicle structure;
3-6 the main location, ``BPIL`` the B-pillar, with 7-8 ``LE``/``RI`` its side; 13-14 the
dimension, ``AC`` acceleration, ``AV`` angular velocity, ``PR`` pressure): a B-pillar Y is that
side's satellite, a channel named for the radiator support or crush zone the upfront satellite, a
channel on an occupant feeds no input unless mapped.

A pressure channel (dimension ``PR``) in the left or right front door is that door's pressure
sensor, ``door_left``/``door_right``: main location ``DOOR`` (or ``DOPA``, the door panel) with
its fine locations and name naming one side and no rear (``10DOORLEFR00PR0P``), or an undefined
main location (``0000``) with a name such as "Door pressure front left"
(``sensing.io.common.iso_placement``). A rear door's, a door's on no side, an occupant's and a
pressure anywhere else feed no input. Its ``Unit`` must be a pressure (kPa, Pa, hPa, mbar, bar,
psi; other than kPa converted, and said in the notes): a pressure channel without one (empty, or
``NOVALUE``) is refused naming the channel, as are a value beyond 500 kPa and an absolute
pressure (kPa above ambient are read). A pressure has no direction: it is never negated.

Several channels are read with ``channel=[...]`` (``--channel`` repeated): codes or file numbers
(a test's default is its X channel alone: satellites, rates and door pressures are named).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import PulseAxisError, PulseFormatError
from ..pulse import Pulse, PulseMeta
from .common import (
    RawChannel,
    assemble_pulse,
    iso_placement,
    module_input_of,
    names_file,
    parse_float,
    resolve_pressure_units,
    resolve_rate_units,
    resolve_units,
    t0_from_offset,
)
from .filter_class import from_mme_field

log = logging.getLogger(__name__)


def _read_header(lines: list[str], path: Path) -> tuple[dict[str, str], int]:
    """Key/value header lines up to the first line without ' :'; returns (fields, data start)."""
    fields: dict[str, str] = {}
    i = 0
    for i, line in enumerate(lines):
        if ":" not in line:
            return fields, i
        key, _, value = line.partition(":")
        if not key.strip():
            raise PulseFormatError(path, "header line with an empty field name", i + 1)
        fields[key.strip().lower()] = value.strip()
    return fields, len(lines)


def read_mme_test(path: str | Path) -> dict[str, str]:
    path = Path(path)
    lines = _read_lines(path)
    fields, _ = _read_header(lines, path)
    if "data format edition number" not in fields:
        raise PulseFormatError(
            path, "not an ISO-MME test file (no 'Data format edition number')", 1
        )
    return fields


def _read_lines(path: Path) -> list[str]:
    try:
        return path.read_text(encoding="latin-1").splitlines()
    except OSError as e:
        # a directory named like a channel, a dangling link, no permission: say which file
        raise PulseFormatError(path, f"cannot read: {e.strerror or e}") from None


def mme_axis(fields: dict[str, str]) -> str | None:
    """The channel's direction from its ``Direction`` field or position 15 of its channel code;
    None when neither says (the reader assumes no axis)."""
    code = fields.get("channel code", "")
    for d in (fields.get("direction", ""), code[14:15]):
        a = d.strip()[:1].lower()
        if a in ("x", "y", "z"):
            return a
    return None


def axis_disagreement(fields: dict[str, str]) -> str | None:
    """Why a channel's ``Direction`` field and its code's direction (position 15) cannot both
    be right, or None: a file that contradicts itself says nothing of its axis (a Y sill
    channel coded ...ACYP under ``Direction :X`` was read as X and decided on; helper 33)."""
    code = fields.get("channel code", "")
    stated = fields.get("direction", "").strip()[:1].lower()
    coded = code[14:15].lower()
    if stated in ("x", "y", "z") and coded in ("x", "y", "z") and stated != coded:
        return (
            f"channel {code}: its Direction field says {stated.upper()} and its channel code "
            f"{coded.upper()} (position 15): which is the channel's axis? correct the file's "
            "Direction or its channel code"
        )
    return None


def mme_location(fields: dict[str, str]) -> str | None:
    """Where the channel's sensor sits, as ``RawChannel.location`` (module docstring)."""
    return iso_placement(fields.get("channel code", ""), fields.get("name of the channel", ""))[1]


def mme_quantity(fields: dict[str, str]) -> str | None:
    """The channel's quantity from its code's physical dimension (positions 13-14: ``AC``,
    ``AV``, ``PR``); None for another dimension or no code."""
    return {"AC": "accel", "AV": "rate", "PR": "pressure"}.get(
        fields.get("channel code", "")[12:14].upper()
    )


def _channel_files(mme: Path) -> list[tuple[Path, dict[str, str]]]:
    folder = mme.parent / "Channel"
    if not folder.is_dir():
        raise PulseFormatError(mme, "no Channel folder beside the test file")
    out = []
    for p in sorted(folder.iterdir()):
        if not p.suffix[1:].isdigit():
            continue
        if not p.is_file():
            log.warning("%s: not a file, ignored (an ISO-MME channel is a file)", p)
            continue
        fields, _ = _read_header(_read_lines(p)[:60], p)
        out.append((p, fields))
    if not out:
        raise PulseFormatError(folder, "no channel files")
    return out


def _describe(p: Path, fields: dict[str, str]) -> str:
    code = fields.get("channel code", "") or "no code"
    return f"{p.name} {code} ({(mme_axis(fields) or '?').upper()})"


def _default_x(mme: Path) -> tuple[Path, str | None]:
    """The vehicle's X acceleration the module reads when no channel is named (test object 1
    first), and a note naming the others when there are several (the first file was taken
    without a word: 094 before 093, RTTF 17.0 for 17.4 ms; helper 33). Most tests carry several
    (tunnel, sills, crossmembers): refusing them all would make every run name one."""
    files = _channel_files(mme)
    xs = [
        (p, f)
        for p, f in files
        if mme_quantity(f) == "accel"
        and module_input_of(mme_axis(f), mme_location(f), "accel") == "x"
    ]
    if not xs:
        return _find_channel(mme, None), None  # its error names the channels
    by_object = sorted(xs, key=lambda x: x[1].get("channel code", "")[:1] not in ("1", ""))
    obj = by_object[0][1].get("channel code", "")[:1]
    same = [x for x in by_object if x[1].get("channel code", "")[:1] == obj]
    if len(same) == 1:
        return same[0][0], None
    chosen, others = same[0], same[1:]
    note = (
        f"X channels: {_describe(*chosen)} taken as the module's X, the first of {len(same)} "
        f"(the others: {', '.join(_describe(p, f) for p, f in others)}); name another with "
        "--channel CODE"
    )
    return chosen[0], note


def _find_channel(mme: Path, channel: str | None) -> Path:
    files = _channel_files(mme)
    if channel is None:
        # the default is test object 1's (the test's vehicle): another object's X comes after
        files = sorted(files, key=lambda f: f[1].get("channel code", "")[:1] not in ("1", ""))
    for p, fields in files:
        code = fields.get("channel code", "")
        if channel is not None and (
            code.lower() == channel.strip().lower() or names_file(p, channel)
        ):
            return p
    listing = ", ".join(_describe(p, f) for p, f in files)
    if channel is None:
        raise PulseAxisError(
            mme,
            f"no X acceleration channel (channels: {listing}): the module's X input takes only "
            f"an X channel; map one explicitly with --channel CODE --as-axis x",
        )
    raise PulseAxisError(mme, f"no channel {channel!r} (channels: {listing})")


def load_mme(
    path: str | Path,
    channel: str | Sequence[str] | None = None,
    as_axis: str | Sequence[str] | None = None,
    units: str | None = None,
    polarity: str | None = None,
) -> Pulse:
    """Load channels of an ISO-MME test.

    ``path`` is the ``.mme`` file (``channel`` is then one or more channel codes or file numbers,
    default the vehicle structure's first X acceleration, said in a note when there are several)
    or a channel file
    ``Channel/TEST.nnn`` directly (``channel`` then adds channels to it). Each channel's code
    decides the input it feeds: a Y channel is run as X only with ``as_axis="x"``.
    """
    path = Path(path)
    names = [channel] if isinstance(channel, str) else list(channel or [])
    if path.suffix.lower() == ".mme":
        test = read_mme_test(path)
        choice_note = None
        if names:
            cpaths = [_find_channel(path, n) for n in names]
        else:
            first, choice_note = _default_x(path)
            cpaths = [first]
    else:
        choice_note = None
        candidates = list(path.parent.parent.glob("*.mme")) + list(path.parent.parent.glob("*.MME"))
        test = read_mme_test(candidates[0]) if candidates else {}
        cpaths = [path]
        mine = [n for n in names if not names_file(path, n)]
        if mine and not candidates:
            raise PulseAxisError(
                path, f"--channel {mine[0]!r}: no test file (.mme) beside the Channel folder"
            )
        cpaths += [_find_channel(candidates[0], n) for n in mine]
        if names and not as_axis and not any(names_file(path, n) for n in names):
            names = [path.suffix[1:], *names]
    if len({p.resolve() for p in cpaths}) != len(cpaths):
        raise PulseAxisError(path, "the same ISO-MME channel is named twice")
    raws: list[RawChannel] = []
    notes: list[str] = [choice_note] if choice_note else []
    cpath = cpaths[0]
    for p in cpaths:
        raw, f, k0, step = _read_channel(p, units, notes)
        if not raws:
            fields, t0, dt = f, k0, step
        elif (k0, raw.values_g.size) != (t0, raws[0].values_g.size) or not np.isclose(
            step, dt, rtol=1e-9
        ):
            raise PulseFormatError(p, f"channel is on another time base than {cpath.name}")
        if raws and raw.label[:1] != raws[0].label[:1] and len(raw.label) >= 14:
            raise PulseAxisError(
                p,
                f"channel {raw.label} is test object {raw.label[:1]}'s, channel "
                f"{raws[0].label} test object {raws[0].label[:1]}'s: a pulse is one vehicle's",
            )
        raws.append(raw)
    code = fields.get("channel code", "")
    # the channel's own test object (ISO/TS 13499 code position 1): a struck vehicle at rest
    # read the striking one's speed (helper 33)
    obj = code[:1] if code[:1].isdigit() and code[:1] != "0" else "1"
    key = f"velocity test object {obj}"
    speed_ms = test.get(key)
    speed_kmh = None
    if speed_ms and speed_ms.strip().upper() != "NOVALUE":
        speed_kmh = parse_float(speed_ms, path, 0, key) * 3.6
    meta = PulseMeta(
        name=f"mme-{test.get('test number', cpath.stem)}-{cpath.suffix[1:]}",
        source=str(cpath),
        kind="crash-test",
        test_number=test.get("test number"),
        vehicle=test.get(f"name of test object {obj}"),
        sensor_location=fields.get("name of the channel") or code,
        axis=(raws[0].axis or "?").upper(),
        impact_speed_kmh=speed_kmh,
        units_in=fields["unit"],
    )
    return assemble_pulse(
        cpath,
        raws,
        1.0 / dt,
        t0,
        meta,
        file_polarity="j211",
        polarity=polarity,
        channel=names if len(cpaths) > 1 else None,
        as_axis=as_axis,
        units_explicit=units is not None,
        notes=notes,
        polarity_note="X negated on import: ISO-MME follows SAE J211 signs",
    )


def _read_channel(
    cpath: Path, units: str | None, notes: list[str]
) -> tuple[RawChannel, dict[str, str], int, float]:
    """One channel file: (the channel, its header fields, time zero's index, the interval)."""
    lines = _read_lines(cpath)
    fields, start = _read_header(lines, cpath)
    for key in ("time of first sample", "sampling interval", "number of samples", "unit"):
        if key not in fields:
            raise PulseFormatError(cpath, f"header field '{key}' is missing")
    t_first = parse_float(fields["time of first sample"], cpath, 0, "time of first sample")
    dt = parse_float(fields["sampling interval"], cpath, 0, "sampling interval")
    if dt <= 0:
        raise PulseFormatError(cpath, f"sampling interval {dt} is not positive")
    try:
        n_expected = int(fields["number of samples"])
    except ValueError:
        raise PulseFormatError(cpath, "number of samples is not an integer") from None
    values = []
    value_lines = []
    for i in range(start, len(lines)):
        s = lines[i].strip()
        if s:
            values.append(parse_float(s, cpath, i + 1, "sample"))
            value_lines.append(i + 1)
    if len(values) != n_expected:
        raise PulseFormatError(
            cpath,
            f"{len(values)} samples where the header says {n_expected} (truncated?)",
            len(lines),
        )
    if len(values) < 2:
        raise PulseFormatError(cpath, f"only {len(values)} sample(s): at least 2 are needed")
    code = fields.get("channel code", "")
    what = f"channel {code or cpath.name}"
    quantity = mme_quantity(fields) or "accel"
    said = axis_disagreement(fields)
    if said:
        raise PulseAxisError(cpath, said)
    if quantity == "rate":
        scale, unit, note = resolve_rate_units(fields["unit"], cpath, what)
    elif quantity == "pressure":
        # NOVALUE, ISO-MME's placeholder for a field without a value (not checked against
        # ISO/TS 13499 RED A here), is no unit either
        stated = fields["unit"]
        stated = None if stated.strip().upper() == "NOVALUE" else stated
        scale, unit, note = resolve_pressure_units(stated, cpath, what)
    else:
        scale, unit, note = resolve_units(fields["unit"], units, cpath, what)
    if note:
        notes.append(note)
    t0 = t0_from_offset(t_first, dt, len(values), cpath, notes)
    raw = RawChannel(
        label=code or cpath.suffix[1:],
        axis=None if quantity == "pressure" else mme_axis(fields),  # a pressure has none
        values_g=np.asarray(values) * scale,
        units=unit,
        line_of=lambda k: value_lines[k],
        aliases=(cpath.suffix[1:], cpath.name)
        + ((str(int(cpath.suffix[1:])),) if cpath.suffix[1:].isdigit() else ()),
        location=mme_location(fields),
        quantity=quantity,
        stated_filter=from_mme_field(fields.get("channel frequency class")),
    )
    return raw, fields, t0, dt
