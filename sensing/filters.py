"""SAE J211-1 / ISO 6487 channel-frequency-class filtering and moving window averages.

The CFC filter is a 2-pole Butterworth low-pass run forward then backward (zero phase, 4 poles
in total), in the difference-equation form of SAE J211-1 Appendix C::

    y[n] = a0 x[n] + a1 x[n-1] + a2 x[n-2] + b1 y[n-1] + b2 y[n-2]
    wd = 2 pi CFC 2.0775          (J211;  ISO 6487: 2 pi CFC 1.25 5/3)
    wa = tan(wd T / 2),  D = 1 + sqrt(2) wa + wa^2
    a0 = wa^2 / D,  a1 = 2 a0,  a2 = a0
    b1 = -2 (wa^2 - 1) / D,  b2 = (-1 + sqrt(2) wa - wa^2) / D

Start-up treatment (tools differ; this is ours): each end is extended by an odd reflection about
the end sample (``2 x[0] - x[k]``), long enough for the filter's transient to die out (at least
10 samples, the NHTSA routine's figure, and at least 3 periods of the -3 dB frequency), and each
pass starts from the steady state of its first extended sample. A constant or a ramp passes the
ends unchanged, so there is no start-up spike.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, signal

from .errors import FilterSpecError, PulseDataError

CFC_CLASSES = (60, 180, 600, 1000)
STANDARDS = ("J211", "ISO6487")

# SAE J211-1 Table 1 (ISO 6487 has the same values for CFC60 and CFC180): pass-band corner fH and
# the frequency fN at the -4 dB lower tolerance, Hz.
J211_CORRIDOR_HZ = {
    1000: (1000.0, 1650.0),
    600: (600.0, 1000.0),
    180: (180.0, 300.0),
    60: (60.0, 100.0),
}


CFC_MIN = 1.0


def cfc_coefficients(fs_hz: float, cfc: float, standard: str = "J211") -> tuple[float, ...]:
    """Return (a0, a1, a2, b1, b2) of one pass of the CFC filter at sample rate ``fs_hz``."""
    if standard not in STANDARDS:
        raise ValueError(f"standard must be one of {STANDARDS}, got {standard!r}")
    if not (math.isfinite(cfc) and math.isfinite(fs_hz) and cfc > 0 and fs_hz > 0):
        raise FilterSpecError(f"CFC {cfc} at {fs_hz} Hz: the class and the rate must be positive")
    if cfc < CFC_MIN:  # below it the filter's start-up solve is singular, and no class is
        raise FilterSpecError(f"CFC {cfc:g}: below {CFC_MIN:g} (the J211 classes are 60 .. 1000)")
    factor = 2.0775 if standard == "J211" else 1.25 * 5.0 / 3.0
    wd = 2.0 * math.pi * cfc * factor
    if not math.isfinite(wd) or wd / fs_hz >= math.pi:
        raise FilterSpecError(f"CFC{cfc:g} is not realisable at {fs_hz:g} Hz (fs too low)")
    wa = math.tan(wd / fs_hz / 2.0)
    if wa <= 0 or not math.isfinite(wa) or wd / fs_hz >= math.pi:
        raise FilterSpecError(f"CFC{cfc:g} is not realisable at {fs_hz:g} Hz (fs too low)")
    d = 1.0 + math.sqrt(2.0) * wa + wa * wa
    a0 = wa * wa / d
    b1 = -2.0 * (wa * wa - 1.0) / d
    b2 = (-1.0 + math.sqrt(2.0) * wa - wa * wa) / d
    return a0, 2.0 * a0, a0, b1, b2


def _ba(fs_hz: float, cfc: float, standard: str) -> tuple[np.ndarray, np.ndarray]:
    a0, a1, a2, b1, b2 = cfc_coefficients(fs_hz, cfc, standard)
    # scipy's denominator convention: a[0] y[n] = b x - a[1] y[n-1] - a[2] y[n-2]
    return np.array([a0, a1, a2]), np.array([1.0, -b1, -b2])


def cfc_pad_samples(fs_hz: float, cfc: float) -> int:
    """Length of the odd-reflection extension used at each end (see module docstring)."""
    return max(10, int(math.ceil(3.0 * fs_hz / (1.25 * cfc))))


def cfc_filter(x: np.ndarray, fs_hz: float, cfc: float, standard: str = "J211") -> np.ndarray:
    """Zero-phase SAE J211 / ISO 6487 CFC filter of ``x`` (any unit, last axis is time).

    ``fs_hz`` is the sample rate, ``cfc`` the channel frequency class (60, 180, 600, 1000 or any
    positive value). Returns an array of the same shape and unit.
    """
    x = np.asarray(x, dtype=float)
    if x.shape[-1] < 3:
        raise PulseDataError("cfc_filter needs at least 3 samples")
    if not np.all(np.isfinite(x)):
        raise PulseDataError("cfc_filter input contains NaN or inf")
    b, a = _ba(fs_hz, cfc, standard)
    pad = min(cfc_pad_samples(fs_hz, cfc), x.shape[-1] - 1)
    return signal.filtfilt(b, a, x, axis=-1, padtype="odd", padlen=pad)


def cfc_magnitude_db(freq_hz: np.ndarray, fs_hz: float, cfc: float, standard: str = "J211"):
    """Two-pass (forward + backward) magnitude response in dB at ``freq_hz``."""
    b, a = _ba(fs_hz, cfc, standard)
    _, h = signal.freqz(b, a, worN=np.asarray(freq_hz, dtype=float), fs=fs_hz)
    return 20.0 * np.log10(np.abs(h) ** 2)


def trailing_sum(x: np.ndarray, n: int) -> np.ndarray:
    """Sum of the trailing ``n`` samples ending at every sample (last axis), with zeros before
    the first sample: the firmware's window while it fills after power-up."""
    x = np.asarray(x, dtype=float)
    c = np.cumsum(np.concatenate([np.zeros(x.shape[:-1] + (1,)), x], axis=-1), axis=-1)
    hi = np.arange(1, x.shape[-1] + 1)
    return c[..., hi] - c[..., np.maximum(hi - n, 0)]


