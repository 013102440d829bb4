"""Kinematics against closed forms (half-sine, square wave) and the primer's worked values."""

import math

import numpy as np
import pytest
from scipy import optimize

from sensing.kinematics import (
    G0,
    MPH,
    delta_v,
    dynamic_crush,
    occupant_displacement,
    required_time_to_fire,
)

FS = 100_000.0
T = 0.100


def half_sine(mph, fs=FS, span=0.2):
    v0 = mph * MPH
    amp = math.pi * v0 / (2 * T)  # m/s^2, so that the total delta-V is v0
    t = np.arange(0, span, 1 / fs)
    return np.where(t <= T, amp * np.sin(np.pi * t / T), 0.0) / G0, amp


def closed_form_t127_half_sine(mph):
    v0 = mph * MPH
    amp = math.pi * v0 / (2 * T)

    def d(t):  # integral of integral of A sin(pi t / T)
        return amp * T / math.pi * (t - T / math.pi * math.sin(math.pi * t / T)) - 0.127

    return optimize.brentq(d, 1e-6, T)


@pytest.mark.parametrize(("mph", "primer_rttf_ms"), [(30, 20.8), (14, 37.6), (12, 41.9), (8, 55.0)])
def test_rttf_half_sine_against_closed_form_and_primer(mph, primer_rttf_ms):
    a, _ = half_sine(mph)
    rttf_ms = required_time_to_fire(a, FS) * 1000
    exact_ms = closed_form_t127_half_sine(mph) * 1000 - 30
    assert rttf_ms == pytest.approx(exact_ms, abs=0.1)
    # the primer's figures are rounded; its 8 mph value (55.0) is 0.25 ms below the exact
    # closed form (55.25 ms), so that one is checked to 0.3 ms
    assert rttf_ms == pytest.approx(primer_rttf_ms, abs=0.1 if mph != 8 else 0.3)


def test_rttf_square_wave_30mph():
    v0 = 30 * MPH
    t = np.arange(0, 0.2, 1 / FS)
    a = np.where(t <= T, v0 / T, 0.0) / G0
    # closed form: d = (v0/T) t^2 / 2 = 0.127
    exact = math.sqrt(2 * 0.127 * T / v0) - 0.030
    assert required_time_to_fire(a, FS) == pytest.approx(exact, abs=1e-4)
    assert required_time_to_fire(a, FS) * 1000 == pytest.approx(13.5, abs=0.1)


def test_delta_v_and_displacement_of_half_sine():
    a, amp = half_sine(30)
    t = np.arange(a.size) / FS
    dv = delta_v(a, FS)
    d = occupant_displacement(a, FS)
    k = int(0.05 * FS)
    assert dv[k] == pytest.approx(amp * T / math.pi * (1 - math.cos(math.pi * t[k] / T)), rel=1e-6)
    assert dv[-1] == pytest.approx(30 * MPH, rel=1e-6)
    assert d[k] == pytest.approx(
        amp * T / math.pi * (t[k] - T / math.pi * math.sin(math.pi * t[k] / T)), rel=1e-5
    )


def test_rttf_none_when_occupant_never_reaches_5_inches():
    a = np.full(200, 1.0)  # 1 g for 20 ms at 10 kHz: 2 mm of travel
    assert required_time_to_fire(a, 10_000.0) is None


def test_dynamic_crush_square_wave():
    v0 = 30 * MPH
    t = np.arange(0, 0.2, 1 / FS)
    a = np.where(t <= T, v0 / T, 0.0) / G0
    crush, t_stop = dynamic_crush(a, FS, v0)
    assert t_stop == pytest.approx(T, abs=1e-4)
    assert crush == pytest.approx(v0 * T / 2, rel=1e-3)  # v0 T - v0 T / 2


def test_bad_arguments():
    with pytest.raises(ValueError):
        delta_v(np.zeros((2, 2)), 1000)
    with pytest.raises(ValueError):
        delta_v(np.zeros(10), 0)
