"""CSV pulses: ``time_s, accel_g[, accel_y_g]`` with an optional header line (and units row).

The header says what each column is: a time column (``time``, ``t``; units ``s``/``ms``/``us``)
and acceleration columns whose names carry the axis (``accel_x``, ``ax``, ``accel_y_g``,
``lateral``, ``accel_z``; a lone ``accel_g`` is the longitudinal one, the README's format) and
the units (``accel_x_g``, ``accel_x [m/s^2]``, ``accel_x (g)``, ``Accel X (m/s^2) CFC60``,
``accel_x_m_s^2``, or a units row under the header: a bracket anywhere in the name, or a word
that can only be a unit, such as ``ms2`` or ``mg``, is the stated unit, and one the reader cannot
map is an error, never g assumed).
The satellites and the gyro are named too: ``ufs`` / ``upfront`` (the upfront satellite's X),
``sat_left`` / ``bpillar_left`` and ``sat_right`` / ``bpillar_right`` (the B-pillar satellites'
Y), ``roll_rate_dps`` / ``roll_rate [rad/s]`` / ``gyro_x`` (the roll rate, whose unit must be
stated). Without a header the columns are ``time_s, accel_g[, accel_y_g]``. Acceleration units
not stated anywhere are g unless ``units=`` (``--units``) says otherwise; a stated unit
contradicting ``units=`` is an error.

The file is in the project's axes (decel-positive X, Y to the left, Z up) unless
``polarity="j211"`` (``--polarity j211``) says it is in SAE J211's (X reading negative when the
vehicle slows down, Y to the right, Z down), as NHTSA, DIAdem and asammdf exports are.

Large files are read in blocks by numpy's C parser (peak memory about twice the parsed numbers),
with a progress bar on a terminal when it takes more than a few seconds.
"""

from __future__ import annotations

import io
import logging
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import PulseFormatError
from ..pulse import Pulse, PulseMeta
from .common import (
    PRESSURE_UNIT_SCALE_TO_KPA,
    RATE_UNIT_SCALE_TO_DPS,
    SATELLITE_LOCATIONS,
    UNIT_SCALE_TO_G,
    RawChannel,
    assemble_pulse,
    check_time_base,
    iso_placement,
    module_input_of,
    own_door_pressure,
    parse_float,
    resolve_pressure_units,
    resolve_rate_units,
    resolve_units,
    t0_index,
    unit_key,
    unit_says,
    word_placement,
)

log = logging.getLogger(__name__)

POLARITIES = ("decel-positive", "j211")
BLOCK_CHARS = 1 << 22  # 4 MiB of text per numpy parse: bounded temporaries
PROGRESS_DELAY_S = 3.0
MAX_COLUMNS = 16

TIME_UNITS = {
    "s": 1.0,
    "sec": 1.0,
    "secs": 1.0,
    "second": 1.0,
    "seconds": 1.0,
    "ms": 1e-3,
    "msec": 1e-3,
    "us": 1e-6,
    "µs": 1e-6,
    "usec": 1e-6,
}
_TIME_WORDS = {"time", "t", "zeit", "tempo", "temps", "timestamp"}
# A time column in ms or us spanning less than this many of its units holds no crash: a time in
# s under an ms label read 10146 at 10 MHz, 0.35 ms long, and gave 'no deploy' (helper 33)
MIN_SPAN_UNITS = 2.0


def _check_time_unit(t: np.ndarray, unit: str, path, line: int) -> None:
    span = float(np.nanmax(t) - np.nanmin(t)) if t.size else 0.0
    if span < MIN_SPAN_UNITS:
        raise PulseFormatError(
            path,
            f"the time column in {unit} spans {span:.6g} {unit}, no crash record's length: a "
            f"time in s under an {unit} label (it would be {span:.6g} s)? name the column "
            "time_s, or give its unit",
            line,
        )


