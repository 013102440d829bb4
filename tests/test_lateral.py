"""The lateral module (side impact and rollover) in integers: closed-form cases, the float
reference (``sensing.lateral_reference``), faults, gyro drift, and the fast engine equal to the
reference engine bit for bit (hypothesis over streams and calibrations).

Limits restated from the shipped calibration (``sensing/data/default_calibration.toml``):
side: window 8 ms, 7.4 km/h, safing 1.0 g for 20 ms; rollover: T 1.55 m, H 0.55 m, K 0.60 m,
rate margin 1.0, floor 30 deg/s, angle 40 deg, leak 4 s (realised 4.096 s: 2**13 samples).
"""

from __future__ import annotations

import ast
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.lateral import (
    FastLateralEngine,
    LateralEngine,
    to_lateral_int_calibration,
)
from firmware_model.lateral.engine import CHANNELS, roll_threshold
from firmware_model.runner import lateral_streams, run_pulse, sample_for_module
from sensing.calibration import load_calibration
from sensing.errors import CalibrationError
from sensing.kinematics import G0
from sensing.lateral_pulses import vehicle_frame
from sensing.lateral_reference import (
    critical_rate_dps,
    door_fire_index,
    rollover_fire_index,
    side_fire_index,
)
from sensing.rollover import PRIMER_VEHICLE
from sensing.sensor import GYRO_SENSOR, KNOWN_CHANNELS, SIDE_SENSOR
from sensing.side_impact import SIDE_LIBRARY, side_pulse

ROOT = Path(__file__).resolve().parents[1]
KNOWN = set(KNOWN_CHANNELS)
FS = 2000.0
SIDE_DV_KMH = 7.4
SIDE_WINDOW_N = 16  # 8 ms at 2 kHz
SAFING_G = 1.0
C_LSB = 240.0 / 4096  # the central ADC: +/-120 g, 12 bit
# out of reach with this model and the primer's conventions (see the README's side timing):
# IIHS 60 km/h's required time is 1.8 ms; the door path fires at 1.5 ms, 0.3 ms before it (a
# 2 ms margin would need a decision 0.2 ms before first contact)
SIDE_OUT_OF_REACH = {"side-iihs-60kmh"}
# each channel's largest code (its ADC's 12 or 10 bits)
LIMITS = {
    "y": 2047,
    "z": 2047,
    "sat_left": 511,
    "sat_right": 511,
    "gyro": 2047,
    "door_left": 511,
    "door_right": 511,
}


def _run_both(lic, streams, fitted, present=None, t0=0):
    ref = LateralEngine(lic, fitted, trace=True)
    r = ref.run(streams, t0, present)
    f, tr = FastLateralEngine(lic, fitted).run(streams, t0, present, trace=True)
    assert np.array_equal(np.array(ref.trace, dtype=np.int64), tr)
    assert r.to_json() == f.to_json()
    return r


def _counts(g: np.ndarray, lsb: float) -> np.ndarray:
    return np.round(np.asarray(g) / lsb).astype(np.int64)


def test_the_shipped_side_limits_are_the_ones_restated_here(cal):
    s = cal.side
    assert (s.dv_kmh, s.window_ms, s.safing_g, s.safing_dwell_ms) == (
        SIDE_DV_KMH,
        SIDE_WINDOW_N / FS * 1000.0,
        SAFING_G,
        20.0,
    )


# ---- static: no floating point in the lateral per-sample path ------------------------------------


def test_fast_lateral_kernel_has_no_float():
    tree = ast.parse((ROOT / "firmware_model/lateral/fast.py").read_text())
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "lateral_stream")
    for node in ast.walk(fn):
        assert not (isinstance(node, ast.Constant) and isinstance(node.value, float)), node.lineno
        assert not (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div)), node.lineno


# ---- closed forms ------------------------------------------------------------------------------


