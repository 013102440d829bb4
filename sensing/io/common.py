"""Checks shared by the importers: numbers, time base, axes, polarity and units.

Every importer reads its channels into ``RawChannel`` (the file's label, the axis, location and
quantity the file gives it, the values with the file's signs) and hands them to
``assemble_pulse``, which applies the one rule set:

* **Which input a channel feeds** (``MODULE_INPUTS``): the central module's ``x``/``y``/``z``, the
  upfront satellite ``ufs`` (an X accelerometer the file places on the radiator support or crush
  zone), the B-pillar satellites ``sat_left``/``sat_right`` (a Y accelerometer the file places on
  the left or right B-pillar), the roll-rate gyro ``roll_rate_dps`` (an angular rate about X) and
  the door pressure sensors ``door_left``/``door_right`` (a pressure the file places in the left
  or right front door: CSV headers and MDF4/TDMS names such as ``door_left [kPa]``,
  ``DoorPressureRight``, an ISO-MME pressure code in a door such as ``10DOORLEFR00PR0P``
  (``iso_placement``), an EV5 pressure curve whose description names the door); a rear
  door's pressure, a door's on no side or on both, and a pressure elsewhere feed no input.
  A channel feeds only the input its own metadata names, unless the user maps it with
  ``channel=``/``as_axis=`` (``--channel``/``--as-axis``): a Y channel is never run as X, a
  B-pillar channel never as the central Y.
* **Signs, once:** SAE J211 (NHTSA, ISO-MME, DIAdem and asammdf exports) has X forward, Y to the
  right and Z down, so a vehicle slowing down reads negative X and a vehicle struck on its left
  (pushed right) positive Y. The project's axes (the domain primer) are X deceleration-positive,
  Y positive to the left, Z positive up: a J211 file's X, Y and Z accelerations are negated on
  import, and said in the notes. A J211 roll rate (right-hand about X forward: the right side
  going down) is the primer's sign already and is kept. A ``decel-positive`` file is in the
  project's axes and is read as it is.
* **Units:** accelerations in g (others converted and said), roll rates in deg/s (rad/s
  converted), door pressures in kPa above ambient (Pa, hPa, mbar, bar, psi converted); a roll
  rate or a pressure whose file states no unit is an error, since a rad/s value read as deg/s
  is a rollover read as a parked car (and Pa read as kPa a door slam read as a pole).
* Every sample is bounded, and the X channel and the B-pillar satellites are checked for
  plausibility (``sensing.io.plausibility``: a struck side's satellite moving outboard is a file
  read in the wrong lateral axes).

A file needs an X channel, unless it carries a B-pillar satellite or a roll rate and the
central Y or Z (a side-impact or rollover record: the central channel is the lateral paths'
safing): then the frontal input is held at 0 g and the notes say so.
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import InputOptionError, PulseAxisError, PulseFormatError, PulsePlausibilityError
from ..kinematics import G0
from ..pulse import Pulse, PulseMeta
from ..sensor import DOOR_CHANNELS
from .filter_class import StatedFilter, from_name, one_statement

log = logging.getLogger(__name__)

# Relative tolerance on the sample interval: files store time with few digits (e.g. 0.000080).
DT_RTOL = 0.02
# The fastest input rate read. Crash-test data acquisition samples at 10-100 kHz (shock rigs up to
# 1 MHz); a rate far above that is a time base in the wrong unit or a corrupt header, and would
# otherwise reach the resampler (or the rest lead before time zero) as an array too big to exist.
MAX_INPUT_RATE_HZ = 10e6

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
    "ms2": _MS2,  # "accel_x_ms2": m/s^2 as headers abbreviate it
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
# The module's inputs a file's channel can feed (``sensing.sensor``'s channel names).
MODULE_INPUTS = (
    "x",
    "y",
    "z",
    "ufs",
    "sat_left",
    "sat_right",
    "roll_rate_dps",
    "door_left",
    "door_right",
)
AXES = MODULE_INPUTS  # --as-axis takes any of them
# Without one of these a file without X is refused: nothing else can make a decision.
_LATERAL_DECIDERS = ("sat_left", "sat_right", "roll_rate_dps")
# inputs two channels of which the user must choose between (``map_axes``)
_CHOSEN_BY_USER = ("y", "sat_left", "sat_right", "roll_rate_dps", "door_left", "door_right")
# Where a file may place a satellite (``RawChannel.location``) and the input it then feeds.
LOCATIONS = ("central", "ufs", "bpillar_left", "bpillar_right", "door_left", "door_right", "other")
SATELLITE_LOCATIONS = ("bpillar_left", "bpillar_right")
QUANTITIES = ("accel", "rate", "pressure")
# The file's axis times this is the project's axis (module docstring), for each frame.
_J211_SIGN = {
    ("accel", "x"): -1.0,
    ("accel", "y"): -1.0,
    ("accel", "z"): -1.0,
    ("rate", "x"): 1.0,
    ("pressure", "-"): 1.0,  # a pressure has no direction
}
# A roll rate beyond this is not a vehicle's (a dolly rollover peaks near 700 deg/s; rate
# sensors for crash tests reach 18,000 deg/s): a value in another unit, or garbage.
VEHICLE_BOUND_DPS = 20000.0
RATE_UNIT_SCALE_TO_DPS = {
    "deg/s": 1.0,
    "deg/sec": 1.0,
    "dps": 1.0,
    "°/s": 1.0,
    "degree/s": 1.0,
    "degrees/s": 1.0,
    "deg*s^-1": 1.0,
    "rad/s": 180.0 / math.pi,
    "rad/sec": 180.0 / math.pi,
    "1/s": 180.0 / math.pi,  # an angular rate in SI base units is rad/s
}
# A door cavity's pressure above ambient beyond this is not a door's (a crash's peak is tens
# of kPa, its membrane bursts): a value in another unit (Pa as kPa)
VEHICLE_BOUND_KPA = 500.0
# Before the crash a door reads its ambient: a gauge pressure near 0. An absolute pressure
# (about 101 kPa at sea level, 70 at 3,000 m) reads far above this (``check_gauge``)
AT_REST_BOUND_KPA = 20.0
PRESSURE_UNIT_SCALE_TO_KPA = {
    "kpa": 1.0,
    "pa": 1e-3,
    "hpa": 0.1,
    "mbar": 0.1,
    "bar": 100.0,
    "psi": 6.894757293168,
}


def module_input_of(axis: str | None, location: str | None, quantity: str) -> str | None:
    """The module input a channel with this axis, location and quantity feeds; None when no
    input reads it (a B-pillar X, a pitch rate, a channel elsewhere on the body)."""
    if quantity == "rate":
        return "roll_rate_dps" if axis == "x" and location in (None, "central") else None
    if quantity == "pressure":
        return location if location in DOOR_CHANNELS else None
    if location in DOOR_CHANNELS:
        return None  # an accelerometer in a door: no input reads it
    if location in (None, "central"):
        return axis
    if location == "ufs":
        return "ufs" if axis == "x" else None
    if location == "bpillar_left":
        return "sat_left" if axis == "y" else None
    if location == "bpillar_right":
        return "sat_right" if axis == "y" else None
    return None


_ISO_CHANNEL = re.compile(
    r"([0-9A-Z?]{2})([0-9A-Z?]{4})([0-9A-Z?]{6})(AC|AV)([XYZ])", re.IGNORECASE
)
# A pressure's code (physical dimension PR): a pressure has no direction, so position 15 is
# any character (ISO/TS 13499 RED B gives "0", undefined/other). Matched only where
# _ISO_CHANNEL does not match, so no accelerometer or rate code is read otherwise than before;
# name_placement (MDF4, TDMS names) and the CSV reader still look for AC/AV codes alone (the
# TDMS reader takes a PR code only standing alone: ``sensing.io.tdms.tdms_placement``).
_ISO_PRESSURE = re.compile(
    r"([0-9A-Z?]{2})([0-9A-Z?]{4})([0-9A-Z?]{6})(PR)([0-9A-Z?])", re.IGNORECASE
)
# ISO/TS 13499 RED B 1.6.2 (as transcribed in jonaskeller14/pyisomme, pyisomme/channel_codes.xml):
# physical dimension PR "Pressure" (default unit Pa); main locations DOOR "Door" and DOPA "Door
# Panel"; fine locations 1-3 LE "Left", RI "Right", FR "Front", RE "Rear"; position (2) 0
# "Undefined", 1-9 and A-Z the seats, an occupant's sensor (a dummy's abdominal pressure).
# Not confirmed: how laboratories code a door cavity's pressure sensor in practice (which fine
# location carries the side, whether the position is used for front/rear): the code's words are
# therefore read by word_placement's rule with the channel's name, and anything unclear, or
# placed anywhere but a door, feeds no input.
_ISO_DOOR_MAINS = {"DOOR", "DOPA"}
_ISO_UNPLACED_MAINS = {"0000", "????"}  # "Undefined": the name may place the channel
_ISO_FINE_WORDS = {"LE": "left", "RI": "right", "FR": "front", "RE": "rear"}


def _iso_pressure_placement(m: re.Match, name: str) -> tuple[None, str, str]:
    """(None, location, "pressure") of a PR code (module docstring of ``iso_placement``)."""
    seat, main, fine = m.group(1).upper(), m.group(2).upper(), m.group(3).upper()
    if seat[1] not in "0?":
        return None, "other", "pressure"  # on an occupant (a dummy's abdominal pressure)
    words = [w.lower() for w in _NAME_WORD.findall(name or "")]
    if main in _ISO_DOOR_MAINS:
        words.append("door")
        words += [
            _ISO_FINE_WORDS[f] for f in (fine[0:2], fine[2:4], fine[4:6]) if f in _ISO_FINE_WORDS
        ]
    elif main not in _ISO_UNPLACED_MAINS:
        return None, "other", "pressure"  # the code places it elsewhere (an airbag, a tank)
    _, location, _ = word_placement(words, None, False, pressure=True)
    return None, location or "other", "pressure"


def iso_placement(code: str, name: str = "") -> tuple[str | None, str | None, str | None]:
    """(axis, location, quantity) of an ISO/TS 13499 channel code (``10BPILLE00ACYP``) and the
    channel's free-text name: position 2 the seat position (0 the vehicle structure, else an
    occupant), 3-6 the main location (``BPIL`` B-pillar, 7-8 ``LE``/``RI`` its side; ``ENGN``
    the engine), 13-14 the dimension (``AC``/``AV``), 15 the direction. A name that says
    B-pillar, radiator, upfront or crush zone places a channel whose code does not.

    A pressure (dimension ``PR``, no axis) feeds a door input only where it is on the vehicle
    structure (position 0), its main location is the door (``DOOR``, ``DOPA``; or undefined,
    ``0000``, where its name alone places it) and the fine locations and the name together
    name one side and no rear (``word_placement``'s rule: ``10DOORLEFR00PR0P``, or
    ``100000000000PR0P`` named "Door pressure front left"): a rear door's, a sideless door's
    or a pressure elsewhere is ``other``, which no input reads."""
    m = _ISO_CHANNEL.search(code or "")
    if m is None:
        p = _ISO_PRESSURE.search(code or "")
        if p is not None:
            return _iso_pressure_placement(p, name)
    axis = quantity = None
    location = None
    text = (name or "").upper()
    if m:
        axis = m.group(5).lower()
        quantity = "accel" if m.group(4).upper() == "AC" else "rate"
        seat, main, fine = m.group(1).upper(), m.group(2).upper(), m.group(3).upper()
        if seat[1] not in "0?":
            return axis, "other", quantity  # on an occupant (a dummy)
        if main == "BPIL":
            side = fine[:2]
            location = {"LE": "bpillar_left", "RI": "bpillar_right"}.get(side, "other")
            return axis, location, quantity
        if main == "ENGN":
            return axis, "other", quantity
        if main in _ISO_DOOR_MAINS:
            # a door's accelerometer moves with the door (intrusion), not with the module: no
            # input reads it unless mapped (as module_input_of says of one in door_left/right)
            return axis, "other", quantity
    if "B-PILLAR" in text or "B PILLAR" in text or "BPILLAR" in text:
        left, right = "LEFT" in text, "RIGHT" in text
        location = ("bpillar_left" if left else "bpillar_right") if left != right else "other"
    elif any(w in text for w in ("RADIATOR", "UPFRONT", "CRUSH ZONE")):
        location = "ufs"
    return axis, location, quantity


_NAME_WORD = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|[0-9]+")


# words that say a channel is an acceleration, whatever its unit says ("accel_x [deg/s]" is an
# acceleration in a wrong unit, an error that says so, not a rate)
ACCEL_WORDS = {"accel", "acc", "acceleration", "decel", "deceleration"}


def unit_says(tokens: Sequence[str], unit: str | None) -> tuple[bool, bool]:
    """(rate, pressure): whether a channel's unit makes it an angular rate (deg/s, rad/s: unless
    its words say acceleration) or a pressure, as the CSV reader, MDF4 and TDMS read it."""
    rate = unit is not None and unit_key(unit) in RATE_UNIT_SCALE_TO_DPS
    return rate and not set(tokens) & ACCEL_WORDS, is_pressure_unit(unit)


def own_door_pressure(tokens: Sequence[str], unit: str | None) -> bool:
    """The module's own names ``door_left``/``door_right`` are its door pressure sensors unless
    the unit is an acceleration's: one without a unit, or in a unit no reader knows, is then an
    error that names it (``resolve_pressure_units``), not a door channel read as something
    else or dropped without a word. The CSV, MDF4 and TDMS readers' one rule."""
    own = list(tokens) in (["door", "left"], ["door", "right"])
    return own and (unit is None or unit_key(unit) not in UNIT_SCALE_TO_G)


