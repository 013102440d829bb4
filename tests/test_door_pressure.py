"""Door pressure sensors and the door path (issue 16): the cavity physics against closed forms,
the path's limits restated, misuse over its seeds, and the engines alike.

Limits restated (``sensing/data/default_calibration.toml`` [door]): the pressure rising
5.2 kPa within 1 ms, and 5.2 kPa above ambient, for 1 ms on end on trusted samples, arms the path
for 10 ms; armed, the struck side's satellite confirming
1 km/h over the side path's 8 ms window fires that side's thorax bag and curtain. The sensor:
+/-51.2 kPa, 10 bit (0.1 kPa), 400 Hz.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.lateral import to_lateral_int_calibration
from firmware_model.lateral.engine import LateralEngine
from firmware_model.lateral.fast import FastLateralEngine
from firmware_model.runner import lateral_streams, sample_for_module
from sensing.lateral_pulses import vehicle_frame
from sensing.sensor import DOOR_SENSOR, SIDE_SENSOR
from sensing.side_impact import (
    CAVITY,
    GAMMA_AIR,
    P_AMBIENT_KPA,
    SIDE_LIBRARY,
    cavity_pressure_kpa,
    misuse,
    side_pulse,
)
from tests.test_import_channels import _csv

FS = 2000.0
RISE_KPA, WINDOW_MS, HOLD_MS, DWELL_MS, SAT_DV_KMH = 5.2, 1.0, 1.0, 10.0, 1.0


def test_the_shipped_limits_are_the_ones_restated_here(cal):
    d = cal.door
    assert (d.rise_kpa, d.window_ms, d.hold_ms, d.dwell_ms, d.sat_dv_kmh) == (
        RISE_KPA,
        WINDOW_MS,
        HOLD_MS,
        DWELL_MS,
        SAT_DV_KMH,
    )
    assert d.enabled
    assert DOOR_SENSOR.lsb_g == pytest.approx(0.1)  # kPa
    assert (DOOR_SENSOR.counts_min, DOOR_SENSOR.counts_max) == (-512, 511)


def _run_both(lic, streams, fitted):
    ref = LateralEngine(lic, fitted, trace=True)
    r = ref.run(streams)
    f, tr = FastLateralEngine(lic, fitted).run(streams, trace=True)
    assert np.array_equal(np.array(ref.trace, dtype=np.int64), tr)
    assert r.to_json() == f.to_json()
    return r


# ---- the cavity against closed forms -------------------------------------------------------------


def test_a_sealed_cavity_follows_the_adiabatic_law():
    """No leak, no burst: p = p0 ((V0 / (V0 - dV))^gamma - 1), the exact solution of
    dp/dV = gamma (p0 + p) / V, within 0.5 % at the simulation's 10 kHz."""
    sealed = replace(CAVITY, leak_ms=1e12, burst_kpa=1e9)
    dv = np.linspace(0.0, 0.4 * sealed.volume_m3, 200)  # 40 % of the cavity in 20 ms
    got = cavity_pressure_kpa(dv, 10_000.0, sealed)
    want = P_AMBIENT_KPA * ((sealed.volume_m3 / (sealed.volume_m3 - dv)) ** GAMMA_AIR - 1.0)
    assert got[-1] == pytest.approx(want[-1], rel=5e-3)
    assert np.allclose(got, want, rtol=5e-3, atol=0.05)


def test_a_small_steady_push_settles_where_the_leak_balances_it():
    """dV/dt = q constant and small: p -> gamma p0 q tau / V0 (1 - exp(-t / tau))."""
    q = 1e-4  # m^3/s: 0.1 L/s, well below the burst
    fs = 10_000.0
    t = np.arange(int(0.2 * fs)) / fs
    got = cavity_pressure_kpa(q * t, fs, CAVITY)
    tau = CAVITY.leak_ms / 1000.0
    want = GAMMA_AIR * P_AMBIENT_KPA * q * tau / CAVITY.volume_m3 * (1.0 - np.exp(-t / tau))
    assert np.allclose(got, want, rtol=0.02, atol=0.002)


