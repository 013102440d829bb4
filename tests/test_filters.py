"""SAE J211 / ISO 6487 filter and moving-average checks."""

import math

import numpy as np
import pytest

from sensing.filters import (
    J211_CORRIDOR_HZ,
    cfc_coefficients,
    cfc_filter,
    cfc_magnitude_db,
    moving_average,
    mwa_equivalent_cutoff_hz,
    mwa_gain,
)


def test_coefficients_match_primer_check_values():
    a0, a1, a2, b1, b2 = cfc_coefficients(10_000, 60, "J211")
    assert a0 == pytest.approx(0.0014523675, abs=1e-10)
    assert b1 == pytest.approx(1.8893432242, abs=1e-10)
    assert b2 == pytest.approx(-0.8951526941, abs=1e-10)
    assert a1 == 2 * a0 and a2 == a0


def test_iso6487_uses_its_own_prewarp_factor():
    j = cfc_coefficients(10_000, 60, "J211")
    i = cfc_coefficients(10_000, 60, "ISO6487")
    assert i[0] != j[0]
    with pytest.raises(ValueError):
        cfc_coefficients(10_000, 60, "DIN")


def corridor(f, fh, fn):
    """SAE J211-1 corridor (dB): returns (lower, upper); lower is -inf in the stop band."""
    fl = 0.1
    upper = np.where(f <= fn, 0.5, 0.5 - 9.0 * np.log2(f / fn))
    upper = np.maximum(upper, -30.0)  # stop band: the upper bound flattens at -30 dB
    lf = np.log10(f)
    lower = np.where(
        f <= fh,
        np.interp(lf, [math.log10(fl), math.log10(fh)], [-0.5, -1.0]),
        np.where(
            f <= fn,
            np.interp(lf, [math.log10(fh), math.log10(fn)], [-1.0, -4.0]),
            -4.0 - 24.0 * np.log2(f / fn),
        ),
    )
    lower = np.where(lower < -30.0, -np.inf, lower)
    return lower, upper


@pytest.mark.parametrize(
    ("cfc", "fs"),
    [
        (60, 10_000.0),
        (180, 10_000.0),
        (600, 10_000.0),
        (60, 20_000.0),
        (180, 20_000.0),
        (600, 20_000.0),
        (1000, 20_000.0),
    ],
)
def test_magnitude_inside_j211_corridor(cfc, fs):
    fh, fn = J211_CORRIDOR_HZ[cfc]
    f = np.geomspace(0.1, fs / 2 * 0.999, 3000)
    mag = cfc_magnitude_db(f, fs, cfc)
    lower, upper = corridor(f, fh, fn)
    # the stop band -30 dB applies where the -9 dB/octave upper line has reached it
    assert np.all(mag <= upper + 1e-9), f[np.argmax(mag - upper)]
    assert np.all(mag >= lower - 1e-9), f[np.argmax(lower - mag)]


def test_cfc1000_at_10khz_leaves_the_corridor_only_near_nyquist():
    # The bilinear transform puts a zero at Nyquist: at fs = 10 fH the digital CFC1000 falls
    # below the -24 dB/octave lower bound above about 3 kHz. Known property, documented here;
    # sample at >= 20 kHz for CFC1000.
    fs = 10_000.0
    f = np.geomspace(0.1, fs / 2 * 0.999, 3000)
    mag = cfc_magnitude_db(f, fs, 1000)
    lower, upper = corridor(f, *J211_CORRIDOR_HZ[1000])
    below = f[mag < lower - 1e-9]
    assert below.size and below.min() > 3000.0
    assert np.all(mag <= upper + 1e-9)


def test_book_worked_corridor_points():
    # -24 dB/oct from (100 Hz, -4 dB): ratio 0.63 at 100 Hz, -30 dB at 212 Hz;
    # -9 dB/oct from (100 Hz, +0.5 dB): ratio 1.06, -30 dB at 1048 Hz
    assert 10 ** (-4 / 20) == pytest.approx(0.63, abs=0.005)
    assert 100 * 2 ** (26 / 24) == pytest.approx(212, abs=1)
    assert 100 * 2 ** (30.5 / 9) == pytest.approx(1048, abs=1)


