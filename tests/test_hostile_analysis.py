"""The analysis figures on odd pulses (helper 38): each is right, or says what qualifies it.

Closed forms restated: a half-sine of peak A and duration T has delta-V 2 A T / pi; a sled
pulse's delta-V is its speed by construction.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acu.cli import main
from sensing.analysis import UNSEEN_OFFSET_G, summarise
from sensing.approximations import (
    MIN_SAMPLES_PER_SHAPE,
    SAMPLED_DV_RTOL,
    ApproximationError,
    parse_name,
    sled_pulse,
)
from sensing.io import load_pulse
from sensing.io.common import T0_SNAP_SAID, t0_snap_note
from sensing.kinematics import G0, required_time_to_fire
from tests.strategies import sled_parameters

FS = 10_000.0


def _half_sine(speed_kmh: float, t_ms: float, fs: float = FS) -> tuple[np.ndarray, np.ndarray]:
    """(t s from time zero, a g) of a half-sine of ``speed_kmh`` over ``t_ms``, 300 ms long."""
    t = np.arange(int(0.3 * fs)) / fs
    peak_g = speed_kmh / 3.6 * math.pi / (2 * t_ms / 1000.0) / G0
    return t, np.where(t <= t_ms / 1000.0, peak_g * np.sin(math.pi * t / (t_ms / 1000.0)), 0.0)


def _write(path, tt, aa):
    rows = (f"{x:.7f},{y:.6f}" for x, y in zip(tt, aa, strict=True))
    path.write_text("time_s,accel_x_g\n" + "\n".join(rows) + "\n")
    return path


def _csv(path, t, a, pre_n: int = 0, fs: float = FS):
    lead = -np.arange(pre_n, 0, -1) / fs
    return _write(path, np.concatenate([lead, t]), np.concatenate([np.zeros(pre_n), a]))


# ---- sled pulses the grid cannot hold ----------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(
    shape=st.sampled_from(["square", "halfsine", "haversine"]),
    speed=st.floats(5.0, 100.0),
    duration_ms=st.floats(0.001, 20.0),
)
def test_property_a_sled_pulse_is_its_speed_or_refused(shape, speed, duration_ms):
    """A 0.001 ms half-sine sampled to all zeros, a 0.01 ms square to 280 km/h, each under its
    name's 56 km/h: refused below 50 samples (5 ms at 10 kHz) or 1 % off its delta-V."""
    assert (MIN_SAMPLES_PER_SHAPE, SAMPLED_DV_RTOL) == (50, 0.01)
    try:
        p = sled_pulse(shape, speed, duration_ms)
    except ApproximationError as e:
        assert "too short for the grid" in str(e)
        return
    assert duration_ms * FS / 1000.0 >= MIN_SAMPLES_PER_SHAPE
    a = p.x_g[p.t0_index :]
    assert float(np.trapezoid(a, dx=1 / FS)) * G0 * 3.6 == pytest.approx(speed, rel=0.01)


@pytest.mark.parametrize("name", ["halfsine:5_6:100", "halfsine: 56 :100", "square:56:1_0"])
def test_a_sled_name_s_numbers_are_plain_digits(name):
    with pytest.raises(ApproximationError, match="must be a number"):
        parse_name(name)


# ---- the filter's smear before time zero ---------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(sled=sled_parameters((16.0, 100.0), (30.0, 150.0)), fs=st.sampled_from([2e3, 1e4, 2e4]))
def test_property_the_cfc_filter_does_not_move_the_rttf(sled, fs):
    """The zero-phase CFC60 filter moves part of a sharp onset before time zero: integrated from
    time zero, a 30 mph, 100 ms square read RTTF 13.9 ms for the closed form's 13.5 (late, i.e.
    a late fire judged in time). The travel integrates from the rest before time zero: the
    filtered RTTF is the unfiltered one within 0.01 ms (the filter's smoothing of a corner)."""
    p = sled_pulse(*sled, fs_hz=fs)
    filtered, raw = summarise(p)["rttf_ms"], summarise(p, cfc=None)["rttf_ms"]
    assert (filtered is None) == (raw is None)
    if raw is not None:
        assert filtered == pytest.approx(raw, abs=0.01)


