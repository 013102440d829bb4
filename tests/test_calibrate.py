"""The calibration search's machinery (requirement, score, case families, searched parameters,
belted classes, leave-one-family-out) and the shipped calibration's claims on its own case set
(`docs/calibration.md` lists the margins)."""

import typing
from dataclasses import fields

import numpy as np
import pytest

import sensing.calibrate as calibrate
from sensing.calibrate import (
    SEARCH_BOUNDS,
    SEARCHED,
    SHARED,
    _corner_case,
    _params,
    _requirement,
    _search,
    _set,
    leave_one_family_out,
    library_cases,
    lofo_families,
    margin_report,
    margins,
    monotone_table,
    multimass_cases,
    nhtsa_cases,
    outcome,
    required_margin_ms,
    score_margins,
    single_mass_cases,
)
from sensing.calibration import Calibration, Thresholds, load_calibration
from sensing.kinematics import MPH, required_time_to_fire
from sensing.library import LIBRARY, expected_class_belted
from sensing.multimass_library import MULTIMASS

# what the shipped calibration does not do in time on the single-mass and NHTSA cases, corners
# included (README: Known limits): a fire, a late fire or a miss
KNOWN_CORNER_FAILURES: set[str] = set()  # the previous calibration fired frontal-8mph@corner
SINGLE_MASS_FAMILIES = {
    "frontal",
    "angular30",
    "odb40",
    "pole",
    "car-to-car",
    "underride",
    "abuse",
}


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


def _mph(mph):
    return mph * MPH * 3.6


# ---- the requirement and the score ----------------------------------------------------------


def _half_sine(mph, ms=100.0, fs=10_000.0):
    v0 = mph * MPH
    t = np.arange(int(ms * fs / 1000)) / fs
    peak = v0 * np.pi / (2 * ms / 1000) / 9.80665
    return peak * np.sin(np.pi * t / (ms / 1000)), fs


def test_required_margin_is_ten_percent_of_rttf_with_a_2_ms_floor():
    # the primer's worked values: 30 mph half-sine of 100 ms -> RTTF 20.8 ms; 14 mph -> 37.6 ms
    a, fs = _half_sine(30)
    rttf = 1000 * required_time_to_fire(a, fs)
    assert rttf == pytest.approx(20.8, abs=0.1)
    assert required_margin_ms(rttf) == pytest.approx(0.1 * rttf)
    a, fs = _half_sine(14)
    assert required_margin_ms(1000 * required_time_to_fire(a, fs)) == pytest.approx(3.76, abs=0.01)
    # 30 mph square wave of 100 ms -> RTTF 13.5 ms: 10 % is 1.35 ms, below the floor
    sq = np.full(1000, 30 * MPH / 0.1 / 9.80665)
    rttf = 1000 * required_time_to_fire(sq, 10_000.0)
    assert rttf == pytest.approx(13.5, abs=0.1)
    assert required_margin_ms(rttf) == 2.0
    assert required_margin_ms(20.0) == 2.0 and required_margin_ms(19.9) == 2.0


def test_must_fire_margin_is_scored_against_the_requirement(cal):
    (case,) = [c for c in single_mass_cases(cal, corners=False) if c.name == "frontal-30mph"]
    assert case.required_ms == pytest.approx(required_margin_ms(case.rttf_ms))
    ((_, m, d),) = margins(cal, [case])
    assert d.deployed
    assert m == pytest.approx((case.rttf_ms - d.ttf_ms - case.required_ms) / 10.0)


