"""Importers: which module input each channel of a file feeds, and in which signs.

Limits restated (``sensing.io.common``): the module's inputs are x, y, z, ufs, sat_left,
sat_right and roll_rate_dps; SAE J211 files (X forward, Y right, Z down) have X, Y and Z
accelerations negated on import, their roll rate kept; a roll rate needs a stated unit (deg/s or
rad/s); a rate beyond 20,000 deg/s is refused; a file without X runs only with a satellite or a
roll rate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.runner import run_pulse
from sensing.analysis import get_pulse
from sensing.calibration import load_calibration
from sensing.errors import (
    InputOptionError,
    PulseAxisError,
    PulseFormatError,
    PulsePlausibilityError,
)
from sensing.io import load_csv, load_ev5, load_mme, load_pulse
from sensing.io.common import MODULE_INPUTS, iso_placement, name_placement

G0 = 9.80665
DEG_PER_RAD = 180.0 / math.pi
J211_SIGN = {"x": -1, "y": -1, "z": -1, "ufs": -1, "sat_left": -1, "sat_right": -1}
J211_SIGN["roll_rate_dps"] = 1
J211_SIGN["door_left"] = J211_SIGN["door_right"] = 1  # a pressure has no direction


def _csv(path, columns: dict[str, np.ndarray], fs_hz: float = 10_000.0, t0: int = 20):
    n = len(next(iter(columns.values())))
    t = (np.arange(n) - t0) / fs_hz
    lines = [",".join(["time_s", *columns])]
    for k in range(n):
        lines.append(",".join([repr(float(t[k]))] + [repr(float(v[k])) for v in columns.values()]))
    path.write_text("\n".join(lines) + "\n")
    return path


def _quiet(n=400, seed=0):
    # a small, crash-free record: the X plausibility checks see no crash either way
    return np.random.default_rng(seed).normal(0.0, 0.05, n)


# --- names -> inputs ------------------------------------------------------------------------

CSV_NAMES = {
    "x": ["accel_x_g", "ax", "accel_x [g]"],
    "y": ["accel_y_g", "lateral", "ay"],
    "z": ["accel_z_g", "vertical", "az"],
    "ufs": ["ufs", "upfront_x_g", "ufs [g]"],
    # a satellite states its unit (helper 35: a side record in m/s^2 read as g fired)
    "sat_left": ["sat_left [g]", "bpillar_left_g", "b_pillar_lh (g)"],
    "sat_right": ["sat_right_g", "bpillar_right [g]", "sat_rh [g]"],
    "roll_rate_dps": ["roll_rate_dps", "roll_rate [deg/s]", "gyro_x [deg/s]"],
    "door_left": ["door_left [kPa]", "door_pressure_left [kpa]", "lh_door_pressure [kPa]"],
    "door_right": ["door_right [kPa]", "door_pressure_rh [kPa]", "right_door [kPa]"],
}


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    chosen=st.lists(st.sampled_from(MODULE_INPUTS), min_size=1, max_size=9, unique=True),
    spelling=st.integers(0, 2),
    order_seed=st.integers(0, 1000),
)
def test_property_csv_header_names_feed_their_inputs_in_any_column_order(
    tmp_path_factory, chosen, spelling, order_seed
):
    if {"sat_left", "sat_right"} & set(chosen) and not {"y", "roll_rate_dps"} & set(chosen):
        chosen = [*chosen, "y"]  # a satellite needs the central Y, its safing
    lateral_record = {"sat_left", "sat_right", "roll_rate_dps"} & set(chosen) and (
        {"y", "z"} & set(chosen)
    )
    if "x" not in chosen and not lateral_record:
        chosen = [*chosen, "x"]
    order = list(np.random.default_rng(order_seed).permutation(len(chosen)))
    cols = {}
    want = {}
    for i in order:
        name = chosen[i]
        # each channel its own values, a swap would show (within the 5 g a channel at rest may
        # average before time zero)
        v = _quiet(seed=i) + 0.5 * i
        cols[CSV_NAMES[name][spelling]] = v
        want[name] = v
    p = load_csv(_csv(tmp_path_factory.mktemp("c") / "p.csv", cols))
    assert set(p.channel_names) == set(chosen)
    for name, v in want.items():
        assert np.array_equal(p.channel(name), v), name  # decel-positive: the project's axes


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(values=st.lists(st.floats(-50, 50, allow_nan=False, width=32), min_size=9, max_size=9))
def test_property_j211_negates_x_y_z_and_keeps_the_roll_rate(tmp_path_factory, values):
    cols = {CSV_NAMES[n][0]: _quiet(seed=i) + values[i] * 0.01 for i, n in enumerate(MODULE_INPUTS)}
    path = _csv(tmp_path_factory.mktemp("j") / "p.csv", cols)
    plain = load_csv(path)
    j211 = load_csv(path, polarity="j211")
    for n in MODULE_INPUTS:
        assert np.array_equal(j211.channel(n), J211_SIGN[n] * plain.channel(n)), n
    said = " ".join(j211.meta.notes)
    assert "X negated" in said and "y, z, sat_left, sat_right negated" in said
    assert "ufs negated on import: the file records deceleration as negative X" in said


@pytest.mark.parametrize(
    "name,want",
    [
        ("SatLeft", ("y", "bpillar_left", "accel")),
        ("BPillarRightY", ("y", "bpillar_right", "accel")),
        ("UFS", ("x", "ufs", "accel")),
        ("RollRate", ("x", None, "rate")),
        ("YawRate", ("z", None, "rate")),
        ("10BPILLE0000ACYP", ("y", "bpillar_left", "accel")),
        ("10BPILRI0000ACYP", ("y", "bpillar_right", "accel")),
        ("10VEHC000000AVXP", ("x", None, "rate")),
        ("11HEAD000000ACXA", ("x", "other", "accel")),  # the driver dummy's head
        ("10ENGN000000ACXP", ("x", "other", "accel")),
        ("TunnelX", ("x", None, "accel")),
    ],
)
def test_measurement_channel_names_place_the_channel(name, want):
    from sensing.io.tdms import tdms_axis

    assert name_placement(name, tdms_axis(name, {})) == want


def test_iso_code_and_channel_name_agree_and_a_sideless_pillar_feeds_nothing():
    assert iso_placement("10BPIL000000ACYP", "") == ("y", "other", "accel")
    assert iso_placement("", "Left B-pillar Y") == (None, "bpillar_left", None)
    assert iso_placement("", "radiator support X")[1] == "ufs"


# --- refusals -------------------------------------------------------------------------------


def test_a_roll_rate_without_a_unit_is_refused_and_rad_s_is_converted(tmp_path):
    with pytest.raises(PulseFormatError, match="angular rate with no unit"):
        load_csv(_csv(tmp_path / "a.csv", {"gyro_x": _quiet(), "sat_left [g]": _quiet()}))
    with pytest.raises(PulseFormatError, match="not an angular rate"):
        load_csv(_csv(tmp_path / "b.csv", {"roll_rate [g]": _quiet(), "ax": _quiet()}))
    v = _quiet()
    p = load_csv(_csv(tmp_path / "c.csv", {"roll_rate [rad/s]": v, "ax": _quiet()}))
    assert np.allclose(p.channel("roll_rate_dps"), v * DEG_PER_RAD, rtol=1e-15)
    assert any("converted to deg/s" in n for n in p.meta.notes)


def test_a_rate_beyond_any_vehicle_sensor_is_refused_naming_the_sample(tmp_path):
    v = _quiet()
    v[50] = 2.5e4
    with pytest.raises(PulsePlausibilityError, match=r"sample 50 .*beyond the 20000 deg/s"):
        load_csv(_csv(tmp_path / "a.csv", {"roll_rate_dps": v, "ax": _quiet()}))


def test_a_file_without_x_runs_only_as_a_side_or_rollover_record(tmp_path):
    """No X: a B-pillar satellite or a roll rate, and the central Y or Z (the lateral paths'
    safing) make a lateral record that runs; anything less is the no-X error."""
    for cols, said in (
        ({"accel_y_g": _quiet(), "accel_z_g": _quiet()}, "no X channel"),  # no decider
        # a satellite without its safing channel (with Z alone too: Z is the rollover's)
        ({"sat_left [g]": _quiet()}, "sat_left without the central Y"),
        ({"sat_left [g]": _quiet(), "accel_z_g": _quiet()}, "sat_left without the central Y"),
        ({"roll_rate_dps": _quiet()}, "no X channel"),
    ):
        with pytest.raises(PulseAxisError, match=said):
            load_csv(_csv(tmp_path / "a.csv", cols))
    lib = get_pulse("side-mdb-54kmh")
    cols = {"accel_y_g": lib.channel("y"), "sat_left [g]": lib.channel("sat_left")}
    p = load_csv(_csv(tmp_path / "b.csv", cols, fs_hz=lib.fs_hz, t0=lib.t0_index))
    assert p.channel_names == ("y", "sat_left")
    assert any("frontal input is held at 0 g" in n for n in p.meta.notes)
    run = run_pulse(p, load_calibration())
    assert run.lateral.outputs["thorax_left"] is not None and not run.result.deployed


def test_two_channels_for_one_lateral_input_leave_it_out_out_loud_and_for_x_are_an_error(
    tmp_path, caplog
):
    p = load_csv(
        _csv(tmp_path / "a.csv", {"ax": _quiet(), "accel_z_g": _quiet(), "vertical": _quiet()})
    )
    assert "z" not in p.channel_names
    assert any("no z input" in n for n in p.meta.notes) and "no z input" in caplog.text
    with pytest.raises(PulseAxisError, match="2 X channels"):
        load_csv(_csv(tmp_path / "b.csv", {"ax": _quiet(), "accel_x_g": _quiet()}))


def test_mapping_checks_the_quantity_and_a_channel_no_input_reads(tmp_path):
    path = _csv(tmp_path / "a.csv", {"ax": _quiet(), "roll_rate_dps": _quiet(), "ay": _quiet()})
    with pytest.raises(PulseAxisError, match="angular rate: it cannot be the module's x"):
        load_csv(path, channel="roll_rate_dps", as_axis="x")
    with pytest.raises(PulseAxisError, match="acceleration: it cannot be the module's roll"):
        load_csv(path, channel="ay", as_axis="roll_rate_dps")
    with pytest.raises(InputOptionError, match="--as-axis 'w'"):
        load_csv(path, channel="ay", as_axis="w")
    # a central Y run as the left satellite, by the user's word: said in the notes
    p = load_csv(path, channel="ay", as_axis="sat_left")
    assert "sat_left" in p.channel_names and "y" not in p.channel_names
    assert any("mapped to sat_left by --as-axis" in n for n in p.meta.notes)


# --- the same decisions from a file as from the library -------------------------------------


@pytest.mark.parametrize("name", ["side-mdb-54kmh", "side-pole-24kmh", "side-misuse-door-slam"])
def test_a_side_crash_written_in_j211_axes_reads_back_to_the_same_decision(tmp_path, name):
    lib = get_pulse(name)
    cols = {}
    spell = {
        "y": "accel_y_g",
        "sat_left": "sat_left [g]",
        "sat_right": "sat_right [g]",
        "door_left": "door_left [kPa]",
        "door_right": "door_right [kPa]",
    }
    for n in lib.channel_names:
        # J211: Y to the right; a pressure has no direction
        sign = 1.0 if n.startswith("door") else -1.0
        cols[spell[n]] = sign * np.asarray(lib.channel(n))
    path = _csv(tmp_path / "side.csv", cols, fs_hz=lib.fs_hz, t0=lib.t0_index)
    got = load_pulse(path, polarity="j211")
    for n in lib.channel_names:
        assert np.array_equal(got.channel(n), lib.channel(n)), n
    cal = load_calibration()
    a, b = run_pulse(lib, cal).lateral, run_pulse(got, cal).lateral
    assert a.outputs == b.outputs and a.fired_by == b.fired_by
    if a.deployed:
        # read in the wrong axes it is refused, naming the option ...
        with pytest.raises(PulsePlausibilityError, match="outboard.*--polarity j211"):
            load_pulse(path)
        # ... and taken as it is only on the user's word, where it fires the other side
        wrong = run_pulse(load_pulse(path, polarity="decel-positive"), cal).lateral
        assert wrong.outputs != a.outputs


def _mme_channel(root, number, code, name, unit, values, dt, t_first):
    from tests.test_importers import _mme_field

    lines = [
        _mme_field("Instrumentation standard", "ISO 6487"),
        _mme_field("Channel code", code),
        _mme_field("Name of the channel", name),
        _mme_field("Unit", unit),
        _mme_field("Time of first sample", repr(t_first)),
        _mme_field("Sampling interval", repr(dt)),
        _mme_field("Number of samples", str(len(values))),
        *[repr(float(v)) for v in values],
    ]
    (root / "Channel" / f"T0001.{number:03d}").write_text("\n".join(lines) + "\n")


def _rollover_mme(tmp_path, lib):
    from tests.test_importers import make_mme

    root = make_mme(tmp_path)
    (root / "Channel" / "T0001.001").unlink()
    dt, t_first = 1.0 / lib.fs_hz, -lib.t0_index / lib.fs_hz
    y, z, p = (np.asarray(lib.channel(n)) for n in ("y", "z", "roll_rate_dps"))
    _mme_channel(root, 1, "11HEAD000000ACXA", "Driver head X", "g", y, dt, t_first)
    _mme_channel(root, 2, "10VEHC000000ACYP", "Vehicle CG Y", "m/s**2", -y * G0, dt, t_first)
    _mme_channel(root, 3, "10VEHC000000ACZP", "Vehicle CG Z", "g", -z, dt, t_first)
    _mme_channel(
        root, 4, "10VEHC000000AVXP", "Vehicle roll rate", "rad/s", p / DEG_PER_RAD, dt, t_first
    )
    return root


def test_a_rollover_in_iso_mme_channels_reads_back_to_the_same_decision(tmp_path):
    lib = get_pulse("roll-curb-28kmh")
    root = _rollover_mme(tmp_path, lib)
    got = load_mme(root / "T0001.mme", channel=["002", "003", "004"])
    assert got.channel_names == ("y", "z", "roll_rate_dps")
    for n in got.channel_names:
        assert np.allclose(got.channel(n), lib.channel(n), rtol=1e-12, atol=1e-12), n
    cal = load_calibration()
    a, b = run_pulse(lib, cal).lateral, run_pulse(got, cal).lateral
    assert a.deployed and _from_t0(a) == _from_t0(b)
    # a channel file named directly takes the others by number, and the dummy's is no input
    assert load_mme(root / "Channel" / "T0001.004", channel=["2"]).channel_names == (
        "y",
        "roll_rate_dps",
    )
    with pytest.raises(PulseAxisError, match="no module input reads it"):
        load_mme(root / "T0001.mme", channel=["001", "004"])
    with pytest.raises(PulseAxisError, match="no X acceleration channel"):
        load_mme(root / "T0001.mme")  # the head's X is not the vehicle's


def test_mme_channels_on_another_time_base_are_refused(tmp_path):
    lib = get_pulse("roll-curb-28kmh")
    root = _rollover_mme(tmp_path, lib)
    y = np.asarray(lib.channel("y"))
    _mme_channel(root, 5, "10VEHC000000ACXP", "Vehicle X", "g", y[:-1], 1 / lib.fs_hz, -0.025)
    with pytest.raises(PulseFormatError, match="another time base"):
        load_mme(root / "T0001.mme", channel=["005", "004"])


# --- EV5: curves beside the first ------------------------------------------------------------


def test_ev5_adds_curves_of_the_same_vehicle_by_number(nhtsa_dir):
    p = load_ev5(nhtsa_dir / "v07292.145", channel="146")
    assert p.channel_names == ("x", "y") and p.meta.source_channels == ("145", "146")
    raw = np.loadtxt(nhtsa_dir / "v07292.146")[:, 1]
    assert np.array_equal(p.y_g, -raw)  # J211 Y is positive to the right
    with pytest.raises(PulseAxisError, match="vehicle 2's"):
        load_ev5(nhtsa_dir / "v07292.145", channel="272")
    with pytest.raises(PulseAxisError, match="no curve '999'"):
        load_ev5(nhtsa_dir / "v07292.145", channel="999")


def test_ev5_b_pillar_and_rate_curves_by_their_header(tmp_path):
    from tests.test_importers import _ev5_fixture, write

    n, us = 40, 100
    rows = [
        f"1|1|AC|NA|TUNL|XG|SEC|G'S|2800|MFG|01/JAN/2020|800|1|40.0|-5|{n - 6}|{us}|AM|P|TUNNEL X",
        f"1|2|AC|NA|OTHR|YG|SEC|G'S|2800|MFG|01/JAN/2020|800|1|40.0|-5|{n - 6}|{us}|AM|P|LEFT B-PILLAR Y",
        f"1|3|AV|NA|VECG|XG|SEC|DEG/SEC|2800|MFG|01/JAN/2020|800|1|40.0|-5|{n - 6}|{us}|AM|P|ROLL RATE",
        f"1|4|AC|01|HDCG|XL|SEC|G'S|2800|MFG|01/JAN/2020|800|1|40.0|-5|{n - 6}|{us}|AM|P|HEAD X",
    ]
    first = _ev5_fixture(tmp_path, n=n, interval_us=us, header_rows="\n".join(rows))
    for c, val in ((2, 3.0), (3, 40.0), (4, 9.0)):
        write(
            tmp_path / f"v00042.{c:03d}",
            "".join(f"{(k - 5) * us * 1e-6:.6f}\t{val:.4f}\n" for k in range(n)),
        )
    p = load_pulse(first, channel=["2", "3"])
    assert p.channel_names == ("x", "sat_left", "roll_rate_dps")
    assert p.channel("sat_left")[10] == -3.0 and p.channel("roll_rate_dps")[10] == 40.0
    with pytest.raises(PulseAxisError, match="no module input reads it"):
        load_pulse(first, channel="4")


def _from_t0(lat) -> dict:
    """A lateral decision's output samples from time zero: a recording is fed a rest lead
    before its first sample (``sensing.sensor.powered_at_rest``), a generated pulse is not."""
    return {k: None if v is None else v - lat.t0_index for k, v in lat.outputs.items()}


def test_mdf4_rate_channels_by_name(tmp_path):
    asammdf = pytest.importorskip("asammdf", reason="MDF4 needs the mf4 extra (asammdf)")
    lib = get_pulse("roll-curb-28kmh")
    t = (np.arange(lib.n_samples) - lib.t0_index) / lib.fs_hz
    y, z, p = (np.asarray(lib.channel(n)) for n in ("y", "z", "roll_rate_dps"))
    mdf = asammdf.MDF(version="4.10")
    sigs = [
        asammdf.Signal(-y, t, name="AccelY", unit="g"),
        asammdf.Signal(-z, t, name="AccelZ", unit="g"),
        asammdf.Signal(p / DEG_PER_RAD, t, name="RollRate", unit="rad/s"),
    ]
    mdf.append(sigs)
    mdf.save(str(tmp_path / "roll.mf4"), overwrite=True)
    mdf.close()
    got = load_pulse(tmp_path / "roll.mf4")
    assert got.channel_names == ("y", "z", "roll_rate_dps")
    for n in got.channel_names:
        assert np.allclose(got.channel(n), lib.channel(n), rtol=1e-12, atol=1e-9), n
    cal = load_calibration()
    assert _from_t0(run_pulse(got, cal).lateral) == _from_t0(run_pulse(lib, cal).lateral)


def test_acu_run_says_how_a_j211_side_file_was_read(tmp_path, capsys):
    from acu.cli import main

    lib = get_pulse("side-mdb-54kmh")
    cols = {"accel_y_g": -lib.channel("y"), "sat_left [g]": -lib.channel("sat_left")}
    path = _csv(tmp_path / "side.csv", cols, fs_hz=lib.fs_hz, t0=lib.t0_index)
    assert main(["run", str(path), "--polarity", "j211"]) == 0
    out = capsys.readouterr().out
    assert "DEPLOY" in out and "input: y, sat_left negated on import" in out
    assert "outputs: thorax_left" in out


def _side_names():
    from sensing.analysis import lateral_library_names

    return [n for n in lateral_library_names() if n.startswith("side-")]


def test_every_side_pulse_reads_back_in_either_axes_and_a_crash_in_the_wrong_ones_is_refused(
    tmp_path,
):
    """No false alarm on any side library pulse (crash or misuse) in its right axes, values
    exact; every crash (and the curb slide) refused in the wrong ones: the struck satellite
    moves first, and it moves inboard. The door, ball, hammer, cart and bicycle misuse stay
    below the 4 km/h the check needs, in either axes."""
    for name in _side_names():
        lib = get_pulse(name)
        spell = {"y": "accel_y_g", "sat_left": "sat_left [g]", "sat_right": "sat_right [g]"}
        # the axes' checks: the accelerations (the doors' pressures have no direction)
        own = {spell[n]: np.asarray(lib.channel(n)) for n in lib.channel_names if n in spell}
        right = _csv(tmp_path / f"{name}.csv", own, fs_hz=lib.fs_hz, t0=lib.t0_index)
        j211 = _csv(
            tmp_path / f"{name}-j211.csv",
            {k: -v for k, v in own.items()},
            fs_hz=lib.fs_hz,
            t0=lib.t0_index,
        )
        for got in (load_pulse(right), load_pulse(j211, polarity="j211")):
            for n in spell:
                assert np.array_equal(got.channel(n), lib.channel(n)), (name, n)
        quiet_misuse = name.startswith("side-misuse-") and "curb" not in name
        if quiet_misuse:
            load_pulse(j211)
        else:
            with pytest.raises(PulsePlausibilityError, match="moves first.*outboard"):
                load_pulse(j211)


def test_a_gain_error_on_the_far_satellite_does_not_decide(tmp_path):
    """At 24 km/h both satellites end near 10 km/h: +/-20 % of gain on the far one moves no
    onset by milliseconds, so the right file loads and the mirrored one is refused."""
    lib = get_pulse("side-mdb-24kmh")
    for gain in (0.8, 1.2):
        # the accelerations (a door's pressure has no direction to mirror)
        cols = {f"{n} [g]": np.asarray(lib.channel(n)) for n in ("y", "sat_left", "sat_right")}
        cols["sat_right [g]"] = cols["sat_right [g]"] * gain
        load_pulse(_csv(tmp_path / f"g{gain}.csv", cols, fs_hz=lib.fs_hz, t0=lib.t0_index))
        mirrored = {k: -v for k, v in cols.items()}
        with pytest.raises(PulsePlausibilityError, match="outboard"):
            load_pulse(_csv(tmp_path / f"m{gain}.csv", mirrored, fs_hz=lib.fs_hz, t0=lib.t0_index))


def test_satellite_values_in_m_s2_read_as_g_are_refused(tmp_path):
    lib = get_pulse("side-mdb-54kmh")
    cols = {"accel_y_g": np.asarray(lib.channel("y")) * G0}
    cols["sat_left [g]"] = np.asarray(lib.channel("sat_left")) * G0
    path = _csv(tmp_path / "ms2.csv", cols, fs_hz=lib.fs_hz, t0=lib.t0_index)
    with pytest.raises(PulsePlausibilityError, match="m/s\\^2 read as g"):
        load_pulse(path)


def test_mdf4_satellite_channels_by_name_give_the_side_decision(tmp_path):
    asammdf = pytest.importorskip("asammdf", reason="MDF4 needs the mf4 extra (asammdf)")
    lib = get_pulse("side-mdb-54kmh")
    t = (np.arange(lib.n_samples) - lib.t0_index) / lib.fs_hz
    mdf = asammdf.MDF(version="4.10")
    names = {"y": "AccelY", "sat_left": "SatLeft", "sat_right": "BPillarRightY"}
    sigs = [asammdf.Signal(-lib.channel(n), t, name=m, unit="g") for n, m in names.items()]
    # the door pressures by name, in kPa (no sign change: a pressure has no direction)
    sigs += [
        asammdf.Signal(lib.channel("door_left"), t, name="DoorPressureLeft", unit="kPa"),
        asammdf.Signal(lib.channel("door_right") * 1000.0, t, name="DoorPressureRight", unit="Pa"),
    ]
    mdf.append(sigs)
    mdf.save(str(tmp_path / "side.mf4"), overwrite=True)
    mdf.close()
    got = load_pulse(tmp_path / "side.mf4")
    assert got.channel_names == ("y", "sat_left", "sat_right", "door_left", "door_right")
    for n in got.channel_names:
        assert np.allclose(got.channel(n), lib.channel(n), rtol=1e-12, atol=1e-12), n
    cal = load_calibration()
    assert _from_t0(run_pulse(got, cal).lateral) == _from_t0(run_pulse(lib, cal).lateral)


# --- review findings: each a case that went wrong ---------------------------------------------


def _half_sine(peak_g=25.0, ms=100.0, n=1500, fs=10_000.0, t0=100):
    a = np.zeros(n)
    k = np.arange(int(ms * fs / 1000))
    a[t0 : t0 + k.size] = peak_g * np.sin(np.pi * k / k.size)
    return a


@pytest.mark.parametrize("beside", ["roll_rate_dps", "gyro_x [deg/s]", "ufs_g"])
def test_the_lone_accel_g_stays_x_beside_a_rate_or_a_satellite(tmp_path, beside):
    path = _csv(tmp_path / "f.csv", {"accel_g": _half_sine(), beside: _quiet(1500)}, t0=100)
    p = load_csv(path)
    assert "x" in p.channel_names and p.x_g.max() == pytest.approx(25.0, rel=1e-3)


def test_two_x_channels_are_an_error_also_when_another_input_is_mapped(tmp_path):
    cols = {"accel_x_left": _half_sine(), "accel_x_right": _half_sine(), "ay": _quiet(1500)}
    cols["gyro [deg/s]"] = _quiet(1500)
    path = _csv(tmp_path / "x2.csv", cols, t0=100)
    for kw in ({}, {"channel": "gyro [deg/s]", "as_axis": "roll_rate_dps"}):
        with pytest.raises(PulseAxisError, match="2 X channels"):
            load_csv(path, **kw)


def test_one_satellite_alone_is_not_judged_but_its_reading_is_said(tmp_path):
    """The far side's satellite moves outboard with the body: alone it cannot tell the struck
    side, so a file with only the far one (and Y) loads, with a note that reads it as a crash
    on the other side and names the mirrored-axes alternative (helper 28: a lone satellite read
    in mirrored axes gave no deploy without a word). The struck side's alone has no note."""
    for name in ("side-mdb-54kmh", "side-pole-24kmh"):
        lib = get_pulse(name)
        far = {"accel_y_g": lib.channel("y"), "sat_right [g]": lib.channel("sat_right")}
        p = load_pulse(_csv(tmp_path / f"{name}.csv", far, fs_hz=lib.fs_hz, t0=lib.t0_index))
        (note,) = [n for n in p.meta.notes if "only B-pillar satellite" in n]
        assert note.startswith("the only B-pillar satellite, the right, moves outboard (")
        assert note.endswith(
            "read as a crash on the left side; if the right side was struck, the lateral axes "
            "are mirrored (--polarity)"
        )
        near = {"accel_y_g": lib.channel("y"), "sat_left [g]": lib.channel("sat_left")}
        p = load_pulse(_csv(tmp_path / f"n{name}.csv", near, fs_hz=lib.fs_hz, t0=lib.t0_index))
        assert not [n for n in p.meta.notes if "only B-pillar satellite" in n]


