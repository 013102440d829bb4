"""Pulses from ASAM MDF4 files (issue 13, item 2): a channel chosen by name, its unit and axis
honoured, J211 signs by default, a bus log in MF4 told apart from a measurement."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acu.cli import main
from sensing.errors import PulseAxisError, PulseFormatError
from sensing.io import classify_replay_input, load_pulse
from sensing.library import library_pulse

asammdf = pytest.importorskip("asammdf", reason="MDF4 needs the mf4 extra (asammdf)")
G0 = 9.80665  # m/s^2 per g, restated
# asammdf's MDF4.__del__ fails on the object its constructor gave up on (a damaged file): its
# own noise at garbage collection, after our one-line error was given
pytestmark = pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")


def _write(path, channels: dict, t):
    """channels: name -> (values, unit)."""
    mdf = asammdf.MDF(version="4.10")
    mdf.append([asammdf.Signal(v, t, name=n, unit=u) for n, (v, u) in channels.items()])
    mdf.save(str(path), overwrite=True)
    mdf.close()


@pytest.fixture(scope="module")
def crash():
    return library_pulse("frontal-30mph")


def test_mf4_j211_m_s2_channel_is_the_library_pulse(tmp_path, crash):
    path = tmp_path / "test.mf4"
    _write(
        path,
        {
            "10TUNL000000ACXP": (-crash.x_g * G0, "m/s^2"),  # J211: deceleration negative
            "Accel_Y": (np.zeros(crash.n_samples), "g"),
            "Temperature": (np.full(crash.n_samples, 21.0), "degC"),
        },
        crash.time_s,
    )
    p = load_pulse(path)
    assert p.channel_names == ("x", "y")
    assert p.t0_index == crash.t0_index and p.fs_hz == pytest.approx(crash.fs_hz)
    assert np.allclose(p.x_g, crash.x_g, atol=1e-9)
    assert p.meta.polarity_inverted
    assert any("converted to g" in n for n in p.meta.notes)


def test_mf4_channel_by_name_and_as_axis(tmp_path, crash):
    path = tmp_path / "named.mf4"
    _write(path, {"SledDecel": (crash.x_g, "g"), "Other": (crash.x_g * 0.5, "g")}, crash.time_s)
    with pytest.raises(PulseAxisError, match="no X channel"):
        load_pulse(path)
    p = load_pulse(path, channel="SledDecel", as_axis="x", polarity="decel-positive")
    assert np.allclose(p.x_g, crash.x_g)
    assert p.meta.source_channels == ("SledDecel",)


def test_mf4_channels_placed_by_their_unit_as_in_the_csv_reader(tmp_path, crash):
    """A pressure's unit places a door's channel (``DoorLeft`` in kPa: the left door's
    pressure, not a door accelerometer), an angular rate's unit a rate (``BodyRoll`` in rad/s:
    the roll rate, converted to deg/s), as the CSV and TDMS readers do."""
    n = crash.n_samples
    t = np.arange(n) / crash.fs_hz - crash.t0_index / crash.fs_hz
    rest = np.zeros(n)
    roll = np.full(n, 0.5)
    _write(
        tmp_path / "c.mf4",
        {
            "AccelX": (-crash.x_g * G0, "m/s^2"),
            "AccelY": (rest, "m/s^2"),
            "DoorLeft": (rest + 0.2, "kPa"),
            "BodyRoll": (roll, "rad/s"),
        },
        t,
    )
    p = load_pulse(tmp_path / "c.mf4")
    assert {"x", "door_left", "roll_rate_dps"} <= set(p.channel_names)
    assert np.allclose(p.channel("door_left"), 0.2)
    # a J211 roll rate (right-hand about X forward) is the primer's sign already: kept
    assert np.allclose(p.channel("roll_rate_dps"), 0.5 * 180.0 / np.pi)


def test_mf4_channel_without_unit_needs_units(tmp_path, crash):
    path = tmp_path / "nounit.mf4"
    _write(path, {"AccelX": (-crash.x_g, "")}, crash.time_s)
    with pytest.raises(PulseFormatError, match="--units"):
        load_pulse(path)
    assert np.allclose(load_pulse(path, units="g").x_g, crash.x_g)


def test_mf4_bus_log_is_a_log_and_a_measurement_a_pulse(tmp_path, crash):
    import can

    log = tmp_path / "bus.mf4"
    with can.Logger(str(log)) as w:
        w(can.Message(timestamp=1.0, arbitration_id=0x80, data=bytes(8), is_extended_id=False))
    meas = tmp_path / "meas.mf4"
    _write(meas, {"AccelX": (-crash.x_g, "g")}, crash.time_s)
    assert classify_replay_input(log) == "log"
    assert classify_replay_input(meas) == "pulse"
    with pytest.raises(PulseFormatError, match="bus log"):
        load_pulse(log)


def test_mf4_damaged_file_is_a_one_line_error(tmp_path, crash, capsys):
    path = tmp_path / "cut.mf4"
    _write(path, {"AccelX": (-crash.x_g, "g")}, crash.time_s)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert "cut.mf4" in err and err.count("\n") == 1


def test_a_damaged_mf4_leaves_no_failing_object_for_the_collector(tmp_path, crash, monkeypatch):
    """asammdf's half-built MDF4 is collected inside the loader: its failing ``__del__`` ran
    later, at any collection, once inside ``ast.parse`` of another test (a CPython 3.11
    SystemError, "AST constructor recursion depth mismatch")."""
    import gc
    import sys

    path = tmp_path / "cut.mf4"
    _write(path, {"AccelX": (-crash.x_g, "g")}, crash.time_s)
    path.write_bytes(path.read_bytes()[:300])
    gc.collect()
    seen = []
    with pytest.raises(PulseFormatError, match="not a readable MDF file"):
        load_pulse(path)
    monkeypatch.setattr(sys, "unraisablehook", seen.append)
    gc.collect()
    assert seen == []


def test_mf4_run_from_the_cli(tmp_path, crash, capsys):
    path = tmp_path / "cli.mf4"
    _write(path, {"AccelX": (-crash.x_g, "g")}, crash.time_s)
    assert main(["run", str(path)]) == 0
    assert "DEPLOY" in capsys.readouterr().out


@settings(max_examples=8, deadline=None)
@given(
    unit=st.sampled_from([("g", 1.0), ("m/s^2", 1.0 / G0), ("m/s2", 1.0 / G0)]),
    name=st.sampled_from(["AccelX", "ACC_X", "10SILL000000ACXP", "Tunnel X"]),
    flip=st.booleans(),
)
def test_property_units_and_axis_names(tmp_path_factory, crash, unit, name, flip):
    u, to_g = unit
    path = tmp_path_factory.mktemp("p") / "p.mf4"
    values = (-crash.x_g if not flip else crash.x_g) / to_g
    _write(path, {name: (values, u)}, crash.time_s)
    p = load_pulse(path, polarity=None if not flip else "decel-positive")
    assert np.allclose(p.x_g, crash.x_g, atol=1e-9)
