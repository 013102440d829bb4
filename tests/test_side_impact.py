"""The side-impact lumped model (issue 16 groundwork). Limits restated: momentum conserved in the
barrier and car tests to 1e-6 relative; the required time (door - occupant closing 120 mm, minus
10 ms) agrees with an independent computation to 0.15 ms and with the solver's own first thorax
contact to one sample; it decreases with speed; the primer's 5-10 ms at FMVSS 214 (MDB 54 km/h,
pole 32 km/h); classes <= 12.9 km/h must-not-fire, >= 24 km/h must-fire, may-fire between; misuse
delta-V below 2 km/h at the central module; every pulse the same for the same seed; no x
channel; bad inputs raise MultimassError."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sensing.errors import PulseDataError, UnknownPulseError
from sensing.multimass import MultimassError, momentum_ratio
from sensing.side_impact import (
    MISUSE,
    SIDE_LIBRARY,
    SideModel,
    car_into_side,
    iihs,
    mdb,
    misuse,
    pole,
    required_time_ms,
    side_class,
    side_pulse,
)


@pytest.mark.parametrize("run", [lambda: mdb(54), lambda: iihs(60), lambda: car_into_side(50)])
def test_momentum_conserved_in_the_barrier_tests(run):
    r = run()
    assert momentum_ratio(r.sim, r.masses) == pytest.approx(1.0, rel=1e-6)


def _closure_independent(sim, gap=0.12):
    """Relative displacement integrated on a 10x finer grid (velocities interpolated), then the
    first crossing of the gap by np.interp (not the module's sample-grid integral)."""
    i, j = sim.nodes.index("S.door"), sim.nodes.index("S.occupant")
    t = np.arange(sim.velocity_mps.shape[1]) / sim.fs_hz
    tf = np.linspace(0.0, t[-1], 10 * (t.size - 1) + 1)
    sign = -sim.facing["S.door"]
    rel = sign * (np.interp(tf, t, sim.velocity_mps[i]) - np.interp(tf, t, sim.velocity_mps[j]))
    d = np.concatenate([[0.0], np.cumsum(0.5 * (rel[1:] + rel[:-1]) * np.diff(tf))])
    k = int(np.argmax(d >= gap))
    assert d[k] >= gap
    return 1000.0 * float(np.interp(gap, d[k - 1 : k + 1], tf[k - 1 : k + 1]))


@pytest.mark.parametrize(
    "run", [lambda: mdb(54), lambda: pole(32), lambda: iihs(60), lambda: car_into_side(50)]
)
def test_required_time_by_independent_integration_and_the_solvers_contact(run):
    r = run()
    rt = required_time_ms(r)
    assert rt == pytest.approx(_closure_independent(r.sim) - 10.0, abs=0.15)
    # the solver's own displacement: the thorax first feels the door in the sample after closure
    occ = r.sim.velocity_mps[r.sim.nodes.index("S.occupant")]
    first = int(np.flatnonzero(np.abs(occ - occ[0]) > 1e-9)[0])
    assert (first - 1.5) / r.sim.fs_hz * 1e3 <= rt + 10.0 <= first / r.sim.fs_hz * 1e3 + 0.05
    p = r.pulse()
    assert p.extra["required_time_ms"] == pytest.approx(rt)
    assert required_time_ms(p) == pytest.approx(rt, abs=1e-9)


def test_primer_typical_required_times_at_the_regulation_speeds():
    """Primer: typically 5-10 ms after contact (MDB 54 km/h: ~6.3 ms; pole 32 km/h: ~7.8 ms)."""
    assert 5.0 <= required_time_ms(mdb(54)) <= 10.0
    assert 5.0 <= required_time_ms(pole(32)) <= 10.0


def _rt(run):
    t = required_time_ms(run)
    return math.inf if t is None else t


@settings(max_examples=12, deadline=None)
@given(v=st.floats(16.0, 70.0), dv=st.floats(3.0, 20.0))
def test_property_required_time_decreases_with_speed(v, dv):
    assert _rt(mdb(v + dv)) < _rt(mdb(v))
    assert _rt(pole(v + dv)) < _rt(pole(v))
    assert _rt(iihs(v + dv)) < _rt(iihs(v))


def test_classes_at_the_boundaries():
    assert side_class(12.9) == "must-not-fire"
    assert side_class(13.0) == "may-fire"
    assert side_class(23.9) == "may-fire"
    assert side_class(24.0) == "must-fire"
    assert mdb(12.9).pulse().meta.expected == "must-not-fire"
    assert pole(24).pulse().meta.expected == "must-fire"
    assert pole(20).pulse().meta.expected == "may-fire"
    for name, e in SIDE_LIBRARY.items():
        if e.kind.startswith("side/misuse"):
            assert e.expected == "must-not-fire", name
        else:
            assert e.expected == side_class(e.speed_kmh), name


def test_pulses_are_lateral_only_and_intrusion_positive():
    p = side_pulse("side-mdb-54kmh")
    assert p.channel_names == ("y", "sat_struck", "door_struck")
    assert p.meta.kind == "side/mdb" and p.meta.axis == "Y"
    with pytest.raises(PulseDataError):
        _ = p.x_g
    sat = p.channel("sat_struck")[p.t0_index :]
    # the struck side is pushed inboard: the velocity it gains (integral of the pulse) is
    # positive in the intrusion direction at both sensors
    assert sat.max() > 100.0
    assert p.extra["delta_v_kmh"]["y"] > 15.0 and p.extra["delta_v_kmh"]["sat_struck"] > 15.0
    assert np.sum(p.channel("y")) / p.fs_hz * 9.80665 * 3.6 == pytest.approx(
        p.extra["delta_v_kmh"]["y"], rel=1e-9
    )


@pytest.mark.parametrize("kind", MISUSE)
def test_misuse_is_short_and_low_delta_v_at_the_central_module(kind):
    for seed in (0, 1, 7):
        p = misuse(kind, seed).pulse()
        y, sat = p.channel("y"), p.channel("sat_struck")
        dv_y = abs(np.sum(y)) / p.fs_hz * 9.80665 * 3.6
        assert dv_y < 2.0, (kind, seed)
        assert np.abs(sat).max() > 3 * np.abs(y).max(), (kind, seed)
        assert p.extra["required_time_ms"] is None
        assert p.meta.expected == "must-not-fire"


@pytest.mark.parametrize("kind", MISUSE)
def test_every_pulse_is_reproducible_for_a_seed(kind):
    a, b = misuse(kind, 3).pulse(), misuse(kind, 3).pulse()
    assert np.array_equal(a.accel_g, b.accel_g) and a.meta == b.meta
    assert not np.array_equal(a.accel_g, misuse(kind, 4).pulse().accel_g)


def test_library_names_and_determinism():
    for name in ("side-mdb-54kmh", "side-pole-32kmh", "side-iihs-60kmh", "side-car-50kmh"):
        assert np.array_equal(side_pulse(name).accel_g, side_pulse(name).accel_g)
        assert side_pulse(name).meta.name == name
    assert "side-misuse-door-slam" in SIDE_LIBRARY
    with pytest.raises(UnknownPulseError):
        side_pulse("side-mdb-99kmh")


@pytest.mark.parametrize(
    "call",
    [
        lambda: mdb(-1.0),
        lambda: mdb(math.nan),
        lambda: pole(math.inf),
        lambda: iihs(-5.0),
        lambda: car_into_side(math.nan),
        lambda: mdb(54, mass_kg=0.0),
        lambda: iihs(60, mass_kg=-1.0),
        lambda: car_into_side(50, mass_kg=0.0),
        lambda: SideModel(door_kg=0.0),
        lambda: SideModel(occupant_kg=math.nan),
        lambda: SideModel(gap_m=0.0),
        lambda: mdb(54, crab_deg=90.0),
        lambda: pole(32, angle_deg=0.0),
        lambda: misuse("door-slam", -1),
        lambda: misuse("meteor"),
    ],
)
def test_bad_inputs_are_errors(call):
    with pytest.raises(MultimassError):
        call()
