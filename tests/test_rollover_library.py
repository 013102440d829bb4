"""The rollover library (issue 16; the book's 6.7): the planar rigid-body simulation against
``sensing.rollover.RigidVehicle``'s closed forms, the pulses' signs and units, the classes of
the named library, reproducibility, the module-location kinematics and the refusals.

Tolerances, and why:

* steady turn: the inner wheels' load reaches 0 at a_y / g = T / 2H within 2 %; the model
  tips 0.7 % early (the stiff tyres' compliance rolls the vehicle ~0.2 deg at the tipping load,
  moving the CG 2 mm out and up), the ramp is quasi-static (0.2 g/s);
* on the edge: 2 % above p_c(phi) goes over, 2 % below falls back; the simulated threshold is
  within 0.2 % of p_c at 0-40 deg (the edge's penetration changes with its load by ~1 mm at
  most, a few % of the 31 mm the CG still has to rise at 40 deg: the 2 % margin is ~10 times
  the error measured);
* curb at the ground line: 3 % above the CSV rolls over, 3 % below does not; the simulated
  threshold is within 1 % (the trip takes ~20 ms on the 0.9 MN/m plastic face, gravity and
  the left wheels act during it: the closed form's trip is instantaneous);
* the module's acceleration against a finite difference of its position: 1e-3 g on 99 % of
  the samples (the difference's O(dt^2) error; the samples where a contact starts or ends,
  force steps of the dampers, are the rest).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sensing.errors import PulseDataError, UnknownPulseError
from sensing.kinematics import G0
from sensing.rollover import PRIMER_VEHICLE, RigidVehicle
from sensing.rollover_library import (
    CHANNELS,
    DEFAULT_MODEL,
    FS_HZ,
    MISUSE,
    MODES,
    ROLLOVER_LIBRARY,
    Controller,
    RollModel,
    RolloverError,
    Scenario,
    Surface,
    curb_trip,
    dolly,
    edge_roll,
    embankment,
    ground,
    misuse,
    ramp,
    roll_class,
    rollover_pulse,
    simulate,
    soil_trip,
    steady_turn,
)

# primer: T = 1.55 m, H = 0.55 m, K = 0.60 m
PC_DEG_S = {0: 142.9, 10: 118.2, 20: 92.7, 30: 66.4, 40: 39.7}
CSV_MPS = 5.726
THETA_C_DEG = 54.64


@pytest.fixture(scope="module")
def library():
    """Every library pulse, simulated once for this module's tests."""
    return {name: e.make() for name, e in ROLLOVER_LIBRARY.items()}


# ---- the closed forms, by the independent simulation ----------------------------------------------


def _tip_g(run) -> float:
    """The road's lateral acceleration (g) when the inner (left) wheels' load first reaches 0."""
    k = int(np.argmax(run.wheel_loads_n[:, 1] <= 0.0))
    assert k > 0, "the inner wheels never unloaded"
    return float(run.frame_accel[k] / G0)


def test_steady_turn_tips_at_the_ssf():
    v = PRIMER_VEHICLE
    run = simulate(steady_turn())
    assert _tip_g(run) == pytest.approx(v.ssf, rel=0.02)
    # the loads on the way, against the closed form's force and moment balance
    for frac in (0.3, 0.7):
        k = int(np.argmin(np.abs(run.frame_accel / G0 - frac * v.ssf)))
        inner, outer = v.wheel_loads_n(run.frame_accel[k] / G0)
        assert run.wheel_loads_n[k, 1] == pytest.approx(inner, abs=0.02 * v.mass_kg * G0)
        assert run.wheel_loads_n[k, 0] == pytest.approx(outer, abs=0.02 * v.mass_kg * G0)


@settings(max_examples=6, deadline=None)
@given(
    t=st.floats(1.35, 1.70),
    h=st.floats(0.48, 0.80),
    m=st.floats(1000.0, 2500.0),
    k=st.floats(0.45, 0.80),
)
def test_property_steady_turn_tips_at_the_ssf_for_other_vehicles(t, h, m, k):
    veh = RigidVehicle(t, h, m, k)
    model = RollModel(vehicle=veh)
    run = simulate(steady_turn(top_g=veh.ssf * 1.1, mu=veh.ssf * 2, model=model), model)
    assert _tip_g(run) == pytest.approx(veh.ssf, rel=0.02)


def _goes_over(phi_deg: float, frac: float) -> bool:
    pc = math.degrees(PRIMER_VEHICLE.critical_roll_rate(math.radians(phi_deg)))
    return simulate(edge_roll(phi_deg, frac * pc)).rolls_over