@pytest.mark.parametrize("pre_n", [0, 200])
@pytest.mark.parametrize("spike_g", [30.0, -80.0])
def test_a_spike_at_time_zero_moves_the_rttf_by_its_area(tmp_path, spike_g, pre_n):
    """One sample of ``spike_g`` at time zero on a 30 mph, 100 ms half-sine of peak A: an
    impulse J = spike * dt, so the free flight is A (T/pi) (t - (T/pi) sin(pi t / T)) + J t,
    solved for 127 mm. Filtered or not, with or without pre-trigger data, the RTTF is that
    closed form's (from time zero the trapezoid dropped half the spike: 0.11 ms late for +30 g,
    0.30 ms early for -80 g)."""
    from scipy.optimize import brentq

    t, a = _half_sine(48.3, 100.0)
    a[0] += spike_g
    p = load_pulse(_csv(tmp_path / "s.csv", t, a, pre_n=pre_n), units="g")
    big_t, peak = 0.1, 48.3 / 3.6 * math.pi / 0.2
    impulse = spike_g * G0 / FS

    def travel_short_of_127mm(tt: float) -> float:
        w = big_t / math.pi
        return peak * w * (tt - w * math.sin(tt / w)) + impulse * tt - 0.127

    closed_ms = 1000.0 * (brentq(travel_short_of_127mm, 1e-4, 0.099) - 0.030)
    for cfc in (60, None):
        assert summarise(p, cfc=cfc)["rttf_ms"] == pytest.approx(closed_ms, abs=0.01)


# ---- a record cut mid-crash, with an RTTF -------------------------------------------------------


def test_a_record_cut_mid_crash_with_an_rttf_says_so(tmp_path, capsys):
    """A 56 km/h, 100 ms half-sine cut at 60 ms (still at 25 g): the delta-V max (36.7) and the
    crush are the record's; the approximations are fitted to its end."""
    t, a = _half_sine(56.0, 100.0)
    keep = t <= 0.060
    path = _csv(tmp_path / "cut.csv", t[keep], a[keep], pre_n=200)
    s = summarise(load_pulse(path))
    assert s["rttf_ms"] is not None and "a record cut short mid-crash?" in s["record_note"]
    assert main(["show", str(path), "--approximations"]) == 0
    out = capsys.readouterr().out
    assert "The delta-V max, occupant travel and dynamic crush are the record's" in out
    assert "each approximation is fitted to the record's end" in out
    assert main(["run", str(path)]) == 0
    assert "a record cut short mid-crash?" in capsys.readouterr().out
    whole = _csv(tmp_path / "whole.csv", t, a, pre_n=200)
    assert "record_note" not in summarise(load_pulse(whole))


# ---- the offset of a record without pre-trigger data ---------------------------------------------


def test_a_record_without_pre_trigger_says_its_offset_is_unknown(tmp_path):
    """A 30 mph half-sine with a 1 g offset throughout, starting at time zero: the offset is
    taken as 0 g (the RTTF 1.7 ms early, unsaid); the caution gives the RTTF with 1 g either
    way, and the true one (without the offset) is inside that range."""
    t, a = _half_sine(48.3, 100.0)
    s = summarise(load_pulse(_csv(tmp_path / "a.csv", t, a + 1.0)))
    true_ms = 1000.0 * required_time_to_fire(a, FS)
    lo, hi = sorted(s["rttf_range_ms"])
    assert UNSEEN_OFFSET_G == 1.0
    assert lo <= true_ms <= hi and "no sample before time zero" in s["rttf_note"]
    with_pre = summarise(load_pulse(_csv(tmp_path / "b.csv", t, a, pre_n=200)))
    assert "rttf_note" not in with_pre


# ---- an RTTF range that may have no RTTF --------------------------------------------------------