def test_the_torn_membrane_vents_the_cavity_within_milliseconds():
    """Past the burst level the leak's time constant is 2 ms: 10 ms later a held crush has
    lost more than 99 % of its pressure (e^-5)."""
    fs = 10_000.0
    dv = np.minimum(np.arange(400) / fs / 0.0025, 1.0) * 0.005  # 5 L in 2.5 ms, then held
    p = cavity_pressure_kpa(dv, fs, CAVITY)
    k = int(np.argmax(p))
    assert p[k] > CAVITY.burst_kpa
    assert p[k + int(0.010 * fs)] < 0.01 * p[k]


def test_every_library_crash_pressurises_its_struck_door_only():
    """The struck door reads the pressure, the far one 0 kPa; a crash's pressure rises within
    the first 2 ms of contact."""
    for name in SIDE_LIBRARY:
        if "misuse" in name:
            continue
        p = vehicle_frame(side_pulse(name))
        left, right = p.channel("door_left"), p.channel("door_right")
        assert not right.any(), name
        k = p.t0_index + int(0.002 * p.fs_hz)
        assert left[k] > 1.0, (name, left[k])


# ---- the door path -----------------------------------------------------------------------------------


def _streams(n, sat_g=0.0, door_kpa=0.0, at=100, y_g=0.0):
    sat = np.zeros(n)
    sat[at:] = sat_g
    door = np.zeros(n)
    door[at:] = door_kpa
    y = np.zeros(n)
    y[at:] = y_g
    c_lsb = 2.0 * 120.0 / 4096
    return {
        "y": np.round(y / c_lsb).astype(np.int64),
        "sat_left": np.round(-sat / SIDE_SENSOR.lsb_g).astype(np.int64),  # inboard = -Y
        "sat_right": np.zeros(n, np.int64),
        "door_left": np.round(door / DOOR_SENSOR.lsb_g).astype(np.int64),
        "door_right": np.zeros(n, np.int64),
    }


FITTED = {c: True for c in ("y", "sat_left", "sat_right", "door_left", "door_right")}


def test_pressure_without_the_satellite_never_fires(lic):
    """A pressure step far above the rise (a slam's flex, a forged sensor) with a quiet
    B-pillar: armed, never confirmed."""
    r = _run_both(lic, _streams(400, door_kpa=40.0), FITTED)
    assert not r.deployed


def test_the_satellite_confirms_within_the_dwell_and_not_after(lic):
    """The pressure steps at sample 100; the satellite reads 10 g from sample ``at``: inside
    the 10 ms dwell the door path fires once its window passes 1 km/h; 2 ms after the dwell
    it does not (the side path's 7.4 km/h needs safing: the central Y reads nothing here)."""
    n = 600
    dwell_n = int(DWELL_MS * FS / 1000.0)
    for at, fires in ((110, True), (100 + dwell_n + 4, False)):
        s = _streams(n, door_kpa=20.0)
        sat = _streams(n, sat_g=10.0, at=at)["sat_left"]
        s["sat_left"] = sat
        r = _run_both(lic, s, FITTED)
        assert (r.door_index["left"] is not None) == fires, at
        assert r.side_index["left"] is None
        if fires:
            # 10 g over k samples: 10 * 9.80665 * k / 2000 * 3.6 km/h reaches 1 km/h at k = 6
            k = math.ceil(SAT_DV_KMH / (10.0 * 9.80665 / FS * 3.6))
            assert r.door_index["left"] - at == pytest.approx(k - 1, abs=1)
            assert r.fired_by["thorax_left"] == "door"
            assert r.outputs["curtain_left"] == r.door_index["left"]


