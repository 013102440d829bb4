"""Conditioning a crash-test channel the way the industry does before analysis."""

from __future__ import annotations

import numpy as np

from .filters import cfc_filter
from .pulse import Pulse

# The pre-trigger data a record's rest (its sensors' offsets) is read from, and the rest a
# shorter one is made up to: the library's lead-in, the importers' rest lead
PRETRIGGER_WINDOW_MS = 20.0


def pretrigger_samples(pulse: Pulse, window_ms: float = PRETRIGGER_WINDOW_MS) -> int:
    """Samples of the pre-trigger window: up to ``window_ms`` before time zero."""
    return min(pulse.t0_index, int(round(window_ms * pulse.fs_hz / 1000.0)))


def pretrigger_mean(pulse: Pulse, n: int) -> np.ndarray:
    """Each channel's mean over the ``n`` samples before time zero (n >= 1), shape (channels,)."""
    return pulse.accel_g[:, pulse.t0_index - n : pulse.t0_index].mean(axis=1)


def remove_pretrigger_bias(pulse: Pulse, window_ms: float = PRETRIGGER_WINDOW_MS) -> Pulse:
    """Subtract each channel's mean over the pre-trigger data (up to ``window_ms`` before time
    zero): accelerometers carry an offset the vehicle at rest does not have."""
    n = pretrigger_samples(pulse, window_ms)
    if n < 1:
        return pulse
    return pulse.with_accel(pulse.accel_g - pretrigger_mean(pulse, n)[:, None])


# The rest a record's pre-trigger data is made up to before the CFC filter: the filter's
# odd-reflection start reflects the crash itself into a short pre-trigger (the vehicle at rest
# before contact is zero after bias removal); the library's lead-in and the importers' rest
# lead (``sensing.io.common.REST_LEAD_MS``) are as long
FILTER_REST_MS = PRETRIGGER_WINDOW_MS


def condition(pulse: Pulse, cfc: float | None = 60, standard: str = "J211") -> Pulse:
    """Bias removal, then the CFC filter (``cfc=None`` skips the filter), of the record with
    its pre-trigger data made up to ``FILTER_REST_MS`` of rest (0 after the bias is removed);
    the pulse returned has the record's own samples. A record with 0.1 ms before time zero gave
    an RTTF 0.2-0.4 ms off the same record's with 20 ms (the filter's start-up).

    A channel the file states as filtered to ``cfc`` or narrower (``PulseMeta.filtered``) is
    not filtered again: CFC60 run twice read 10146's 45.4 g peak as 43.8
    (``filter_notes`` says what was done)."""
    p = remove_pretrigger_bias(pulse)
    if cfc is None:
        return p
    lead = max(0, int(round(FILTER_REST_MS * p.fs_hz / 1000.0)) - p.t0_index)
    x = np.pad(np.atleast_2d(p.accel_g), ((0, 0), (lead, 0)))
    out = np.atleast_2d(cfc_filter(x, p.fs_hz, cfc, standard))[:, lead:]
    stated = dict(p.meta.filtered)
    for i, name in enumerate(p.channel_names):
        band = stated.get(name)
        if band is not None and band <= cfc:
            out[i] = p.accel_g[i]
    return p.with_accel(out)


def filter_notes(pulse: Pulse, cfc: float | None) -> list[str]:
    """What ``condition(pulse, cfc)`` did with each channel the file states a filter for."""
    notes = []
    for name, band in pulse.meta.filtered:
        if name not in pulse.channel_names or band is None:
            continue  # an unknown band: the importer's note says it is read as unfiltered
        shown = name.upper() if len(name) == 1 else name
        if cfc is None:
            notes.append(
                f"{shown}: CFC{band:g} in the file (no filter asked): its band is CFC{band:g}'s"
            )
        elif band > cfc:
            notes.append(f"{shown}: CFC{band:g} in the file, filtered to CFC{cfc:g}")
        elif band == cfc:
            notes.append(f"{shown}: CFC{band:g} in the file, not filtered again")
        else:
            notes.append(
                f"{shown}: CFC{band:g} in the file, not filtered again: its band is narrower "
                f"than the CFC{cfc:g} asked (no filter restores it), so its figures are "
                f"CFC{band:g}'s"
            )
    return notes
