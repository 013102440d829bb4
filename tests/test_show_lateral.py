"""``acu show`` of a pulse without X: the lateral figures, checked against closed forms.

Limits restated: delta-V is the trapezoid integral of the (bias-free, CFC-filtered) channel from
time zero, km/h, signed in the project's axes (Y positive to the left); the roll angle is the
trapezoid integral of the unfiltered roll rate from time zero, deg.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acu.cli import main
from sensing.analysis import summarise_lateral
from sensing.pulse import Pulse, PulseMeta

G0 = 9.80665


def _square_side_pulse(level_g=-20.0, ms=10.0, fs=10_000.0, t0=100):
    n = t0 + int(fs * 0.1)
    sat = np.zeros(n)
    sat[t0 : t0 + int(ms * fs / 1000)] = level_g
    rate = np.zeros(n)
    rate[t0:] = 90.0  # deg/s from time zero: 9 deg after 100 ms
    accel = np.vstack([sat * 0.1, sat, np.zeros(n), rate])
    return Pulse(
        accel,
        fs,
        PulseMeta(name="square", source="test", kind="synthetic"),
        t0_index=t0,
        channel_names=("y", "sat_left", "sat_right", "roll_rate_dps"),
    )


def test_lateral_summary_of_a_square_pulse_is_its_closed_form():
    s = summarise_lateral(_square_side_pulse(), cfc=None)
    # 20 g on samples 0..99 from time zero, struck left (-Y): the trapezoid over 99 full steps
    # and the half step down is 99.5 steps of 0.1 ms (7.0255 km/h; 10 ms in full would be 7.0608)
    sat = s["accel"]["sat_left"]
    assert sat["peak_g"] == -20.0
    assert sat["delta_v_kmh_at_ms"]["20"] == pytest.approx(-99.5e-4 * 20 * G0 * 3.6, rel=1e-12)
    assert sat["delta_v_kmh_at_ms"]["5"] == pytest.approx(-50e-4 * 20 * G0 * 3.6, rel=1e-12)
    # 90 deg/s on 1000 samples: 999 steps of 0.1 ms
    assert s["roll"]["max_angle_deg"] == pytest.approx(90.0 * 999e-4, rel=1e-12)
    assert s["roll"]["peak_rate_dps"] == 90.0


@settings(max_examples=25, deadline=None)
@given(offset_dps=st.floats(min_value=-20.0, max_value=20.0, allow_nan=False))
def test_property_a_gyro_offset_is_removed_before_the_roll_angle(offset_dps):
    """The gyro's zero-rate offset, there at rest before time zero, is removed as the
    accelerometers' bias is: the angle is the square pulse's closed form whatever the offset
    (helper 28: acu show integrated a 4 deg/s offset into 31.8 deg where the firmware had 23.2)."""
    p = _square_side_pulse()
    k = p.channel_names.index("roll_rate_dps")
    accel = p.accel_g.copy()
    accel[k] += offset_dps
    s = summarise_lateral(p.with_accel(accel), cfc=None)
    assert s["roll"]["max_angle_deg"] == pytest.approx(90.0 * 999e-4, rel=1e-9)
    assert s["roll"]["peak_rate_dps"] == pytest.approx(90.0, rel=1e-9)


def test_acu_show_of_a_side_pulse_prints_its_figures_and_the_lateral_decision(capsys):
    assert main(["show", "side-mdb-54kmh", "--algorithms"]) == 0
    out = capsys.readouterr().out
    assert "no X channel" in out and "sat_left          peak -" in out
    assert "side path left: fired at" in out and "required time 6.3 ms" in out
    assert main(["show", "roll-curb-28kmh", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["roll"]["peak_rate_dps"] > 200 and s["stability_angle_deg"] == pytest.approx(
        54.6, abs=0.1
    )
    assert "delta_v_max_kmh" not in s["accel"]["z"]  # a vertical specific force: no delta-V


def test_acu_show_refuses_the_approximations_of_a_pulse_without_x(capsys):
    assert main(["show", "side-pole-24kmh", "--approximations"]) == 2
    assert "no X channel" in capsys.readouterr().err


def test_lateral_plot_series_is_the_summary_s_and_the_figure_is_written(tmp_path, capsys):
    from acu.plots import lateral_series

    p = _square_side_pulse()
    s = lateral_series(p, cfc=None)
    k20 = int(np.flatnonzero(np.isclose(s["t_ms"], 20.0))[0])
    summ = summarise_lateral(p, cfc=None)
    assert s["dv_kmh"]["sat_left"][k20] == pytest.approx(
        summ["accel"]["sat_left"]["delta_v_kmh_at_ms"]["20"], rel=1e-12
    )
    assert s["roll_deg"][-1] == pytest.approx(summ["roll"]["max_angle_deg"], rel=1e-12)
    assert s["t_ms"][0] == pytest.approx(-10.0)
    out = tmp_path / "side.png"
    assert main(["show", "side-mdb-54kmh", "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
    assert "plot written to" in capsys.readouterr().out


def test_door_pressure_figures_are_the_ramp_s_closed_form(capsys):
    """A door pressure ramping 5 kPa per ms for 4 ms, then held: peak 20 kPa at 4 ms, the
    largest rise in 1 ms 5 kPa; ``acu show`` prints them for the library's pole crash."""
    fs, t0 = 10_000.0, 100
    n = t0 + 1000
    door = np.zeros(n)
    ramp = np.arange(41) * 0.5  # 0.5 kPa per 0.1 ms sample
    door[t0 : t0 + 41] = ramp
    door[t0 + 41 :] = 20.0
    p = Pulse(
        np.vstack([np.zeros(n), np.zeros(n), door]),
        fs,
        PulseMeta(name="ramp", source="test", kind="synthetic"),
        t0_index=t0,
        channel_names=("y", "sat_left", "door_left"),
    )
    d = summarise_lateral(p, cfc=None)["door"]["door_left"]
    assert d["peak_kpa"] == 20.0 and d["t_peak_ms"] == pytest.approx(4.0)
    assert d["max_rise_1ms_kpa"] == pytest.approx(5.0)
    assert main(["show", "side-pole-32kmh"]) == 0
    out = capsys.readouterr().out
    assert "door_left         peak +28.9 kPa" in out and "largest rise 6.9 kPa in 1 ms" in out