def test_side_threshold_is_the_window_delta_v_of_a_square_pulse(lic):
    """A square satellite pulse of A g fires at the first sample where A g0 (j + 1) / fs reaches
    7.4 km/h; one just below the 8 ms window's full sum never fires."""
    n = 400
    need_g = SIDE_DV_KMH / 3.6 / G0 / (SIDE_WINDOW_N / FS)  # the level whose full window is 7.4
    for level_g, fires in ((need_g * 1.5, True), (need_g * 0.98, False)):
        sat = np.zeros(n)
        sat[100:200] = -level_g  # the left satellite pushed right: -Y, inboard
        y = np.zeros(n)
        y[100:200] = -2.0  # the body pushed right too: safing for the left side
        streams = {"y": _counts(y, C_LSB), "sat_left": _counts(sat, SIDE_SENSOR.lsb_g)}
        r = _run_both(lic, streams, {"y": True, "sat_left": True})
        if not fires:
            assert r.side_index["left"] is None
            continue
        a_au = round(level_g / SIDE_SENSOR.lsb_g) * 256  # the quantised level
        j = math.ceil(lic.side_thr / a_au) - 1  # samples after onset
        assert r.side_index["left"] == 100 + j
        assert r.outputs["thorax_left"] == r.outputs["curtain_left"] == 100 + j
        assert r.side_index["right"] is None and r.outputs["thorax_right"] is None


def test_side_needs_central_y_inboard_for_that_side(lic):
    """The same satellite pulse with the central Y still, or reading the other way, never
    fires: the Y sensor is the safing."""
    n = 300
    sat = np.zeros(n)
    sat[100:200] = -60.0
    for y_level in (0.0, +3.0):  # still, or pushed left (the right side's safing)
        y = np.zeros(n)
        y[100:200] = y_level
        streams = {"y": _counts(y, C_LSB), "sat_left": _counts(sat, SIDE_SENSOR.lsb_g)}
        r = _run_both(lic, streams, {"y": True, "sat_left": True})
        assert r.side_index["left"] is None and not r.deployed


def test_rollover_critical_rate_table_is_the_primer_curve(lic, cal):
    """The integer table at the primer's angles: p_c = 142.9 / 118.2 / 92.7 / 66.4 / 39.7 deg/s
    at phi = 0 / 10 / 20 / 30 / 40 deg (T 1.55, H 0.55, K 0.60), to the table's resolution."""
    unit = lic.phi_unit_deg
    for phi_deg, pc in ((0, 142.9), (10, 118.2), (20, 92.7), (30, 66.4), (40, 39.7)):
        thr = roll_threshold(lic, round(phi_deg / unit)) * lic.p_au_dps
        assert thr == pytest.approx(max(pc, 30.0), abs=0.3), phi_deg
        assert critical_rate_dps(cal.rollover, phi_deg)[0] == pytest.approx(max(pc, 30.0), abs=0.05)
    assert math.degrees(PRIMER_VEHICLE.stability_angle_rad) == pytest.approx(54.64, abs=0.01)


def test_rollover_fires_where_the_float_reference_does(lic, cal):
    """A roll rate ramping up at 300 deg/s^2 with lateral acceleration for safing: the integer
    path fires within one sample of the float reference (the leaky angle, the critical curve)."""
    n = 3000
    t = np.arange(n) / FS
    p = np.clip(300.0 * (t - 0.1), 0.0, 250.0)
    y = np.where(t > 0.1, -0.8, 0.0)
    dz = np.zeros(n)
    streams = {
        "y": _counts(y, C_LSB),
        "z": np.zeros(n, np.int64),
        "gyro": _counts(p, GYRO_SENSOR.lsb_g),
    }
    r = _run_both(lic, streams, {"y": True, "z": True, "gyro": True})
    want = rollover_fire_index(
        _counts(p, GYRO_SENSOR.lsb_g) * GYRO_SENSOR.lsb_g, y, dz, FS, cal.rollover
    )
    assert want is not None and r.rollover_index is not None
    assert abs(r.rollover_index - want) <= 1
    assert r.roll_direction == "right"
    assert {o for o, v in r.outputs.items() if v is not None} == {
        "curtain_left",
        "curtain_right",
        "roll_pretensioners",
    }