def test_100hz_sine_through_cfc60_keeps_70_7_percent_and_no_phase_shift():
    fs = 10_000.0
    t = np.arange(0, 1.0, 1 / fs)
    x = np.sin(2 * np.pi * 100.0 * t)
    y = cfc_filter(x, fs, 60)
    mid = slice(2000, 8000)
    ratio = np.max(np.abs(y[mid])) / np.max(np.abs(x[mid]))
    assert ratio == pytest.approx(0.707, abs=0.005)
    # zero phase: the output is the input scaled, sample for sample
    assert np.max(np.abs(y[mid] - ratio * x[mid])) < 2e-3
    # and the peak of a filtered half-sine stays where it was
    hs = np.where(t < 0.1, np.sin(np.pi * t / 0.1), 0.0)
    assert np.argmax(cfc_filter(hs, fs, 60)) == np.argmax(hs)


def _direct_two_pass(x, fs, cfc):
    """Independent implementation: the J211 difference equation, forward then backward."""
    a0, a1, a2, b1, b2 = cfc_coefficients(fs, cfc)

    def one(u):
        y = [0.0] * len(u)
        for n in range(len(u)):
            y[n] = (
                a0 * u[n]
                + (a1 * u[n - 1] if n >= 1 else 0.0)
                + (a2 * u[n - 2] if n >= 2 else 0.0)
                + (b1 * y[n - 1] if n >= 1 else 0.0)
                + (b2 * y[n - 2] if n >= 2 else 0.0)
            )
        return y

    fwd = one(list(x))
    return np.array(one(fwd[::-1])[::-1])


@pytest.mark.parametrize("cfc", [60, 180, 600, 1000])
def test_matches_independent_two_pass_away_from_the_ends(cfc):
    rng = np.random.default_rng(1)
    fs = 10_000.0
    x = np.cumsum(rng.normal(size=4000)) * 0.1 + 20 * np.sin(np.arange(4000) / 50.0)
    ours = cfc_filter(x, fs, cfc)
    ref = _direct_two_pass(x, fs, cfc)
    mid = slice(600, 3400)  # 60 ms from each end: both start-up transients have died out
    assert np.max(np.abs(ours[mid] - ref[mid])) < 1e-6


def test_filter_rejects_nan_and_short_input():
    from sensing.errors import PulseDataError

    with pytest.raises(PulseDataError):
        cfc_filter(np.array([0.0, np.nan, 1.0, 2.0]), 10_000, 60)
    with pytest.raises(PulseDataError):
        cfc_filter(np.array([0.0, 1.0]), 10_000, 60)


def test_constant_passes_without_startup_spike():
    y = cfc_filter(np.full(500, 3.0), 10_000, 60)
    assert np.max(np.abs(y - 3.0)) < 1e-9


def test_moving_average_causal_and_centred():
    x = np.arange(10, dtype=float)
    c = moving_average(x, 4, causal=True)
    assert c[3] == pytest.approx((0 + 1 + 2 + 3) / 4)
    assert c[0] == pytest.approx(0 / 4)  # zeros before the first sample (window filling)
    assert c[9] == pytest.approx((6 + 7 + 8 + 9) / 4)
    m = moving_average(x, 3)
    assert m[5] == pytest.approx(5.0)  # centred: a ramp is unchanged away from the ends
    with pytest.raises(ValueError):
        moving_average(x, 0)


def test_causal_mwa_delay_is_half_the_window():
    fs, n = 2000.0, 21
    t = np.arange(4000) / fs
    x = np.sin(2 * np.pi * 5.0 * t)
    y = moving_average(x, n, causal=True)
    lag = np.argmax(np.correlate(y[1000:3000], x[1000 - 50 : 3000 + 50], mode="valid")) - 50
    assert lag == pytest.approx((n - 1) / 2, abs=1)


def test_mwa_equivalent_cutoff_definitions():
    fs, n = 2000.0, 20
    f3 = mwa_equivalent_cutoff_hz(n, fs)
    assert f3 == pytest.approx(0.443 * fs / n, rel=0.01)
    assert mwa_gain(f3, n, fs) == pytest.approx(1 / math.sqrt(2), abs=1e-9)
    assert mwa_equivalent_cutoff_hz(n, fs, 0.5) == pytest.approx(0.60 * fs / n, rel=0.01)