@pytest.mark.parametrize("name", ["side-mdb-54kmh", "side-pole-24kmh", "side-iihs-24kmh"])
@pytest.mark.parametrize("flipped", ["sat_left [g]", "sat_right [g]", "accel_y_g"])
def test_a_satellite_and_the_central_y_moving_opposite_ways_is_an_error(tmp_path, name, flipped):
    """The body is rigid between the module and a B-pillar: one channel's sign flipped (which
    no --polarity can fix, it turns them all) is an error naming the pair, with one satellite
    or two; with --polarity stated it is a warning, the file read as it is."""
    lib = get_pulse(name)
    cols = {
        "accel_y_g": np.asarray(lib.channel("y")),
        "sat_left [g]": np.asarray(lib.channel("sat_left")),
        "sat_right [g]": np.asarray(lib.channel("sat_right")),
    }
    cols[flipped] = -cols[flipped]
    path = _csv(tmp_path / "f.csv", cols, fs_hz=lib.fs_hz, t0=lib.t0_index)
    with pytest.raises(PulsePlausibilityError, match="move opposite ways over the first 30 ms"):
        load_pulse(path)
    p = load_pulse(path, polarity="decel-positive")
    assert np.array_equal(p.channel("sat_left"), cols["sat_left [g]"])
    one = {"accel_y_g": cols["accel_y_g"], "sat_left [g]": cols["sat_left [g]"]}
    if flipped != "sat_right [g]":
        with pytest.raises(PulsePlausibilityError, match="the left B-pillar satellite and the"):
            load_pulse(_csv(tmp_path / "one.csv", one, fs_hz=lib.fs_hz, t0=lib.t0_index))