def test_a_gyro_offset_that_appears_while_parked_is_learned(lic):
    """Parked, the gyro's offset steps to +3.5 deg/s 5 s after power-up (temperature: the
    primer's few deg/s, above the 3 deg/s a quiet test on the raw rate would miss): the
    module learns it at rest, the angle leaks back below 1 deg, nothing fires or faults."""
    n = int(20 * FS)
    p = np.zeros(n)
    p[int(5 * FS) :] = 3.5
    dither = np.where(np.arange(n) % 2 == 0, 0, 1)  # a real gyro's last bit moves
    streams = {
        "y": np.zeros(n, np.int64),
        "z": np.zeros(n, np.int64),
        "gyro": _counts(p, GYRO_SENSOR.lsb_g) + dither,
    }
    eng = LateralEngine(lic, {"y": True, "z": True, "gyro": True})
    r = eng.run(streams)
    assert r.rollover_index is None and r.faults == []
    assert abs(eng.phi) * lic.phi_unit_deg < 1.0
    learned_dps = (eng.fe["gyro"].off_q16 / 65536.0) * GYRO_SENSOR.lsb_g
    assert learned_dps == pytest.approx(3.5, abs=0.2)


def test_a_gyro_on_its_rail_in_a_roll_still_fires_and_a_short_is_implausible(lic):
    """A roll rate ramping beyond +/-300 deg/s keeps the gyro on its rail: a lower bound of
    the rate, trusted, so the rollover fires and no fault latches within the 5 s rail limit.
    The same rail reached in one sample from rest is a short: implausible, never fired on."""
    n = 1600
    t = np.arange(n) / FS
    rate = np.clip(4000.0 * (t - 0.1), 0.0, 450.0)  # 4000 deg/s^2: on the rail from 175 ms
    y = np.where(t > 0.1, -0.8, 0.0)
    codes = np.clip(
        _counts(rate, GYRO_SENSOR.lsb_g), GYRO_SENSOR.counts_min, GYRO_SENSOR.counts_max
    )
    fit = {"y": True, "gyro": True}
    # fire on the rail: the safing arms late here, after the rate has reached it
    y_late = np.where(t > 0.2, -0.8, 0.0)
    r = _run_both(lic, {"y": _counts(y_late, C_LSB), "gyro": codes}, fit)
    assert r.rollover_index is not None and codes[r.rollover_index] == GYRO_SENSOR.counts_max
    assert r.faults == []
    short = np.zeros(n, np.int64)
    short[300:] = GYRO_SENSOR.counts_max
    r = _run_both(lic, {"y": _counts(y, C_LSB), "gyro": short}, fit)
    assert r.rollover_index is None
    assert {"channel": "gyro", "fault": "implausible", "index": 300} in r.faults


def test_a_steady_turn_is_no_stuck_fault_and_a_side_impact_after_it_fires(lic):
    """1.2 g of steady cornering for 1 s (a noise-free Y, constant), then a side impact on
    the left: no stuck fault latched, the side fires."""
    n = 3000
    y = np.zeros(n)
    y[200:2200] = 1.2
    sat = np.zeros(n)
    sat[2400:2500] = -80.0
    y[2400:2500] = -np.linspace(2.0, 8.0, 100)  # the body pushed right, its level rising
    streams = {"y": _counts(y, C_LSB), "sat_left": _counts(sat, SIDE_SENSOR.lsb_g)}
    r = _run_both(lic, streams, {"y": True, "sat_left": True})
    assert r.side_index["left"] is not None and 2400 <= r.side_index["left"] < 2420
    assert all(f["channel"] != "y" for f in r.faults)


def test_the_critical_rate_table_between_its_points_is_the_curve(lic, cal):
    """At angles between the table's points: the integer interpolation (64-bit product, C
    division) against the float curve, within 1 deg/s (the chord of a 2 deg step: 0.75 deg/s
    at most, where the curve meets the 30 deg/s floor; the chord lies above, the safe side)."""
    rng = np.random.default_rng(7)
    theta = math.degrees(PRIMER_VEHICLE.stability_angle_rad)
    for phi_deg in rng.uniform(0.0, theta + 5.0, 200):
        got = roll_threshold(lic, round(phi_deg / lic.phi_unit_deg)) * lic.p_au_dps
        want = critical_rate_dps(cal.rollover, phi_deg)[0]
        assert got == pytest.approx(want, abs=1.0), phi_deg
        assert got >= want - 0.05, phi_deg  # never below the curve but by rounding