def name_placement(
    name: str, axis: str | None, unit: str | None = None, context: str = ""
) -> tuple[str | None, str | None, str]:
    """(axis, location, quantity) a measurement channel's name gives (MDF4, TDMS): an ISO code in
    it, else its words: ``RollRate``/``Gyro_X`` a rate about X, ``UFS``/``Upfront`` the upfront
    satellite (X), ``SatLeft``/``BPillarRightY`` a B-pillar satellite (Y), an occupant's word a
    dummy's sensor; ``axis`` is what the name's axis word said; ``unit`` the channel's stated
    unit (``unit_says``: a rate's or a pressure's makes it one, its words then placing it,
    ``word_placement``); ``context`` more words that place it (a TDMS channel's group)."""
    m = _ISO_CHANNEL.search(name)
    if m:
        a, loc, q = iso_placement(m.group(0), name)
        return a, loc, q or "accel"
    for w in re.split(r"[\s_\[\](){}]+", name):
        # a pressure's code standing as a word of the name ("10DOORLEFR00PR0P [kPa]"), as the
        # TDMS reader takes one: a door pressure so named is one, not a channel dropped
        if len(w) in (15, 16) and _ISO_PRESSURE.match(w):
            a, loc, q = iso_placement(w, name)
            return a, loc, q or "accel"
    own = [w.lower() for w in _NAME_WORD.findall(name)]
    tokens = [w.lower() for w in _NAME_WORD.findall(context)] + own
    rate_unit, pressure = unit_says(tokens, unit)
    pressure = pressure or own_door_pressure(own, unit)
    rate = bool(set(tokens) & {"rate", "gyro", "angular", "dps"}) or rate_unit
    return word_placement(tokens, axis, rate, pressure)