_ACCEL_WORDS = {"accel", "acc", "acceleration", "a", "decel", "deceleration", "value", "g"}
_AXIS_WORDS = {
    "x": "x",
    "long": "x",
    "longitudinal": "x",
    "fore-aft": "x",
    "foreaft": "x",
    "y": "y",
    "lat": "y",
    "lateral": "y",
    "z": "z",
    "vert": "z",
    "vertical": "z",
}
_AXIS_TOKEN = re.compile(r"^(?:a|acc|accel|acceleration)([xyz])$")
_ISO_CODE = re.compile(r"^[0-9a-z]{12}ac([xyz])[0-9a-z]?$")
# an accelerometer's, a rate's or a pressure's ISO/TS 13499 code as a header word
_ISO_CODE_ANY = re.compile(r"^[0-9a-z?]{12}((ac|av)[xyz]|pr[0-9a-z?])[0-9a-z?]?$")
# a bracketed group anywhere in a header cell: "accel_x [m/s^2]", "Accel X (m/s^2) CFC60"
_BRACKET = re.compile(r"[\[({]\s*([^\])}]*?)\s*[\])}]")
# a word that can only be a unit: a quotient or power ("m/s^2", "s^2"), or m/s^2 or milli-g
# written without one ("ms2", "mps2", "mg"); read as the stated unit, so that one the reader
# cannot map is an error rather than g assumed (an 8 mph crash in m/s^2 read as g fires)
_UNITISH = re.compile(r"[/^*\u00b2]|^(m|mm|cm|km|ft|in)p?s(ec)?-?2$|^[mu]g$")


@dataclass(frozen=True)
class Column:
    label: str
    role: str  # "time" | "accel" (any channel that is not time: an acceleration or a rate)
    axis: str | None
    unit: str | None  # as stated by the name or the units row; None: not stated
    location: str | None = None  # RawChannel.location
    quantity: str = "accel"  # RawChannel.quantity


def _cells(line: str) -> list[str]:
    return [c.strip().strip('"').strip("'").strip() for c in line.replace(";", ",").split(",")]


def _is_unit(token: str) -> bool:
    k = unit_key(token)
    return (
        k in UNIT_SCALE_TO_G
        or k in TIME_UNITS
        or k in RATE_UNIT_SCALE_TO_DPS
        or k in PRESSURE_UNIT_SCALE_TO_KPA
    )


def _placement(
    tokens: list[str], axis: str | None, unit: str | None
) -> tuple[str | None, str | None, str]:
    """(axis, location, quantity) a column's name words give beyond its axis: a satellite or a
    rate channel (module docstring); the axis it implies where the name gives none."""
    words = set(tokens)
    for t in tokens:  # an ISO/TS 13499 channel code as the header: its own placement
        if _ISO_CODE_ANY.match(t):
            a, loc, q = iso_placement(t.upper())
            return a, loc, q or "accel"
    rate_unit, pressure_unit = unit_says(tokens, unit)
    rate = bool(words & {"rate", "gyro", "angular"}) or rate_unit
    # other door words ("door_open") are no pressure without a pressure word or unit
    pressure = pressure_unit or own_door_pressure(tokens, unit)
    return word_placement(tokens, axis, rate, pressure)


def parse_column_name(cell: str) -> Column:
    """What a header cell says: role, axis and unit (see the module docstring)."""
    label = cell.strip()
    base, unit = label, None
    groups = [g for g in _BRACKET.finditer(label) if g.group(1)]
    if groups:
        # the group that is a unit, else the first (a word in brackets that is no unit is
        # then named as one the reader does not know)
        g = next((g for g in groups if _is_unit(g.group(1))), groups[0])
        base, unit = label[: g.start()] + " " + label[g.end() :], g.group(1)
    base = re.sub(r"[\[\](){}]", " ", base)
    tokens = [t for t in re.split(r"[_\s.\-]+", base.strip().lower()) if t]
    if unit is None and len(tokens) > 2 and tokens[-2] in ("deg", "rad") and tokens[-1] == "s":
        unit, tokens = f"{tokens[-2]}/s", tokens[:-2]  # "roll_rate_deg_s"
    if unit is None and len(tokens) > 1 and _is_unit(tokens[-1]):
        unit, tokens = tokens[-1], tokens[:-1]
    # "m/s^2" split on nothing stays whole; "accel_x_m/s^2" ends in it
    if unit is None and tokens and "/" in tokens[-1] and _is_unit(tokens[-1]):
        unit, tokens = tokens[-1], tokens[:-1]
    if unit is None and len(tokens) > 2 and _is_unit(f"{tokens[-2]}/{tokens[-1]}"):
        unit, tokens = f"{tokens[-2]}/{tokens[-1]}", tokens[:-2]  # "accel_x_m_s^2"
    if unit is None:
        # a unit-only word anywhere: the stated unit, known or not ("accel_x_ms2_cfc60")
        k = next((i for i, t in enumerate(tokens) if i > 0 and _UNITISH.search(t)), None)
        if k is not None:
            unit, tokens = tokens[k], tokens[:k] + tokens[k + 1 :]
    words = set(tokens)
    if words & _TIME_WORDS or (unit is not None and unit_key(unit) in TIME_UNITS):
        return Column(label, "time", None, unit)
    axis = None
    for t in tokens:
        a = _AXIS_WORDS.get(t)
        if a is None:
            m2 = _AXIS_TOKEN.match(t) or _ISO_CODE.match(t)
            a = m2.group(1) if m2 else None
        if a is not None:
            axis = a
            break
    if tokens[-1:] == ["dps"]:  # "roll_rate_dps": the project's own name, unit in it
        if unit is not None and unit_key(unit) not in ("deg/s", "dps"):
            # "roll_rate_dps [rad/s]": two units; neither may win unsaid (rad/s read as deg/s
            # is a rollover read as a parked car)
            unit = f"{unit} (and 'dps' in the name)"
        else:
            unit = "deg/s"
        tokens = tokens[:-1]
    axis, location, quantity = _placement(tokens, axis, unit)
    return Column(label, "accel", axis, unit, location, quantity)