# ---- faults ------------------------------------------------------------------------------------


def test_a_satellite_on_its_rail_faults_and_never_fires(lic):
    n = 300
    sat = np.zeros(n, np.int64)
    sat[100:] = SIDE_SENSOR.counts_min  # the left satellite shorted to its negative rail: -Y
    y = np.zeros(n)
    y[100:] = -5.0
    r = _run_both(lic, {"y": _counts(y, C_LSB), "sat_left": sat}, {"y": True, "sat_left": True})
    assert r.side_index["left"] is None
    assert {"channel": "sat_left", "fault": "saturation", "index": 103} in r.faults


def test_missing_satellite_samples_time_out_and_never_fire(lic):
    n = 300
    sat = np.zeros(n)
    sat[100:200] = -80.0
    y = np.zeros(n)
    y[100:200] = -5.0
    present = {"sat_left": np.r_[np.ones(101, bool), np.zeros(n - 101, bool)]}  # lost 1 sample in
    streams = {"y": _counts(y, C_LSB), "sat_left": _counts(sat, SIDE_SENSOR.lsb_g)}
    r = _run_both(lic, streams, {"y": True, "sat_left": True}, present)
    assert r.side_index["left"] is None
    assert {"channel": "sat_left", "fault": "timeout", "index": 102} in r.faults


@pytest.mark.parametrize(
    ("section", "key", "value", "named", "why"),
    [
        ("rollover", "angle_fire_deg", 55.0, "angle_fire_deg", "theta_c is 54.64 deg"),
        ("rollover", "rate_floor_dps", 300.0, "rate_floor_dps", "the gyro reads 300 deg/s"),
        ("rollover", "min_angle_deg", 40.0, "min_angle_deg", "not below angle_fire_deg"),
        ("side", "window_ms", 0.5, "dv_kmh", "one 240 g sample is 4.2 km/h, below 7.4"),
    ],
)
def test_a_lateral_threshold_no_sensor_can_reach_is_refused(cal, section, key, value, named, why):
    from sensing.calibration import calibration_from_dict

    d = cal.to_dict()
    d[section][key] = value
    with pytest.raises(CalibrationError, match=f"{section}.{named}"):
        calibration_from_dict(d)


# ---- the side library --------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(SIDE_LIBRARY))
def test_side_library_case(cal, lic, name):
    """Both engines alike; must-fire cases fire the struck side by the required time with
    max(2 ms, 10 %) to spare (but those out of reach, listed); misuse and must-not-fire never
    fire; the far side never fires; the frontal module stays quiet; the integer fire sample is
    within one sample of the float reference."""
    e = SIDE_LIBRARY[name]
    p = vehicle_frame(side_pulse(name))
    sp = sample_for_module(p, cal)
    streams, fitted = lateral_streams(sp)
    r = _run_both(lic, streams, fitted, t0=sp.t0_index)
    assert r.faults == []  # a crash or a misuse is no sensor fault
    run = run_pulse(p, cal)
    assert not run.result.deployed  # X held at 0 g: the frontal module never fires
    assert r.side_index["right"] is None and r.outputs["thorax_right"] is None
    t = r.ms_from_t0(r.outputs["thorax_left"])  # the first of the side and door paths
    rt = p.extra["required_time_ms"]
    if e.expected == "must-not-fire":
        assert not r.deployed, t
    elif e.expected == "must-fire" and name not in SIDE_OUT_OF_REACH:
        assert t is not None and rt - t >= max(2.0, 0.1 * rt) - 1e-9, (t, rt)
    if name in SIDE_OUT_OF_REACH:  # still fired, just not in time
        assert t is not None
    sat_g = sp.side.counts[0] * sp.side.lsb_g
    y_g = sp.counts[sp.channel_names.index("y")] * sp.lsb_g
    want = side_fire_index(sat_g, y_g, sp.fs_hz, cal.side, "left")
    got = r.side_index["left"]
    assert (want is None) == (got is None)
    if got is not None:
        assert abs(got - want) <= 1
    door_kpa = sp.door.counts[sp.door.channel_names.index("door_left")] * sp.door.lsb_g
    want = door_fire_index(door_kpa, sat_g, sp.fs_hz, cal.door, cal.side, "left")
    got = r.door_index["left"]
    assert (want is None) == (got is None)
    if got is not None:
        assert abs(got - want) <= 1
    assert r.door_index["right"] is None


