"""Reference algorithms, each against a closed form or an independent computation."""

import math

import numpy as np
import pytest
from scipy import integrate

from sensing.bit import BallInTubeSensor, damage_boundary_curve, dbc_closed_form
from sensing.curve_length import curve_length_ms, sliding_excess_g
from sensing.energy import (
    energy_density_absorbed,
    power_density,
    power_rate_density,
    relative_energy_density,
    residual_energy_density,
)
from sensing.few import (
    few_coefficients,
    few_delta_v_total,
    few_prd,
    few_wave,
    sliding_few,
    sliding_prd,
)
from sensing.kinematics import G0, MPH, delta_v, occupant_displacement
from sensing.library import library_pulse

FS = 20_000.0
T = 0.1


def half_sine(peak_g=20.0, fs=FS, span=T):
    t = np.arange(0, span + 0.5 / fs, 1 / fs)
    return t, peak_g * np.sin(np.pi * t / T)


# ---- energy -----------------------------------------------------------------------------


def test_energy_absorbed_equals_kinetic_energy_lost():
    """Closed form: ED = (v0^2 - v^2) / 2, computed independently as integral(a v dt)."""
    t, a = half_sine()
    v0 = 15.0
    v = v0 - delta_v(a, FS)
    np.testing.assert_allclose(energy_density_absorbed(a, FS, v0), 0.5 * (v0**2 - v**2), atol=1e-3)
    np.testing.assert_allclose(residual_energy_density(a, FS, v0), 0.5 * v**2)


def test_residual_energy_slope_is_minus_deceleration():
    """dRED/dx = -a, with x the vehicle's displacement."""
    t, a = half_sine()
    v0 = 15.0
    red = residual_energy_density(a, FS, v0)
    x = v0 * t - occupant_displacement(a, FS)
    slope = np.gradient(red, x)
    np.testing.assert_allclose(slope[100:-100], -a[100:-100] * G0, rtol=2e-3)