def test_a_slow_rise_never_arms(lic):
    """The ambient drifting 30 kPa in 2 s (a pass, a tunnel, the HVAC): far below 5.2 kPa per ms,
    so the path never arms, and the offset tracker follows it: the corrected door sample lags
    by the ramp times the tracker's time constant (15 kPa/s x 2**8 samples at 2 kHz = 1.92 kPa)
    and no more, while the side path sleeps."""
    n = 4000
    s = _streams(n, sat_g=10.0, at=2000)
    door = np.linspace(0.0, 30.0, n)
    s["door_left"] = np.round(door / DOOR_SENSOR.lsb_g).astype(np.int64)
    ref = LateralEngine(lic, FITTED, trace=True)
    r = ref.run(s)
    assert r.door_index["left"] is None
    tr = np.array(ref.trace)
    assert not tr[:, list(ref_columns()).index("door_arm_l")].any()
    d_l = tr[:1990, list(ref_columns()).index("d_l")] * lic.d_au_kpa
    assert np.abs(d_l).max() < 15.0 * 256 / FS + 0.1


def ref_columns():
    from firmware_model.lateral.engine import TRACE_COLUMNS

    return TRACE_COLUMNS


def test_a_faulted_door_sensor_never_fires(lic):
    """A door sensor on its rail for 50 ms is faulted: a crash after that is the side path's
    alone (it still fires with safing)."""
    n = 600
    s = _streams(n, sat_g=30.0, at=300, y_g=-3.0)
    s["door_left"][:] = 511
    r = _run_both(lic, s, FITTED)
    assert any(f["channel"] == "door_left" and f["fault"] == "saturation" for f in r.faults)
    assert r.door_index["left"] is None
    assert r.side_index["left"] is not None


def test_a_door_on_its_rail_in_a_crash_is_no_fault_before_50_ms(lic):
    """A crash drives the door onto its rail while the side path is awake: neither the
    saturation nor the stuck test latches before 50 ms (100 samples) on it."""
    n = 600
    s = _streams(n, sat_g=30.0, at=100, y_g=-3.0)
    s["door_left"][100:199] = 511  # 99 samples on the rail, then back
    r = _run_both(lic, s, FITTED)
    assert not [f for f in r.faults if f["channel"] == "door_left"]
    s["door_left"][100:201] = 511  # 101: the fault, at the 100th
    r = _run_both(lic, s, FITTED)
    assert [f["index"] for f in r.faults if f["channel"] == "door_left"] == [199]


def test_an_unfitted_door_changes_nothing(lic):
    """The door channels given but not fitted: the same decisions as without them."""
    s = _streams(600, sat_g=10.0, door_kpa=20.0, at=110)
    fitted = dict(FITTED, door_left=False, door_right=False)
    a = _run_both(lic, s, fitted)
    b = _run_both(lic, {c: v for c, v in s.items() if not c.startswith("door")}, fitted)
    assert a.to_json() == b.to_json()
    assert a.door_index == {"left": None, "right": None}


def test_disabled_door_path_never_fires(cal):
    lic = to_lateral_int_calibration(replace(cal, door=replace(cal.door, enabled=False)))
    s = _streams(600, door_kpa=20.0)
    s["sat_left"] = _streams(600, sat_g=10.0, at=110)["sat_left"]
    assert not _run_both(lic, s, FITTED).deployed


def _slam_streams(cal):
    p = vehicle_frame(misuse("door-slam", 0).pulse())
    sp = sample_for_module(p, cal)
    streams, fitted = lateral_streams(sp)
    return {c: np.array(v, np.int64) for c, v in streams.items()}, fitted, sp.t0_index


def test_a_one_sample_glitch_in_a_slam_never_arms(cal, lic):
    """A door slam's satellite confirms by itself (its window reaches 1-2 km/h): a single
    sample on the rail (a connector jolted by the slam, a corrupt value that passed its CRC)
    anywhere in the first 8 ms must not fire. One sample fails the 1 ms hold."""
    base, fitted, t0 = _slam_streams(cal)
    assert not _run_both(lic, base, fitted).deployed
    for k in range(0, 17):
        s = {c: v.copy() for c, v in base.items()}
        s["door_left"][t0 + k] = 510
        r = _run_both(lic, s, fitted)
        assert not r.deployed, k