def moving_average(x: np.ndarray, n: int, causal: bool = False) -> np.ndarray:
    """Moving window average (boxcar) of ``n`` samples along the last axis.

    ``causal=True`` is the firmware's trailing window ``y[k] = sum(x[k-n+1..k]) / n`` with zeros
    before the first sample (the window fills up after wake-up), delay (n-1)/(2 fs).
    ``causal=False`` centres the window (offline analysis, no delay), shrinking it at the ends.
    """
    x = np.asarray(x, dtype=float)
    if n < 1 or int(n) != n:
        raise ValueError("window length n must be a positive integer")
    n = int(n)
    if causal:
        return trailing_sum(x, n) / n
    c = np.cumsum(np.concatenate([np.zeros(x.shape[:-1] + (1,)), x], axis=-1), axis=-1)
    m = x.shape[-1]
    half_lo = (n - 1) // 2
    half_hi = n - 1 - half_lo
    idx = np.arange(m)
    lo = np.maximum(idx - half_lo, 0)
    hi = np.minimum(idx + half_hi + 1, m)
    return (c[..., hi] - c[..., lo]) / (hi - lo)


def mwa_gain(freq_hz: np.ndarray, n: int, fs_hz: float) -> np.ndarray:
    """Magnitude of an n-sample boxcar at ``freq_hz``: |sin(pi f n/fs) / (n sin(pi f/fs))|."""
    f = np.asarray(freq_hz, dtype=float)
    w = np.pi * f / fs_hz
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.abs(np.sin(n * w) / (n * np.sin(w)))
    return np.where(w == 0, 1.0, g)


def mwa_equivalent_cutoff_hz(n: int, fs_hz: float, level: float = 1.0 / math.sqrt(2.0)) -> float:
    """Equivalent cutoff frequency of an n-sample moving average, Hz.

    Defined (our stated convention) as the lowest frequency where the boxcar's gain falls to
    ``level``; the default 0.7071 is the Butterworth's -3 dB point, giving about 0.443 fs/n.
    ``level=0.5`` gives the half-amplitude point near 0.60 fs/n.
    """
    if n < 2:
        return fs_hz / 2.0
    first_null = fs_hz / n
    return float(optimize.brentq(lambda f: mwa_gain(f, n, fs_hz) - level, 1e-9, first_null))


def lindley(increments: np.ndarray) -> np.ndarray:
    """``s[k] = max(0, s[k-1] + inc[k])`` with s[-1] = 0, without a Python loop."""
    c = np.cumsum(increments)
    return c - np.minimum(0.0, np.minimum.accumulate(c))