@pytest.mark.parametrize("phi", sorted(PC_DEG_S))
def test_edge_start_goes_over_just_above_the_critical_roll_rate(phi):
    pc = math.degrees(PRIMER_VEHICLE.critical_roll_rate(math.radians(phi)))
    assert pc == pytest.approx(PC_DEG_S[phi], abs=0.05)  # the primer's worked values
    assert _goes_over(phi, 1.02)
    assert not _goes_over(phi, 0.98)


@settings(max_examples=15, deadline=None)
@given(phi=st.floats(0.0, 45.0))
def test_property_energy_criterion_over_the_roll_angle(phi):
    assert _goes_over(phi, 1.02)
    assert not _goes_over(phi, 0.98)


def test_falling_back_from_the_edge_peaks_where_the_energy_runs_out():
    """Below p_c the roll peaks where 1/2 I_e p^2 = m g R (cos(theta_c - phi_max) -
    cos(theta_c - phi0)): the simulation's peak within 0.5 deg."""
    v = PRIMER_VEHICLE
    th = v.stability_angle_rad
    for phi0, frac in ((0.0, 0.8), (20.0, 0.6), (30.0, 0.9)):
        p0 = frac * v.critical_roll_rate(math.radians(phi0))
        run = simulate(edge_roll(phi0, math.degrees(p0), duration_s=1.5))
        e = 0.5 * v.inertia_edge * p0**2 / (v.mass_kg * G0 * v.edge_radius_m)
        peak = th - math.acos(e + math.cos(th - math.radians(phi0)))
        assert run.max_roll_deg == pytest.approx(math.degrees(peak), abs=0.5)
        assert not run.rolls_over


def test_curb_trip_at_the_critical_sliding_velocity():
    """A frictionless slide into a curb at the wheels' ground line (no pavement behind it: the
    closed form's curb): over at 1.03 CSV, not at 0.97 CSV."""
    csv = PRIMER_VEHICLE.critical_sliding_velocity_mps
    assert csv == pytest.approx(CSV_MPS, abs=5e-4)

    def over(frac: float) -> bool:
        scn = curb_trip(frac * csv * 3.6, road_mu=0.0, pavement=False, duration_s=2.5)
        return simulate(scn).rolls_over

    assert over(1.03)
    assert not over(0.97)


# ---- signs and units --------------------------------------------------------------------------------


def test_at_rest_on_the_edge_the_module_reads_gravity_in_body_axes():
    """Balanced on the right edge at theta_c (the CG above it, at rest): y = +sin(phi) (Y, to
    the left, tilted up), z = cos(phi)."""
    phi = math.degrees(PRIMER_VEHICLE.stability_angle_rad) - 1e-4
    run = simulate(edge_roll(phi, 0.0, duration_s=0.3))
    y, z = run.specific_force_g()
    assert y[-1] == pytest.approx(math.sin(math.radians(phi)), abs=1e-4)
    assert z[-1] == pytest.approx(math.cos(math.radians(phi)), abs=1e-4)
    assert run.roll_deg[-1] == pytest.approx(phi, abs=0.01)


@pytest.mark.parametrize("seed", [0, 1])
def test_parked_on_a_side_slope_reads_sin_and_cos(seed):
    p = simulate(misuse("slope", seed)).pulse()
    phi = math.radians(p.extra["roll_angle_deg"][-1])
    assert p.extra["roll_angle_deg"][-1] > 24.0  # right side down
    assert p.channel("y")[-1] == pytest.approx(math.sin(phi), abs=0.005)
    assert p.channel("z")[-1] == pytest.approx(math.cos(phi), abs=0.005)
    assert abs(p.channel("roll_rate_dps")[-1]) < 0.5
    left = simulate(misuse("slope", seed).mirrored()).pulse()
    assert left.channel("y")[-1] == pytest.approx(-p.channel("y")[-1], abs=1e-9)
    assert left.extra["roll_direction"] == "left"


def test_level_at_rest_reads_one_g_up(library):
    """The lead-in of a curb trip (time zero: the wheels reach the curb's face; its 6 cm foot,
    where the tyre is pinched, about 8 ms before at 28 km/h): level, z = +1 g; sliding to
    the right, road friction decelerates it towards the left: y = +mu, the tyres rolled by
    the friction's moment (a tenth of a degree) from the start."""
    p = library["roll-curb-28kmh"]
    lead = slice(0, p.t0_index - 20)
    assert np.allclose(p.channel("z")[lead], 1.0, atol=2e-3)
    assert np.allclose(p.channel("roll_rate_dps")[lead], 0.0, atol=0.1)
    assert 0.0 < p.extra["roll_angle_deg"][lead].min() < p.extra["roll_angle_deg"][lead].max() < 0.1
    assert np.allclose(p.channel("y")[lead], 0.7, atol=0.02)