def test_relative_energy_and_power_density_closed_form():
    t, a = half_sine(20.0)
    A, w = 20.0 * G0, math.pi / T
    dv = A / w * (1 - np.cos(w * t))
    e_rel, d = relative_energy_density(a, FS)
    np.testing.assert_allclose(e_rel, 0.5 * dv**2, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(power_density(a, FS), A * np.sin(w * t) * dv, rtol=1e-4, atol=1e-3)
    prd = power_rate_density(a, FS, prefilter_cfc=None)
    exact = A**2 * np.sin(w * t) ** 2 + dv * A * w * np.cos(w * t)
    np.testing.assert_allclose(prd[10:-10], exact[10:-10], rtol=1e-3, atol=5.0)


# ---- Fourier Equivalent Wave ----------------------------------------------------------------


def test_half_sine_gives_one_coefficient():
    _, a = half_sine(20.0)
    c = few_coefficients(a, FS, 6, duration_s=T)
    assert c[0] == pytest.approx(20.0, rel=1e-4)
    assert np.max(np.abs(c[1:])) < 1e-3


def test_odd_coefficient_delta_v_identity():
    p = library_pulse("frontal-30mph")
    a = p.from_time_zero()
    dur = 0.12
    n = int(dur * p.fs_hz)
    c = few_coefficients(
        a[: n + 1], p.fs_hz, 401, duration_s=dur
    )  # the identity is for the whole series
    assert few_delta_v_total(c, dur) == pytest.approx(delta_v(a[: n + 1], p.fs_hz)[-1], rel=1e-3)
    # and the wave's own closed-form delta-V at T agrees
    assert few_wave(c, dur, np.array([dur]))["delta_v_mps"][0] == pytest.approx(
        few_delta_v_total(c, dur), rel=1e-9
    )


def test_fit_error_falls_as_terms_are_added():
    p = library_pulse("frontal-30mph")
    dur = 0.12
    a = p.from_time_zero()[: int(dur * p.fs_hz) + 1]
    t = np.arange(a.size) / p.fs_hz
    errs = [
        np.sqrt(
            np.mean((few_wave(few_coefficients(a, p.fs_hz, n, dur), dur, t)["accel_g"] - a) ** 2)
        )
        for n in (1, 2, 4, 8, 16)
    ]
    assert all(e2 < e1 for e1, e2 in zip(errs, errs[1:], strict=False))


def test_soft_then_stiff_pole_pulse_has_negative_second_coefficient():
    p = library_pulse("pole-25mph")
    a = p.from_time_zero()
    dur = 0.10
    c = few_coefficients(a[: int(dur * p.fs_hz) + 1], p.fs_hz, 4, dur)
    assert c[0] > 0 and c[1] < 0  # load later in the window than a half-sine: a_2 < 0
    fr = library_pulse("frontal-30mph").from_time_zero()
    c_fr = few_coefficients(fr[: int(dur * p.fs_hz) + 1], p.fs_hz, 4, dur)
    assert c[1] / c[0] < c_fr[1] / c_fr[0]


def test_wave_kinematics_closed_form_against_numerical_integration():
    c = np.array([10.0, -3.0, 2.0, 0.5])
    t = np.linspace(0, T, 4001)
    w = few_wave(c, T, t)
    dv_num = delta_v(w["accel_g"], 4000 / T)
    np.testing.assert_allclose(w["delta_v_mps"], dv_num, atol=1e-5)
    np.testing.assert_allclose(
        w["displacement_m"], occupant_displacement(w["accel_g"], 4000 / T), atol=1e-6
    )


def test_sliding_form_matches_whole_window_form():
    fs, W = 2000.0, 32
    p = library_pulse("frontal-30mph")
    from sensing import sample

    s = sample(p)
    a = s.accel_g[0]
    coeffs = sliding_few(a, fs, W, 4)
    k = s.t0_index + 40
    window = a[k - W + 1 : k + 1]
    # midpoint rule on the same samples, computed directly
    j = np.arange(W)
    direct = [(2 / W) * np.sum(window * np.sin(n * np.pi * (j + 0.5) / W)) for n in (1, 2, 3, 4)]
    np.testing.assert_allclose(coeffs[k], direct, rtol=1e-12)
    # PRD at the centre equals few_prd of the wave at T/2 given the delta-V at the window start
    Tw = W / fs
    dv_now = 3.0
    dv_start = dv_now - few_wave(coeffs[k], Tw, np.array([Tw]))["delta_v_mps"][0]
    ref = few_prd(coeffs[k], Tw, np.array([Tw / 2]), dv0_mps=dv_start)[0]
    assert sliding_prd(coeffs[k : k + 1], np.array([dv_now]), W, fs)[0] == pytest.approx(
        ref, rel=1e-9
    )


# ---- pulse curve length ----------------------------------------------------------------------


def test_curve_length_flat_line_and_ramp():
    fs = 2000.0
    assert curve_length_ms(np.zeros(21), fs) == pytest.approx(10.0)
    slope = 3.0  # g per ms
    ramp = slope * np.arange(21) * 0.5
    assert curve_length_ms(ramp, fs) == pytest.approx(10.0 * math.sqrt(1 + slope**2))


def test_curve_length_of_sine_against_quadrature():
    fs, f_hz, amp = 20_000.0, 100.0, 5.0
    t = np.arange(0, 0.01 + 1e-12, 1 / fs)
    a = amp * np.sin(2 * np.pi * f_hz * t)

    def ds(tt):  # in ms units, kappa = 1 g/ms
        return math.sqrt(1 + (amp * 2 * np.pi * f_hz * math.cos(2 * np.pi * f_hz * tt) / 1000) ** 2)

    exact, _ = integrate.quad(ds, 0, 0.01, limit=200)
    assert curve_length_ms(a, fs) == pytest.approx(exact * 1000, rel=1e-3)
    ex = sliding_excess_g(a, fs, 40)
    assert ex[-1] == pytest.approx(curve_length_ms(a[-41:], fs) - 2.0, rel=1e-9)


# ---- ball-in-tube ----------------------------------------------------------------------------


def test_primer_dbc_worked_values():
    s = BallInTubeSensor(bias_g=5.0, damping_per_s=2000.0, travel_mm=3.0)
    assert s.dv_cal_mps == pytest.approx(6.0)
    levels = [8.0, 15.0, 20.0, 80.0]
    np.testing.assert_allclose(dbc_closed_form(s, levels), [16.0, 9.0, 8.0, 6.4])
    sim = damage_boundary_curve(s, levels)
    # the simulated (finite damping) boundary approaches the heavy-damping closed form
    np.testing.assert_allclose(sim, [16.0, 9.0, 8.0, 6.4], rtol=0.02)


def test_heavier_damping_converges_to_closed_form():
    levels = [10.0, 40.0]
    errs = []
    for c in (500.0, 2000.0, 8000.0):
        s = BallInTubeSensor.from_calibration(6.0, 5.0, c)
        errs.append(
            np.max(np.abs(damage_boundary_curve(s, levels) / dbc_closed_form(s, levels) - 1))
        )
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.005


def test_ten_mph_sensor_calibrates_to_4_47_mps():
    s = BallInTubeSensor.from_calibration(10 * MPH, bias_g=4.0, damping_per_s=3000.0)
    assert s.dv_cal_mps == pytest.approx(4.4704, abs=1e-4)
    # at a very high level the boundary tends to dV_cal
    assert damage_boundary_curve(s, [400.0])[0] == pytest.approx(4.47 * 400 / 396, rel=0.02)


def test_safing_dbc_inside_crash_dbc_and_seated_below_bias():
    crash = BallInTubeSensor(bias_g=5.0, damping_per_s=2000.0, travel_mm=3.0)
    safing = BallInTubeSensor(bias_g=2.0, damping_per_s=2000.0, travel_mm=1.0)
    levels = [6.0, 10.0, 20.0, 50.0]
    assert np.all(damage_boundary_curve(safing, levels) < damage_boundary_curve(crash, levels))
    r = crash.simulate(np.full(2000, 4.9), FS)  # below the bias: never leaves the stop
    assert r.closure_s is None and np.all(r.travel_mm == 0)


def test_linear_bias_needs_more_delta_v():
    flat = BallInTubeSensor(bias_g=5.0, damping_per_s=2000.0, travel_mm=3.0)
    spring = BallInTubeSensor(
        bias_g=5.0, damping_per_s=2000.0, travel_mm=3.0, bias_slope_g_per_mm=1.0
    )
    assert damage_boundary_curve(spring, [15.0])[0] > damage_boundary_curve(flat, [15.0])[0]


# ---- soft then stiff --------------------------------------------------------------------------


def test_plateau_level_against_a_loop():
    """Independent computation: the definition, a loop over explicit windows."""
    from sensing.stiffening import plateau_level

    rng = np.random.default_rng(11)
    a = rng.normal(3.0, 4.0, 300)
    for n_avg, n_pl, gap in ((8, 16, 2), (1, 1, 0), (3, 7, 5)):
        got = plateau_level(a, n_avg, n_pl, gap)
        padded = np.concatenate([np.zeros(n_avg + n_pl + gap), a])
        off = n_avg + n_pl + gap
        m = [padded[off + k - n_avg + 1 : off + k + 1].mean() for k in range(-n_pl - gap, a.size)]
        m = np.array(m)  # m[j + n_pl + gap] is the trailing mean at sample j
        ref = [
            min(m[k - gap - n_pl + 1 + n_pl + gap : k - gap + 1 + n_pl + gap])
            for k in range(a.size)
        ]
        np.testing.assert_allclose(got, ref, atol=1e-12)


def test_plateau_of_a_constant_is_the_filling_window():
    """Closed form: a constant c from sample 0 gives m[k] = c min(k + 1, n) / n, rising, so the
    plateau at k is m at the oldest sample of its window, k - gap - n_plateau + 1."""
    from sensing.stiffening import plateau_level

    c, n_avg, n_pl, gap = 4.0, 8, 16, 2
    got = plateau_level(np.full(100, c), n_avg, n_pl, gap)
    j = np.arange(100) - gap - n_pl + 1
    ref = np.where(j >= 0, c * np.minimum(j + 1, n_avg) / n_avg, 0.0)
    np.testing.assert_allclose(got, ref, atol=1e-12)


def test_sts_path_fires_at_the_step_of_a_soft_then_stiff_pulse_and_not_on_a_burst():
    """3 g for 20 ms then 15 g: with window 4 ms, plateau 8 ms, gap 1 ms, short 0.5 ms the path
    fires at the first 15 g sample; a 15 g, 10 ms half-sine out of rest never does (its
    plateau window always holds the quiet samples before it)."""
    from dataclasses import replace

    from sensing.calibration import Calibration, Safing, Sts, Wakeup
    from sensing.discriminator import discriminate

    fs = 2000.0
    cal = Calibration(sts=Sts(window_ms=4.0, plateau_ms=8.0, gap_ms=1.0, short_ms=0.5))
    cal = replace(
        cal.only_paths("sts"),
        guard=replace(cal.guard, enabled=False),
        safing=Safing(bias_g=0.0, dv_kmh=0.1, dwell_ms=50.0),
        wakeup=Wakeup(threshold_g=1.0),
    )
    cal = cal.with_threshold("unbelted", sts_plateau_g=2.5, sts_stiff_g=12.0)
    x = np.zeros(400)
    x[100:140] = 3.0
    x[140:] = 15.0
    d = discriminate(x, fs, cal)
    assert d.paths["sts"] == 140 and d.fire_index == 140
    # the delta-V gate: 20 ms at 3 g is 2.1 km/h, above a 2 km/h limit, so the path stays shut
    gated = cal.with_threshold("unbelted", sts_max_dv_kmh=2.0)
    assert discriminate(x, fs, gated).paths["sts"] is None
    t = np.arange(400) / fs
    burst = np.where((t >= 0.05) & (t <= 0.06), 15.0 * np.sin(np.pi * (t - 0.05) / 0.01), 0.0)
    d = discriminate(burst, fs, cal)
    assert d.paths["sts"] is None and not d.deployed


def test_the_package_names_the_issue_asks_for():
    """`sensing.few_coefficients`, `sensing.BallInTubeSensor`, `sensing.damage_boundary_curve`
    are the public names; the lazy table resolves every one it lists."""
    import sensing

    for name in sensing.__all__:
        assert getattr(sensing, name) is not None, name
    t, a = half_sine()
    coeffs = sensing.few_coefficients(a, FS, 3, duration_s=T)
    assert abs(coeffs[0] - 20.0) < 0.01 and np.all(np.abs(coeffs[1:]) < 0.01)
    s = sensing.BallInTubeSensor(bias_g=5.0, damping_per_s=2000.0, travel_mm=3.0)
    dv = sensing.damage_boundary_curve(s, np.array([20.0]))
    assert abs(dv[0] - 8.0) < 0.2  # the primer's worked value at 20 g
