"""The reference decision and the default calibration's claims, run on the whole library."""

import numpy as np
import pytest

from sensing import library_pulse, load_pulse
from sensing.analysis import summarise
from sensing.calibration import (
    Calibration,
    calibration_from_dict,
    load_calibration,
    loads_calibration,
)
from sensing.discriminator import discriminate, discriminate_pulse, lindley
from sensing.errors import CalibrationError
from sensing.library import LIBRARY
from sensing.sensor import central_only

# The default calibration's stated claims (README, closing note): every must-fire library event
# fires no later than its RTTF and no must-not-fire event fires.


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


@pytest.fixture(scope="module")
def library_results(cal):
    out = {}
    for name, e in LIBRARY.items():
        p = e.pulse()
        out[name] = (e.expected, discriminate_pulse(p, cal), summarise(p)["rttf_ms"])
    return out


def test_default_calibration_claims_on_the_whole_library(library_results):
    assert len(library_results) == len(LIBRARY) >= 30
    for name, (expected, d, rttf) in library_results.items():
        if expected == "must-fire":
            assert d.deployed, f"{name}: missed"
            assert d.ttf_ms <= rttf, f"{name}: TTF {d.ttf_ms} > RTTF {rttf:.1f}"
        elif expected == "must-not-fire":
            assert not d.deployed, f"{name}: inadvertent fire at {d.ttf_ms} ms"


def test_nhtsa_10146_fires_before_rttf_unbelted(cal, nhtsa_dir):
    for ch in ("093", "094"):
        p = load_pulse(nhtsa_dir / f"v10146.{ch}")
        d = discriminate_pulse(p, cal, belted=False)
        rttf = summarise(p)["rttf_ms"]
        assert d.deployed and d.ttf_ms <= rttf, (ch, d.ttf_ms, rttf)


def test_belted_thresholds_are_higher(cal):
    assert all(
        b >= u for b, u in zip(cal.belted.mwa_table_g, cal.unbelted.mwa_table_g, strict=True)
    )
    p = library_pulse("frontal-20mph")
    u = discriminate_pulse(p, cal, belted=False)
    b = discriminate_pulse(p, cal, belted=True)
    assert u.deployed and (not b.deployed or b.ttf_ms >= u.ttf_ms)
    assert u.stages["pretensioner"] is None  # pretensioners only for a buckled seat


def test_stages_and_latching(cal):
    d = discriminate_pulse(library_pulse("frontal-35mph"), cal)
    assert d.stages["first"] == d.fire_index
    assert d.stages["second"] is not None and d.stages["second"] > d.stages["first"]
    assert d.ms_from_wake(d.fire_index) < d.ttf_ms  # wake-up comes after first contact
    # latched: once fired, the event does not reset
    assert d.events[-1][1] == len(d.traces["awake"]) - 1


def test_invalid_data_is_never_fired_on(cal):
    p = library_pulse("frontal-35mph")
    from sensing import sample

    s = sample(p)
    valid = np.ones(s.n_samples, dtype=bool)
    valid[s.t0_index :] = False
    d = discriminate(s.accel_g, s.fs_hz, cal, t0_index=s.t0_index, valid=valid)
    assert not d.deployed


def test_wake_and_reset_on_a_quiet_signal(cal):
    fs = cal.module.fs_hz
    x = np.zeros(2000)
    x[100:110] = 5.0  # a bump wakes the algorithm, then it resets when quiet
    x[1500:1510] = 5.0
    d = discriminate(x, fs, cal)
    assert not d.deployed and len(d.events) == 2
    assert d.events[0][1] < 1500


def test_lindley_matches_a_loop():
    rng = np.random.default_rng(3)
    inc = rng.normal(size=500)
    s, out = 0.0, []
    for v in inc:
        s = max(0.0, s + v)
        out.append(s)
    np.testing.assert_allclose(lindley(inc), out, atol=1e-9)


def test_one_threshold_changes_the_decision(cal):
    """A test that cannot pass by construction: raising the stiff threshold of the path that
    fires frontal-30mph (soft then stiff) moves its TTF; the result depends on the calibration."""
    p = library_pulse("frontal-30mph")
    p = central_only(p)  # STS fires it
    d0 = discriminate_pulse(p, cal)
    assert d0.paths["sts"] == d0.fire_index
    stiff = min(cal.unbelted.sts_stiff_g * 3, 40.0)
    d1 = discriminate_pulse(p, cal.with_threshold("unbelted", sts_stiff_g=stiff))
    assert d1.ttf_ms is None or d1.ttf_ms > d0.ttf_ms


# ---- calibration file -------------------------------------------------------------------------


def test_toml_round_trip(cal, tmp_path):
    path = tmp_path / "c.toml"
    cal.save(path)
    again = load_calibration(path)
    assert again == cal and again.sha256() == cal.sha256()


@pytest.mark.parametrize(
    ("mutate", "key"),
    [
        (lambda d: d["wakeup"].__setitem__("threshold_g", "high"), "wakeup.threshold_g"),
        (lambda d: d["wakeup"].__setitem__("threshold_g", -1.0), "wakeup.threshold_g"),
        (
            lambda d: d["thresholds"]["unbelted"].__setitem__("bit_dv_kmh", float("nan")),
            "thresholds.unbelted.bit_dv_kmh",
        ),
        (
            lambda d: d["thresholds"]["belted"].pop("red_e0_j_per_kg"),
            "thresholds.belted.red_e0_j_per_kg",
        ),
        (lambda d: d["mwa"].__setitem__("colour", "red"), "mwa.colour"),
        (lambda d: d.pop("safing"), "safing"),
        (lambda d: d["few"].__setitem__("n_terms", 2.5), "few.n_terms"),
        (lambda d: d["mwa"].__setitem__("enabled", 1), "mwa.enabled"),
        (
            lambda d: d["thresholds"]["unbelted"].__setitem__("mwa_table_g", [1.0, 2.0]),
            "thresholds.unbelted.mwa_table_g",
        ),
        (
            lambda d: d["mwa"].__setitem__("dv_breakpoints_kmh", [0, 1, 1, 2, 3, 4, 5]),
            "mwa.dv_breakpoints_kmh",
        ),
        (lambda d: d["thresholds"].__setitem__("child", {}), "thresholds.child"),
    ],
)
def test_bad_calibration_names_the_key(cal, mutate, key):
    d = cal.to_dict()
    mutate(d)
    with pytest.raises(CalibrationError) as e:
        calibration_from_dict(d)
    assert e.value.key == key


def test_bad_toml_text():
    with pytest.raises(CalibrationError, match="not valid TOML"):
        loads_calibration("[wakeup\nthreshold_g = 3")


def test_disabling_every_path_never_fires(cal):
    off = cal.only_paths()
    assert not discriminate_pulse(library_pulse("frontal-35mph"), off).deployed
    with pytest.raises(ValueError, match="unknown paths"):
        cal.only_paths("mwa", "radar")


def test_default_constructor_is_valid():
    calibration_from_dict(Calibration().to_dict())