@pytest.mark.parametrize(
    "dip_kpa, ms",
    [(-51.2, 2.0), (-7.0, 1.0), (-20.0, 0.5)],
    ids=["rail-2ms", "suction-1ms", "dip-0.5ms"],
)
def test_a_return_from_a_dip_or_a_rail_is_no_rise(lic, dip_kpa, ms):
    """The door reading low (on its rail, an intermittent connector, a suction) then back to
    its ambient: the return climbs more than 5.2 kPa in 1 ms, but the pressure is not 5.2 kPa above
    ambient (and a railed sample is not trusted): with a pillar input like a slam's (5 g for
    6 ms, 1 km/h confirmed) nothing arms."""
    n = 600
    s = _streams(n, sat_g=5.0, at=100)
    k = int(ms * FS / 1000.0)
    s["door_left"][100 : 100 + k] = max(-512, round(dip_kpa / DOOR_SENSOR.lsb_g))
    ref = LateralEngine(lic, FITTED, trace=True)
    r = ref.run(s)
    assert not r.deployed
    assert not np.array(ref.trace)[:, list(ref_columns()).index("door_arm_l")].any()
    _run_both(lic, s, FITTED)


def test_a_missing_sample_in_the_window_holds_the_arming_off(lic):
    """A crash's rise (4 kPa a sample from sample 110) arms at 112 (the rise over 1 ms and the
    level reach 5.2 kPa at 111, held to 112). A missing sample at 111 (held, not trusted) puts off
    the arming until the window and the hold are on delivered samples again: 113, 114 fill the
    window, 114 and 115 the hold, armed at 115."""
    n = 600
    s = _streams(n)
    s["door_left"][110:121] = np.arange(1, 12) * 40  # 4 kPa a sample, to 44 kPa, then held
    s["door_left"][121:] = 440
    col = list(ref_columns()).index("door_arm_l")

    def first_armed(present):
        ref = LateralEngine(lic, FITTED, trace=True)
        r = ref.run(s, present=present)
        f = FastLateralEngine(lic, FITTED).run(s, present=present)
        assert r.to_json() == f.to_json()
        return int(np.flatnonzero(np.array(ref.trace)[:, col])[0])

    assert first_armed(None) == 112
    missing = np.ones(n, bool)
    missing[111] = False
    assert first_armed({"door_left": missing}) == 115


# ---- misuse over its seeds ---------------------------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(
    kind=st.sampled_from(["door-slam", "ball", "shopping-cart", "bicycle"]),
    seed=st.integers(0, 10_000),
)
def test_property_no_door_misuse_arms_or_fires(cal, lic, kind, seed):
    """Every seed of the misuse that loads the door (the hammer and the curb strike the pillar
    and the sill: no cavity load): the pressure never rises 5.2 kPa in 1 ms, not even 60 % of it
    (the slam's worst over 300 seeds: 2.7 kPa), the firmware's door path never arms, and the
    module never fires."""
    p = vehicle_frame(misuse(kind, seed).pulse())
    d = p.channel("door_left")
    n = int(WINDOW_MS * p.fs_hz / 1000.0)
    assert (d[n:] - d[:-n]).max() < 0.6 * RISE_KPA, kind
    streams, fitted = lateral_streams(sample_for_module(p, cal))
    ref = LateralEngine(lic, fitted, trace=True)
    assert not ref.run(streams).deployed
    assert not np.array(ref.trace)[:, list(ref_columns()).index("door_arm_l")].any()
    assert not _run_both(lic, streams, fitted).deployed


# ---- importers ----------------------------------------------------------------------------------------


