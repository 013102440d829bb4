"""Conditioning a crash-test channel the way the industry does before analysis."""

from __future__ import annotations

import numpy as np

from .filters import cfc_filter
from .pulse import Pulse


def remove_pretrigger_bias(pulse: Pulse, window_ms: float = 20.0) -> Pulse:
    """Subtract each channel's mean over the pre-trigger data (up to ``window_ms`` before time
    zero): accelerometers carry an offset the vehicle at rest does not have."""
    n = min(pulse.t0_index, int(round(window_ms * pulse.fs_hz / 1000.0)))
    if n < 1:
        return pulse
    bias = pulse.accel_g[:, pulse.t0_index - n : pulse.t0_index].mean(axis=1, keepdims=True)
    return pulse.with_accel(pulse.accel_g - bias)


# The rest a record's pre-trigger data is made up to before the CFC filter: the filter's
# odd-reflection start reflects the crash itself into a short pre-trigger (the vehicle at rest
# before contact is zero after bias removal); the library's lead-in and the importers' rest
# lead (``sensing.io.common.REST_LEAD_MS``) are as long
FILTER_REST_MS = 20.0


def condition(pulse: Pulse, cfc: float | None = 60, standard: str = "J211") -> Pulse:
    """Bias removal, then the CFC filter (``cfc=None`` skips the filter), of the record with
    its pre-trigger data made up to ``FILTER_REST_MS`` of rest (0 after the bias is removed);
    the pulse returned has the record's own samples. A record with 0.1 ms before time zero gave
    an RTTF 0.2-0.4 ms off the same record's with 20 ms (the filter's start-up)."""
    p = remove_pretrigger_bias(pulse)
    if cfc is None:
        return p
    lead = max(0, int(round(FILTER_REST_MS * p.fs_hz / 1000.0)) - p.t0_index)
    x = np.pad(np.atleast_2d(p.accel_g), ((0, 0), (lead, 0)))
    return p.with_accel(np.atleast_2d(cfc_filter(x, p.fs_hz, cfc, standard))[:, lead:])
