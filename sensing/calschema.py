"""The calibration schema: every field declares its unit, range and doc next to it.

A section is a frozen dataclass whose fields are made with ``param`` (a number or a list of
numbers, with its range) or ``flag`` (a switch); ``shipped("section")`` then sets every field's
default from the shipped TOML (``sensing/data/default_calibration.toml``), read once at import.
There is no second copy of a value in code, so the defaults cannot drift from the file, and a
field without a unit, range and doc is a ``TypeError`` when its module is imported.

Why ``dataclasses.field(metadata=...)`` and not a validation library (pydantic, attrs
validators): the sections stay plain frozen dataclasses, so ``replace``, ``asdict`` (which the
calibration's sha256 is computed from) and the integer conversion keep working unchanged; the
error keeps naming the dotted TOML key in our ``CalibrationError``; and the metadata is plain
data that ``acu calibration show`` and the calibration search read without a model layer or a
new dependency.
"""

from __future__ import annotations

import tomllib
from dataclasses import MISSING, Field, dataclass, field, fields
from importlib import resources
from typing import Any

from .errors import CalibrationError

SHIPPED_FILE = "data/default_calibration.toml"
# The shipped calibration, parsed once: the dataclass defaults and load_calibration(None) both
# come from this one dict.
SHIPPED: dict = tomllib.loads(resources.files("sensing").joinpath(SHIPPED_FILE).read_text())


@dataclass(frozen=True)
class FieldSpec:
    """What a calibration field is: its unit, inclusive range (items of a list each) and doc."""

    unit: str
    lo: float | bool
    hi: float | bool
    doc: str

    @property
    def range(self) -> tuple[float | bool, float | bool]:
        return (self.lo, self.hi)


def param(unit: str, lo: float, hi: float, doc: str) -> Any:
    """A numeric calibration field (or a list of numbers, each in ``lo .. hi``)."""
    if not (unit and doc) or not lo <= hi:
        raise TypeError(f"param needs a unit, a doc and lo <= hi (got {unit!r}, {lo}, {hi})")
    return field(metadata={"spec": FieldSpec(unit, lo, hi, doc)})


def flag(doc: str) -> Any:
    """A true/false calibration field."""
    if not doc:
        raise TypeError("flag needs a doc")
    return field(metadata={"spec": FieldSpec("bool", False, True, doc)})


def spec_of(f: Field) -> FieldSpec | None:
    return f.metadata.get("spec")


_TYPES = {"float": float, "int": int, "bool": bool, "str": str}


def shipped_table(section: str) -> dict:
    """The shipped TOML's table at a dotted path (``thresholds.belted``)."""
    node: Any = SHIPPED
    for part in section.split("."):
        if not isinstance(node, dict) or part not in node:
            raise TypeError(f"the shipped calibration has no [{section}] table")
        node = node[part]
    return node


def typed(annotation: str, value: Any) -> Any:
    """A TOML value as the field's type (TOML lists become tuples, integers of float fields
    become floats), so that a default is exactly what loading the file gives."""
    if annotation.startswith("tuple"):
        return tuple(float(v) for v in value)
    return _TYPES[annotation](value)


def shipped(section: str):
    """Class decorator, applied under ``@dataclass``: every field must be a ``param``/``flag``,
    and its default is the shipped TOML's value at ``section.<field>``."""

    def deco(cls):
        table = shipped_table(section)
        for name, annotation in cls.__annotations__.items():
            f = cls.__dict__.get(name)
            if not isinstance(f, Field) or spec_of(f) is None:
                raise TypeError(f"{section}.{name}: declare it with param() or flag()")
            if name not in table:
                raise TypeError(f"{section}.{name}: missing from the shipped calibration")
            f.default = typed(annotation, table[name])
        return cls

    return deco


def field_specs(cls) -> dict[str, FieldSpec]:
    """Every field of a section with its spec (a section without one is a bug, see ``shipped``)."""
    out = {}
    for f in fields(cls):
        s = spec_of(f)
        if s is None:
            raise TypeError(f"{cls.__name__}.{f.name} has no unit/range/doc")
        out[f.name] = s
    return out


def coerce(key: str, value, default):
    """``value`` checked against the type of ``default``; a mismatch names ``key``."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise CalibrationError(key, f"must be true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise CalibrationError(key, f"must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise CalibrationError(key, f"must be a number, got {value!r}")
        try:
            v = float(value)
        except OverflowError:  # an int beyond any float (from a dict; TOML caps at 64 bits)
            raise CalibrationError(key, f"must be finite, got {value!r}") from None
        if v != v or v in (float("inf"), float("-inf")):
            raise CalibrationError(key, "must be finite")
        return v
    if isinstance(default, tuple):
        if not isinstance(value, list | tuple) or not value:
            raise CalibrationError(key, f"must be a non-empty list of numbers, got {value!r}")
        return tuple(coerce(f"{key}[{i}]", v, 0.0) for i, v in enumerate(value))
    if isinstance(default, str):
        if not isinstance(value, str):
            raise CalibrationError(key, f"must be a string, got {value!r}")
        return value
    raise CalibrationError(key, "unsupported type")  # pragma: no cover


def check_section(cls, data, prefix: str):
    """Build section ``cls`` from a TOML table: every key known, present, typed and in range."""
    if not isinstance(data, dict):
        raise CalibrationError(prefix, "must be a table")
    specs = field_specs(cls)
    for k in data:
        if k not in specs:
            raise CalibrationError(f"{prefix}.{k}", f"unknown key (known: {', '.join(specs)})")
    values = {}
    for f in fields(cls):
        key = f"{prefix}.{f.name}"
        if f.name not in data:
            raise CalibrationError(key, "missing")
        default = f.default if f.default is not MISSING else f.default_factory()  # type: ignore[misc]
        v = coerce(key, data[f.name], default)
        s = specs[f.name]
        if not isinstance(default, bool):
            for item in v if isinstance(v, tuple) else (v,):
                if not (s.lo <= item <= s.hi):
                    raise CalibrationError(key, f"{item} is outside {s.lo} .. {s.hi}")
        values[f.name] = v
    return cls(**values)