def is_pressure_unit(unit: str | None) -> bool:
    return unit is not None and unit_key(unit) in PRESSURE_UNIT_SCALE_TO_KPA


# no single letters: "accel_y_b_r" is not a right B-pillar satellite
_LEFT_WORDS, _RIGHT_WORDS = {"left", "lh", "lhs"}, {"right", "rh", "rhs"}
_PILLAR_WORDS = {"sat", "satellite", "pillar", "bpillar", "bpil"}
_UPFRONT_WORDS = {"ufs", "upfront", "frontsat", "crushzone"}
_RATE_AXES = {"roll": "x", "pitch": "y", "yaw": "z"}
_PRESSURE_WORDS = {"pressure", "press", "pres"}
# the module's door sensors are the front doors': a rear door's cavity feeds no input
# the body around a door: an accelerometer there moves with the body, not with the door
STRUCTURE_WORDS = {
    "sill",
    "rocker",
    "pillar",
    "bpillar",
    "striker",
    "hinge",
    "crossmember",
    "opening",
}
_REAR_WORDS = {"rear", "rr", "rl", "back", "2nd", "second"}
# an occupant's (a dummy's) sensor: it moves with the occupant, not with the module
OCCUPANT_WORDS = {
    "dummy",
    "atd",
    "occupant",
    "driver",
    "passenger",
    "head",
    "neck",
    "chest",
    "thorax",
    "rib",
    "spine",
    "lumbar",
    "abdomen",
    "pelvis",
    "femur",
    "tibia",
    # the same in the other languages of crash-test labs' channel names (a German head
    # channel, Fahrer/Kopf_X, was taken for the module's X; helper 33)
    "fahrer",
    "beifahrer",
    "insasse",
    "puppe",
    "kopf",
    "hals",
    "nacken",
    "brust",
    "becken",
    "oberschenkel",
    "schienbein",
    "conducteur",
    "passager",
    "mannequin",
    "tete",
    "tête",
    "cou",
    "poitrine",
    "bassin",
    "conductor",
    "pasajero",
    "maniqui",
    "maniquí",
    "cabeza",
    "pecho",
    "guidatore",
    "conducente",
    "passeggero",
    "manichino",
    "testa",
    "torace",
    "bacino",
}