def test_a_long_record_resting_on_its_side_is_no_units_error(tmp_path):
    fs, n = 1000.0, 10_000
    sat = np.zeros(n)
    sat[2000:] = 1.0  # on its side from 2 s: 1 g on Y for 8 s
    cols = {"accel_y_g": sat.copy(), "sat_left [g]": sat, "sat_right [g]": sat.copy()}
    cols["roll_rate_dps"] = np.zeros(n)
    p = load_pulse(_csv(tmp_path / "long.csv", cols, fs_hz=fs, t0=100))
    assert "sat_left" in p.channel_names


@pytest.mark.parametrize(
    "header,want",
    [
        ("10BPILLE0000ACYP [g]", "sat_left"),  # an ISO code as the CSV header: its placement
        ("11HEAD000000ACXA", None),  # the driver dummy's head is no module input
        ("b_pillar_y [g]", None),  # a B-pillar on no side
        ("accel_y_b_r", "y"),  # single letters are not a side or a pillar
    ],
)
def test_csv_headers_place_channels_as_the_codes_do(tmp_path, header, want):
    cols = {"10VEHC000000ACXP": _quiet(), "accel_z_g": _quiet(), header: _quiet() + 1.0}
    p = load_csv(_csv(tmp_path / "h.csv", cols))
    if want is None:
        assert set(p.channel_names) == {"x", "z"}
    else:
        assert np.array_equal(p.channel(want), _quiet() + 1.0)


