"""The crash-path registry, firmware layer: the integer class, trace columns and fault codes of
each path, referring to its float entry (``sensing.paths``: name, section, reference, version)
by name, so that no fact about a path is written twice.

The reference engine composes the paths from here, the trace's columns and the fault table come
from here, and ``firmware_model.fast`` checks its inlined kernel against it at import.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from sensing.paths import PathSpec, path_names
from sensing.paths import path as sensing_path

from ..errors import FirmwareLayoutError
from ..frontend import FRONTEND_FAULTS, Fault
from ..intcal import IntCalibration
from .bit import BitPath
from .few import FewPath
from .mwa import MwaPath
from .red import RedPath
from .sts import StsPath
from .ufs import UfsPath


@dataclass(frozen=True)
class Column:
    """One trace column of a path: an integer read from the path object after its step;
    ``awake_only`` columns read 0 while the algorithm sleeps."""

    name: str
    get: Callable[[Any], int]
    awake_only: bool = True
    unit: str = ""  # of the physical value: the integer times ``scale(ic)``
    scale: Callable[[IntCalibration], float] | None = None  # None: a count, flag or code


@dataclass(frozen=True)
class FirmwarePath:
    name: str  # the sensing.paths entry this completes
    # reset(), push(a) (a path with a window; an upfront one: push(a_u, u_ok)),
    # step(a, dv, d) -> bool, value
    cls: Callable[[IntCalibration], Any]
    columns: tuple[Column, ...]  # the trace adds c_<name>, the condition, after these
    faults: tuple[Fault, ...] = ()  # faults the path can latch (none of the shipped ones)

    @property
    def spec(self) -> PathSpec:
        return sensing_path(self.name)

    @property
    def version(self) -> str:
        return self.spec.version

    @property
    def sensor(self) -> str:
        """ "central" or "upfront": which front end's sample the path is fed."""
        return self.spec.sensor

    @property
    def trace_columns(self) -> tuple[str, ...]:
        return (*(c.name for c in self.columns), f"c_{self.name}")


def _value(p) -> int:
    return p.value


def _g(ic: IntCalibration) -> float:
    return ic.au_g


def _kmh(ic: IntCalibration) -> float:
    return ic.kmh_per_u_dv


PATHS: tuple[FirmwarePath, ...] = (
    FirmwarePath(
        "mwa",
        MwaPath,
        (
            Column("mwa", _value, unit="g", scale=_g),
            Column("mwa_thr", lambda p: p.threshold, unit="g", scale=_g),
        ),
    ),
    FirmwarePath(
        "red",
        RedPath,
        (Column("red", _value, unit="J/kg", scale=lambda ic: ic.u_v_mps**2),),
    ),
    FirmwarePath(
        "few",
        FewPath,
        (Column("prd", _value, unit="m^2/s^4", scale=lambda ic: ic.prd_unit),),
    ),
    FirmwarePath(
        "bit",
        BitPath,
        (Column("bit", _value, unit="km/h", scale=_kmh),),
    ),
    FirmwarePath(
        "sts",
        StsPath,
        (
            Column("sts_plateau", lambda p: p.plateau_level(), unit="g", scale=_g),
            Column("sts_short", lambda p: p.stiff, awake_only=False, unit="g", scale=_g),
            Column("sts_rise", lambda p: p.rise(), unit="g", scale=_g),
            # why the rough-road gate holds the event (sensing.stiffening.HELD_*), 0: open
            Column("sts_held", lambda p: p.held),
        ),
    ),
    FirmwarePath(
        "ufs",
        UfsPath,
        (
            Column("ufs", _value, unit="km/h", scale=lambda ic: ic.kmh_per_ufs_sum),
            Column("ufs_hold", lambda p: p.hold, awake_only=False, unit="samples"),
        ),
    ),
)
_extra: list[FirmwarePath] = []

# The columns every trace has, before the paths' groups (engine.ReferenceEngine._record)
CORE_COLUMNS = (
    "k",
    "raw_x",
    "a",
    "valid",
    "awake",
    "dv",
    "d",
    "guard_excess",
    "guard_limit",
    "safe_s",
    "armed",
    "blocked",
    "first",
    "second",
    "pretensioner",
    "off_q16",
    "fault_x",
    "fault_y",
    "a_y",
    "raw_u",
    "a_u",
    "u_valid",
    "fault_u",
    "u_judges",  # the satellite judges: fitted, no latched fault, the UFS path on
)


def registered() -> tuple[FirmwarePath, ...]:
    """The firmware entries in the float registry's order; a path in one registry but not the
    other is a ``FirmwareLayoutError``."""
    entries = PATHS + tuple(_extra)
    names = tuple(e.name for e in entries)
    if names != path_names():
        raise FirmwareLayoutError(
            f"crash paths differ between sensing.paths {path_names()} and "
            f"firmware_model.paths.registry {names}: each path needs both entries, in one order"
        )
    return entries


def trace_fields() -> tuple[str, ...]:
    """The trace's columns: the core ones, then each path's group."""
    return (*CORE_COLUMNS, *(c for e in registered() for c in e.trace_columns))


def faults() -> tuple[Fault, ...]:
    """The one fault table: the front end's faults and those the paths declare."""
    table = (*FRONTEND_FAULTS, *(f for e in registered() for f in e.faults))
    for attr in ("name", "code", "status_bit"):
        values = [getattr(f, attr) for f in table]
        if len(set(values)) != len(values):
            raise FirmwareLayoutError(f"two faults share a {attr}: {values}")
    return table


def fault_code(name: str | None) -> int:
    """The trace code of a fault (0: none)."""
    return next((f.code for f in faults() if f.name == name), 0)


def fault_name(code: int) -> str:
    for f in faults():
        if f.code == code:
            return f.name
    raise FirmwareLayoutError(f"fault code {code} is not in the fault table")


def fault_status_bit(name: str | None) -> int:
    """The fault's bit in the status frame's ``FaultBits`` (0: none)."""
    return next((f.status_bit for f in faults() if f.name == name), 0)


@contextmanager
def extra_path(entry: FirmwarePath) -> Iterator[FirmwarePath]:
    """Register ``entry`` after the shipped paths for a ``with`` block (with its float entry,
    ``sensing.paths.extra_path``). Not thread-safe: the registry is process state."""
    _extra.append(entry)
    try:
        yield entry
    finally:
        _extra.remove(entry)
