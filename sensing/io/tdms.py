"""IIHS / NI DIAdem TDMS channels, through the optional ``nptdms`` extra (``pip install .[tdms]``).

Every numeric channel of every group is a candidate, named ``"group/channel"`` (``--channel``
takes that or the bare channel name; repeat it, paired with ``--as-axis``, to choose and map
several), as the MDF4 reader does: which module input each feeds is
``sensing.io.common.map_axes``'s rule. A channel's axis comes from a ``Direction``/``Axis``/ISO
channel-code property, else from its name (``TunnelX``, ``Accel_Y``, ``10TUNL000000ACXP``); its
placement and quantity from an ISO code (the property's, or the name when it is one: a
``BPIL`` satellite, an ``AV`` rate, a ``PR`` pressure in a ``DOOR`` such as
``10DOORLEFR00PR0P``: ``iso_placement``), else from its name's words (``SatLeft``,
``BPillarRightY``, ``UFS``, ``RollRate``, ``DoorLeftPressure``: ``name_placement``), a channel
whose unit is a pressure being placed as one (``DoorLeft`` in kPa). So central X, Y and Z, the
upfront satellite, the B-pillar satellites, the roll rate and the door pressures come from one
file; a side or rollover record without X loads as ``map_axes`` allows.

Each chosen channel's time base is its waveform properties ``wf_increment`` (s) and
``wf_start_offset`` (s, time of the first sample relative to time zero; default 0): the chosen
channels must share one (increment, start within a quarter sample, sample count). Its unit is
``unit_string`` (or ``NI_UnitDescription``): an acceleration without one needs ``units=``
(``--units``), a roll rate (deg/s, rad/s) and a pressure (kPa, Pa, ...) need their own. Channels
not chosen are not checked (a unitless temperature beside the accelerations does not stop the
load). IIHS data follow SAE J211 signs, so X, Y and Z accelerations are negated unless
``polarity="decel-positive"``; a roll rate and a pressure keep theirs (``assemble_pulse``).

nptdms reads a truncated or damaged file with only a logged warning (and fewer samples): here
every warning nptdms logs while reading is an error.
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PulseAxisError, PulseFormatError
from ..pulse import Pulse, PulseMeta
from .common import (
    RawChannel,
    assemble_pulse,
    iso_placement,
    map_axes,
    name_placement,
    resolve_pressure_units,
    resolve_rate_units,
    resolve_units,
    t0_from_offset,
)

_AXIS_PROPS = ("direction", "axis", "orientation", "iso_direction")
_CODE_PROPS = ("iso code", "iso_code", "channel code", "channel_code", "isocode")
_ISO_CODE = re.compile(r"[0-9A-Z]{12}AC([XYZ])[0-9A-Z]?", re.IGNORECASE)
_AXIS_WORD = re.compile(r"^(?:a|acc|accel|acceleration)?([xyz])$", re.IGNORECASE)
# an ISO/TS 13499 channel code standing alone: upper case, as the standard writes it, in a
# name ("LeftFrontDoorPre" is words); a code property is read in any case (upper-cased first)
_ISO_WORD = re.compile(r"[0-9A-Z?]{15,16}")


class _Collect(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@contextmanager
def _nptdms_warnings():
    """Collect what nptdms logs while reading, and keep its own console handler quiet (the
    warnings become our error, and one message is enough)."""
    collect = _Collect()
    parent = logging.getLogger("nptdms")
    parent.addHandler(collect)
    console = None
    try:
        from nptdms.log import log_manager

        console = log_manager.console_handler
        old_level = console.level
        console.setLevel(logging.CRITICAL + 1)
    except (ImportError, AttributeError):  # pragma: no cover - another nptdms layout
        console = None
    try:
        yield collect.messages
    finally:
        parent.removeHandler(collect)
        if console is not None:
            console.setLevel(old_level)


def tdms_axis(name: str, props: dict) -> str | None:
    """The channel's axis from its properties, else its name; None when neither says."""
    low = {str(k).lower(): v for k, v in props.items()}
    for key in _AXIS_PROPS:
        if key in low:
            a = str(low[key]).strip()[:1].lower()
            if a in ("x", "y", "z"):
                return a
    for key in _CODE_PROPS:
        m = _ISO_CODE.search(str(low.get(key, "")))
        if m:
            return m.group(1).lower()
    m = _ISO_CODE.search(name)
    if m:
        return m.group(1).lower()
    # "TunnelX" -> tunnel, x; "Accel_Y" -> accel, y; "Seat X accel" -> seat, x, accel
    words = re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|[0-9]+", name)
    for w in reversed(words):
        m = _AXIS_WORD.match(w)
        if m:
            return m.group(1).lower()
    return None


def _prop_float(
    props: dict, key: str, path: Path, label: str, default: float | None = None
) -> float:
    if key not in props:
        if default is None:
            raise PulseFormatError(path, f"channel {label} has no {key}")
        return default
    try:
        v = float(props[key])
    except (TypeError, ValueError):
        raise PulseFormatError(
            path, f"channel {label}: {key} {props[key]!r} is not a number"
        ) from None
    if not math.isfinite(v):
        raise PulseFormatError(path, f"channel {label}: {key} {v} is not finite")
    return v


