"""Soft-then-stiff (stiffening) measures: a sustained low deceleration followed by a sharp rise.

Pole impacts and truck underride load the vehicle softly at first (the fascia wraps the pole,
the bumper passes under the trailer's guard): a few g for 10-20 ms, then the engine or the
A-pillars engage and the deceleration rises steeply. Their RTTF falls at about the start of the
rise, when their delta-V (2-3 km/h) and peak are still below what a curb strike or an
undercarriage hit produces, so no magnitude threshold separates them in time. What does is the
history: abuse is a short burst out of nothing; these crashes have been decelerating steadily
before the rise. The path asks for both:

* **plateau level** ``P[k] = min(m[k-gap-n+1 .. k-gap])``, where ``m`` is the trailing average
  over ``n_avg`` samples: the deceleration has stayed at or above P for the plateau window,
  which ended ``gap`` samples ago (the gap keeps the rise itself out of the plateau);
* **stiff level** ``S[k]``: the trailing average over ``n_short`` samples, now.

The path fires when ``P >= sts_plateau_g`` and ``S >= sts_stiff_g``, unless the event began on a
rough road: ``rough_activity`` at the wake-up at or above ``ROUGH_LIMIT_G``, or a delta-V since
the wake-up short of half its absolute integral (``one_sided``). Windows run continuously, with
zeros before the first sample, as in the firmware (``firmware_model.paths.sts``).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import minimum_filter1d

from .filters import moving_average


def plateau_level(a_g: np.ndarray, n_avg: int, n_plateau: int, n_gap: int) -> np.ndarray:
    """Lowest ``n_avg``-sample trailing average (g) over the ``n_plateau`` samples that ended
    ``n_gap`` samples before each sample; samples before the first count as 0 g."""
    if n_avg < 1 or n_plateau < 1 or n_gap < 0:
        raise ValueError("n_avg and n_plateau must be >= 1, n_gap >= 0")
    m = moving_average(np.asarray(a_g, dtype=float), n_avg, causal=True)
    pad = n_plateau + n_gap
    padded = np.concatenate([np.zeros(pad), m])
    # minimum over [i - n_plateau + 1, i] of the padded series (origin shifts the window back)
    mins = minimum_filter1d(padded, n_plateau, origin=(n_plateau - 1) // 2, mode="nearest")
    return mins[pad - n_gap : pad - n_gap + m.size]


def stiff_level(a_g: np.ndarray, n_short: int) -> np.ndarray:
    """Trailing ``n_short``-sample average (g), zeros before the first sample."""
    return moving_average(np.asarray(a_g, dtype=float), n_short, causal=True)


# The rough-road gate: the path does not decide an event that began on a rough road. Activity is
# an EMA over ROUGH_MS of |a - its EMA over ROUGH_SLOW_MS| (a swing about the signal's own slow
# mean: a braking deceleration or a learned offset is none), taken at the wake-up, against
# ROUGH_LIMIT_G. The library's rough road (4 g rms, 5-150 Hz) met the plateau and the stiff level
# on its swings and fired the module in 49 of 200 sweep draws; the crashes this path decides
# come with little activity (the sweep's sensor noise, at most 0.3 g rms, is 0.24 g of it).
# The firmware's (``firmware_model.intcal``) are the same, as powers of two of the sample rate.
ROUGH_SLOW_MS = 32.0
ROUGH_MS = 64.0
ROUGH_LIMIT_G = 1.0


def ema_shift(tau_s: float, fs_hz: float) -> int:
    """An EMA's shift for a time constant ``tau_s`` at ``fs_hz``: alpha = 2**-shift, shift >= 1."""
    return max(1, int(round(np.log2(tau_s * fs_hz))))


def rough_activity(a_g: np.ndarray, fs_hz: float) -> np.ndarray:
    """The rough-road activity (g) after each sample: ``slow += alpha1 (a - slow)``, ``act +=
    alpha2 (|a - slow| - act)``, alphas 2**-ema_shift of ROUGH_SLOW_MS and ROUGH_MS."""
    from scipy.signal import lfilter

    a = np.asarray(a_g, dtype=float)
    a1 = 2.0 ** -ema_shift(ROUGH_SLOW_MS / 1000.0, fs_hz)
    a2 = 2.0 ** -ema_shift(ROUGH_MS / 1000.0, fs_hz)
    slow = lfilter([a1], [1.0, a1 - 1.0], a)
    return lfilter([a2], [1.0, a2 - 1.0], np.abs(a - slow))


# The abrupt rough road: a vibration that starts at full strength out of rest woke the module
# before the activity had built up (7 of 200 sweep draws fired, 43-133 ms in). A test of the
# event itself holds most of it: a crash decelerates one way, so since its wake-up its delta-V
# is nearly its whole absolute integral (0.86 or more on every library crash STS decides, noise
# corners and central-only copies included); a vibration's velocity swings back, so its delta-V
# is a small part. A second test, X at or below -2 g in the 32 ms before the wake-up, held the
# rest but also real crashes: a tap or a push from behind just before an underride, a pole's
# first-contact ring that starts negative (16-36 ms late, helper 42); it is not kept.
ONE_SIDED_SHIFT = 1  # delta-V since the wake-up >= (its absolute integral >> 1)

# why the gate holds an event (the traces' ``sts_held``, the first that holds); 0: open
HELD_ACTIVITY = 1  # the activity at the wake-up at or above ROUGH_LIMIT_G
HELD_SWUNG_BACK = 2  # the delta-V since the wake-up short of half its absolute integral (now)
HELD_REASONS = {
    HELD_ACTIVITY: "rough road before the wake-up",
    HELD_SWUNG_BACK: "its delta-V since the wake-up swung back",
}


def one_sided(a_since_wake_g: np.ndarray) -> np.ndarray:
    """After each sample since the wake-up: its delta-V is at least half its absolute integral
    (``sum(a) >= sum(|a|) / 2**ONE_SIDED_SHIFT``)."""
    a = np.asarray(a_since_wake_g, dtype=float)
    return np.cumsum(a) >= np.cumsum(np.abs(a)) / 2.0**ONE_SIDED_SHIFT