def word_placement(
    tokens: Sequence[str], axis: str | None, rate: bool, pressure: bool = False
) -> tuple[str | None, str | None, str]:
    """(axis, location, quantity) of a channel from its name's lower-case words (the CSV
    header's, an MDF4/TDMS name's), its axis word's ``axis``, and whether the caller reads it
    as a rate (or a pressure, by its unit): a rate's axis from roll/pitch/yaw, an upfront
    satellite (X), a B-pillar satellite (Y) on the side its words name, a pressure in the door
    its words name (on none or both: no input reads it)."""
    words = set(tokens)
    if pressure or words & _PRESSURE_WORDS:
        left = bool(words & (_LEFT_WORDS | {"fl"}))
        right = bool(words & (_RIGHT_WORDS | {"fr"}))
        if ("door" in words or words & {"fl", "fr"}) and left != right and not words & _REAR_WORDS:
            return None, "door_left" if left else "door_right", "pressure"
        return None, "other", "pressure"
    if words & OCCUPANT_WORDS:  # no input reads an occupant's (a dummy's) sensor
        return axis, "other", "rate" if rate else "accel"
    if rate:
        named = [_RATE_AXES[t] for t in tokens if t in _RATE_AXES]
        return (named[0] if named else axis), None, "rate"
    if words & _UPFRONT_WORDS:
        return axis or "x", "ufs", "accel"
    if words & _PILLAR_WORDS:
        if bool(words & _LEFT_WORDS) == bool(words & _RIGHT_WORDS):
            return axis, "other", "accel"
        loc = "bpillar_left" if words & _LEFT_WORDS else "bpillar_right"
        return axis or "y", loc, "accel"
    if "door" in words and not words & STRUCTURE_WORDS:
        return axis, "other", "accel"  # a door's accelerometer: no input reads it (above)
    return axis, None, "accel"


def names_file(path: Path, name: str) -> bool:
    """Whether ``name`` (``--channel``) names the channel file ``path``: its file name, or its
    number with or without leading zeros (``146``, ``0146``, ``.146``)."""
    n = name.strip().lstrip(".").lower()
    number = path.suffix[1:]
    if n.isdigit() and number.isdigit():
        return int(n) == int(number)
    return n in (number.lower(), path.name.lower())


def input_axis(name: str) -> str:
    """The vehicle axis a module input reads (its sign rule on import)."""
    return {
        "ufs": "x",
        "sat_left": "y",
        "sat_right": "y",
        "roll_rate_dps": "x",
        "door_left": "-",
        "door_right": "-",
    }.get(name, name)


def input_quantity(name: str) -> str:
    if name in DOOR_CHANNELS:
        return "pressure"
    return "rate" if name == "roll_rate_dps" else "accel"