def test_a_right_side_crash_fires_the_right_side(cal, lic):
    """The same crash struck on the right: the right satellite reads it (+Y inboard), the
    body's Y keeps the intrusion sign, the right side fires and the left never does."""
    from sensing.pulse import Pulse

    base = side_pulse("side-mdb-54kmh")
    p = Pulse(
        base.accel_g,
        base.fs_hz,
        base.meta,
        t0_index=base.t0_index,
        channel_names=base.channel_names,
        extra=dict(base.extra, struck_side="right"),
    )
    v = vehicle_frame(p)
    assert np.array_equal(v.channel("sat_right"), base.channel("sat_struck"))
    assert np.array_equal(v.channel("y"), base.channel("y"))
    sp = sample_for_module(v, cal)
    streams, fitted = lateral_streams(sp)
    r = _run_both(lic, streams, fitted, t0=sp.t0_index)
    assert r.side_index["left"] is None and r.side_index["right"] is not None
    assert r.door_index["left"] is None and r.door_index["right"] is not None


# ---- bit identity over the class ------------------------------------------------------------------


@st.composite
def lateral_case(draw):
    n = draw(st.integers(20, 400))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    streams, present, fitted = {}, {}, {}
    lim = LIMITS
    for c in CHANNELS:
        if not draw(st.booleans()):
            continue
        fitted[c] = True
        kind = draw(st.sampled_from(["noise", "pulse", "rail", "stuck"]))
        v = rng.normal(0, draw(st.sampled_from([1, 20, 300])), n)
        if kind == "pulse":
            a, b = sorted(rng.integers(0, n, 2))
            v[a:b] += rng.uniform(-lim[c], lim[c])
        elif kind == "rail":
            v[rng.integers(0, n) :] = lim[c] * draw(st.sampled_from([-2, 2]))
        elif kind == "stuck":
            v[rng.integers(0, n) :] = rng.uniform(-lim[c], lim[c])
        streams[c] = np.clip(np.round(v), -lim[c] - 1, lim[c]).astype(np.int64)
        if draw(st.booleans()):
            present[c] = rng.random(n) > draw(st.sampled_from([0.0, 0.1, 0.5]))
    if not streams:
        streams["y"] = np.zeros(n, np.int64)
        fitted["y"] = True
    return streams, present, fitted


@st.composite
def lateral_calibration(draw):
    cal = load_calibration()
    side = replace(
        cal.side,
        window_ms=draw(st.sampled_from([0.5, 2.0, 8.0, 20.0])),
        dv_kmh=draw(st.floats(0.5, 20.0)),
        safing_g=draw(st.floats(0.2, 5.0)),
        wake_g=draw(st.floats(0.5, 20.0)),
    )
    ro = replace(
        cal.rollover,
        rate_margin=draw(st.floats(0.5, 3.0)),
        rate_floor_dps=draw(st.floats(0.0, 100.0)),
        angle_leak_s=draw(st.floats(0.5, 60.0)),
        rest_ms=draw(st.sampled_from([1.0, 10.0, 200.0])),
        safing_y_g=draw(st.floats(0.05, 2.0)),
        enabled=draw(st.booleans()),
    )
    door = replace(
        cal.door,
        window_ms=draw(st.sampled_from([0.5, 1.0, 4.0])),
        rise_kpa=draw(st.floats(0.5, 20.0)),
        dwell_ms=draw(st.sampled_from([1.0, 10.0, 50.0])),
        sat_dv_kmh=draw(st.floats(0.1, 10.0)),
        enabled=draw(st.booleans()),
    )
    return replace(cal, side=side, rollover=ro, door=door)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=lateral_case(), cal=lateral_calibration())
def test_property_fast_lateral_engine_is_bit_identical(case, cal):
    streams, present, fitted = case
    _run_both(to_lateral_int_calibration(cal), streams, fitted, present)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=lateral_case())