def _is_numeric_row(cells: list[str]) -> bool:
    try:
        [float(c) for c in cells]
    except ValueError:
        return False
    return True


def _is_units_row(cells: list[str]) -> bool:
    def unitish(c: str) -> bool:
        c = c.strip().strip("[]()").strip()
        return not c or _is_unit(c)

    return any(c.strip() for c in cells) and all(unitish(c) for c in cells)


def _open(path: Path):
    try:
        # utf-8-sig: a byte-order mark is not part of the first cell (Excel writes one)
        return open(path, encoding="utf-8-sig")
    except OSError as e:
        raise PulseFormatError(path, f"cannot read: {e.strerror or e}") from None


def load_csv(
    path: str | Path,
    units: str | None = None,
    polarity: str | None = None,
    name: str | None = None,
    channel: str | Sequence[str] | None = None,
    as_axis: str | Sequence[str] | None = None,
) -> Pulse:
    path = Path(path)
    try:
        with _open(path) as fh:
            header, units_row, first_line, pending, lineno = _read_preamble(fh, path)
            ncols = len(header) if header else (len(_cells(pending)) if pending else 0)
            if header is None and ncols not in (2, 3):
                raise PulseFormatError(path, f"expected 2 or 3 columns, found {ncols}", first_line)
            if header is not None and not 2 <= ncols <= MAX_COLUMNS:
                raise PulseFormatError(
                    path, f"expected 2 to {MAX_COLUMNS} columns, found {ncols}", first_line
                )
            data, line_of, ends_nl = _read_body(fh, path, ncols, pending, lineno)
    except UnicodeDecodeError as e:
        raise PulseFormatError(path, f"not a text file ({e.reason})") from None
    except OSError as e:
        raise PulseFormatError(path, f"cannot read: {e.strerror or e}") from None
    n = data[0].size if data else 0
    if n and not ends_nl:
        raise PulseFormatError(
            path, "file does not end with a newline (truncated?)", line_of(n - 1)
        )
    if n < 2:
        raise PulseFormatError(path, "no data rows (need at least 2)")
    columns = _columns(path, header, units_row, ncols, first_line)
    t_col = [i for i, c in enumerate(columns) if c.role == "time"]
    if len(t_col) != 1:
        raise PulseFormatError(
            path,
            f"{'no' if not t_col else len(t_col)} time column(s) in the header "
            f"({', '.join(c.label for c in columns)}): name one 'time_s'",
            first_line,
        )
    ti = t_col[0]
    t_unit = columns[ti].unit
    t_scale = TIME_UNITS[unit_key(t_unit)] if t_unit else 1.0
    if t_scale < 1.0:
        _check_time_unit(data[ti], t_unit, path, first_line)
    t = data[ti] * t_scale if t_scale != 1.0 else data[ti]
    fs = check_time_base(t, line_of, path)
    t0_notes: list[str] = []  # a time zero between samples is said
    t0 = t0_index(t, fs, path, t0_notes)
    del t
    accel_cols = [i for i, c in enumerate(columns) if c.role == "accel"]
    if not accel_cols:
        raise PulseFormatError(path, "no acceleration column", first_line)
    central = [
        i for i in accel_cols if columns[i].quantity == "accel" and columns[i].location is None
    ]
    lone = [i for i in central if columns[i].axis is None]
    named = [i for i in central if columns[i].axis is not None]
    channels: list[RawChannel] = []
    notes: list[str] = list(t0_notes)
    units_explicit = units is not None
    for i in accel_cols:
        c = columns[i]
        axis = c.axis
        if (
            axis is None
            and i in lone
            and header is not None
            and len(lone) == 1
            and c.label
            and (set(re.split(r"[_\s.\-]+", c.label.lower())) & _ACCEL_WORDS)
            and not any(columns[j].axis == "x" for j in named)
        ):
            # the README's `accel_g`: the one acceleration column without an axis is X
            axis = "x"
        if c.quantity == "rate" and c.unit is None and module_input_of(axis, None, "rate") is None:
            # a yaw or pitch rate, a gyro's temperature: no input reads it, and its unit is
            # needed only where one does
            notes.append(f"column {c.label}: a rate no module input reads, not loaded")
            continue
        what = f"column {c.label}"
        if c.quantity == "rate":
            scale, unit, note = resolve_rate_units(c.unit, path, what, first_line)
        elif c.quantity == "pressure":
            scale, unit, note = resolve_pressure_units(c.unit, path, what, first_line)
        else:
            if c.unit is None and units is None and c.location in SATELLITE_LOCATIONS:
                # a side record in m/s^2 read as g fires on a door slam, and no cross-check
                # sees it when every channel is off by the same factor (helper 35)
                raise PulseFormatError(
                    path,
                    f"{what} is a B-pillar satellite with no unit: state it in the header "
                    f"('{c.label} [g]') or a units row, or pass --units",
                    first_line,
                )
            scale, unit, note = resolve_units(c.unit, units, path, what, first_line)
        if note:
            notes.append(note)
        col = data[i]
        if scale != 1.0:
            col *= scale  # in place: a big file's column is not copied
        channels.append(
            RawChannel(
                c.label,
                axis,
                col,
                unit,
                line_of,
                aliases=(str(i + 1), f"column {i + 1}"),
                location=c.location,
                quantity=c.quantity,
            )
        )
    del data
    meta = PulseMeta(
        name=name or path.stem, source=str(path), kind="file", axis="X", units_in=channels[0].units
    )
    return assemble_pulse(
        path,
        channels,
        fs,
        t0,
        meta,
        file_polarity="decel-positive",
        polarity=polarity,
        channel=channel,
        as_axis=as_axis,
        units_explicit=units_explicit,
        notes=notes,
    )