def resolve_pressure_units(
    stated: str | None, path: Path, what: str, line: int | None = None
) -> tuple[float, str, str | None]:
    """``resolve_units`` for a door pressure: (scale to kPa, "kPa", note of a conversion or
    None). An error when the unit is not stated or is not a pressure."""
    if stated is None or not stated.strip():
        raise PulseFormatError(
            path,
            f"{what} is a pressure with no unit: state kPa (or Pa, hPa, mbar, bar, psi) in the "
            "file (a CSV header 'door_left [kPa]')",
            line,
        )
    key = unit_key(stated)
    if key not in PRESSURE_UNIT_SCALE_TO_KPA:
        raise PulseFormatError(
            path,
            f"{what}: unit {stated!r} is not a pressure ({sorted(PRESSURE_UNIT_SCALE_TO_KPA)})",
            line,
        )
    scale = PRESSURE_UNIT_SCALE_TO_KPA[key]
    note = None if scale == 1.0 else f"{what}: units {stated!r} converted to kPa"
    return scale, "kPa", note


def resolve_rate_units(
    stated: str | None, path: Path, what: str, line: int | None = None
) -> tuple[float, str, str | None]:
    """``resolve_units`` for an angular rate: (scale to deg/s, "deg/s", note of a conversion or
    None). An error when the unit is not stated or is not an angular rate."""
    scale = _rate_scale_to_dps(stated, path, what, line)
    note = None if scale == 1.0 else f"{what}: units {stated!r} converted to deg/s"
    return scale, "deg/s", note


def _rate_scale_to_dps(unit: str | None, path: Path, what: str, line: int | None = None) -> float:
    if unit is None or not unit.strip():
        raise PulseFormatError(
            path,
            f"{what} is an angular rate with no unit: state deg/s or rad/s in the file "
            f"(a CSV header 'roll_rate_dps' or 'roll_rate [rad/s]')",
            line,
        )
    key = unit_key(unit)
    if key not in RATE_UNIT_SCALE_TO_DPS:
        raise PulseFormatError(
            path,
            f"{what}: unit {unit!r} is not an angular rate ({sorted(RATE_UNIT_SCALE_TO_DPS)})",
            line,
        )
    return RATE_UNIT_SCALE_TO_DPS[key]


def unit_key(unit: str) -> str:
    return unit.strip().lower().replace(" ", "")