def _stated_unit(props: dict) -> str | None:
    """The channel's unit as the file states it; None when it states none (or a blank)."""
    stated = props.get("unit_string", props.get("NI_UnitDescription"))
    return None if stated is None or not str(stated).strip() else str(stated).strip()


def _code_property(props: dict) -> str:
    low = {str(k).lower(): v for k, v in props.items()}
    return next((str(low[k]).strip() for k in _CODE_PROPS if str(low.get(k, "")).strip()), "")


def tdms_placement(name: str, props: dict, group: str = "") -> tuple[str | None, str | None, str]:
    """(axis, location, quantity) of a TDMS channel (module docstring): an ISO code, the
    property's first, else the words of its group's and its own name (``Dummy/ChestY`` is a
    dummy's, ``LeftFrontDoor/AccelY`` a door's: neither the module's Y); the axis from
    ``tdms_axis`` (properties first)."""
    axis = tdms_axis(name, props)
    # a code property, or a name that is a code: only a whole word counts, since a code's
    # search finds one inside free text ("LeftFrontDoorPressure" holds a PR code's shape)
    for code in (_code_property(props).upper(), name.strip()):
        if _ISO_WORD.fullmatch(code):
            a, location, quantity = iso_placement(code, name)
            if quantity == "pressure":
                return None, location, quantity  # a pressure has no direction
            if quantity is not None:
                return axis or a, location, quantity
    return name_placement(name, axis, _stated_unit(props), context=group)


def _read(path: Path) -> Any:
    """The TdmsFile, or a ``PulseFormatError``: no TDSm lead-in, unreadable, or anything nptdms
    warns about while reading (a truncated file)."""
    try:
        from nptdms import TdmsFile
    except ImportError:  # pragma: no cover - depends on the install
        raise PulseFormatError(
            path, "TDMS needs the optional extra: pip install 'acu-emulator[tdms]'"
        ) from None
    try:
        with open(path, "rb") as fh:
            lead_in = fh.read(4)
    except OSError as e:
        raise PulseFormatError(path, f"cannot read: {e.strerror or e}") from None
    if lead_in != b"TDSm":
        raise PulseFormatError(path, "not a readable TDMS file (no TDSm lead-in)")
    # nptdms raises bare ValueError/KeyError/struct.error on bad files
    return _checked(
        path,
        lambda: TdmsFile.read(path),
        "not a readable TDMS file",
        "damaged or truncated TDMS file",
    )


def _checked(path: Path, read: Any, failed: str, warned_as: str) -> Any:
    """``read()`` with whatever nptdms raises or logs as a ``PulseFormatError``: it reads a
    truncated file, or a channel whose scaling it does not support, with only a logged warning
    (fewer samples; the raw, unscaled values)."""
    with _nptdms_warnings() as warned:
        try:
            out = read()
        except Exception as e:
            raise PulseFormatError(path, f"{failed}: {e}") from None
    if warned:
        raise PulseFormatError(path, f"{warned_as} (nptdms: {warned[0].rstrip('.')})")
    return out


def _scaling_checked(path: Path, label: str, read: Any) -> Any:
    return _checked(
        path, read, f"channel {label}: cannot be read", f"channel {label}: cannot be read as scaled"
    )


def _is_numeric(ch: Any, label: str, path: Path) -> bool:
    return _scaling_checked(path, label, lambda: np.dtype(ch.dtype).kind) in "iuf"


def _candidates(f: Any, path: Path) -> dict[str, tuple[RawChannel, Any]]:
    """Every numeric channel as a RawChannel without values (the choice is made on names and
    properties alone), with its nptdms channel, by label."""
    chans = [(g.name, c) for g in f.groups() for c in g.channels()]
    if not chans:
        raise PulseFormatError(path, "no channels")
    out: dict[str, tuple[RawChannel, Any]] = {}
    for group, ch in chans:
        label = f"{group}/{ch.name}"
        if not _is_numeric(ch, label, path):
            continue  # strings, timestamps, booleans, a channel without data: no measurement
        axis, location, quantity = tdms_placement(ch.name, ch.properties, group)
        raw = RawChannel(
            label=label,
            axis=axis,
            values_g=np.zeros(0),
            units=_stated_unit(ch.properties) or "",
            aliases=(ch.name,),
            location=location,
            quantity=quantity,
        )
        out.setdefault(label, (raw, ch))
    if not out:
        raise PulseFormatError(path, "no numeric channel in the TDMS file")
    return out


def _samples(ch: Any, label: str, path: Path) -> tuple[TimeBase, np.ndarray]:
    """(time base, values) of a chosen channel, each checked."""
    props = ch.properties
    dt = _prop_float(props, "wf_increment", path, label)
    if not dt > 0:
        raise PulseFormatError(path, f"channel {label}: wf_increment {dt} is not positive")
    start = _prop_float(props, "wf_start_offset", path, label, default=0.0)
    data = _scaling_checked(path, label, lambda: np.asarray(ch[:], dtype=float))
    if data.size < 2:
        raise PulseFormatError(path, f"channel {label} has {data.size} samples")
    if not np.all(np.isfinite(data)):
        k = int(np.flatnonzero(~np.isfinite(data))[0])
        raise PulseFormatError(path, f"channel {label}: non-finite value at sample {k}")
    return TimeBase(dt, start, data.size, _start_time(props, path, label)), data