def test_a_roll_to_the_right_is_positive_and_the_mirror_is_exact(library):
    right, left = library["roll-curb-28kmh"], library["roll-curb-28kmh-left"]
    rate = right.channel("roll_rate_dps")
    assert rate.max() > 200.0 and right.extra["roll_direction"] == "right"
    assert right.extra["roll_angle_deg"].max() > THETA_C_DEG
    # the rate integrates to the roll angle, both positive to the right
    ang = right.extra["roll_angle_deg"]
    k0, k1 = right.t0_index, right.t0_index + 600
    assert np.sum(rate[k0:k1]) / right.fs_hz == pytest.approx(ang[k1] - ang[k0], abs=1.0)
    flip = np.array([[-1.0], [1.0], [-1.0]])
    assert np.allclose(left.accel_g, right.accel_g * flip, atol=1e-9)
    assert left.extra["roll_direction"] == "left"
    assert left.extra["required_time_ms"] == pytest.approx(right.extra["required_time_ms"])


def test_ramp_side_is_the_lifted_track():
    """A left-side ramp lifts the left wheels: the vehicle rolls right (positive)."""
    assert simulate(ramp(50.0)).roll_direction == "right"
    assert simulate(ramp(50.0, side="right")).roll_direction == "left"


def test_pulse_format(library):
    for name, p in library.items():
        assert p.channel_names == CHANNELS == ("y", "z", "roll_rate_dps"), name
        with pytest.raises(PulseDataError):
            _ = p.x_g
        assert p.fs_hz == FS_HZ == 2000.0
        assert p.t0_index == 100  # 50 ms lead-in
        assert p.meta.axis == "Y,Z,roll"
        assert p.meta.name == name
        assert p.meta.kind == ("rollover-misuse" if "misuse" in name else "rollover")
        assert p.meta.expected == ROLLOVER_LIBRARY[name].expected, name
        assert any("deg/s" in n for n in p.meta.notes)
        assert any("positive to the left" in n for n in p.meta.notes)
        x = p.extra
        assert len(x["roll_angle_deg"]) == p.n_samples
        assert x["stability_angle_deg"] == pytest.approx(THETA_C_DEG, abs=5e-3)
        assert x["vehicle"] == {"T": 1.55, "H": 0.55, "m": 1500.0, "K": 0.60}
        assert x["module_offset_m"] == pytest.approx((0.0, -0.25))
        assert x["roll_direction"] in ("right", "left")
        assert x["max_roll_deg"] == pytest.approx(np.abs(x["roll_angle_deg"]).max(), abs=0.5)
        assert p.n_samples / p.fs_hz >= 1.5  # the whole event


def test_channels_are_the_box_mean_of_the_simulation():
    run = simulate(curb_trip(28.0))
    fine, coarse = run.pulse(10_000.0), run.pulse(2_000.0)
    sf = run.specific_force_g()
    assert np.array_equal(fine.accel_g[:2], sf)
    assert np.allclose(fine.channel("roll_rate_dps"), np.degrees(run.state[:, 5]))
    k = 700  # an output sample in the trip: the mean of 5 simulation samples about it
    assert coarse.accel_g[0, k] == pytest.approx(sf[0, 5 * k - 2 : 5 * k + 3].mean())
    assert coarse.t0_index == 100 and fine.t0_index == 500
    with pytest.raises(RolloverError):
        run.pulse(2500.0)  # 4 simulation samples a period: not centred
    with pytest.raises(RolloverError):
        run.pulse(3000.0)


# ---- the module's location ---------------------------------------------------------------------------


@pytest.mark.parametrize("offset_y", [0.0, 0.4])
def test_module_acceleration_against_a_finite_difference_of_its_position(offset_y):
    model = replace(DEFAULT_MODEL, module_y_m=offset_y)
    run = simulate(curb_trip(28.0, model=model), model)
    dt = run.t_s[1] - run.t_s[0]
    by, bz = model.module_offset_m
    phi = run.state[:, 2]
    c, s = np.cos(phi), np.sin(phi)
    qy = run.state[:, 0] + c * by - s * bz
    qz = run.state[:, 1] + s * by + c * bz
    ay = np.diff(qy, 2) / dt**2 + run.frame_accel[1:-1]
    az = np.diff(qz, 2) / dt**2 + G0
    c, s = c[1:-1], s[1:-1]
    fd = np.vstack([c * ay + s * az, -s * ay + c * az]) / G0
    got = run.specific_force_g()[:, 1:-1]
    assert np.percentile(np.abs(fd - got), 99, axis=1).max() < 1e-3
    # the rotation terms matter: the CG's reading is not the module's (by g, in the trip)
    cg = run.specific_force_g((0.0, 0.0))[:, 1:-1]
    assert np.abs(cg - got).max() > 1.0
    assert np.percentile(np.abs(fd - cg), 99, axis=1).max() > 0.1