def unit_scale_to_g(unit: str, path: Path, line: int | None = None, what: str = "") -> float:
    key = unit_key(unit)
    if key not in UNIT_SCALE_TO_G:
        lead = f"{what}: " if what else ""
        raise PulseFormatError(
            path,
            f"{lead}unit {unit!r} is not an acceleration unit ({sorted(UNIT_SCALE_TO_G)})",
            line,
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
        scale = unit_scale_to_g(stated, path, line, what)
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
            path, f"time does not increase ({float(t[k - 1])!r} then {float(t[k])!r})", line_of(k)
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


def t0_index(t: np.ndarray, fs_hz: float, path: Path, notes: list[str] | None = None) -> int:
    """Index of the sample nearest time zero (first contact); a time zero between samples is
    said in ``notes`` (``t0_snap_note``)."""
    if t[0] > 0.5 / fs_hz or t[-1] < 0:
        raise PulseFormatError(path, f"time zero is outside the data ({t[0]:.6g} .. {t[-1]:.6g} s)")
    k = -float(t[0]) * fs_hz
    _say(notes, t0_snap_note(k, fs_hz))
    return int(np.clip(round(k), 0, t.size - 1))


def t0_from_offset(
    t_first_s: float, dt_s: float, n: int, path: Path, notes: list[str] | None = None
) -> int:
    """Index of time zero from the time of the first sample; an error unless it is in the data
    (and finite: ``round(inf)`` would raise a bare OverflowError)."""
    k = -t_first_s / dt_s
    if not math.isfinite(k) or not 0 <= round(k) < n:
        raise PulseFormatError(
            path, f"time zero is outside the data (first sample at {t_first_s:.6g} s, {n} samples)"
        )
    _say(notes, t0_snap_note(k, 1.0 / dt_s))
    return int(round(k))


# time zero this far (a fraction of a sample) from the nearest sample is said: every time is
# from that sample (a 1 kHz record's RTTF 0.35 ms late, unsaid; helper 38)
T0_SNAP_SAID = 0.05


def t0_snap_note(k: float, fs_hz: float) -> str | None:
    """What snapping time zero (``k`` samples from the first, not whole) to its nearest sample
    moves every time by, where that is ``T0_SNAP_SAID`` of a sample or more."""
    off = round(k) - k  # samples the figures' time zero is after the true one
    if abs(off) < T0_SNAP_SAID:
        return None
    ms = 1000.0 * off / fs_hz
    return (
        f"time zero falls between samples: times are from the nearest sample, {abs(ms):.3g} ms "
        f"{'after' if ms > 0 else 'before'} it (every time from time zero {'early' if ms > 0 else 'late'} "
        f"by that much; {abs(off):.2f} of a sample at {fs_hz:g} Hz)"
    )


def _say(notes: list[str] | None, note: str | None) -> None:
    if notes is not None and note is not None:
        notes.append(note)


@dataclass(frozen=True)
class RawChannel:
    """One channel as the file gives it, before input mapping and signs."""

    label: str  # the file's name: CSV header, EV5 curve number, MME code, TDMS group/channel
    axis: str | None  # "x", "y", "z" from the file; None when the file does not say
    values_g: np.ndarray  # g for an acceleration, deg/s for a rate; the file's signs
    units: str = "g"  # as the file (or --units) stated them
    line_of: LineOf | None = None  # sample index -> line in the file, for error messages
    aliases: tuple[str, ...] = ()  # other names --channel may use (column number, file number)
    location: str | None = None  # LOCATIONS; None: the file does not say (read as central)
    quantity: str = "accel"  # QUANTITIES
    # a filter the file states beyond the channel's name (an ISO-MME header's frequency class)
    stated_filter: StatedFilter | None = None

    @property
    def module_input(self) -> str | None:
        return module_input_of(self.axis, self.location, self.quantity)

    def describe(self) -> str:
        mi = self.module_input
        if mi in ("x", "y", "z"):
            what = mi.upper()
        elif mi:
            what = mi
        elif self.axis is None and self.location in (None, "central") and self.quantity == "accel":
            what = "?"
        else:
            q = self.quantity
            what = f"{(self.axis or '?').upper()} {q} at {self.location or 'central'}: no input"
        return f"{self.label} ({what})"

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
    notes: list[str] | None = None,
) -> tuple[dict[str, RawChannel], bool]:
    """Choose the channel each module input takes among ``channels``: by the file's own axes,
    locations and quantities, or by the user's explicit mapping (``channel`` names paired in
    order with ``as_axis``). Returns ({input: channel}, mapped_by_user). Raises
    ``PulseAxisError`` listing the channels.

    Two channels for X, Y or an input that fires side or rollover bags (a B-pillar satellite,
    the roll rate, a door pressure) are an error (the user chooses); two for Z or the upfront
    satellite leave that input out, with a note in ``notes`` (a file with several Z channels ran
    before that input existed, and still runs; the frontal decision says it is central-only).
    A B-pillar satellite needs the central Y, the side path's safing: without it a side record
    is an error, and a rollover or frontal record's notes say the side path cannot fire."""
    names, axes = _as_list(channel), [a.strip().lower() for a in _as_list(as_axis)]
    for a in axes:
        if a not in MODULE_INPUTS:
            raise InputOptionError(f"--as-axis {a!r}: must be one of {', '.join(MODULE_INPUTS)}")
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
        by_label = [c for c in hits if c.label.lower() == n.strip().lower()]
        if len(hits) > 1 and len(by_label) != 1:
            # a bare TDMS name in two groups ("AccelX" in Dummy/ and Vehicle/): the first one
            # found would be a guess
            raise PulseAxisError(
                path,
                f"--channel {n!r} names {len(hits)} channels ({channel_list(hits)}): "
                "give the one meant by its full name",
            )
        hits = by_label or hits
        if any(hits[0] is c for c in picked):
            raise InputOptionError(f"--channel {n!r}: that channel is named twice")
        picked.append(hits[0])
    chosen: dict[str, RawChannel] = {}
    if axes:
        for c, a in zip(picked, axes, strict=True):
            if c.quantity != input_quantity(a):
                kind = {"rate": "an angular rate", "pressure": "a pressure"}.get(
                    c.quantity, "an acceleration"
                )
                raise PulseAxisError(
                    path, f"channel {c.label} is {kind}: it cannot be the module's {a} input"
                )
            chosen[a] = c
        used = {id(c) for c in picked}
        # unmapped inputs still come from the file, but never from a channel the user moved
        pool = [c for c in channels if id(c) not in used]
    else:
        for c in picked:
            if c.module_input is None:
                raise PulseAxisError(
                    path,
                    f"channel {c.describe()}: no module input reads it; map it with "
                    f"--channel {c.label} --as-axis INPUT ({', '.join(MODULE_INPUTS)})",
                )
        pool = picked or list(channels)
    for a in MODULE_INPUTS:
        if a in chosen:
            continue
        same = [c for c in pool if c.module_input == a]
        if len(same) > 1:
            msg = (
                f"{len(same)} {a.upper() if len(a) == 1 else a} channels ({channel_list(same)}): "
                f"choose one with --channel NAME"
            )
            # two X channels are always the user's choice (X decides the frontal bags); two Y
            # are too, and two of a channel that fires side or rollover bags (a satellite, the
            # gyro, a door: left out, that side could never fire, and a pole crash ran as a
            # confident no deploy; helper 35), unless the user is already mapping channels
            # (then the input is left out, said)
            if a == "x" or (a in _CHOSEN_BY_USER and not axes):
                raise PulseAxisError(path, msg)
            if notes is not None:
                notes.append(f"no {a} input: {msg}")
            log.warning("%s: no %s input: %s", path, a, msg)
            continue
        if same:
            chosen[a] = same[0]
    lateral_record = any(a in chosen for a in _LATERAL_DECIDERS) and (
        "y" in chosen or "z" in chosen
    )
    sats = [a for a in ("sat_left", "sat_right") if a in chosen]
    if sats and "y" not in chosen:
        # the central Y is the side path's safing: without it no side bag can fire
        said = (
            f"{' and '.join(sats)} without the central Y: the side path's safing is the "
            "central Y, so no side bag could fire"
        )
        if "roll_rate_dps" not in chosen and "x" not in chosen:
            raise PulseAxisError(
                path,
                f"{said} ({listing}); is the central Y under another axis? map it with "
                "--channel NAME --as-axis y",
            )
        if notes is not None:  # a rollover or frontal record: its own paths still decide
            notes.append(f"no central Y input: {said}")
    if "x" not in chosen and not lateral_record:
        hint = (
            "the module's X input takes only an X (longitudinal) channel; "
            "map one explicitly with --channel NAME --as-axis x (a side or rollover record "
            "without X needs a B-pillar satellite or a roll rate and the central Y or Z)"
        )
        raise PulseAxisError(path, f"no X channel ({listing}): {hint}")
    return chosen, bool(axes)