# ---- acu show --algorithms: how close each lateral path came ---------------------------------


def _lateral_cases():
    from sensing.analysis import lateral_library_names

    names = lateral_library_names()
    side = [n for n in names if n.startswith("side-")]
    roll = [n for n in names if n.startswith("roll-")]
    return side + roll[::4]  # every side case, a sample of the (long) rollovers


@pytest.mark.parametrize("name", _lateral_cases())
def test_each_ratio_reaches_1_exactly_where_its_path_s_metric_meets_its_threshold(name):
    """From the firmware's trace: the side ratio reaches 1 where the path fired (and its window
    sum is the ratio's), the door ratio where the door path armed, the rollover's rate ratio
    wherever the rate criterion fired it (the angle criterion may fire below 1)."""
    from firmware_model.lateral import to_lateral_int_calibration
    from firmware_model.lateral.engine import TRACE_COLUMNS
    from firmware_model.lateral.ratios import lateral_ratios
    from firmware_model.runner import run_pulse
    from sensing.analysis import get_pulse
    from sensing.calibration import load_calibration

    cal = load_calibration()
    lic = to_lateral_int_calibration(cal)
    run = run_pulse(get_pulse(name), cal, engine="reference", trace=True)
    lat, tr = run.lateral, run.lateral_trace
    r = lateral_ratios(tr, lic, lat.fitted)
    col = {c: tr[:, j] for j, c in enumerate(TRACE_COLUMNS)}
    for side, s in (("left", "l"), ("right", "r")):
        if r[f"side_{side}"] is not None:
            assert r[f"side_{side}"] == pytest.approx(max(col[f"sum_{s}"].max(), 0) / lic.side_thr)
            if lat.side_index[side] is not None:
                assert r[f"side_{side}"] >= 1.0
        if r[f"door_{side}"] is not None:
            assert (r[f"door_{side}"] >= 1.0) == bool(col[f"door_arm_{s}"].any()), side
    if lat.rollover_index is not None and r["rollover"] is not None:
        k = lat.rollover_index
        p, thr, phi = int(col["p"][k]), int(col["roll_thr"][k]), abs(int(col["phi"][k]))
        if phi < lic.roll_angle_u:  # fired by the rate criterion: the ratio met there
            assert r["rollover"] >= abs(p) / thr >= 1.0


