"""IIHS / NI DIAdem TDMS channels, through the optional ``nptdms`` extra (``pip install .[tdms]``).

A channel is named ``"group/channel"``; its waveform properties ``wf_increment`` (s) and
``wf_start_offset`` (s, time of the first sample relative to time zero) give the time base, and
``unit_string`` (or ``NI_UnitDescription``) the unit. IIHS data follow SAE J211 signs, so the
longitudinal channel is negated unless ``polarity="deceleration-positive"``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import PulseFormatError
from ..pulse import Pulse, PulseMeta
from .common import unit_scale_to_g


def load_tdms(path: str | Path, channel: str | None = None, polarity: str = "j211") -> Pulse:
    path = Path(path)
    try:
        from nptdms import TdmsFile
    except ImportError:  # pragma: no cover - depends on the install
        raise PulseFormatError(
            path, "TDMS needs the optional extra: pip install 'acu-emulator[tdms]'"
        ) from None
    with open(path, "rb") as fh:
        if fh.read(4) != b"TDSm":
            raise PulseFormatError(path, "not a readable TDMS file (no TDSm lead-in)")
    try:
        f = TdmsFile.read(path)
    except Exception as e:  # nptdms raises bare ValueError/KeyError/struct.error on bad files
        raise PulseFormatError(path, f"not a readable TDMS file: {e}") from None
    chans = [(g.name, c) for g in f.groups() for c in g.channels()]
    if not chans:
        raise PulseFormatError(path, "no channels")
    if channel is None:
        g, ch = chans[0]
    else:
        hits = [(g, c) for g, c in chans if f"{g}/{c.name}" == channel or c.name == channel]
        if not hits:
            names = ", ".join(f"{g}/{c.name}" for g, c in chans)
            raise PulseFormatError(path, f"no channel {channel!r} (has {names})")
        g, ch = hits[0]
    props = ch.properties
    try:
        dt = float(props["wf_increment"])
    except (KeyError, TypeError, ValueError):
        raise PulseFormatError(path, f"channel {g}/{ch.name} has no wf_increment") from None
    if not dt > 0:
        raise PulseFormatError(path, f"channel {g}/{ch.name}: wf_increment {dt} is not positive")
    start = float(props.get("wf_start_offset", 0.0))
    unit = str(props.get("unit_string", props.get("NI_UnitDescription", "g")))
    data = np.asarray(ch[:], dtype=float)
    if data.size < 2:
        raise PulseFormatError(path, f"channel {g}/{ch.name} has {data.size} samples")
    if not np.all(np.isfinite(data)):
        k = int(np.flatnonzero(~np.isfinite(data))[0])
        raise PulseFormatError(path, f"channel {g}/{ch.name}: non-finite value at sample {k}")
    inverted = polarity == "j211"
    x = data * unit_scale_to_g(unit, path) * (-1.0 if inverted else 1.0)
    t0 = int(round(-start / dt))
    if not 0 <= t0 < x.size:
        raise PulseFormatError(path, "time zero is outside the data")
    meta = PulseMeta(
        name=f"tdms-{path.stem}-{ch.name}",
        source=str(path),
        kind="crash-test",
        sensor_location=f"{g}/{ch.name}",
        axis="X",
        polarity_inverted=inverted,
        units_in=unit,
    )
    return Pulse(x, 1.0 / dt, meta, t0_index=t0)