def test_score_orders_nominal_before_corner_before_total():
    nominal = np.array([False, False, True, True])
    one_nominal_short = score_margins(np.array([-0.01, 1.0, 1.0, 1.0]), nominal)
    two_corners_short = score_margins(np.array([1.0, 1.0, -5.0, -5.0]), nominal)
    assert two_corners_short > one_nominal_short  # no corner is bought with a nominal case
    one_corner_short = score_margins(np.array([0.0, 0.0, -9.0, 0.0]), nominal)
    assert one_corner_short > two_corners_short
    # equal counts: the smaller total shortfall wins, then the smallest margin, then the mean
    a = score_margins(np.array([-0.1, 1.0, -0.1, 0.0]), nominal)
    b = score_margins(np.array([-0.3, 3.0, -0.1, 0.0]), nominal)
    assert a > b
    c = score_margins(np.array([0.5, 0.5, 0.5, 0.5]), nominal)
    d = score_margins(np.array([0.2, 2.0, 2.0, 2.0]), nominal)
    assert c > d and c[:3] == d[:3]
    assert score_margins(np.array([0.5, 0.6]), [False, False]) > score_margins(
        np.array([0.5, 0.5]), [False, False]
    )


# ---- cases ----------------------------------------------------------------------------------


def _family_by_name(name, expected_kind):
    if name.startswith("nhtsa"):
        return "nhtsa"
    if name.startswith("mm-"):
        if "-into-" in name:
            return "mm-vehicle-to-vehicle"
        if name.startswith("mm-fit"):
            return "mm-fit"
        return next(f"mm-{f}" for f in ("small-car", "midsize", "large-suv") if f in name)
    return "abuse" if expected_kind.startswith("abuse") else expected_kind


def test_every_case_has_its_family_and_every_classed_entry_is_in(cal):
    kinds = {e.name: e.kind for e in LIBRARY.values()}
    for belted in (False, True):
        cases = library_cases(cal, corners=True, belted=belted)
        for c in cases:
            kind = kinds.get(c.base, c.base.rsplit("-", 1)[0])
            assert c.family == _family_by_name(c.base, kind), c.name
            assert c.expected in ("must-fire", "must-not-fire")
            assert c.corner == c.name.endswith("@corner")
        names = {c.name for c in cases}
        for e in MULTIMASS.values():  # the multi-mass families' requirement cases, no others
            if not belted:
                assert (e.name in names) == (e.expected != "may-fire"), e.name
        assert {c.family for c in cases} >= SINGLE_MASS_FAMILIES | {
            "mm-small-car",
            "mm-midsize",
            "mm-large-suv",
            "mm-vehicle-to-vehicle",
            "mm-fit",
        }
    assert "abuse" not in lofo_families(cases)


def test_multimass_corner_is_the_sensor_only(cal):
    nom, corner = multimass_cases(cal, names={"mm-midsize-30mph"})
    assert corner.name == "mm-midsize-30mph@corner" and corner.family == "mm-midsize"
    assert corner.rttf_ms == nom.rttf_ms  # the same pulse: no speed or stiffness moved
    assert not np.array_equal(corner.sampled.accel_g, nom.sampled.accel_g)


def test_corner_keeps_the_class_and_requirement_of_its_speed(cal):
    calls = []

    def maker(e):
        def make(speed=1.0, stiffness=1.0):
            calls.append((e.name, speed, stiffness))
            return e.pulse(speed_kmh=e.speed_kmh * speed, stiffness=stiffness)

        return make

    def corner(name, expected, belted=False, held=True):
        e = LIBRARY[name]
        _corner_case(cal, name, expected, maker(e), True, e.kind, e.speed_kmh, "", belted, held)

    corner("frontal-8mph", "must-not-fire", held=False)
    corner("frontal-30mph", "must-fire")
    # belted: 16 mph slower would be may-fire, 30 mph slower no longer held to the margin
    corner("frontal-16mph", "must-fire", belted=True, held=False)
    corner("frontal-30mph", "must-fire", belted=True)
    corner("frontal-35mph", "must-fire", belted=True)
    # 8 mph faster would be may-fire: only stiffness moves; 30 mph goes 5 % slower and softer
    assert calls == [
        ("frontal-8mph", 1.0, 1.1),
        ("frontal-30mph", 0.95, 0.9),
        ("frontal-16mph", 1.0, 0.9),
        ("frontal-30mph", 1.0, 0.9),
        ("frontal-35mph", 0.95, 0.9),
    ]


