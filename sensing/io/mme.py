"""ISO-MME (ISO/TS 13499) tests: ``TEST.mme`` plus ``Channel/TEST.chn`` and ``Channel/TEST.nnn``.

The test file and each channel file begin with header lines ``Name of the field :value`` (the
colon at a fixed column, with padding before it); a channel file's header is followed by one
value per line. Header fields used:

* test file: ``Test number``, ``Name of test object 1``, ``Velocity test object 1`` (m/s, per the
  standard), ``Type of the test``;
* channel: ``Channel code`` (16 characters, e.g. ``10VEHC0000ACXP``: position 15 is the
  direction), ``Name of the channel``, ``Unit``, ``Time of first sample`` (s),
  ``Sampling interval`` (s), ``Number of samples``, ``Direction``.

ISO-MME follows the SAE J211 sign convention (a vehicle slowing down reads negative X): X
channels are negated on import. The direction (field, else channel code) decides which input a
channel feeds; a channel with neither is of unknown axis and is run only when mapped explicitly.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import PulseAxisError, PulseFormatError
from ..pulse import Pulse, PulseMeta
from .common import RawChannel, assemble_pulse, parse_float, resolve_units, t0_from_offset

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


def _find_channel(mme: Path, channel: str | None) -> Path:
    files = _channel_files(mme)
    for p, fields in files:
        code = fields.get("channel code", "")
        if channel is None and code[12:14].upper() == "AC" and mme_axis(fields) == "x":
            return p
        if channel is not None and (
            code.lower() == channel.strip().lower() or p.suffix[1:] == channel.strip().lstrip(".")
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
    """Load one channel of an ISO-MME test.

    ``path`` is the ``.mme`` file (``channel`` is then a channel code or file number, default the
    first X acceleration) or a channel file ``Channel/TEST.nnn`` directly. The channel's direction
    decides the input it feeds: a Y channel is run as X only with ``as_axis="x"``.
    """
    path = Path(path)
    names = [channel] if isinstance(channel, str) else list(channel or [])
    if len(names) > 1:
        raise PulseAxisError(path, "an ISO-MME pulse takes one --channel")
    if path.suffix.lower() == ".mme":
        test = read_mme_test(path)
        cpath = _find_channel(path, names[0] if names else None)
    else:
        cpath = path
        candidates = list(path.parent.parent.glob("*.mme")) + list(path.parent.parent.glob("*.MME"))
        test = read_mme_test(candidates[0]) if candidates else {}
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
    notes: list[str] = []
    scale, unit, note = resolve_units(fields["unit"], units, cpath, f"channel {code or cpath.name}")
    if note:
        notes.append(note)
    t0 = t0_from_offset(t_first, dt, len(values), cpath)
    raw = RawChannel(
        label=code or cpath.suffix[1:],
        axis=mme_axis(fields),
        values_g=np.asarray(values) * scale,
        units=unit,
        line_of=lambda k: value_lines[k],
        aliases=(cpath.suffix[1:], cpath.name),
    )
    speed_ms = test.get("velocity test object 1")
    speed_kmh = None
    if speed_ms:
        speed_kmh = parse_float(speed_ms, path, 0, "velocity test object 1") * 3.6
    meta = PulseMeta(
        name=f"mme-{test.get('test number', cpath.stem)}-{cpath.suffix[1:]}",
        source=str(cpath),
        kind="crash-test",
        test_number=test.get("test number"),
        vehicle=test.get("name of test object 1"),
        sensor_location=fields.get("name of the channel") or code,
        axis=(raw.axis or "?").upper(),
        impact_speed_kmh=speed_kmh,
        units_in=fields["unit"],
    )
    return assemble_pulse(
        cpath,
        [raw],
        1.0 / dt,
        t0,
        meta,
        file_polarity="j211",
        polarity=polarity,
        as_axis=as_axis,
        units_explicit=units is not None,
        notes=notes,
        polarity_note="X negated on import: ISO-MME follows SAE J211 signs",
    )