def test_property_never_fires_on_a_faulted_or_untrusted_channel(case):
    """Whatever the streams: a side fires only on a sample its satellite delivered off the
    rails and unfaulted; a rollover only on such a gyro sample."""
    streams, present, fitted = case
    lic = to_lateral_int_calibration(load_calibration())
    r = _run_both(lic, streams, fitted, present)
    for side, ch in (("left", "sat_left"), ("right", "sat_right")):
        k = r.side_index[side]
        if k is None:
            continue
        assert fitted.get(ch)
        raw = streams[ch][k]
        assert SIDE_SENSOR.counts_min < raw < SIDE_SENSOR.counts_max
        assert present.get(ch) is None or present[ch][k]
        assert all(f["index"] > k for f in r.faults if f["channel"] == ch)
    for side, ch, door in (("left", "sat_left", "door_left"), ("right", "sat_right", "door_right")):
        k = r.door_index[side]
        if k is None:
            continue
        # the door path: its door fitted and unfaulted, its satellite's sample trusted
        assert fitted.get(door) and fitted.get(ch)
        assert SIDE_SENSOR.counts_min < streams[ch][k] < SIDE_SENSOR.counts_max
        assert present.get(ch) is None or present[ch][k]
        assert all(f["index"] > k for f in r.faults if f["channel"] in (ch, door))
    if r.rollover_index is not None:
        k = r.rollover_index
        assert fitted.get("gyro")
        assert GYRO_SENSOR.counts_min < streams["gyro"][k] < GYRO_SENSOR.counts_max
        assert present.get("gyro") is None or present["gyro"][k]
        assert all(f["index"] > k for f in r.faults if f["channel"] == "gyro")


# ---- hostile inputs ------------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(name=st.text(min_size=1, max_size=12).filter(lambda s: s not in KNOWN))
def test_a_channel_no_sensor_reads_is_refused(cal, name):
    """A pulse channel the module has no sensor for is an error naming it, never silently fed
    to another input (the worst case: a lateral channel reaching X or a satellite)."""
    from sensing.errors import PulseDataError
    from sensing.pulse import Pulse, PulseMeta

    p = Pulse(np.zeros((2, 400)), 10_000.0, PulseMeta(name="p"), channel_names=("y", name))
    with pytest.raises(PulseDataError, match="no sensor reads channel"):
        sample_for_module(p, cal)


def test_a_side_pulse_without_its_struck_side_is_refused():
    from sensing.errors import PulseDataError

    p = side_pulse("side-mdb-54kmh")
    for extra in ({}, {"sign": "intrusion-positive"}, {**p.extra, "struck_side": "front"}):
        bad = type(p)(
            p.accel_g,
            p.fs_hz,
            p.meta,
            t0_index=p.t0_index,
            channel_names=p.channel_names,
            extra=extra,
        )
        with pytest.raises(PulseDataError):
            vehicle_frame(bad)


def test_a_calibration_without_the_lateral_sections_is_refused(cal):
    from sensing.calibration import calibration_from_dict

    for section in ("side", "rollover"):
        d = cal.to_dict()
        del d[section]
        with pytest.raises(CalibrationError, match=f"'{section}': section missing"):
            calibration_from_dict(d)


def test_a_pulse_without_x_never_puts_another_axis_on_x(cal):
    """The side pulse's first channel is Y: the frontal engine's X is 0 g, not Y."""
    from firmware_model.runner import stream_of

    sp = sample_for_module(vehicle_frame(side_pulse("side-iihs-60kmh")), cal)
    cx, cy = stream_of(sp)
    assert not cx.any() and cy is not None and cy.any()


# ---- the rollover library ----------------------------------------------------------------------


def _rollover_names():
    from sensing.rollover_library import ROLLOVER_LIBRARY

    return list(ROLLOVER_LIBRARY)