def test_a_rate_no_input_reads_needs_no_unit_and_an_acceleration_in_deg_s_is_refused(tmp_path):
    p = load_csv(_csv(tmp_path / "y.csv", {"accel_x_g": _quiet(), "yaw_rate": _quiet()}))
    assert p.channel_names == ("x",) and any("not loaded" in n for n in p.meta.notes)
    with pytest.raises(PulseFormatError, match="not an acceleration unit"):
        load_csv(_csv(tmp_path / "d.csv", {"accel_x [deg/s]": _quiet(), "ay": _quiet()}))


def test_mme_channels_of_another_test_object_are_refused(tmp_path):
    lib = get_pulse("roll-curb-28kmh")
    root = _rollover_mme(tmp_path, lib)
    y = np.asarray(lib.channel("y"))
    _mme_channel(root, 6, "20BPILLE0000ACYP", "Car 2 left B-pillar Y", "g", y, 1 / lib.fs_hz,
                 -lib.t0_index / lib.fs_hz)  # fmt: skip
    with pytest.raises(PulseAxisError, match="test object 2's.*one vehicle's"):
        load_mme(root / "T0001.mme", channel=["002", "006"])


def test_tdms_default_is_the_body_x_not_a_rate_about_x(tmp_path):
    pytest.importorskip("nptdms", reason="TDMS needs the tdms extra (nptdms)")
    from nptdms import ChannelObject, TdmsWriter

    a = _half_sine()
    props = {"wf_increment": 1e-4, "wf_start_offset": -0.01}
    with TdmsWriter(str(tmp_path / "t.tdms")) as w:
        w.write_segment(
            [
                ChannelObject(
                    "g", "RollRateX", np.zeros(a.size), {**props, "unit_string": "deg/s"}
                ),
                ChannelObject("g", "TunnelX", -a, {**props, "unit_string": "g"}),
            ]
        )
    p = load_pulse(tmp_path / "t.tdms")
    # every channel is read: the rate about X feeds the gyro input, never the X input
    assert p.channel_names == ("x", "roll_rate_dps")
    assert p.meta.source_channels == ("g/TunnelX", "g/RollRateX")
    assert p.x_g.max() == pytest.approx(25.0, rel=1e-3)
    assert p.meta.name == "tdms-t-TunnelX"