def test_belted_classes_at_8_12_16_30_mph():
    for kind in ("frontal", "angular30", "underride"):
        assert expected_class_belted(kind, _mph(8)) == "must-not-fire"
        assert expected_class_belted(kind, _mph(8.2)) == "may-fire"
        assert expected_class_belted(kind, _mph(12)) == "may-fire"
        assert expected_class_belted(kind, _mph(15.9)) == "may-fire"
        assert expected_class_belted(kind, _mph(16)) == "must-fire"
        assert expected_class_belted(kind, _mph(30)) == "must-fire"
    assert expected_class_belted("pole", _mph(16)) == "may-fire"  # pole: 20 mph, as unbelted
    assert expected_class_belted("pole", _mph(20)) == "must-fire"
    assert expected_class_belted("car-to-car", _mph(30)) == "may-fire"  # BEV 15 mph
    assert expected_class_belted("car-to-car", _mph(32)) == "must-fire"
    assert expected_class_belted("abuse/hammer", 0.0) == "must-not-fire"
    # only belted must-fire of >= 30 mph BEV is held to the margin; unbelted every must-fire
    assert _requirement("frontal", _mph(16), True) == ("must-fire", False)
    assert _requirement("frontal", _mph(29.9), True) == ("must-fire", False)
    assert _requirement("frontal", _mph(30), True) == ("must-fire", True)
    assert _requirement("car-to-car", _mph(50), True) == ("must-fire", False)  # BEV 25 mph
    assert _requirement("frontal", _mph(14), False) == ("must-fire", True)


def test_belted_multimass_classes_follow_their_bev(cal):
    cases = {c.name: c for c in multimass_cases(cal, corners=False, belted=True)}
    assert "mm-midsize-12mph" not in cases and cases["mm-midsize-8mph"].expected == "must-not-fire"
    assert cases["mm-midsize-16mph"].required_ms == 0.0  # must fire by RTTF
    assert cases["mm-midsize-30mph"].required_ms > 0.0  # held to the margin
    # equal masses at 40 mph closing: 20 mph each, belted must-fire by RTTF
    assert cases["mm-midsize-into-midsize-40mph-struck"].required_ms == 0.0
    assert "mm-midsize-into-midsize-30mph-struck" not in cases  # 15 mph: belted may-fire
    assert "mm-fit-7292-striking" not in cases  # the library's own may-fire judgement


# ---- what is searched -----------------------------------------------------------------------


def test_searched_holds_every_float_threshold():
    hints = typing.get_type_hints(Thresholds)
    th = Thresholds()
    expected = []
    for f in fields(Thresholds):
        if hints[f.name] is float:
            expected.append(f.name)
        elif typing.get_origin(hints[f.name]) is tuple:
            expected += [f"{f.name}[{i}]" for i in range(len(getattr(th, f.name)))]
    assert expected and sorted(SEARCHED) == sorted(expected)
    cal = Calibration()
    params = _params(cal)
    # every threshold of an enabled path (and the guard's) is moved, a disabled path's is not
    on = {n for n in SEARCHED if (p := calibrate._path_of(n)) is None or cal.section(p).enabled}
    assert on <= set(params)
    only_mwa = _params(cal.only_paths("mwa"))
    assert {n for n in SEARCHED if n.startswith(("mwa_", "guard_"))} <= set(only_mwa)
    assert not any(n.startswith(("red_", "few_", "bit_", "sts_")) for n in only_mwa)
    assert {f"{a}.{b}" for a, b in SHARED} <= set(params)
    assert not any("." in n for n in _params(cal, "belted"))  # belted: thresholds only