def test_acu_show_algorithms_says_how_close_the_iihs_12_9_kmh_barrier_came(capsys):
    """The must-not-fire IIHS barrier at 12.9 km/h: 0.92 of the side path's 7.4 km/h, 0.79 of
    the door path's held 5.2 kPa (4.1 kPa): what the sweep's gain tolerance can close."""
    assert main(["show", "side-iihs-12.9kmh", "--algorithms"]) == 0
    out = capsys.readouterr().out
    assert "largest metric / threshold: side left 0.92, door left 0.79" in out
    assert main(["show", "side-iihs-12.9kmh", "--algorithms", "--json"]) == 0
    ratios = json.loads(capsys.readouterr().out)["algorithms"]["ratios"]
    assert ratios["side_left"] == pytest.approx(0.92, abs=0.005)
    assert ratios["door_left"] == pytest.approx(4.1 / 5.2, abs=0.005)
    assert ratios["rollover"] is None  # no gyro in a side pulse


def test_the_held_rise_of_a_ramp_and_of_runs_too_short_for_it():
    """A door ramping 4 AU a sample: over a 2-sample window the rise is 8, the level from 8 up;
    held for 3 samples on end min(rise, level) is 8. A run no longer than the window, or too
    short for the hold, has none."""
    from firmware_model.lateral.ratios import _held_rise

    ramp = np.arange(0, 80, 4)
    assert _held_rise(ramp, 2, 3) == 8
    assert _held_rise(ramp[:2], 2, 3) == 0
    assert _held_rise(ramp[:4], 2, 3) == 0
    assert _held_rise(-ramp, 2, 1) == 0  # a falling pressure: no rise


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.integers(-50, 400), min_size=1, max_size=40),
    st.integers(1, 6),
    st.integers(1, 5),
)
def test_property_the_held_rise_peak_is_a_brute_force_scan_s(d, window_n, hold_n):
    """``held_rise_peak`` against a scan written out: at row i (i >= window_n) the door path's
    quantity is min(d[i] - d[i - window_n], d[i]); the held value ending at row e is the least
    of the hold_n quantities up to e; the peak is the largest (floor 0), first where tied."""
    from firmware_model.lateral.ratios import held_rise_peak

    q = {i: min(d[i] - d[i - window_n], d[i]) for i in range(window_n, len(d))}
    ends = [e for e in range(window_n + hold_n - 1, len(d))]
    value, row = held_rise_peak(np.array(d), window_n, hold_n)
    if not ends:
        assert (value, row) == (0, None)
        return
    held = {e: min(q[j] for j in range(e - hold_n + 1, e + 1)) for e in ends}
    best = max(held.values())
    assert value == max(best, 0)
    assert row == min(e for e in ends if held[e] == best)


def test_the_matrix_s_closest_path_of_a_door_slam_is_the_door_s():
    """A door slam never arms the side path's safing, so its closeness was 'no fire possible';
    the door path it tests is ranked now, with the ratio ``acu show --algorithms`` gives and the
    time where the hold peaked (helper 30: the matrix ranked the side and rollover paths only)."""
    from acu.matrix.report import lateral_details
    from firmware_model.lateral import to_lateral_int_calibration
    from firmware_model.lateral.ratios import lateral_ratios
    from firmware_model.runner import run_pulse
    from sensing.analysis import get_pulse
    from sensing.calibration import load_calibration

    cal = load_calibration()
    p = get_pulse("side-misuse-door-slam")
    run = run_pulse(p, cal, trace=True)
    c = lateral_details(p, run, {"deployed": False}, cal)["closeness"]
    ratios = lateral_ratios(run.lateral_trace, to_lateral_int_calibration(cal), run.lateral.fitted)
    assert c["path"] == "door_left"
    assert c["peak"] == pytest.approx(ratios["door_left"], abs=1e-4) and 0.1 < c["peak"] < 0.8
    assert c["paths"]["side_left"] is None  # safing never allowed the side path a fire
    assert 0.0 <= c["t_ms"] <= 100.0