# ---- the library --------------------------------------------------------------------------------------


def test_classes_follow_the_primer(library):
    classes = set()
    for name, p in library.items():
        e, x = ROLLOVER_LIBRARY[name], p.extra
        classes.add(e.expected)
        assert e.expected == roll_class(x["max_roll_deg"], x["rolls_over"]) or "misuse" in name
        if e.expected == "must-fire":
            assert x["rolls_over"], name
            rt = x["required_time_ms"]
            assert rt is not None and rt > 0.0, name
            # the roll trace reaches theta_c at the required time
            k = p.t0_index + int(round(rt * p.fs_hz / 1000.0))
            assert abs(p.extra["roll_angle_deg"][k]) == pytest.approx(THETA_C_DEG, abs=1.5)
            assert x["max_roll_deg"] > THETA_C_DEG + 2.0, name
        else:
            assert not x["rolls_over"] and x["required_time_ms"] is None, name
        if e.expected == "must-not-fire":
            assert x["max_roll_deg"] < 30.0 - 2.0, name  # with a margin
        if e.expected == "may-fire":
            assert 30.0 + 2.0 < x["max_roll_deg"] < THETA_C_DEG - 2.0, name
    assert classes == {"must-fire", "may-fire", "must-not-fire"}


def test_each_mode_has_several_severities_and_classes():
    modes: dict[str, set[str]] = {}
    for mode, _, exp in MODES:
        modes.setdefault(mode, set()).add(exp)
    assert set(modes) == {"dolly", "curb", "soil", "ramp", "embankment"}
    for mode, classes in modes.items():
        assert len([m for m, _, _ in MODES if m == mode]) >= 3, mode
        assert len(classes) >= 2, mode
    assert {e.kind for e in ROLLOVER_LIBRARY.values() if "misuse" in e.name} == {
        f"rollover-misuse/{k}" for k in MISUSE
    }
    assert "roll-dolly-48kmh" in ROLLOVER_LIBRARY  # FMVSS 208: 48 km/h
    prefixes = ("misuse", "dolly", "curb", "soil", "ramp", "embankment")
    for name in ROLLOVER_LIBRARY:
        assert name.startswith(tuple(f"roll-{p}-" for p in prefixes)), name


@pytest.mark.parametrize("kind", MISUSE)
def test_misuse_stays_below_30_deg_for_any_seed(kind):
    for seed in range(5):
        run = simulate(misuse(kind, seed))
        assert run.max_roll_deg < 30.0, (kind, seed)
        assert run.expected == "must-not-fire"
        assert run.required_time_ms is None


def test_misuse_signatures(library):
    """What makes each misuse a misuse, as the brief's shapes."""
    jump = library["roll-misuse-jump"]
    z = jump.channel("z")[jump.t0_index :]
    assert np.abs(z[200:600]).min() < 0.05  # free flight: about 0 g
    assert z.max() > 3.0  # the landing
    lane = library["roll-misuse-lane-change"]
    assert 0.65 < np.abs(lane.channel("y")).max() < 0.9
    assert np.abs(lane.channel("roll_rate_dps")).max() < 20.0
    wash = library["roll-misuse-washboard"]
    assert np.std(wash.channel("z")[wash.t0_index :]) > 0.2
    assert wash.extra["max_roll_deg"] < 5.0
    bank = library["roll-misuse-banked-turn"]
    assert 19.0 < bank.extra["max_roll_deg"] < 27.0 and bank.channel("z")[-1] > 1.05
    two = simulate(misuse("two-wheel"))
    held = two.t_s > 1.0
    assert (two.wheel_loads_n[held & (two.t_s < 1.6), 1] == 0.0).all()  # on two wheels
    assert 10.0 < two.roll_deg[held & (two.t_s < 1.6)].min()