def _marginal(tmp_path, kmh: float) -> dict:
    """A 60 ms half-sine of a few km/h in a 100 ms record, 5 ms of noisy pre-trigger (0.3 g
    rms): its occupant travel ends near 127 mm, so whether it has an RTTF depends on the
    offset (helper 38's marginal6.5 and 6.6)."""
    rng = np.random.default_rng(1)
    tt = np.arange(-50, 1001) / FS
    noise = np.where(tt < 0, rng.normal(0, 0.3, tt.size), 0.0)
    peak_g = kmh / 3.6 * math.pi / (2 * 0.06) / G0
    a = np.where(
        (tt >= 0) & (tt <= 0.06), peak_g * np.sin(math.pi * np.clip(tt, 0, 0.06) / 0.06), 0
    )
    return summarise(load_pulse(_write(tmp_path / f"m{kmh:.2f}.csv", tt, a + noise)))


def test_an_rttf_range_that_may_have_no_rttf_is_open(tmp_path):
    """Moved 3 standard errors, the offset can make or unmake the RTTF: the range is open at
    that end and the note says a fire may not be needed (or may be), never the nominal RTTF
    written for a missing end (66.0-69.0 ms for an RTTF that may not be)."""
    kinds = set()
    for kmh in np.arange(6.40, 6.90, 0.02):
        s = _marginal(tmp_path, float(kmh))
        rng = s.get("rttf_range_ms")
        if rng is None or rng[1] is not None:
            continue
        if s["rttf_ms"] is not None:
            assert "never travels 127 mm" in s["rttf_note"]
            kinds.add("open, with an RTTF")
        else:
            assert "depends on it" in s["rttf_note"]
            kinds.add("open, without one")
    assert kinds == {"open, with an RTTF", "open, without one"}


# ---- one RTTF on one screen ---------------------------------------------------------------------


