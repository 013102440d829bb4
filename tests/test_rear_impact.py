"""A rear impact (helper 39): the frontal module never fires on it, and its EDR record is a rear
one.

A rear impact pushes the vehicle forward: X (deceleration positive) goes negative. While the
frontal algorithm sleeps its offset tracker (alpha = 2**-8 at 2 kHz: a 128 ms time constant)
followed such a pulse; at its end the corrected signal stepped up by what the tracker had taken,
woke the algorithm and was read as a frontal crash: a 50 km/h, 80 ms rear half-sine fired the
first stage at 84.5 ms (STS), with or without noise, and the EDR recorded it as a frontal
+26..+89 km/h event at 300 ms. The tracker now holds on a sample at or below minus the wake
level (in either engine and the float reference); the EDR's time-zero, trigger and maximum rules
read the longitudinal delta-V in magnitude (Part 563: "a change in velocity ... equals or
exceeds 8 km/h"), its maximum signed.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.edr.record import NO_TIME, NOT_RECORDED
from firmware_model.edr.storage import EdrStore
from firmware_model.runner import record_pulse, run_pulse, sample_for_module
from sensing.approximations import sled_pulse
from sensing.calibration import load_calibration
from sensing.discriminator import discriminate_sampled
from tests.strategies import sled_parameters

CAL = load_calibration()


def _rear(shape: str, speed_kmh: float, duration_ms: float, noise_g: float, seed: int):
    p = sled_pulse(shape, speed_kmh, duration_ms)
    a = -p.accel_g + np.random.default_rng(seed).normal(0.0, noise_g, p.accel_g.shape)
    return replace(p, accel_g=a)


@settings(max_examples=25, deadline=None)
@given(
    sled=sled_parameters((8.0, 100.0), (40.0, 150.0)),
    noise_g=st.sampled_from([0.0, 0.3, 1.0]),
    seed=st.integers(0, 2**16),
)
def test_property_a_rear_impact_never_fires_the_frontal_module(sled, noise_g, seed):
    """Either engine, and the float reference on the same samples: no stage fires."""
    p = _rear(*sled, noise_g, seed)
    for engine in ("fast", "reference"):
        r = run_pulse(p, CAL, engine=engine).result
        assert r.fire_index is None, (engine, r.paths)
    assert discriminate_sampled(sample_for_module(p, CAL), CAL).fire_index is None


@pytest.mark.parametrize(("speed", "duration_ms"), [(16, 100), (30, 100), (50, 80)])
def test_a_rear_impact_is_recorded_as_one(tmp_path, speed, duration_ms):
    """One non-deployment record: time zero early in the pulse (its 0.8 km/h in 20 ms rule, in
    magnitude), the delta-V negative and within 1 km/h of the pulse's (a sled pulse's delta-V
    is its speed), its maximum the most negative, reached by the pulse's end."""
    store = EdrStore(tmp_path / "edr.img")
    p = _rear("halfsine", speed, duration_ms, 0.0, 0)
    _, _, t0 = record_pulse(p, CAL, store)
    (rec,) = store.records()
    fs = CAL.module.fs_hz
    t0_ms = (rec.wake_sample - t0) * 1000.0 / fs
    assert 0.0 <= t0_ms <= 20.0
    assert rec.max_dv_long_dkmh / 10.0 == pytest.approx(-speed, abs=1.0)
    t_max_ms = t0_ms + rec.t_max_dv_long * 1000.0 / fs
    assert t_max_ms <= duration_ms + 5.0
    assert min(v for v in rec.dv_long_dkmh if v != NOT_RECORDED) / 10.0 == pytest.approx(
        -speed, abs=1.0
    )
    assert rec.t_first == NO_TIME
