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


def condition(pulse: Pulse, cfc: float | None = 60, standard: str = "J211") -> Pulse:
    """Bias removal, then the CFC filter (``cfc=None`` skips the filter)."""
    p = remove_pretrigger_bias(pulse)
    if cfc is None:
        return p
    return p.with_accel(np.atleast_2d(cfc_filter(p.accel_g, p.fs_hz, cfc, standard)))