def _read_preamble(fh, path: Path):
    """Header, units row and the first data line. Returns (header cells or None, units cells or
    None, line of the header (or first data line), first data line text or None, its number)."""
    header = units_row = None
    first_line = None
    lineno = 0
    for raw in iter(fh.readline, ""):
        lineno += 1
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        cells = _cells(s)
        if first_line is None:
            first_line = lineno
        if header is None and units_row is None and not _is_numeric_row(cells):
            if first_line == lineno:
                header = cells
                continue
        if (
            header is not None
            and units_row is None
            and lineno > first_line
            and (not _is_numeric_row(cells) and _is_units_row(cells))
        ):
            if len(cells) != len(header):
                raise PulseFormatError(
                    path, f"units row has {len(cells)} cells for {len(header)} columns", lineno
                )
            units_row = cells
            continue
        return header, units_row, first_line, raw, lineno
    return header, units_row, first_line, None, lineno


def _columns(path, header, units_row, ncols, line) -> list[Column]:
    if header is None:
        names = ["time_s", "accel_g", "accel_y_g"][:ncols]
        cols = [parse_column_name(n) for n in names]
        return [
            Column(f"column {i + 1}" if i else c.label, c.role, "x" if i == 1 else c.axis, None)
            for i, c in enumerate(cols)
        ]
    cols = [parse_column_name(c) for c in header]
    if units_row is not None:
        out = []
        for c, u in zip(cols, units_row, strict=True):
            u = u.strip().strip("[]()").strip()
            if u and c.unit and unit_key(u) != unit_key(c.unit):
                raise PulseFormatError(
                    path, f"column {c.label}: the units row says {u!r}, the name {c.unit!r}", line
                )
            unit = c.unit or (u or None)
            role = "time" if unit and unit_key(unit) in TIME_UNITS else c.role
            out.append(
                Column(
                    c.label, role, c.axis if role == "accel" else None, unit, c.location, c.quantity
                )
            )
        cols = out
    for c in cols:
        if c.role == "time" and c.unit and unit_key(c.unit) not in TIME_UNITS:
            raise PulseFormatError(path, f"column {c.label}: {c.unit!r} is not a time unit", line)
    return cols