@dataclass(frozen=True)
class TimeBase:
    """A channel's time base: ``wf_increment`` (s), ``wf_start_offset`` (s), its sample count
    and its ``wf_start_time`` (the record's absolute start; None where the file has none)."""

    dt_s: float
    start_s: float
    n: int
    start_time: np.datetime64 | None


def _start_time(props: dict, path: Path, label: str) -> np.datetime64 | None:
    v = props.get("wf_start_time")
    if v is None:
        return None
    try:
        return np.datetime64(v, "ns")
    except (TypeError, ValueError):
        raise PulseFormatError(path, f"channel {label}: wf_start_time {v!r} is no time") from None


def _check_same_time_base(path: Path, a: str, ta: TimeBase, b: str, tb: TimeBase) -> None:
    """The chosen channels are one record: same increment (the file's float, so a tight
    relative tolerance), start offset within a quarter sample, same sample count, and, where
    both carry one, the same absolute start time within a quarter sample."""
    quarter_s = 0.25 * ta.dt_s
    if not math.isclose(ta.dt_s, tb.dt_s, rel_tol=1e-9, abs_tol=0.0):
        why = f"wf_increment {ta.dt_s:.9g} s and {tb.dt_s:.9g} s"
    elif abs(ta.start_s - tb.start_s) > quarter_s:
        why = f"wf_start_offset {ta.start_s:.9g} s and {tb.start_s:.9g} s"
    elif ta.n != tb.n:
        why = f"{ta.n} and {tb.n} samples"
    elif (
        ta.start_time is not None
        and tb.start_time is not None
        and abs((ta.start_time - tb.start_time) / np.timedelta64(1, "ns")) * 1e-9 > quarter_s
    ):
        why = f"wf_start_time {ta.start_time} and {tb.start_time}"
    else:
        return
    raise PulseAxisError(path, f"channels {a} and {b} have different time bases ({why})")


def _scale(c: RawChannel, units: str | None, path: Path) -> tuple[float, str, str | None]:
    """(scale, unit, note) of a chosen channel, by its quantity (``resolve_*_units``)."""
    stated = c.units or None
    what = f"channel {c.label}"
    if c.quantity == "rate":
        return resolve_rate_units(stated, path, what)
    if c.quantity == "pressure":
        return resolve_pressure_units(stated, path, what)
    if stated is None and units is None:
        raise PulseFormatError(
            path, f"{what} has no unit_string: state the units with --units g|m/s^2"
        )
    return resolve_units(stated, units, path, what)


def _read_chosen(
    path: Path,
    chosen: Sequence[RawChannel],
    by_label: dict[str, tuple[RawChannel, Any]],
    units: str | None,
    notes: list[str],
) -> tuple[list[RawChannel], TimeBase]:
    """The chosen channels with their values converted (notes of conversions appended), and
    their one time base."""
    raws: list[RawChannel] = []
    base: TimeBase | None = None
    for c in chosen:
        tb, data = _samples(by_label[c.label][1], c.label, path)
        if base is None:
            base = tb
        else:
            _check_same_time_base(path, raws[0].label, base, c.label, tb)
        scale, unit, note = _scale(c, units, path)
        if note:
            notes.append(note)
        raws.append(replace(c, values_g=data * scale, units=unit))
    if base is None:  # pragma: no cover - map_axes chooses a channel or raises
        raise PulseAxisError(path, "no channel chosen")
    return raws, base


def load_tdms(
    path: str | Path,
    channel: str | Sequence[str] | None = None,
    polarity: str | None = None,
    as_axis: str | Sequence[str] | None = None,
    units: str | None = None,
) -> Pulse:
    path = Path(path)
    by_label = _candidates(_read(path), path)
    # the choice is made on names and properties; only the chosen channels are read and checked
    notes: list[str] = []
    chosen, _ = map_axes(path, [r for r, _ in by_label.values()], channel, as_axis, notes)
    raws, base = _read_chosen(path, list(chosen.values()), by_label, units, notes)
    dt = base.dt_s
    t0 = t0_from_offset(base.start_s, dt, base.n, path, notes)
    lead = raws[0]
    meta = PulseMeta(
        name=f"tdms-{path.stem}-{lead.aliases[0]}",
        source=str(path),
        kind="crash-test",
        sensor_location=lead.label,
        axis=(lead.axis or "?").upper(),
        units_in=lead.units,
    )
    return assemble_pulse(
        path,
        raws,
        1.0 / dt,
        t0,
        meta,
        file_polarity="j211",
        polarity=polarity,
        channel=channel,
        as_axis=as_axis,
        units_explicit=units is not None,
        notes=notes,
        polarity_note="X negated on import: IIHS/DIAdem data follow SAE J211 signs",
    )