def test_show_algorithms_uses_the_cfc_asked(capsys):
    assert main(["show", "square:48.3:100", "--cfc", "1000", "--algorithms", "--json"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert out["algorithms"]["rttf_ms"] == out["rttf_ms"]


# ---- time zero between samples ------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 50.0), st.sampled_from([1000.0, 2000.0, 10_000.0]))
def test_property_a_time_zero_between_samples_is_said(k, fs):
    note = t0_snap_note(k, fs)
    off = abs(round(k) - k)
    assert T0_SNAP_SAID == 0.05
    assert (note is None) == (off < T0_SNAP_SAID)
    if note is not None:
        assert f"{1000.0 * off / fs:.3g} ms" in note


def test_a_1khz_record_with_time_zero_between_samples_says_so(tmp_path, capsys):
    t, a = _half_sine(48.3, 100.0, fs=1000.0)
    path = tmp_path / "off.csv"
    tt = t + 0.0006 - 0.001  # samples at -0.4, 0.6, ... ms
    p = load_pulse(_write(path, tt, a))
    assert any("time zero falls between samples" in n and "late" in n for n in p.meta.notes)
    assert main(["show", str(path)]) == 0
    assert "time zero falls between samples" in capsys.readouterr().out


# ---- the ball-in-tube damage boundary curve against the exact ball ------------------------------


def _exact_critical_dv(level_g: float, bias_g: float, c: float, d_m: float) -> float:
    """The damped ball's exact boundary for a square pulse (constant bias): during the pulse
    x(t) = (F/c)(t - (1 - e^-ct)/c), F = g0 (A - b); after it the ball coasts against the bias
    (F2 = -g0 b) to its furthest point; the shortest pulse whose furthest point reaches D,
    found by brentq. An independent computation of what ``sensing.bit`` simulates."""
    from scipy.optimize import brentq

    def furthest(t_p: float) -> float:
        f1 = G0 * (level_g - bias_g)
        x1 = (f1 / c) * (t_p - (1 - math.exp(-c * t_p)) / c)
        v1 = (f1 / c) * (1 - math.exp(-c * t_p))
        if x1 >= d_m or bias_g == 0:
            return x1 + (0.0 if x1 >= d_m else v1 / c)
        f2 = -G0 * bias_g
        tau = -math.log((-f2 / c) / (v1 - f2 / c)) / c  # when the coasting ball stops
        return x1 + (f2 / c) * tau + (v1 - f2 / c) * (1 - math.exp(-c * tau)) / c

    hi = 1e-6
    while furthest(hi) < d_m:
        hi *= 2
    t_p = brentq(lambda t: furthest(t) - d_m, hi / 2, hi, xtol=1e-13)
    return level_g * G0 * t_p


@pytest.mark.parametrize("level_g", [15.0, 50.0, 120.0])
def test_the_damage_boundary_curves_are_the_exact_ball_s(level_g):
    """helper 38: the safing sensor's boundary was up to 29 % off (0.25 km/h for 0.355 at
    120 g: its critical pulses are 84-1900 us, the bisection's resolution 20 us on a 50 us
    grid), not monotonic. Both sensors' boundaries are within 0.2 % of the exact ball's."""
    from acu.plots import bit_sensors
    from sensing.bit import critical_delta_v
    from sensing.calibration import load_calibration

    crash, safing = bit_sensors(load_calibration(), belted=False, damping_per_s=2000.0)
    for s in (crash, safing):
        want = _exact_critical_dv(level_g, s.bias_g, s.damping_per_s, s.travel_mm / 1000.0)
        assert critical_delta_v(s, level_g) == pytest.approx(want, rel=2e-3)


@pytest.mark.parametrize(
    ("kmh", "want"),
    [(12.9, "must-not-fire"), (12.95, "may-fire"), (22.45, "may-fire"), (22.5, "must-fire")],
)
def test_a_speed_typed_as_shown_gets_the_class_shown(kmh, want):
    """helper 38: halfsine:22.5:100 was may-fire while frontal-14mph (22.53) showed as 22.5
    must-fire. A class boundary is met within half the 0.1 km/h shown."""
    from sensing.library import CLASS_SPEED_TOL_KMH, expected_class

    assert CLASS_SPEED_TOL_KMH == 0.05
    assert expected_class("frontal", kmh) == want


def test_a_rear_impact_read_as_stated_shows_its_signed_peak(tmp_path):
    """helper 38: 'peak 0.0 g, delta-V max 0.0 km/h' for a -12.6 g, -30 km/h pulse."""
    t, a = _half_sine(30.0, 100.0)
    s = summarise(
        load_pulse(_csv(tmp_path / "rear.csv", t, -a, pre_n=200), polarity="decel-positive")
    )
    assert s["peak_g"] == pytest.approx(-a.max(), rel=0.05) and s["peak_g"] < 0
    assert s["delta_v_max_kmh"] == pytest.approx(-30.0, abs=0.3)


# ---- a filter class no standard has ---------------------------------------------------------------


@pytest.mark.parametrize("cfc", [1.0, 100.0, 59.9])
def test_a_cfc_that_is_no_j211_class_is_said(cfc, capsys):
    """``--cfc 1`` ran without a word (helper 38): the J211 design at any corner is computed,
    and the summary says it is no J211 / ISO 6487 class (60, 180, 600, 1000)."""
    assert main(["show", "frontal-30mph", "--cfc", str(cfc)]) == 0
    out = capsys.readouterr().out
    assert f"CFC{cfc:g} is no SAE J211 / ISO 6487 channel class (60, 180, 600, 1000)" in out
    assert "no SAE J211" not in str(summarise(sled_pulse("halfsine", 48.3, 100.0), 180))


def test_the_occupant_travel_says_it_runs_to_the_record_s_end(capsys):
    """3353 mm for a 30 mph sled is free flight to the record's end, a figure of the record's
    length (helper 38): the line says so, with the end."""
    assert main(["show", "halfsine:48.3:100"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "occupant travel" in x)
    assert line.endswith("mm max (unbelted free flight to the record's end, 299.9 ms)")
