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
channels are negated on import.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import PulseFormatError
from ..pulse import Pulse, PulseMeta
from .common import parse_float, unit_scale_to_g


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
    try:
        lines = path.read_text(encoding="latin-1").splitlines()
    except OSError as e:
        raise PulseFormatError(path, f"cannot read: {e.strerror}") from None
    fields, _ = _read_header(lines, path)
    if "data format edition number" not in fields:
        raise PulseFormatError(
            path, "not an ISO-MME test file (no 'Data format edition number')", 1
        )
    return fields


def _find_channel(mme: Path, channel: str | None) -> Path:
    folder = mme.parent / "Channel"
    if not folder.is_dir():
        raise PulseFormatError(mme, "no Channel folder beside the test file")
    files = sorted(p for p in folder.iterdir() if p.suffix[1:].isdigit())
    if not files:
        raise PulseFormatError(folder, "no channel files")
    for p in files:
        head = p.read_text(encoding="latin-1").splitlines()[:40]
        fields, _ = _read_header(head, p)
        code = fields.get("channel code", "")
        direction = (fields.get("direction") or code[14:15]).upper()[:1]
        if channel is None and code[12:14] == "AC" and direction == "X":
            return p
        if channel is not None and (code == channel or p.suffix[1:] == channel.lstrip(".")):
            return p
    raise PulseFormatError(
        mme, f"no channel {channel or 'with an X acceleration code'} in {folder}"
    )


def load_mme(path: str | Path, channel: str | None = None) -> Pulse:
    """Load one channel of an ISO-MME test.

    ``path`` is the ``.mme`` file (``channel`` is then a channel code or file number, default the
    first X acceleration) or a channel file ``Channel/TEST.nnn`` directly.
    """
    path = Path(path)
    if path.suffix.lower() == ".mme":
        test = read_mme_test(path)
        cpath = _find_channel(path, channel)
    else:
        cpath = path
        candidates = list(path.parent.parent.glob("*.mme")) + list(path.parent.parent.glob("*.MME"))
        test = read_mme_test(candidates[0]) if candidates else {}
    try:
        lines = cpath.read_text(encoding="latin-1").splitlines()
    except OSError as e:
        raise PulseFormatError(cpath, f"cannot read: {e.strerror}") from None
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
    for i in range(start, len(lines)):
        s = lines[i].strip()
        if s:
            values.append(parse_float(s, cpath, i + 1, "sample"))
    if len(values) != n_expected:
        raise PulseFormatError(
            cpath,
            f"{len(values)} samples where the header says {n_expected} (truncated?)",
            len(lines),
        )
    scale = unit_scale_to_g(fields["unit"], cpath)
    code = fields.get("channel code", "")
    direction = (fields.get("direction") or code[14:15] or "X").upper()[:1]
    inverted = direction == "X"
    x = np.asarray(values) * scale * (-1.0 if inverted else 1.0)
    t0 = int(round(-t_first / dt))
    if not 0 <= t0 < x.size:
        raise PulseFormatError(cpath, "time zero is outside the data")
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
        axis=direction,
        impact_speed_kmh=speed_kmh,
        polarity_inverted=inverted,
        units_in=fields["unit"],
        notes=("X negated on import: ISO-MME follows SAE J211 signs",) if inverted else (),
    )
    return Pulse(
        x,
        1.0 / dt,
        meta,
        t0_index=t0,
        channel_names=("x" if direction == "X" else direction.lower(),),
    )