@pytest.mark.parametrize("name", _rollover_names())
def test_rollover_library_case(cal, lic, name):
    """Both engines alike; a must-fire rollover fires before the roll angle reaches the static
    stability angle (the pulse's required time), in the direction it rolls; a must-not-fire
    one (misuse included) never fires; no side path fires; the frontal module stays quiet; the
    integer fire sample is within one sample of the float reference."""
    from sensing.rollover_library import ROLLOVER_LIBRARY, rollover_pulse

    e = ROLLOVER_LIBRARY[name]
    p = rollover_pulse(name)
    sp = sample_for_module(p, cal)
    streams, fitted = lateral_streams(sp)
    assert fitted == {"y": True, "z": True, "gyro": True}
    r = _run_both(lic, streams, fitted, t0=sp.t0_index)
    assert r.faults == []  # a roll beyond the gyro's range, a steady turn: no sensor fault
    assert not run_pulse(p, cal).result.deployed
    assert r.side_index == {"left": None, "right": None}
    t = r.ms_from_t0(r.rollover_index)
    if e.expected == "must-not-fire":
        assert not r.deployed, t
    elif e.expected == "must-fire":
        assert t is not None and t < p.extra["required_time_ms"], (t, p.extra["required_time_ms"])
        assert r.roll_direction == p.extra["roll_direction"]
    y = sp.counts[sp.channel_names.index("y")] * sp.lsb_g
    z = sp.counts[sp.channel_names.index("z")] * sp.lsb_g
    rate = sp.gyro.counts[0] * sp.gyro.lsb_g
    want = rollover_fire_index(rate, y - y[0], z - z[0], sp.fs_hz, cal.rollover)
    got = r.rollover_index
    assert (want is None) == (got is None), (want, got)
    if got is not None:
        assert abs(got - want) <= 1


def test_duplicate_channel_names_are_refused():
    from sensing.errors import PulseDataError
    from sensing.pulse import Pulse, PulseMeta

    with pytest.raises(PulseDataError, match="duplicate channel"):
        Pulse(
            np.zeros((3, 10)),
            10_000.0,
            PulseMeta(name="p"),
            channel_names=("y", "sat_left", "sat_left"),
        )


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=lateral_case(), junk=st.integers(0, 2**32 - 1))
def test_property_an_unfitted_channel_changes_nothing(case, junk):
    """Data on a channel the module does not have (a stream given for it anyway) leaves every
    decision and fault as with zeros there."""
    streams, present, fitted = case
    rng = np.random.default_rng(junk)
    lic = to_lateral_int_calibration(load_calibration())
    n = len(next(iter(streams.values())))
    lim = LIMITS
    noisy = dict(streams)
    for c in CHANNELS:
        if not fitted.get(c):
            noisy[c] = rng.integers(-lim[c] - 1, lim[c] + 1, n)
    a = _run_both(lic, noisy, fitted, present)
    b = _run_both(lic, {c: v for c, v in streams.items() if fitted.get(c)}, fitted, present)
    assert a.to_json() == b.to_json()


def _side_then_roll(n: int = 3000) -> dict:
    """A left side impact at 50 ms, then a roll to the right from 200 ms (a multi-event)."""
    t = np.arange(n) / FS
    sat = np.zeros(n)
    sat[100:200] = -80.0
    y = np.zeros(n)
    y[100:200] = -np.linspace(2.0, 8.0, 100)
    y[400:] = -0.8
    rate = np.clip(300.0 * (t - 0.2), 0.0, 250.0)
    return {
        "y": _counts(y, C_LSB),
        "sat_left": _counts(sat, SIDE_SENSOR.lsb_g),
        "gyro": _counts(rate, GYRO_SENSOR.lsb_g),
    }


def test_a_side_impact_then_a_rollover_keeps_each_output_first_fired(lic, cal):
    """The left curtain fired by the side path stays the side path's; the rollover adds the
    right curtain and the pretensioners; with the side path disabled, the rollover fires the left
    curtain too and no thorax bag fires."""
    streams = _side_then_roll()
    fit = {"y": True, "sat_left": True, "gyro": True}
    r = _run_both(lic, streams, fit)
    assert r.fired_by["curtain_left"] == "side" and r.outputs["curtain_left"] < 200
    assert r.fired_by["curtain_right"] == "rollover" and r.rollover_index > 400
    assert r.outputs["roll_pretensioners"] == r.rollover_index
    off = to_lateral_int_calibration(replace(cal, side=replace(cal.side, enabled=False)))
    r = _run_both(off, streams, fit)
    assert r.side_index["left"] is None and r.outputs["thorax_left"] is None
    assert r.fired_by["curtain_left"] == "rollover"


