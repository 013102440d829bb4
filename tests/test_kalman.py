"""Kalman/RTS reference: accuracy on noisy data, channel fusion, the innovation test, the gain."""

import numpy as np
import pytest

from sensing import library_pulse, load_pulse
from sensing.conditioning import condition
from sensing.kalman import estimate_kinematics, offset_tracker_shift, steady_state_gain
from sensing.kinematics import delta_v, occupant_displacement


def test_smoothed_delta_v_on_noisy_pulse_beats_raw_integration_of_one_channel():
    p = condition(library_pulse("frontal-30mph"), 180)
    a = p.from_time_zero()[:2000]
    fs = p.fs_hz
    truth = delta_v(a, fs)
    rng = np.random.default_rng(7)
    noisy = np.vstack([a + 3.0 + rng.normal(0, 3.0, a.size), a - 3.0 + rng.normal(0, 3.0, a.size)])
    e = estimate_kinematics(noisy, fs, noise_g=3.0)
    err_fused = np.max(np.abs(e.delta_v_mps - truth)) * 3.6
    err_single = np.max(np.abs(delta_v(noisy[0], fs) - truth)) * 3.6
    assert err_fused < 1.0  # Part 563 resolution
    assert err_fused * 10 < err_single  # the two biases cancel in the fusion; one alone drifts
    d_true = occupant_displacement(a, fs)
    early = d_true < 0.3  # where the 5 in rule is decided
    # 5 mm is 4 % of the 127 mm that sets RTTF; one biased channel alone is off by far more
    assert np.max(np.abs(e.displacement_m - d_true)[early]) < 0.005
    assert np.max(np.abs(occupant_displacement(noisy[0], fs) - d_true)[early]) > 0.02


def test_nhtsa_crossmember_channels_agree_and_a_fault_is_flagged(nhtsa_dir):
    chans = [
        condition(load_pulse(nhtsa_dir / f"v10146.{c}"), 180).from_time_zero()[:2000]
        for c in ("093", "094")
    ]
    x = np.vstack(chans)
    e = estimate_kinematics(x, 10_000.0)
    assert e.flagged_channels == ()
    assert e.delta_v_mps.max() * 3.6 == pytest.approx(
        delta_v(x.mean(axis=0), 10_000.0).max() * 3.6, abs=0.5
    )
    n = x.shape[1]
    stuck = np.where(np.arange(n) > 300, x[1][300], x[1])
    assert estimate_kinematics(np.vstack([x, stuck]), 10_000.0).flagged_channels == (2,)
    offset = x[1] + np.where(np.arange(n) > 800, 15.0, 0.0)
    assert estimate_kinematics(np.vstack([x, offset]), 10_000.0).flagged_channels == (2,)


def test_offset_tracker_gain_from_the_steady_state():
    k = steady_state_gain(0.1, 0.0175, 2000.0)
    # scalar random walk: K = (-q + sqrt(q^2 + 4 q r)) / (2 r) after the predict step
    q, r = 0.0175**2 / 2000.0, 0.1**2
    p_prior = (q + np.sqrt(q * q + 4 * q * r)) / 2
    assert k == pytest.approx(p_prior / (p_prior + r), rel=1e-6)
    assert offset_tracker_shift() == 8
