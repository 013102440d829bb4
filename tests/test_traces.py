"""Firmware traces in physical units (CSV with a units row, raw CSV, MDF4) and ``acu run --plot``
(issue 13, items 2 and 3). The scale factors are checked against a second computation: the
delta-V and displacement columns against the acceleration column integrated here in floats."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from acu.cli import main
from firmware_model.engine import TRACE_FIELDS
from firmware_model.runner import run_pulse
from firmware_model.trace import path_ratios, physical, trace_columns
from sensing.calibration import load_calibration
from sensing.kinematics import G0
from sensing.library import library_pulse
from tests.calibrations import calibration_at

asammdf = pytest.importorskip("asammdf", reason="MDF4 needs the mf4 extra (asammdf)")


@pytest.fixture(scope="module")
def run30():
    return run_pulse(library_pulse("frontal-30mph"), load_calibration(), trace=True)


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1], np.array(rows[2:], dtype=float)


def test_units_of_the_columns_an_engineer_reads(run30):
    units = {c.name: c.unit for c in trace_columns(run30.int_calibration)}
    assert (units["a"], units["dv"], units["d"], units["mwa"], units["bit"]) == (
        "g",
        "km/h",
        "mm",
        "g",
        "km/h",
    )
    assert tuple(units) == TRACE_FIELDS


def test_physical_scales_agree_with_integrating_the_acceleration(run30):
    """dv [km/h] and d [mm] against the a [g] column integrated in floats (G0 = 9.80665)."""
    cols, phys = physical(run30.trace, run30.int_calibration)
    j = {c.name: i for i, c in enumerate(cols)}
    fs = run30.int_calibration.fs_hz
    awake = phys[:, j["awake"]] > 0
    start = int(np.flatnonzero(awake)[0])
    a_g = phys[start:, j["a"]]
    dv_kmh = np.cumsum(a_g) * G0 / fs * 3.6
    n = 60  # 30 ms of the crash: the firmware's integrators, before any saturation
    assert phys[start + n, j["dv"]] == pytest.approx(dv_kmh[n], rel=1e-3)
    d_mm = np.cumsum(np.cumsum(a_g) * G0 / fs) / fs * 1000.0
    assert phys[start + n, j["d"]] == pytest.approx(d_mm[n], rel=0.02)
    # 48 km/h (30 mph) barrier: delta-V of the order of the impact speed, not thousands
    assert 40.0 < phys[-1, j["dv"]] < 70.0


def test_csv_trace_physical_and_raw(tmp_path):
    phys_path, raw_path = tmp_path / "t.csv", tmp_path / "raw.csv"
    assert main(["run", "frontal-30mph", "--trace", str(phys_path)]) == 0
    assert main(["run", "frontal-30mph", "--trace", str(raw_path), "--trace-raw"]) == 0
    head, units, phys = _read_csv(phys_path)
    rhead, runits, raw = _read_csv(raw_path)
    assert head == rhead and head[1:] == list(TRACE_FIELDS)
    assert units[head.index("dv")] == "km/h" and units[0] == "ms"
    assert runits[head.index("dv")].endswith(" km/h")  # what one integer step is
    k = head.index("dv")
    scale = float(runits[k].split()[0])
    assert np.allclose(phys[:, k], raw[:, k] * scale, rtol=1e-5)
    assert np.array_equal(raw[:, k], np.round(raw[:, k]))  # integers


def test_mf4_trace_reads_back_with_asammdf(tmp_path, run30):
    path = tmp_path / "t.mf4"
    assert main(["run", "frontal-30mph", "--trace", str(path)]) == 0
    mdf = asammdf.MDF(str(path))
    try:
        dv = mdf.get("dv")
        dv_raw = mdf.get("dv", raw=True)
        flag = mdf.get("armed")
        assert dv.unit == "km/h"
        _, phys = physical(run30.trace, run30.int_calibration)
        j = TRACE_FIELDS.index("dv")
        assert np.allclose(dv.samples, phys[:, j])
        assert np.array_equal(dv_raw.samples, run30.trace[:, j])  # the firmware's integers
        assert set(np.unique(flag.samples)) <= {0, 1}
        assert dv.timestamps[run30.sampled.t0_index] == pytest.approx(0.0)
        assert np.diff(dv.timestamps) == pytest.approx(0.0005)
        # README's recipe: a DataFrame whose index is ms-from-time-zero-true (helper 32: the
        # default time_from_zero=True put the first stage at 30.0 ms for 10.0)
        df = mdf.to_dataframe(time_from_zero=False)
        first = df.index[np.argmax(df["first"].to_numpy() > 0)]
        assert 1000.0 * first == pytest.approx(run30.result.ttf_ms)
    finally:
        mdf.close()


def test_path_ratios_reach_one_where_the_path_fires(run30):
    ratios = path_ratios(run30.trace, run30.int_calibration)
    j = TRACE_FIELDS.index("c_mwa")
    k = int(np.flatnonzero(run30.trace[:, j] > 0)[0])
    assert ratios["mwa"][k] >= 1.0 > ratios["mwa"][k - 5]


@pytest.mark.parametrize("suffix", [".png", ".svg"])
def test_run_plot_writes_a_figure(tmp_path, suffix, capsys):
    path = tmp_path / f"run{suffix}"
    assert main(["run", "frontal-30mph", "--plot", str(path)]) == 0
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" if suffix == ".png" else b"<svg" in data[:2000]
    if suffix == ".svg":
        text = data.decode()
        for label in (
            "127 mm",
            "RTTF 22.2 ms",
            "fire (first stage) 10.0 ms",
            "wake-up",
            "fires 10.0 ms",
        ):
            assert label in text, label


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--trace", "t.txt"], "suffix"),
        (["--plot", "p.jpg"], "suffix"),
        (["--trace-raw"], "--trace FILE.csv"),
        (["--trace", "t.mf4", "--trace-raw"], "--trace FILE.csv"),
    ],
)
def test_bad_output_options_are_one_line_errors(tmp_path, capsys, argv, words):
    argv = [a if not a.startswith(("t.", "p.")) else str(tmp_path / a) for a in argv]
    assert main(["run", "frontal-30mph", *argv]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1


@pytest.mark.parametrize("name", ["side-mdb-54kmh", "roll-curb-28kmh"])
def test_a_side_or_rollover_trace_holds_the_lateral_module_too(tmp_path, capsys, name):
    """helper 30: the trace of a side crash held only the frontal module (every deploy column
    0 while the side bags fired at 1.5 ms). The lateral module's signals stand beside the
    frontal ones, in their units: its outputs' bits rise where its result says they fired, and
    the side window's delta-V is the satellite's own, summed."""
    from firmware_model.lateral import LATERAL_OUTPUTS
    from firmware_model.trace import lateral_trace_columns
    from sensing.analysis import get_pulse

    cal = load_calibration()
    run = run_pulse(get_pulse(name), cal, trace=True)
    assert run.lateral is not None and run.lateral.deployed
    out = tmp_path / "t.csv"
    assert main(["run", name, "--trace", str(out)]) == 0
    head, units, rows = _read_csv(out)
    cols = lateral_trace_columns(run.lateral_int_calibration)
    assert [c.name for c in cols] == head[-len(cols) :]
    assert dict(zip(head, units, strict=True))["lat_phi"] == "deg"
    t = rows[:, 0]
    bits = rows[:, head.index("lat_fired_bits")].astype(int)
    for i, o in enumerate(LATERAL_OUTPUTS):
        fired = run.lateral.ms_from_t0(run.lateral.outputs[o])
        on = np.flatnonzero(bits & (1 << i))
        if fired is None:
            assert on.size == 0, o
        else:
            assert t[on[0]] == pytest.approx(fired), o
    mf4 = tmp_path / "t.mf4"
    assert main(["run", name, "--trace", str(mf4)]) == 0
    with asammdf.MDF(str(mf4)) as m:
        sig = m.get("lat_fired_bits")
        assert np.array_equal(sig.samples.astype(int), bits)


@pytest.mark.parametrize("fs_hz", [4000.0, 3000.0])
def test_the_trace_csv_times_are_the_sample_grid_at_any_rate(tmp_path, fs_hz):
    """One decimal wrote a 4 kHz trace's times as -20.0, -19.8, -19.5, -19.2 (helper 40): each
    row's ``t_ms`` is (k - t0) / fs to the decimals the rate needs (3 kHz: within 5e-7 ms)."""
    cal = calibration_at(tmp_path, fs_hz)
    out = tmp_path / "t.csv"
    assert main(["run", "frontal-30mph", "--calibration", str(cal), "--trace", str(out)]) == 0
    rows = list(csv.reader(out.open()))[2:]
    t_ms = np.array([float(r[0]) for r in rows])
    k = np.array([int(r[1]) for r in rows])
    t0 = int(round(-t_ms[0] * fs_hz / 1000.0)) + k[0]
    assert np.abs(t_ms - (k - t0) * 1000.0 / fs_hz).max() <= 5e-7