@pytest.mark.parametrize("kind", MISUSE)
def test_misuse_is_reproducible_for_a_seed(kind):
    a, b = simulate(misuse(kind, 3)).pulse(), simulate(misuse(kind, 3)).pulse()
    assert np.array_equal(a.accel_g, b.accel_g) and a.meta == b.meta
    assert np.array_equal(a.extra["roll_angle_deg"], b.extra["roll_angle_deg"])
    assert not np.array_equal(a.accel_g, simulate(misuse(kind, 4)).pulse().accel_g)
    assert a.meta.name == f"roll-misuse-{kind}-s3"


def test_library_pulses_are_made_afresh_and_identical():
    a, b = rollover_pulse("roll-dolly-48kmh"), rollover_pulse("roll-dolly-48kmh")
    assert a is not b and np.array_equal(a.accel_g, b.accel_g)
    assert a.meta.impact_speed_kmh == 48.0


def test_unknown_name_lists_the_library():
    with pytest.raises(UnknownPulseError) as err:
        rollover_pulse("roll-curb-99kmh")
    assert "roll-dolly-48kmh" in str(err.value) and "roll-misuse-jump" in str(err.value)


# ---- refusals --------------------------------------------------------------------------------------------

bad_numbers = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf]),
    st.floats(max_value=-1e-3, allow_nan=False, allow_infinity=False),
)


@settings(max_examples=30, deadline=None)
@given(bad=bad_numbers)
def test_property_non_finite_or_negative_parameters_are_refused(bad):
    calls = [
        lambda: curb_trip(bad),
        lambda: soil_trip(bad),
        lambda: dolly(bad),
        lambda: ramp(bad),
        lambda: embankment(bad),
        lambda: curb_trip(20.0, road_mu=bad),
        lambda: soil_trip(20.0, soil_mu=bad),
        lambda: ramp(40.0, height_m=bad),
        lambda: embankment(30.0, drift_mps=bad),
        lambda: dolly(48.0, decel_g=bad),
        lambda: RollModel(wheel_k_n_per_m=bad),
        lambda: RollModel(body_c_ns_per_m=bad),
        lambda: RollModel(module_height_m=bad),
        lambda: Surface((0.0, 0.0), (1.0, 0.0), mu=bad),
        lambda: Surface((0.0, 0.0), (1.0, 0.0), depth_m=bad),
        lambda: edge_roll(bad, 10.0),
        lambda: edge_roll(10.0, bad),
        lambda: steady_turn(top_g=bad),
        lambda: Controller(((0.0, 0.3),), kp=bad),
    ]
    for call in calls:
        with pytest.raises(RolloverError):
            call()
    with pytest.raises(ValueError):
        RigidVehicle(1.55, bad, 1500.0, 0.6)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_geometry_is_refused(bad):
    for call in (
        lambda: Surface((0.0, 0.0), (1.0, bad)),
        lambda: Surface((0.0, 0.0), (1.0, 0.0), keys=((0.0, 0.0, 0.0, 1.0, bad),)),
        lambda: Surface((0.0, 0.0), (1.0, 0.0), vibration=((0.0, 0.001, bad, 0.0),)),
        lambda: Scenario("x", "y", (ground(),), (0, 0, 0, bad, 0, 0), 1.0),
        lambda: RollModel(module_y_m=bad),
    ):
        with pytest.raises(RolloverError):
            call()


@pytest.mark.parametrize(
    "call",
    [
        lambda: misuse("meteor"),
        lambda: misuse("slope", -1),
        lambda: misuse("slope", True),
        lambda: misuse("slope", 1.5),
        lambda: curb_trip(20.0, side="up"),
        lambda: curb_trip(20.0, curb_height_m=0.0),
        lambda: simulate(curb_trip(20.0), dt_s=1e-3),
        lambda: simulate(curb_trip(20.0), dt_s=0.0),
        lambda: Scenario("x", "y", (), (0, 0, 0, 0, 0, 0), 1.0),
        lambda: Scenario("x", "y", (ground(),), (0, 0, math.nan, 0, 0, 0), 1.0),
        lambda: Scenario(
            "x", "y", (ground(),), (0, 0, 0, 0, 0, 0), 1.0, frame_accel=((1, 0), (0, 0))
        ),
        lambda: Surface((0.0, 0.0), (0.0, 0.0)),
        lambda: Surface((0.0, 0.0), (1.0, 0.0), keys=((1.0, 0, 0, 1, 0), (0.5, 0, 0, 1, 0))),
        lambda: RollModel(half_width_m=0.5),  # inside the track
        lambda: RollModel(roof_height_m=0.5),  # below the CG
        lambda: edge_roll(60.0, 0.0),  # beyond theta_c
        lambda: Controller(((0.0, 0.3),), side=0),
    ],
)
def test_bad_inputs_are_errors(call):
    with pytest.raises(RolloverError):
        call()