def test_table_moves_stay_non_increasing_and_in_bounds():
    cal = monotone_table(Calibration())
    t = cal.unbelted.mwa_table_g
    assert all(b <= a for a, b in zip(t, t[1:], strict=False))
    up = _set(cal, "mwa_table_g[3]", 100.0)  # clipped by its left neighbour
    assert up.unbelted.mwa_table_g[3] == t[2]
    down = _set(cal, "mwa_table_g[3]", 0.0)  # clipped by its right neighbour
    assert down.unbelted.mwa_table_g[3] == t[4]
    lo, hi = SEARCH_BOUNDS["wakeup.threshold_g"]
    assert _set(cal, "wakeup.threshold_g", 50.0).wakeup.threshold_g == hi
    assert (
        _set(cal, "sts_plateau_g", 0.01).unbelted.sts_plateau_g == SEARCH_BOUNDS["sts_plateau_g"][0]
    )
    belted = _set(cal, "bit_dv_kmh", 30.0, "belted")
    assert belted.belted.bit_dv_kmh == 30.0 and belted.unbelted == cal.unbelted


# ---- leave one family out -------------------------------------------------------------------

TINY = ("frontal-8mph", "frontal-30mph", "pole-8mph", "pole-25mph", "door-slam")


@pytest.fixture(scope="module")
def tiny(cal):
    return [c for c in single_mass_cases(cal, corners=False) if c.name in TINY]


def test_lofo_searches_without_the_held_out_family(cal, tiny, monkeypatch):
    seen = []
    real = calibrate.score

    def spy(c, cases, belted=False):
        seen.append(frozenset(x.family for x in cases))
        return real(c, cases, belted)

    monkeypatch.setattr(calibrate, "score", spy)
    res = leave_one_family_out(cal, tiny, max_rounds=1, restarts=0, log=lambda _: None)
    assert list(res) == ["frontal", "pole"]  # abuse is never held out
    assert set(seen) == {frozenset({"pole", "abuse"}), frozenset({"frontal", "abuse"})}
    for fam, r in res.items():
        assert {c.family for c, _, _ in r.held_out} == {fam}
        assert len(r.held_out) == sum(c.family == fam for c in tiny)
    again = leave_one_family_out(cal, tiny, max_rounds=1, restarts=0, log=lambda _: None)
    assert all(again[f].calibration == res[f].calibration for f in res)  # deterministic
    md = margin_report(cal, tiny, tiny, res)
    assert "## Leave one family out" in md and "## Belted" in md
    assert "| frontal-30mph | frontal | must-fire |" in md


def test_belted_search_moves_only_the_belted_thresholds(cal, tiny):
    best, _ = _search(cal, tiny, 1, 0, 1, lambda _: None, "belted")
    assert best.unbelted == cal.unbelted
    for sec, f in SHARED:
        assert getattr(getattr(best, sec), f) == getattr(getattr(cal, sec), f)


# ---- the shipped calibration ----------------------------------------------------------------


def test_shipped_calibration_fires_in_time_on_the_single_mass_cases(cal, nhtsa_dir):
    cases = single_mass_cases(cal) + nhtsa_cases(cal)
    assert sum(c.family == "nhtsa" for c in cases) == 4  # both 10146 channels, with corners
    res = margins(cal, cases)
    failed = {
        c.name
        for c, (_, _, d) in zip(cases, res, strict=True)
        if outcome(c, d, cal).verdict in ("late", "missed", "FIRED")
    }
    assert failed == KNOWN_CORNER_FAILURES


def test_a_hard_failure_is_never_bought_with_margins():
    """A misuse fire (or a late must-fire) ranks below any number of thin margins; with the
    satellite before its central-only fallback; the fallback tier counts apart (its late case
    is not also a shortfall of the main set)."""
    nominal = np.array([False, False, False, False])
    one_fire = score_margins(np.array([-5.0, 1.0, 1.0, 1.0]), nominal, np.array([1, 0, 0, 0]))
    three_thin = score_margins(np.array([-0.1, -0.1, -0.1, 1.0]), nominal)
    assert three_thin > one_fire
    fb = np.array([False, False, False, True])
    fallback_late = score_margins(
        np.array([1.0, 1.0, 1.0, -1.0]), nominal, np.array([0, 0, 0, 1]), fb
    )
    assert fallback_late > one_fire  # the module with its satellite comes first
    assert fallback_late < score_margins(np.array([1.0, 1.0, 1.0, 1.0]), nominal, None, fb)
    assert fallback_late[3] == 0 and fallback_late[5] == 0.0  # not a main-set shortfall


