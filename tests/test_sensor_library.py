"""Sensor/ADC model and the pulse library."""

import json

import numpy as np
import pytest

from sensing import AccelerometerModel, library_names, library_pulse, sample
from sensing.analysis import summarise
from sensing.errors import PulseDataError, UnknownPulseError
from sensing.kinematics import delta_v
from sensing.library import LIBRARY, expected_class
from sensing.pulse import Pulse, PulseMeta


def const_pulse(g, fs=10_000.0, n=1000, t0=200):
    return Pulse(np.full(n, g), fs, PulseMeta("c"), t0_index=t0)


def test_lsb_and_range_defaults():
    m = AccelerometerModel()
    assert m.lsb_g == pytest.approx(240 / 4096)
    assert (m.counts_min, m.counts_max) == (-2048, 2047)


def test_quantisation_to_nearest_lsb_and_grid_on_time_zero():
    s = sample(const_pulse(10.0))
    m = AccelerometerModel()
    assert s.fs_hz == 2000.0
    assert s.t0_index == 40  # 20 ms of pre-trigger at 2 kHz
    assert np.all(s.counts == round(10.0 / m.lsb_g))
    assert s.counts.dtype == np.int32


def test_clipping_is_flagged():
    s = sample(const_pulse(150.0))
    assert np.all(s.counts == 2047) and s.clipped.all()
    s = sample(const_pulse(-150.0))
    assert np.all(s.counts == -2048) and s.clipped.all()
    assert not sample(const_pulse(50.0)).clipped.any()


def test_antialias_attenuates_above_400hz():
    fs = 20_000.0
    t = np.arange(4000) / fs
    for f_hz, keep in ((50.0, 0.95), (2000.0, 0.06)):
        p = Pulse(20 * np.sin(2 * np.pi * f_hz * t), fs, PulseMeta("s"))
        g = sample(p, AccelerometerModel(bits=16)).accel_g[0][200:]
        assert (np.max(np.abs(g)) / 20 > keep) == (f_hz < 400)


def test_module_rate_above_input_rate_is_an_error():
    with pytest.raises(PulseDataError):
        sample(const_pulse(1.0, fs=1000.0))


def test_sampled_delta_v_matches_the_pulse():
    p = library_pulse("frontal-30mph")
    s = sample(p)
    dv_in = delta_v(p.from_time_zero(), p.fs_hz)[int(0.1 * p.fs_hz)]
    dv_out = delta_v(s.accel_g[0][s.t0_index :], s.fs_hz)[int(0.1 * s.fs_hz)]
    assert dv_out == pytest.approx(dv_in, rel=0.01)


def test_library_is_reproducible_and_complete():
    names = library_names()
    kinds = {LIBRARY[n].kind for n in names}
    for k in ("frontal", "angular30", "odb40", "pole", "car-to-car", "underride"):
        assert k in kinds
    for k in (
        "hammer",
        "rough-road",
        "pothole",
        "curb-strike",
        "door-slam",
        "undercarriage",
        "deer",
    ):
        assert f"abuse/{k}" in kinds
    for mph in (8, 10, 12, 14, 16):
        assert f"frontal-{mph}mph" in names
    a = library_pulse("pole-20mph")
    b = library_pulse("pole-20mph")
    assert np.array_equal(a.accel_g, b.accel_g)
    c = library_pulse("pole-20mph", seed=99)
    assert not np.array_equal(a.accel_g, c.accel_g)
    with pytest.raises(UnknownPulseError):
        library_pulse("nope")


def test_expected_classes_follow_the_primer():
    assert expected_class("frontal", 8 * 1.609344) == "must-not-fire"
    assert expected_class("frontal", 12 * 1.609344) == "may-fire"
    assert expected_class("frontal", 14 * 1.609344) == "must-fire"
    assert expected_class("pole", 15 * 1.609344) == "may-fire"
    assert expected_class("pole", 20 * 1.609344) == "must-fire"
    assert LIBRARY["hammer"].expected == "must-not-fire"


def test_crash_pulses_have_the_delta_v_of_their_speed():
    # rigid barrier: delta-V = v0 (1 + e), restitution about 0.1
    for name in ("frontal-8mph", "frontal-30mph", "pole-25mph"):
        s = summarise(library_pulse(name))
        v0 = LIBRARY[name].speed_kmh
        assert v0 * 1.0 < s["delta_v_max_kmh"] < v0 * 1.25, name


def test_abuse_events_are_high_g_low_delta_v():
    for name in ("hammer", "door-slam", "curb-strike", "undercarriage", "pothole"):
        p = library_pulse(name)
        s = summarise(p, cfc=None)
        assert s["peak_g"] > 10 and s["delta_v_max_kmh"] < 8, name


def test_ringing_is_present_in_crash_pulses():
    p = library_pulse("frontal-30mph")
    a = p.from_time_zero()[: int(0.08 * p.fs_hz)]
    # sign changes of the derivative: a smooth pulse would have one or two
    assert np.count_nonzero(np.diff(np.sign(np.diff(a)))) > 20


def test_summary_json_shape():
    s = summarise(library_pulse("frontal-30mph"))
    json.dumps(s)
    for key in ("name", "fs_hz", "speed_kmh", "peak_g", "delta_v_max_kmh", "rttf_ms"):
        assert key in s
    assert 10 < s["rttf_ms"] < 25
