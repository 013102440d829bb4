"""ASAM MDF4 (``.mf4``) acceleration channels, through the optional ``asammdf`` extra
(``pip install 'acu-emulator[mf4]'``): what CANape, DIAdem and asammdf itself write.

Every numeric channel of the file is a candidate, named as the file names it (``--channel NAME``
chooses, ``--as-axis`` maps); its axis comes from its name (``AccelX``, ``ACC_Y``, an ISO-MME
code such as ``10TUNL000000ACXP``), the satellites' and the gyro's from theirs too (``UFS``,
``SatLeft``, ``BPillarRightY``, ``RollRate``, a ``BPIL`` or ``AV`` ISO code:
``sensing.io.common.name_placement``), its unit from the channel's own unit (a channel without
one needs ``--units``; a rate needs its own unit), its time base from its master channel (s,
time zero at t = 0; the chosen channels must share one). DIAdem and asammdf data follow SAE J211
signs, so X, Y and Z accelerations are negated unless ``--polarity decel-positive``. A bus log in MF4 (python-can's
``CAN_DataFrame`` channels) is not a pulse: ``acu replay`` takes it as a log.
"""

from __future__ import annotations

import gc
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import PulseAxisError, PulseFormatError
from ..pulse import Pulse, PulseMeta
from .common import (
    RawChannel,
    assemble_pulse,
    check_time_base,
    map_axes,
    name_placement,
    resolve_pressure_units,
    resolve_rate_units,
    resolve_units,
    t0_index,
)
from .tdms import tdms_axis

BUS_LOG_CHANNEL = "CAN_DataFrame"  # python-can's (and ASAM's) bus-logging channel group


def _open(path: Path):
    try:
        from asammdf import MDF
    except ImportError:  # pragma: no cover - depends on the install
        raise PulseFormatError(
            path, "MF4 needs the optional extra: pip install 'acu-emulator[mf4]'"
        ) from None
    try:
        return MDF(str(path))
    except Exception as e:  # asammdf raises many kinds on damaged files
        why = f"not a readable MDF file: {e}"
    _collect_quietly()  # outside the except block: the exception held the object alive
    raise PulseFormatError(path, why)


def _collect_quietly() -> None:
    """Collect the MDF4 object whose constructor gave up, here and without a word. It sits in
    a reference cycle and its ``__del__`` fails (no ``_file``) whenever the collector finds it:
    on stderr long after our one-line error, or inside another library's C code, where it broke
    CPython 3.11's ``ast.parse`` ("AST constructor recursion depth mismatch") in a later test."""
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _: None
    try:
        gc.collect()
    finally:
        sys.unraisablehook = hook


def is_bus_log(path: str | Path) -> bool:
    """True when the MDF file holds CAN bus-logging channels rather than measurement data."""
    mdf = _open(Path(path))
    try:
        return any(name.startswith(BUS_LOG_CHANNEL) for name in mdf.channels_db)
    finally:
        mdf.close()


def _signals(mdf, path: Path) -> list:
    """Every numeric, one-dimensional, non-master channel, as asammdf signals (physical)."""
    masters = set()
    for gi, grp in enumerate(mdf.groups):
        m = mdf.masters_db.get(gi)
        if m is not None:
            masters.add(grp.channels[m].name)
    out = []
    seen = set()
    for name, where in mdf.channels_db.items():
        if name in masters or name in seen or name.startswith(BUS_LOG_CHANNEL):
            continue
        seen.add(name)
        gi, ci = where[0]
        try:
            sig = mdf.get(name, group=gi, index=ci)
        except Exception as e:  # a channel asammdf cannot read: named, not a traceback
            raise PulseFormatError(path, f"channel {name}: cannot be read: {e}") from None
        s = np.asarray(sig.samples)
        if s.ndim != 1 or s.dtype.kind not in "iuf":
            continue
        out.append(sig)
    if not out:
        raise PulseFormatError(path, "no numeric channel in the MDF file")
    return out


def load_mf4(
    path: str | Path,
    channel: str | Sequence[str] | None = None,
    polarity: str | None = None,
    as_axis: str | Sequence[str] | None = None,
    units: str | None = None,
) -> Pulse:
    path = Path(path)
    mdf = _open(path)
    try:
        if any(n.startswith(BUS_LOG_CHANNEL) for n in mdf.channels_db):
            raise PulseFormatError(
                path, "is a CAN bus log (CAN_DataFrame channels), not a pulse: acu replay it"
            )
        sigs = _signals(mdf, path)
    finally:
        mdf.close()
    # axes chosen on the channels' names first; values are converted once the choice is made
    by_name = {s.name: s for s in sigs}
    probe = []
    for s in sigs:
        axis, location, quantity = name_placement(s.name, tdms_axis(s.name, {}), s.unit or None)
        probe.append(
            RawChannel(
                label=s.name,
                axis=axis,
                values_g=np.zeros(0),
                units=s.unit,
                location=location,
                quantity=quantity,
            )
        )
    map_notes: list[str] = []  # an input left out among all the file's channels: said
    chosen, _ = map_axes(path, probe, channel, as_axis, map_notes)
    first = by_name[next(iter(chosen.values())).label]
    t = np.asarray(first.timestamps, dtype=float)
    fs = check_time_base(t, None, path)
    t0 = t0_index(t, fs, path, map_notes)
    raws, notes = [], list(map_notes)
    for c in chosen.values():
        s = by_name[c.label]
        ts = np.asarray(s.timestamps, dtype=float)
        if ts.shape != t.shape or not np.allclose(ts, t, rtol=0, atol=0.25 / fs):
            raise PulseAxisError(
                path, f"channels {first.name} and {s.name} have different time bases"
            )
        data = np.asarray(s.samples, dtype=float)
        if not np.all(np.isfinite(data)):
            k = int(np.flatnonzero(~np.isfinite(data))[0])
            raise PulseFormatError(path, f"channel {s.name}: non-finite value at sample {k}")
        stated = (s.unit or "").strip()
        if c.quantity == "rate":
            scale, unit, note = resolve_rate_units(stated or None, path, f"channel {s.name}")
        elif c.quantity == "pressure":
            scale, unit, note = resolve_pressure_units(stated or None, path, f"channel {s.name}")
        else:
            if not stated and units is None:
                raise PulseFormatError(
                    path, f"channel {s.name} has no unit: state the units with --units g|m/s^2"
                )
            scale, unit, note = resolve_units(stated or None, units, path, f"channel {s.name}")
        if note:
            notes.append(note)
        raws.append(
            RawChannel(
                label=s.name,
                axis=c.axis,
                values_g=data * scale,
                units=unit,
                location=c.location,
                quantity=c.quantity,
            )
        )
    x = raws[0]
    meta = PulseMeta(
        name=f"mf4-{path.stem}-{x.label}",
        source=str(path),
        kind="crash-test",
        sensor_location=x.label,
        axis=(x.axis or "?").upper(),
        units_in=x.units,
    )
    return assemble_pulse(
        path,
        raws,
        fs,
        t0,
        meta,
        file_polarity="j211",
        polarity=polarity,
        channel=channel,
        as_axis=as_axis,
        units_explicit=units is not None,
        notes=notes,
        polarity_note="X negated on import: MDF measurement data follow SAE J211 signs",
    )