def check_bound(path: Path, ch: RawChannel, values: np.ndarray, t0: int, fs_hz: float) -> None:
    """A sample beyond ``VEHICLE_BOUND_G`` (a rate beyond ``VEHICLE_BOUND_DPS``) is an error
    naming the sample (index, time, line)."""
    bound, unit, what = {
        "rate": (VEHICLE_BOUND_DPS, "deg/s", "a vehicle rate sensor"),
        "pressure": (VEHICLE_BOUND_KPA, "kPa", "a door pressure sensor"),
    }.get(ch.quantity, (VEHICLE_BOUND_G, "g", "a vehicle accelerometer"))
    over = np.flatnonzero(~(np.abs(values) <= bound))
    if over.size:
        k = int(over[0])
        line = ch.line_of(k) if ch.line_of else None
        raise PulsePlausibilityError(
            path,
            f"channel {ch.label}: sample {k} (t = {1000.0 * (k - t0) / fs_hz:.3f} ms) is "
            f"{values[k]:.6g} {unit}, beyond the {bound:g} {unit} range of {what}"
            + (f" ({over.size} samples in all)" if over.size > 1 else ""),
            line,
        )


def check_gauge(path: Path, ch: RawChannel, values: np.ndarray, t0: int, fs_hz: float) -> None:
    """A door pressure must be gauge (kPa above ambient): its median before time zero (the
    first 10 ms where the record starts at it) within ``AT_REST_BOUND_KPA`` of 0, else the file
    holds an absolute pressure, which the module would read as a crash (or a fault)."""
    rest = values[:t0] if t0 > 0 else values[: max(1, int(round(0.010 * fs_hz)))]
    level = float(np.median(rest))
    if abs(level) > AT_REST_BOUND_KPA:
        raise PulsePlausibilityError(
            path,
            f"channel {ch.label}: the door pressure reads {level:.1f} kPa at rest (before time "
            f"zero): an absolute pressure? the module reads gauge pressure, kPa above ambient "
            f"(subtract the ambient, or state the unit of a gauge channel)",
        )


# A record that starts at time zero gets this much rest (0 g, 0 deg/s, 0 kPa) before it: the
# library's lead-in (``sensing.library.LEAD_IN_MS``)
REST_LEAD_MS = 20.0


_UNFILTERED = math.inf


def _stated_band(path: Path, c: RawChannel, name: str, notes: list[str]) -> float | None:
    """The band (CFC) the file states channel ``c`` (feeding input ``name``) already has:
    ``_UNFILTERED`` where it states none or says unfiltered, None for a filter of unknown band;
    a stated filter goes into ``notes``. Two statements that disagree are an error."""
    said = one_statement(from_name(c.label), c.stated_filter)
    if isinstance(said, str):
        raise PulseFormatError(
            path,
            f"channel {c.label}: the file states two different filters ({said}): which one "
            "its data had cannot be known",
        )
    if said is None or said.cfc == _UNFILTERED:
        return _UNFILTERED
    shown = name if len(name) > 1 else name.upper()
    if said.cfc is None:
        notes.append(
            f"{shown}: the file states {said.text}: its band is unknown, and it is read as if "
            "unfiltered (a figure that depends on the band may be off)"
        )
    else:
        notes.append(
            f"{shown}: filtered to {said.what} in the file ({said.source}): the analysis does "
            "not filter it again (a CFC filter run twice is narrower than its class); the "
            "module is fed it as it is, with its band, not the real sensor's"
        )
    return said.cfc