def test_a_door_pressure_in_pa_reads_back_to_the_same_decision(tmp_path, cal):
    """The pole crash in a CSV with the struck door's pressure in Pa under a plain header name:
    converted to kPa (said in the notes), the door path fires as on the library pulse."""
    from firmware_model.runner import run_pulse
    from sensing.io import load_pulse

    lib = vehicle_frame(side_pulse("side-pole-32kmh"))
    cols = {
        "accel_y_g": lib.channel("y"),
        "sat_left [g]": lib.channel("sat_left"),
        "sat_right [g]": lib.channel("sat_right"),
        "door_pressure_left [Pa]": lib.channel("door_left") * 1000.0,
    }
    path = _csv(tmp_path / "pole.csv", cols, lib.fs_hz, lib.t0_index)
    got = load_pulse(path, polarity="decel-positive")
    assert "door_left" in got.channel_names and "door_right" not in got.channel_names
    assert np.allclose(got.channel("door_left"), lib.channel("door_left"), atol=1e-9)
    assert any("converted to kPa" in n for n in got.meta.notes)
    a, b = run_pulse(lib, cal).lateral, run_pulse(got, cal).lateral
    assert b.door_index["left"] is not None
    assert a.outputs == b.outputs and a.fired_by == b.fired_by


@pytest.mark.parametrize(
    ("header", "match"),
    [
        ("door_left", "pressure with no unit"),  # a door's sensor is a pressure sensor
        ("door_pressure_left", "pressure with no unit"),
        ("door_left [degC]", "degC"),  # an error either way, naming the unit
    ],
)
def test_a_door_pressure_without_a_pressure_unit_is_refused(tmp_path, header, match):
    from sensing.errors import PulseAxisError, PulseFormatError
    from sensing.io import load_pulse

    n = 400
    cols = {
        "accel_y_g": np.zeros(n),
        "sat_left [g]": np.zeros(n),
        header: np.zeros(n),
    }
    path = _csv(tmp_path / "d.csv", cols, 10_000.0, 20)
    with pytest.raises((PulseFormatError, PulseAxisError), match=match):
        load_pulse(path, polarity="decel-positive")


def test_a_pressure_beyond_any_door_is_refused_naming_the_sample(tmp_path):
    """Pa written as kPa: beyond 500 kPa above ambient is not a door's reading."""
    from sensing.errors import PulsePlausibilityError
    from sensing.io import load_pulse

    n = 400
    door = np.zeros(n)
    door[300] = 101_325.0  # Pa in a kPa column
    cols = {"accel_y_g": np.zeros(n), "sat_left [g]": np.zeros(n), "door_left [kPa]": door}
    path = _csv(tmp_path / "d.csv", cols, 10_000.0, 20)
    with pytest.raises(PulsePlausibilityError, match="sample 300.*door pressure sensor"):
        load_pulse(path, polarity="decel-positive")


@pytest.mark.parametrize("ambient_kpa", [101.325, 70.1])
def test_an_absolute_pressure_is_refused(tmp_path, cal, ambient_kpa):
    """The pole crash with its door in absolute kPa (sea level, 3,000 m): read as gauge it
    would rail the sensor, fault it and leave the pole to the late B-pillar path; refused."""
    from sensing.errors import PulsePlausibilityError
    from sensing.io import load_pulse

    lib = vehicle_frame(side_pulse("side-pole-32kmh"))
    cols = {
        "accel_y_g": lib.channel("y"),
        "sat_left [g]": lib.channel("sat_left"),
        "door_left [kPa]": lib.channel("door_left") + ambient_kpa,
    }
    path = _csv(tmp_path / "abs.csv", cols, lib.fs_hz, lib.t0_index)
    with pytest.raises(PulsePlausibilityError, match="absolute pressure"):
        load_pulse(path, polarity="decel-positive")