def _progress(path: Path):
    """A byte-count progress bar on a terminal, shown only past PROGRESS_DELAY_S."""
    try:
        size = path.stat().st_size
        if not sys.stderr.isatty() or size < BLOCK_CHARS:
            return None
        from tqdm import tqdm
    except (OSError, ImportError, ValueError):
        return None
    return tqdm(
        total=size,
        unit="B",
        unit_scale=True,
        delay=PROGRESS_DELAY_S,
        leave=False,
        desc=f"reading {path.name}",
        file=sys.stderr,
    )


def _read_body(fh, path: Path, ncols: int, pending: str | None, lineno: int):
    """Parse the data rows block by block. Returns (one array per column, line_of, ends_newline).

    Each block goes to numpy's C reader; a block it rejects (or with comments, blank lines,
    non-finite values) is re-read line by line so the error names the line."""
    # per column, its parsed blocks: a column is concatenated (and its blocks dropped) at a time,
    # so the peak is the numbers once plus one column, not twice the numbers
    blocks: list[list[np.ndarray]] = [[] for _ in range(ncols)]
    # (first row index, first line, explicit line numbers or None) per block, for line_of
    spans: list[tuple[int, int, np.ndarray | None]] = []
    rows = 0
    ends_nl = True
    bar = _progress(path)
    carry = pending or ""
    next_line = lineno  # the line number of carry's first line
    try:
        while True:
            chunk = fh.read(BLOCK_CHARS)
            if bar is not None:
                bar.update(len(chunk))
            text = carry + chunk
            if not chunk:
                if not text:
                    break
                block, carry = text, ""
                ends_nl = text.endswith("\n")
            else:
                cut = text.rfind("\n")
                if cut < 0:
                    carry = text
                    continue
                block, carry = text[: cut + 1], text[cut + 1 :]
            nlines = block.count("\n") + (0 if block.endswith("\n") else 1)
            arr = _fast_block(block, ncols, nlines)
            if arr is not None:
                spans.append((rows, next_line, None))
            else:
                arr, lines = _slow_block(block, path, ncols, next_line)
                spans.append((rows, next_line, lines))
            if arr.shape[0]:
                for i in range(ncols):
                    blocks[i].append(np.ascontiguousarray(arr[:, i]))
                rows += arr.shape[0]
            del arr
            next_line += nlines
            if not chunk:
                break
    finally:
        if bar is not None:
            bar.close()
    data = []
    for i in range(ncols):
        data.append(np.concatenate(blocks[i]) if blocks[i] else np.empty(0))
        blocks[i] = []  # this column's blocks go before the next column is built
    starts = np.array([s[0] for s in spans], dtype=np.int64)

    def line_of(k: int) -> int:
        b = int(np.searchsorted(starts, k, side="right")) - 1
        first_row, first_line, lines = spans[b]
        return int(lines[k - first_row]) if lines is not None else first_line + (k - first_row)

    return data, line_of, ends_nl


def _fast_block(block: str, ncols: int, nlines: int) -> np.ndarray | None:
    if "#" in block or "\n\n" in block or block.startswith("\n"):
        return None
    text = block.replace(";", ",") if ";" in block else block
    try:
        arr = np.loadtxt(io.StringIO(text), delimiter=",", dtype=float, ndmin=2, comments=None)
    except ValueError:
        return None
    if arr.shape != (nlines, ncols) or not np.all(np.isfinite(arr)):
        return None
    return arr


def _slow_block(block: str, path: Path, ncols: int, first_line: int):
    rows: list[list[float]] = []
    lines: list[int] = []
    for lineno, raw in enumerate(block.splitlines(), start=first_line):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        cells = [c.strip() for c in s.replace(";", ",").split(",")]
        if len(cells) != ncols:
            raise PulseFormatError(
                path, f"{len(cells)} column(s) where {ncols} expected (truncated line?)", lineno
            )
        rows.append([parse_float(c, path, lineno, f"column {i + 1}") for i, c in enumerate(cells)])
        lines.append(lineno)
    arr = np.asarray(rows, dtype=float).reshape(-1, ncols)
    return arr, np.asarray(lines, dtype=np.int64)