def with_rest_before_time_zero(pulse: Pulse) -> Pulse:
    """A record that starts at time zero (no pre-crash sample) with ``REST_LEAD_MS`` of rest
    before it, said in its notes; any other record as it is. The module is powered and at rest
    before a crash, and takes its first sample as its zero-g offset: fed a record that starts at
    contact, it would take the crash's first sample for rest (a square pulse of 20 g from time
    zero read as 0 g: no fire)."""
    if pulse.t0_index > 0:
        return pulse
    n = int(round(REST_LEAD_MS * pulse.fs_hz / 1000.0))
    accel = np.hstack([np.zeros((pulse.accel_g.shape[0], n)), pulse.accel_g])
    note = (
        f"the record starts at time zero: {REST_LEAD_MS:g} ms at rest (0 g) put before it, so "
        "the module powers up at rest as in the vehicle (its first sample is its zero-g offset)"
    )
    meta = replace(pulse.meta, notes=(*pulse.meta.notes, note), no_pretrigger=True)
    return replace(pulse, accel_g=accel, t0_index=n, meta=meta)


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
    from .plausibility import (
        check_at_rest_before_time_zero,
        check_lateral_plausibility,
        check_plausibility,
        check_roll_rate_plausibility,
        single_satellite_note,
    )

    if not (math.isfinite(fs_hz) and 0 < fs_hz <= MAX_INPUT_RATE_HZ):
        raise PulseFormatError(
            path,
            f"sample rate {fs_hz:.6g} Hz is not a crash record's (at most "
            f"{MAX_INPUT_RATE_HZ:.0f} Hz): a time base in the wrong unit, or a corrupt header?",
        )
    if isinstance(polarity, str) and polarity.strip().lower() == "inverted":
        # the other of the format's own convention (a matrix case's "inverted")
        polarity = "j211" if file_polarity == "decel-positive" else "decel-positive"
    user_polarity = normalise_polarity(polarity)
    effective = user_polarity or file_polarity
    all_notes = list(notes)
    user_inputs = {a.strip().lower() for a in _as_list(as_axis)}
    chosen, mapped = map_axes(path, channels, channel, as_axis, all_notes)
    j211 = effective == "j211"
    negated: list[str] = []
    kept_sign: list[str] = []
    rows, names, labels = [], [], []
    filtered: list[tuple[str, float | None]] = []
    for a in MODULE_INPUTS:
        if a not in chosen:
            continue
        c = chosen[a]
        v = np.asarray(c.values_g, dtype=float)
        check_bound(path, c, v, t0, fs_hz)
        if c.quantity == "pressure":
            check_gauge(path, c, v, t0, fs_hz)
        ax = input_axis(a)
        if j211 and _J211_SIGN[(input_quantity(a), ax)] < 0:
            if c.axis in (ax, None) or user_polarity is not None:
                v = -v
                negated.append(a)
            else:
                # a channel the file gives another axis keeps its recorded sign where it is
                # mapped, unless --polarity says how to read it (the user knows the sensor)
                kept_sign.append(a)
        rows.append(v)
        names.append(a)
        labels.append(c.label)
        band = _stated_band(path, c, a, all_notes)
        if band != _UNFILTERED:
            filtered.append((a, band))
        if a in user_inputs or c.module_input != a:
            all_notes.append(
                f"channel {c.label} (file axis {(c.axis or 'unknown').upper()}) "
                f"mapped to {a if len(a) > 1 else a.upper()} by --as-axis"
            )
    if "x" in negated:
        all_notes.append(
            polarity_note
            or (
                "X negated on import: --polarity j211 (deceleration recorded as negative)"
                if user_polarity
                else "X negated on import: the file records deceleration as negative X (J211)"
            )
        )
    # an input along X (the upfront satellite) is negated for X's reason, not Y's or Z's
    along_x = [a for a in negated if a != "x" and input_axis(a) == "x"]
    others = [a for a in negated if a != "x" and a not in along_x]
    if along_x:
        all_notes.append(
            f"{', '.join(along_x)} negated on import: the file records deceleration as negative "
            "X (J211), the module as positive"
        )
    if others:
        all_notes.append(
            f"{', '.join(others)} negated on import: SAE J211 Y is positive to the right and Z "
            f"down; the module's Y is positive to the left and Z up"
        )
    if kept_sign:
        all_notes.append(
            f"{', '.join(kept_sign)}: recorded sign kept (the channel's file axis is another; "
            f"pass --polarity to say how to read it)"
        )
    if "x" not in chosen:
        all_notes.append(
            "no X channel: the frontal input is held at 0 g (a side-impact or rollover record)"
        )
    meta = replace(
        meta,
        polarity_inverted="x" in negated,
        source_channels=tuple(labels),
        filtered=tuple(filtered),
        axis_source="user" if mapped else "file",
        notes=tuple(meta.notes) + tuple(all_notes),
    )
    accel = np.vstack(rows) if len(rows) > 1 else rows[0][np.newaxis, :]
    pulse = Pulse(accel, fs_hz, meta, t0_index=t0, channel_names=tuple(names))
    check_at_rest_before_time_zero(pulse, path)
    pulse = with_rest_before_time_zero(pulse)
    if "sat_left" in chosen or "sat_right" in chosen:
        check_lateral_plausibility(
            pulse,
            path,
            polarity=effective,
            polarity_explicit=user_polarity is not None,
            units_explicit=units_explicit,
        )
    if "roll_rate_dps" in chosen:
        check_roll_rate_plausibility(pulse, path, units_explicit=units_explicit)
    if "sat_left" in chosen or "sat_right" in chosen:
        lone = single_satellite_note(pulse)
        if lone:
            pulse = replace(pulse, meta=replace(pulse.meta, notes=(*pulse.meta.notes, lone)))
    if "x" in chosen:
        check_plausibility(
            pulse,
            path,
            polarity="j211" if "x" in negated else "decel-positive",  # how X was actually read
            polarity_explicit=user_polarity is not None,
            units_explicit=units_explicit,
        )
    return pulse
