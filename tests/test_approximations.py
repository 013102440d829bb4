"""The book's pulse approximations (Huang ch. 2; issue 15, item 2), against their closed forms.

Each formula is restated here, independently of ``sensing.approximations``: ESW level
``v0^2/(2C)`` for ``2C/v0``; ASW ``v0/tm`` for ``tm``; TESW ``a0 = 4v0/tm - 6C/tm^2``,
``a1 = 6C/tm^2 - 2v0/tm``; a half sine ``A = pi v0/(2T)`` with ``T = 2C/v0``; a haversine
``A = 2v0/T``; the triangle's centroid is the mean of its corners. Matches are measured on the
*sampled* approximation with ``sensing.kinematics``, not read back from the fit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acu.cli import main
from sensing.analysis import get_pulse, summarise
from sensing.approximations import (
    ASW,
    BSA,
    ESW,
    KINDS,
    TESW,
    TWA,
    ApproximationError,
    Halfsine,
    Haversine,
    PulseFeatures,
    SquareWave,
    fit,
    is_approximation_name,
    parse_name,
    pulse_features,
    source_figures,
)
from sensing.errors import AcuError, InputOptionError
from sensing.kinematics import G0, MPH, delta_v, dynamic_crush, time_to_displacement

FS = 10_000.0
REL = 0.005  # the 0.5 %
V30 = 30 * MPH  # 13.4112 m/s


def _features(v0: float, crush: float, tm: float, name: str = "f") -> PulseFeatures:
    return PulseFeatures(name, v0, crush, tm, crush / v0, FS, None, "impact speed", np.zeros(2))


def _measured(pulse, v0: float) -> dict:
    """delta-V, crush and its time of a sampled shape of delta-V ``v0``, by the kinematics
    functions: where its delta-V first reaches v0 (or its maximum, when sampling left it short)."""
    a = pulse.from_time_zero()
    dv = delta_v(a, pulse.fs_hz)
    crush, t = dynamic_crush(a, pulse.fs_hz, min(v0, float(dv.max())))
    at = float(np.interp(t, np.arange(dv.size) / pulse.fs_hz, dv))
    return {"delta_v": at, "crush": crush, "stop": float(t)}


# ---- closed forms -----------------------------------------------------------------------------


def test_fits_restate_the_closed_forms():
    v0, C, tm = 15.0, 0.70, 0.075
    f = _features(v0, C, tm)
    esw, asw, tesw = ESW.fit(f), ASW.fit(f), TESW.fit(f)
    assert esw.level_g * G0 == pytest.approx(v0**2 / (2 * C))
    assert esw.duration_ms == pytest.approx(2000 * C / v0)
    assert asw.level_g * G0 == pytest.approx(v0 / tm) and asw.duration_ms == pytest.approx(75)
    assert tesw.initial_g * G0 == pytest.approx(4 * v0 / tm - 6 * C / tm**2)
    assert tesw.final_g * G0 == pytest.approx(6 * C / tm**2 - 2 * v0 / tm)
    hs, hv = Halfsine.fit(f), Haversine.fit(f)
    T = 2 * C / v0
    assert hs.duration_ms == pytest.approx(1000 * T) == hv.duration_ms
    assert hs.peak_g * G0 == pytest.approx(math.pi * v0 / (2 * T))
    assert hv.peak_g * G0 == pytest.approx(2 * v0 / T)
    bsa = BSA.fit(f)
    assert bsa.peak_g * G0 == pytest.approx(2 * v0 / tm)
    assert (0 + bsa.peak_ms + 75) / 3 == pytest.approx(1000 * C / v0)  # centroid of the corners
    twa = TWA.fit(f)
    te, A = twa.rise_ms / 1000, twa.level_g * G0
    assert A * (tm - te / 2) == pytest.approx(v0)  # area
    assert A * (tm**2 / 2 - te**2 / 6) == pytest.approx(C)  # first moment = crush


def test_limits_of_the_zero_initial_shapes():
    tm, v0 = 0.1, 10.0
    # centroid at the middle: the TWA is a square wave, the BSA a symmetric triangle
    mid = _features(v0, v0 * tm / 2, tm)
    assert TWA.fit(mid).rise_ms == pytest.approx(0, abs=1e-2)
    assert BSA.fit(mid).peak_ms == pytest.approx(50)
    # centroid at two thirds: both are the rising triangle; the TESW starts at zero
    late = _features(v0, v0 * 2 * tm / 3, tm)
    assert TWA.fit(late).rise_ms == pytest.approx(100, rel=1e-6)
    assert BSA.fit(late).peak_ms == pytest.approx(100)
    assert TESW.fit(late).initial_g == pytest.approx(0, abs=1e-9)
    # a third: the falling triangle, a TESW that ends at zero; no TWA
    early = _features(v0, v0 * tm / 3, tm)
    assert BSA.fit(early).peak_ms == pytest.approx(0, abs=1e-9)
    assert TESW.fit(early).final_g == pytest.approx(0, abs=1e-9)
    with pytest.raises(ApproximationError, match="no TWA: the centroid is 0.333"):
        TWA.fit(early)
    too_early = _features(v0, v0 * tm / 4, tm)
    for cls in (TESW, BSA):
        with pytest.raises(ApproximationError, match="centroid"):
            cls.fit(too_early)
    # more back-loaded than a triangle: the TESW starts negative and still matches
    back = _features(v0, v0 * 0.75 * tm, tm)
    assert TESW.fit(back).initial_g < 0
    assert _measured(TESW.fit(back).pulse(FS), v0)["crush"] == pytest.approx(0.75, rel=REL)


SHAPES = [
    SquareWave(20.0, 100.0),
    TESW(5.0, 30.0, 80.0),
    TESW(-3.0, 25.0, 90.0),
    TWA(25.0, 30.0, 80.0),
    BSA(30.0, 40.0, 90.0),
    BSA(30.0, 0.0, 90.0),
    Halfsine(25.0, 100.0),
    Haversine(25.0, 100.0),
]


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: f"{s.kind}-{s.describe()}")
def test_sampled_shape_has_its_closed_form_moments(shape):
    m = _measured(shape.pulse(FS), shape.delta_v_mps)
    assert m["delta_v"] == pytest.approx(shape.delta_v_mps, rel=1e-3)
    assert m["crush"] == pytest.approx(shape.crush_m, rel=1e-3)
    assert m["stop"] == pytest.approx(shape.duration_s, abs=1.5 / FS)
    t = np.arange(shape.pulse(FS).n_samples - 200) / FS
    a = shape.accel_g(t) * G0
    assert np.trapezoid(t * a, t) / np.trapezoid(a, t) == pytest.approx(shape.centroid_s, rel=1e-3)
    p = shape.pulse(FS)
    assert p.t0_index == 200 and p.n_samples == 200 + 3000  # 20 ms lead-in, 300 ms
    assert np.all(p.accel_g[0, :200] == 0)


def test_square_wave_fit_gives_the_square_wave_back():
    level, T = V30 / 0.1 / G0, 100.0
    p = SquareWave(level, T).pulse(FS)
    for kind in ("esw", "asw", "tesw", "twa"):
        a = fit(kind, p, cfc=None)
        assert a.duration_ms == pytest.approx(T, rel=REL), kind
    assert fit("esw", p, cfc=None).level_g == pytest.approx(level, rel=REL)
    assert fit("asw", p, cfc=None).level_g == pytest.approx(level, rel=REL)
    tesw = fit("tesw", p, cfc=None)
    assert tesw.initial_g == pytest.approx(level, rel=REL)
    assert tesw.final_g == pytest.approx(level, rel=REL)
    assert fit("twa", p, cfc=None).rise_ms < 1.0
    # CFC60 smears a step by a few ms, and moves area before time zero: the ESW, which
    # matches area and crush, stays within 1 %; the ASW's duration (the stop time) does not
    esw60 = fit("esw", p, cfc=60)
    assert esw60.level_g == pytest.approx(level, rel=0.01)
    assert esw60.duration_ms == pytest.approx(T, rel=0.01)


@pytest.mark.parametrize("cfc", [None, 60])
def test_halfsine_fit_gives_the_halfsine_back(cfc):
    hs = Halfsine.from_delta_v(V30, 0.1)
    back = fit("halfsine", hs.pulse(FS), cfc=cfc)
    assert back.peak_g == pytest.approx(hs.peak_g, rel=REL)
    assert back.duration_ms == pytest.approx(100.0, rel=REL)
    hv = Haversine.from_delta_v(V30, 0.1)
    back = fit("haversine", hv.pulse(FS), cfc=cfc)
    assert back.peak_g == pytest.approx(hv.peak_g, rel=REL)
    assert back.duration_ms == pytest.approx(100.0, rel=REL)


# ---- the primer's worked values (domain.md, kinematics) ----------------------------------------


def _halfsine_rttf_ms(v0: float, T: float = 0.1) -> float:
    """Closed form: d(t) = (A T/pi) (t - (T/pi) sin(pi t/T)), A = pi v0/(2T); bisect d = 127 mm."""
    A = math.pi * v0 / (2 * T)
    lo, hi = 0.0, T
    for _ in range(60):
        t = (lo + hi) / 2
        d = A * T / math.pi * (t - T / math.pi * math.sin(math.pi * t / T))
        lo, hi = (t, hi) if d < 0.127 else (lo, t)
    return 1000 * (lo - 0.030)


# The primer's 8 mph figure (55.0 ms) is 0.25 ms under the closed form (55.25 ms); the others
# agree with it to 0.05 ms.
@pytest.mark.parametrize(
    "mph, rttf_ms, tol", [(30, 20.8, 0.05), (14, 37.6, 0.05), (12, 41.9, 0.05), (8, 55.0, 0.3)]
)
def test_halfsine_worked_values(mph, rttf_ms, tol):
    p = get_pulse(f"halfsine:{mph * MPH * 3.6!r}:100")
    got = summarise(p)["rttf_ms"]
    assert got == pytest.approx(_halfsine_rttf_ms(mph * MPH), abs=0.02)
    assert got == pytest.approx(rttf_ms, abs=tol)
    if mph == 30:
        t = time_to_displacement(p.from_time_zero(), p.fs_hz, 127.0)
        assert 1000 * t == pytest.approx(50.8, abs=0.05)


def test_square_wave_worked_value():
    """13.5 ms is the square wave's closed form, sqrt(2 * 0.127 m * T / v0) - 30 ms, filtered
    or not: CFC60 rounds the step's corner and moves part of it before time zero, and the
    travel integrates from the rest before time zero (it read 13.9 ms from time zero: late)."""
    p = get_pulse(f"square:{V30 * 3.6!r}:100")
    assert summarise(p, cfc=None)["rttf_ms"] == pytest.approx(13.5, abs=0.05)
    assert 1000 * (math.sqrt(2 * 0.127 * 0.1 / V30) - 0.030) == pytest.approx(13.5, abs=0.05)
    assert summarise(p)["rttf_ms"] == pytest.approx(13.5, abs=0.05)


# ---- fits of real and library pulses ----------------------------------------------------------


def _check_matches(pulse, infeasible=()):
    f = pulse_features(pulse)
    assert f.tc_s == pytest.approx(f.crush_m / f.v0_mps, rel=REL)  # C = v0 tc
    want = {"delta_v": f.v0_mps, "crush": f.crush_m, "stop": f.tm_s}
    for kind, cls in KINDS.items():
        if kind in infeasible:
            with pytest.raises(ApproximationError, match="centroid"):
                cls.fit(f)
            continue
        approx = cls.fit(f)
        got = _measured(approx.pulse(f.fs_hz), approx.delta_v_mps)
        for m in cls.matches:
            assert got[m] == pytest.approx(want[m], rel=REL), (pulse.meta.name, kind, m)
    return f


@pytest.mark.parametrize(
    "name, infeasible",
    [
        ("frontal-30mph", ()),
        ("frontal-8mph", ()),
        ("odb40-25mph", ()),
        ("car-to-car-30mph", ()),  # its delta-V never reaches the closing speed
        ("pole-20mph", ("twa", "bsa")),  # centroid 0.73 of tm: more back-loaded than a triangle
        ("underride-30mph", ("twa", "bsa")),
    ],
)
def test_library_pulses_matched(name, infeasible):
    f = _check_matches(get_pulse(name), infeasible)
    assert f.v0_basis == ("maximum delta-V" if name.startswith("car-to-car") else "impact speed")


def test_nhtsa_10146_matched(nhtsa_dir):
    f = _check_matches(get_pulse(nhtsa_dir / "v10146.093"))
    assert f.v0_mps * 3.6 == pytest.approx(57.09)
    assert f.crush_m * 1000 == pytest.approx(752, abs=2)
    assert f.tm_s * 1000 == pytest.approx(74.3, abs=0.2)


def test_source_figures_are_summarise_s():
    p = get_pulse("frontal-30mph")
    s, mine = summarise(p), source_figures(pulse_features(p))
    assert mine["rttf_ms"] == pytest.approx(s["rttf_ms"])
    assert mine["delta_v_kmh_at_ms"] == pytest.approx(s["delta_v_kmh_at_ms"])
    assert mine["dynamic_crush_mm"] == pytest.approx(s["dynamic_crush_mm"])
    assert mine["t_dynamic_crush_ms"] == pytest.approx(s["t_dynamic_crush_ms"])


# ---- each fit inverts its own sampled shape (hypothesis) ---------------------------------------

# durations on the 10 kHz grid, so the shape's end falls on a sample as a test pulse's would
durations = st.integers(400, 2000).map(lambda k: k / 10)
levels = st.floats(2.0, 60.0)


def _inverts(shape, rel=REL, abs_ms=0.15):
    back = type(shape).fit(pulse_features(shape.pulse(FS), cfc=None))
    scale = max(abs(v) for k, v in shape.params().items() if k.endswith("_g"))
    for k, v in shape.params().items():
        if k == "kind" or v is None:
            continue
        got = back.params()[k]
        if k.endswith("_g"):
            assert got == pytest.approx(v, abs=rel * scale), k
        elif k.endswith("_ms"):
            assert got == pytest.approx(v, rel=rel, abs=abs_ms), k


@settings(max_examples=25, deadline=None)
@given(st.sampled_from(["asw", "esw"]), levels, durations)
def test_square_waves_invert(kind, level, duration):
    _inverts(KINDS[kind](level, duration))


@settings(max_examples=25, deadline=None)
@given(levels, levels, durations)
def test_tesw_inverts(a0, a1, duration):
    _inverts(TESW(a0, a1, duration))


@settings(max_examples=25, deadline=None)
@given(levels, st.floats(0.05, 0.8), durations)
def test_twa_inverts(level, rise, duration):
    _inverts(TWA(level, rise * duration, duration))


@settings(max_examples=25, deadline=None)
@given(levels, st.floats(0.02, 0.98), durations)
def test_bsa_inverts(peak, at, duration):
    _inverts(BSA(peak, at * duration, duration))


@settings(max_examples=25, deadline=None)
@given(st.sampled_from([Halfsine, Haversine]), levels, durations)
def test_harmonic_pulses_invert(cls, peak, duration):
    _inverts(cls(peak, duration))


# ---- names, options and errors ------------------------------------------------------------------


def test_names_resolve_through_get_pulse():
    p = get_pulse("approx:esw:frontal-30mph")
    assert p.meta.name == "approx:esw:frontal-30mph" and p.meta.kind == "approximation/esw"
    assert p.meta.expected == "must-fire" and p.fs_hz == FS
    assert p.meta.impact_speed_kmh == pytest.approx(48.28, abs=0.01)
    nested = get_pulse("approx:halfsine:approx:bsa:frontal-30mph")
    assert nested.meta.kind == "approximation/halfsine"
    sled = get_pulse("haversine:40:90", fs_hz=2000.0)
    assert sled.fs_hz == 2000.0 and sled.meta.kind == "sled/haversine"
    assert _measured(sled, 40 / 3.6)["delta_v"] * 3.6 == pytest.approx(40, rel=REL)
    assert parse_name("approx:twa:x.csv").source == "x.csv"
    assert parse_name("halfsine:48.3:100").pulse_kind == "sled/halfsine"
    assert not is_approximation_name("frontal-30mph") and not is_approximation_name("a/b:c.csv")
    with pytest.raises(InputOptionError, match="--units"):
        get_pulse("halfsine:48:100", units="g")
    with pytest.raises(ApproximationError, match="takes only"):
        get_pulse("halfsine:48:100", speed_kmh=3)


def test_constructors_refuse_bad_numbers():
    for bad in (
        lambda: ESW(float("nan"), 100),
        lambda: ESW(-1, 100),
        lambda: Halfsine(20, 0),
        lambda: TWA(20, 120, 100),
        lambda: BSA(20, -1, 100),
        lambda: SquareWave(20, 100).pulse(0),
        lambda: SquareWave(20, 100).pulse(FS, duration_ms=50),
        lambda: fit("nope", get_pulse("hammer")),
    ):
        with pytest.raises(ApproximationError):
            bad()
    assert issubclass(ApproximationError, AcuError)


@pytest.mark.parametrize(
    "name",
    [
        "approx:nope:frontal-30mph",
        "approx:esw:",
        "approx:esw:no-such-pulse",
        "approx:bsa:pole-20mph",
        "halfsine:48",
        "halfsine:48:100:3",
        "halfsine:nan:100",
        "halfsine:inf:100",
        "halfsine:-5:100",
        "haversine:48:abc",
        "square:48:0",
        "square:400:100",
    ],
)
def test_bad_names_are_one_line_errors(name, capsys):
    assert main(["show", name]) == 2
    err = capsys.readouterr().err
    assert err.startswith("acu show: error: ") and err.count("\n") == 1, err


# ---- the command line ---------------------------------------------------------------------------


def test_show_approximations_table(capsys):
    assert main(["show", "pole-20mph", "--approximations"]) == 0
    out = capsys.readouterr().out
    assert "approximations (Huang ch. 2), fitted at CFC60" in out
    for kind in KINDS:
        assert f"\n    {kind} " in out
    assert "twa       cannot match: pole-20mph: no TWA" in out


def test_show_approximations_json(acu_json):
    s = acu_json("show", "frontal-30mph", "--approximations", "--json")
    r = s["approximations"]
    assert r["features"]["v0_kmh"] == pytest.approx(48.28, abs=0.01)
    assert set(r["approximations"]) == set(KINDS)
    esw = r["approximations"]["esw"]
    assert esw["parameters"]["kind"] == "esw" and esw["matches"] == ["delta_v", "crush"]
    assert abs(esw["errors"]["dynamic_crush_mm"]) < 0.005 * r["features"]["dynamic_crush_mm"]
    assert set(esw["errors"]["delta_v_kmh_at_ms"]) == {"10", "15", "20", "30"}
    assert r["approximations"]["bsa"]["parameters"]["rise_slope_g_per_ms"] > 0


def test_run_an_approximation_as_a_sled_pulse(acu_json):
    out = acu_json("run", "approx:halfsine:frontal-30mph", "--json")
    assert out["pulse"] == "approx:halfsine:frontal-30mph"
    assert out["deployed"]


@settings(max_examples=200, deadline=None)
@given(r=st.floats(0.49, 0.51) | st.floats(0.66, 0.67) | st.floats(0.32, 0.34))
def test_property_a_centroid_ratio_outside_its_range_never_prints_as_its_bound(r):
    """ "the centroid is 0.500 of the time of dynamic crush; ... needs 0.500 .. 0.667" for
    0.49995 (helper 38): the ratio is printed with as many decimals as keep it on its side of
    the bound it misses."""
    from sensing.approximations import _ratio

    for lo, hi in ((0.5, 2 / 3), (1 / 3, 2 / 3)):
        shown = float(_ratio(r, (lo, hi)))
        if r < lo:
            assert shown < lo
        if r > hi:
            assert shown > hi