@pytest.mark.parametrize(
    "header, feeds",
    [
        ("rear_door_pressure_left [kPa]", None),
        ("door_rear_left [kPa]", None),
        ("pressure_door_fl [kPa]", "door_left"),
        ("door_pressure_right [kPa]", "door_right"),
        ("door_open", None),  # a status channel: no pressure, no error
        ("driver_door_ajar", None),
    ],
)
def test_door_words_place_only_a_front_door_pressure(tmp_path, header, feeds):
    """A rear door's cavity never decides the front thorax bag; a door status column without a
    pressure word or unit is no pressure (and the file still loads)."""
    from sensing.io import load_pulse

    n = 400
    cols = {"accel_y_g": np.zeros(n), "sat_left [g]": np.zeros(n), header: np.zeros(n)}
    p = load_pulse(_csv(tmp_path / "w.csv", cols, 10_000.0, 20), polarity="decel-positive")
    doors = [c for c in p.channel_names if c.startswith("door")]
    assert doors == ([] if feeds is None else [feeds])


def test_a_noisy_corner_gives_the_doors_their_own_noise():
    """A robustness corner with accelerometer noise (in g) gives the door sensors 0.2 kPa rms
    of their own, not the g figure read as kPa; a corner without noise gives them none."""
    from sensing.sensor import DOOR_CORNER_NOISE_KPA, AccelerometerModel, sample

    p = vehicle_frame(misuse("ball", 0).pulse())
    quiet = sample(p, AccelerometerModel())
    noisy = sample(p, AccelerometerModel(noise_g_rms=0.3), np.random.default_rng(1))
    i = quiet.door.channel_names.index("door_right")  # the far door: 0 kPa, noise alone
    assert not quiet.door.counts[i].any()
    rms = float(np.std(noisy.door.counts[i] * noisy.door.lsb_g))
    assert rms == pytest.approx(DOOR_CORNER_NOISE_KPA, rel=0.15)


def test_a_slammed_door_compresses_its_cavity_first():
    """The door stops and its outer skin carries on into the cavity: the first pressure
    excursion beyond 0.5 kPa is a rise, then the panel rings."""
    for seed in range(5):
        d = misuse("door-slam", seed).pulse().channel("door_struck")
        first = d[np.flatnonzero(np.abs(d) > 0.5)[0]]
        assert first > 0, seed


def test_a_door_without_a_satellite_still_runs_the_lateral_module(cal):
    """A record with the central Y and a door pressure only: the lateral module runs (the
    channel is not dropped unsaid) and never fires (the door path needs its satellite)."""
    from firmware_model.runner import run_lateral
    from sensing.pulse import Pulse, PulseMeta

    lib = vehicle_frame(side_pulse("side-pole-32kmh"))
    p = Pulse(
        np.vstack([lib.channel("y"), lib.channel("door_left")]),
        lib.fs_hz,
        PulseMeta(name="door-only", source="test", kind="synthetic"),
        t0_index=lib.t0_index,
        channel_names=("y", "door_left"),
    )
    got = run_lateral(sample_for_module(p, cal), cal)
    assert got is not None
    r = got[0]
    assert r.fitted["door_left"] and not r.fitted["sat_left"]
    assert not r.deployed


def test_the_float_reference_reads_the_door_off_its_first_sample(cal):
    """As the firmware takes its first sample as the ambient, the float reference's door path
    is the same on a pressure recorded 3 kPa above its ambient from the start."""
    from sensing.lateral_reference import door_fire_index

    p = vehicle_frame(side_pulse("side-pole-32kmh"))
    sp = sample_for_module(p, cal)
    door = sp.door.counts[sp.door.channel_names.index("door_left")] * sp.door.lsb_g
    sat = sp.side.counts[sp.side.channel_names.index("sat_left")] * sp.side.lsb_g
    want = door_fire_index(door, sat, sp.fs_hz, cal.door, cal.side, "left")
    assert want is not None
    assert door_fire_index(door + 3.0, sat, sp.fs_hz, cal.door, cal.side, "left") == want
