"""Conditioning a crash-test channel the way the industry does before analysis."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .filters import cfc_filter
from .kinematics import delta_v, occupant_displacement, required_time_to_fire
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
    ``FILTER_REST_MS`` of made-up rest before it (0 after the bias is removed); the pulse
    returned has the record's own samples. A record with 0.1 ms before time zero gave an RTTF
    0.2-0.4 ms off the same record's with 20 ms (the filter's start-up).

    A channel the file states as filtered to ``cfc`` or narrower (``PulseMeta.filtered``) is
    not filtered again: CFC60 run twice read 10146's 45.4 g peak as 43.8
    (``filter_notes`` says what was done)."""
    p, out, lead = _conditioned(pulse, cfc, standard)
    return p if out is None else p.with_accel(out[:, lead:])


def x_from_rest(pulse: Pulse, cfc: float | None = 60, standard: str = "J211") -> RestedX:
    """The conditioned X (g) from ``FILTER_REST_MS`` before time zero: the record's own
    samples there, the made-up rest (0 g, through the filter) where it has fewer.

    The kinematics integrate it from its first sample, not from time zero: the zero-phase
    filter moves part of a sharp onset before time zero, and integrating from there dropped
    it (a 30 mph, 100 ms square pulse read RTTF 13.9 ms for the closed form's 13.5, late; the
    library's pulses 0.03-0.15 ms late). Over the bias window the bias-free rest integrates
    to 0, so what the integrals gain before time zero is the crash the filter moved there
    (and the filtered noise's share: NHTSA 7292 and 10146 moved 0.02-0.06 ms, either way)."""
    p, out, lead = _conditioned(pulse, cfc, standard)
    n_rest = int(round(FILTER_REST_MS * p.fs_hz / 1000.0))
    made_up = max(0, n_rest - p.t0_index)
    if out is None:  # no filter: the made-up rest is zeros
        out, lead = np.pad(np.atleast_2d(p.accel_g), ((0, 0), (made_up, 0))), made_up
    x = out[p.channel_names.index("x")] if "x" in p.channel_names else p.x_g
    start = lead + p.t0_index - n_rest  # n_rest before time zero
    x = np.asarray(x[start:], dtype=float)
    return RestedX(x_g=x, fs_hz=p.fs_hz, n_before=n_rest, own_from=made_up)


@dataclass(frozen=True)
class RestedX:
    """The conditioned X from rest (``x_from_rest``): ``x_g`` starts ``n_before`` samples
    before time zero; its samples from ``own_from`` on are the record's (before: made-up rest).
    Its integrals run from its first sample; each is returned from ``before`` samples before
    time zero on (default: time zero)."""

    x_g: np.ndarray
    fs_hz: float
    n_before: int
    own_from: int

    @property
    def from_time_zero(self) -> np.ndarray:
        return self.x_g[self.n_before :]

    def delta_v_mps(self, before: int = 0) -> np.ndarray:
        """Delta-V (m/s), the unbelted occupant's free-flight velocity."""
        return delta_v(self.x_g, self.fs_hz)[self.n_before - before :]

    def displacement_m(self, before: int = 0) -> np.ndarray:
        """The unbelted occupant's free-flight displacement (m)."""
        return occupant_displacement(self.x_g, self.fs_hz)[self.n_before - before :]

    def rttf_s(self) -> float | None:
        """The required time to fire (s from time zero; None: none)."""
        t = required_time_to_fire(self.x_g, self.fs_hz)
        return None if t is None else t - self.n_before / self.fs_hz

    def shifted(self, delta_g: float) -> RestedX:
        """``delta_g`` more deceleration in the record's own samples (an offset error; the
        made-up rest is not the record's)."""
        x = self.x_g.copy()
        x[self.own_from :] += delta_g
        return replace(self, x_g=x)


def _conditioned(pulse: Pulse, cfc: float | None, standard: str):
    """(the bias-free pulse, its channels filtered with ``lead`` made-up samples before them or
    None without a filter, lead)."""
    p = remove_pretrigger_bias(pulse)
    if cfc is None:
        return p, None, 0
    # the made-up rest before every record, not only a short one: the filter's odd-reflection
    # start on a record's first (noisy) sample rang through the bias window the kinematics
    # integrate from (``x_from_rest``)
    lead = int(round(FILTER_REST_MS * p.fs_hz / 1000.0))
    x = np.pad(np.atleast_2d(p.accel_g), ((0, 0), (lead, 0)))
    out = np.atleast_2d(cfc_filter(x, p.fs_hz, cfc, standard))
    stated = dict(p.meta.filtered)
    for i, name in enumerate(p.channel_names):
        band = stated.get(name)
        if band is not None and band <= cfc:
            out[i] = x[i]  # the record's own samples, its made-up rest as it was (0)
    return p, out, lead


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