@pytest.mark.parametrize(
    "header, match",
    [
        ("roll_rate_dps [rad/s]", r"rad/s \(and 'dps' in the name\)"),
        ("roll_rate [rps]", "'rps' is not an angular rate"),
    ],
)
def test_a_roll_rate_with_two_units_or_revolutions_is_refused(tmp_path, header, match):
    """A name that says deg/s with a bracket that says rad/s states two units: neither wins
    unsaid (helper 28: 'dps' won, rad/s read as deg/s, a curb-trip rollover at 2.6 deg). 'rps'
    (revolutions per second as often as radians) is no unit the reader guesses."""
    from sensing.io import load_csv

    n = 400
    cols = {header: _quiet(n), "accel_y_g": _quiet(n, seed=1)}
    with pytest.raises(PulseFormatError, match=match):
        load_csv(_csv(tmp_path / "r.csv", cols))


@pytest.mark.parametrize(
    "words", ["Fahrer Kopf X", "Beifahrer Brust X", "mannequin tete X", "conductor cabeza X"]
)
def test_a_dummy_channel_named_in_another_language_is_no_module_input(tmp_path, words):
    """A German head channel beside the tunnel's was taken for the module's X and fired 46 ms
    late (helper 33: the occupant words were English only)."""
    from sensing.errors import PulseAxisError

    t = np.arange(-200, 3000) / 10_000.0
    x = np.where((t >= 0) & (t < 0.1), 20.0 * np.sin(np.pi * np.clip(t, 0, 0.1) / 0.1), 0.0)
    path = tmp_path / "de.csv"
    path.write_text(
        f"time_s,Tunnel Laengs [g],{words} [g]\n"
        + "".join(f"{a!r},{b!r},{b!r}\n" for a, b in zip(t.tolist(), (-x).tolist(), strict=True))
    )
    with pytest.raises(PulseAxisError, match="no X channel"):
        load_pulse(path)


def test_acu_run_names_the_channel_its_x_input_reads(nhtsa_dir, capsys):
    from acu.cli import main

    assert main(["run", str(nhtsa_dir / "v10146.093")]) == 0
    assert "  X input: channel 93 (as the file gives it, file axis XG)" in capsys.readouterr().out
    assert main(["run", str(nhtsa_dir / "v10146.093"), "--json"]) == 0
    out = capsys.readouterr().out
    assert '"x_input": "channel 93 (as the file gives it, file axis XG)"' in out


def test_an_upfront_channel_is_negated_for_x_s_reason(nhtsa_dir):
    """A J211 X channel mapped to the upfront satellite is negated because J211 records
    deceleration as negative X; the note gave the Y and Z reason (helper 33)."""
    p = load_pulse(nhtsa_dir / "v10146.093", channel=["94"], as_axis=["ufs"])
    notes = " ".join(p.meta.notes)
    assert "ufs negated on import: the file records deceleration as negative X (J211)" in notes
    assert "SAE J211 Y is positive" not in notes