@pytest.mark.parametrize("engine", ["reference", "fast"])
def test_engines_refuse_what_no_module_can_receive(lic, engine):
    """An unknown channel, a code outside the channel's ADC range, streams of two lengths:
    errors, in both engines alike."""
    make = LateralEngine if engine == "reference" else FastLateralEngine
    with pytest.raises(ValueError, match="unknown lateral channels"):
        make(lic, {"y": True, "sat_middle": True})
    eng = make(lic, {"y": True, "sat_left": True})
    with pytest.raises(ValueError, match="sat_left: codes outside its ADC range"):
        eng.run({"y": np.zeros(5, np.int64), "sat_left": np.full(5, 512, np.int64)})
    with pytest.raises(ValueError, match="one length"):
        eng.run({"y": np.zeros(5, np.int64), "sat_left": np.zeros(6, np.int64)})


@pytest.mark.parametrize("engine", ["reference", "fast"])
def test_a_misspelt_stream_or_presence_key_is_an_input_error(lic, engine):
    """A misspelt key was ignored: its channel read 0 (a satellite that never fires) or every
    sample counted as present. Now an error naming it, in both engines alike."""
    make = LateralEngine if engine == "reference" else FastLateralEngine
    eng = make(lic, {"y": True, "sat_left": True})
    z = np.zeros(5, np.int64)
    with pytest.raises(ValueError, match=r"unknown lateral stream channels \['sat_lft'\]"):
        eng.run({"y": z, "sat_lft": z})
    with pytest.raises(ValueError, match=r"unknown lateral presence channels \['sat_lft'\]"):
        eng.run({"y": z, "sat_left": z}, 0, {"sat_lft": [False] * 5})


@given(
    channel=st.sampled_from(["y", "z", "sat_left", "sat_right", "gyro", "door_left", "door_right"]),
    k=st.integers(0, 49),
    value=st.one_of(
        st.floats(-500.0, 500.0).filter(lambda v: v != int(v)),
        st.sampled_from([float("nan"), float("inf")]),
    ),
)
@settings(max_examples=40, deadline=None)
def test_a_code_that_is_no_integer_is_an_input_error_in_both_engines(lic, channel, k, value):
    """g, kPa or deg/s passed where counts go: truncated, a 0.4 g satellite read 0; now an
    error naming the channel and the sample."""
    streams = {c: np.zeros(50) for c in CHANNELS}
    streams[channel][k] = value
    fitted = {c: True for c in CHANNELS}
    for eng in (LateralEngine(lic, fitted), FastLateralEngine(lic, fitted)):
        with pytest.raises(ValueError, match=f"lateral channel {channel}: sample {k} is"):
            eng.run(streams)


@pytest.mark.parametrize("engine", ["reference", "fast"])
@pytest.mark.parametrize("bad", [np.int64(3), np.zeros((5, 1), np.int64)])
def test_a_stream_that_is_no_one_dimensional_array_is_refused_as_such(lic, engine, bad):
    make = LateralEngine if engine == "reference" else FastLateralEngine
    eng = make(lic, {"y": True, "sat_left": True})
    with pytest.raises(ValueError, match="lateral channel sat_left is one-dimensional"):
        eng.run({"y": np.zeros(5, np.int64), "sat_left": bad})


@pytest.mark.parametrize("flags", [[True], [True] * 9, [True] * 11, [[True] * 10]])
def test_presence_flags_of_another_length_are_an_input_error_in_both_engines(lic, flags):
    """One flag is not broadcast to a stream of them, nor a longer list cut to fit."""
    streams = {"y": np.zeros(10, np.int64)}
    fitted = {"y": True}
    for eng in (LateralEngine(lic, fitted), FastLateralEngine(lic, fitted)):
        with pytest.raises(ValueError, match="presence flags of shape .* for 10 samples"):
            eng.run(streams, 0, {"y": flags})