def test_a_belted_threshold_is_never_easier_than_the_unbelted_one(cal):
    """The belt switches to harder thresholds only: a belted move below an unbelted threshold
    stops at it, and a guard limit (easier when raised) stops at the unbelted one from above."""
    from sensing.calibrate import _set, get_param

    u = cal.unbelted
    low = _set(cal, "sts_stiff_g", 0.6, "belted")
    assert get_param(low.belted, "sts_stiff_g") == u.sts_stiff_g
    guard = _set(cal, "guard_base_g", 5000.0, "belted")
    assert get_param(guard.belted, "guard_base_g") == u.guard_base_g
    raised = _set(cal, "sts_max_dv_kmh", 100.0, "belted")  # easier when raised
    assert get_param(raised.belted, "sts_max_dv_kmh") == u.sts_max_dv_kmh


# ---- the central-only fallback ----------------------------------------------------------------

# what the shipped calibration's central-only fallback fires that it must not (docs/calibration.md
# lists them; README: Known limits): where the satellite judges, the MWA table is doubled and the
# STS path asks its rise, so the module with its satellite keeps these quiet
KNOWN_FALLBACK_FIRES = {
    "mm-small-car-8mph@central",
    "mm-small-car-8mph@central@corner",
    "mm-midsize-8mph@central",
    "mm-midsize-8mph@central@corner",
    "mm-large-suv-8mph@central",
    "mm-large-suv-8mph@central@corner",
    "mm-small-car-into-large-suv-20mph-struck@central",
    "mm-small-car-into-large-suv-20mph-struck@central@corner",
    "mm-large-suv-into-small-car-20mph-striking@central",
    "mm-large-suv-into-small-car-20mph-striking@central@corner",
    "pothole@central@corner",
}


def test_the_fallback_runs_every_must_not_fire_case_and_its_corner_without_the_satellite(cal):
    """A must-not-fire case is run central-only, nominal and corner, not assumed quiet (the
    module with its satellite scales the MWA table up and asks the STS rise: its fallback is
    the easier calibration); a must-fire case's nominal only, by RTTF."""
    cases = single_mass_cases(cal) + multimass_cases(cal)
    fallback = calibrate.central_only_cases(cases)
    names = {c.name for c in fallback}
    for c in cases:
        if c.sampled.upfront is None or c.expected == "may-fire":
            continue
        if c.expected == "must-not-fire":
            want = f"{c.base}@central" + ("@corner" if c.corner else "")
            assert want in names, c.name
        elif not c.corner:
            assert f"{c.name}@central" in names
    assert len(names) == len(fallback)  # one copy a case
    for c in fallback:
        assert c.fallback and c.sampled.upfront is None and c.required_ms == 0.0
        assert c.corner == c.name.endswith("@corner")
        assert c.expected != "may-fire" and not (c.corner and c.expected == "must-fire")
    res = margins(cal, fallback)
    fired = {c.name for c, (_, _, d) in zip(fallback, res, strict=True) if d.deployed}
    fired &= {c.name for c in fallback if c.expected == "must-not-fire"}
    assert fired == KNOWN_FALLBACK_FIRES
    # the score counts them in the fallback tier, the report lists them
    s = calibrate.score(cal, fallback)
    late = sum(
        outcome(c, d, cal).verdict in ("late", "missed")
        for c, (_, _, d) in zip(fallback, res, strict=True)
    )
    assert s[:3] == (0, 0, -(len(KNOWN_FALLBACK_FIRES) + late))
    md = margin_report(cal, fallback)
    assert "| mm-small-car-8mph@central | mm-small-car | must-not-fire |" in md
    assert "* mm-small-car-8mph@central (FIRED, corner FIRED)" in md
    assert "| frontal-8mph@central | frontal | must-not-fire | 56.6 | no fire |" in md
