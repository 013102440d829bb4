"""``acu show --algorithms`` on a frontal pulse: each path against its threshold.

A path that did not cross said "not crossed" only (helper 32): an engineer could not tell a
path at 0.95 of its threshold from one at 0.1. Each now says how near it came, where a fire
was possible (safing armed, awake, the guard open): ``sensing.calibrate.path_closeness``, the
closeness the calibration search scores (its largest entry is ``closeness``).
"""

from __future__ import annotations

import numpy as np
import pytest

from acu.algorithms_view import algorithms_report
from acu.commands.show import _path_text, format_algorithms
from sensing.analysis import get_pulse
from sensing.calibrate import closeness, path_closeness
from sensing.calibration import load_calibration
from sensing.discriminator import discriminate_pulse

PULSES = ("frontal-8mph", "frontal-30mph", "deer", "rough-road", "pole-20mph", "underride-30mph")


@pytest.mark.parametrize("name", PULSES)
def test_closeness_is_the_largest_path_s(name):
    cal = load_calibration()
    d = discriminate_pulse(get_pulse(name), cal, False)
    peaks = path_closeness(d, cal.thresholds(False), cal)
    assert closeness(d, cal.thresholds(False), cal) == max(r for r, _ in peaks.values())


@pytest.mark.parametrize("name", PULSES)
def test_the_mwa_peak_is_a_brute_force_scan_s(name):
    """The MWA entry against a scan of every sample where a fire was possible."""
    cal = load_calibration()
    d = discriminate_pulse(get_pulse(name), cal, False)
    t = d.traces
    r, k = path_closeness(d, cal.thresholds(False), cal)["mwa"]
    best, at = -np.inf, -1
    for i in range(t["mwa_g"].size):
        possible = t["armed"][i] > 0 and t["awake"][i] > 0
        possible = possible and not t["guard_excess_g"][i] > t["guard_limit_g"][i]
        if possible and t["mwa_g"][i] / t["mwa_thr_g"][i] > best:
            best, at = t["mwa_g"][i] / t["mwa_thr_g"][i], i
    assert (r, k) == (best, at)


def test_a_path_that_did_not_cross_says_how_near_it_came(capsys):
    """The deer (must-not-fire): its upfront path came closest, 0.85 of its threshold (the
    calibration report's figure), at the sample the JSON names."""
    a = algorithms_report(get_pulse("deer"), None, False, None)
    ufs = a["paths"]["ufs"]
    assert not ufs["fired"] and ufs["closest_ratio"] == pytest.approx(0.85, abs=0.005)
    text = format_algorithms(a)
    want = f"path ufs            not crossed: at most {ufs['closest_ratio']:.2f} of its threshold"
    assert f"{want} at {ufs['closest_t_ms']:.1f} ms" in text
    for name, p in a["paths"].items():
        assert f"path {name:14s} not crossed: at most" in text
        assert p["closest_ratio"] < 1.0


def test_a_crossed_path_says_when(capsys):
    a = algorithms_report(get_pulse("frontal-30mph"), None, False, None)
    assert a["paths"]["sts"]["fired"]
    assert (
        f"path sts            crossed at {a['paths']['sts']['t_ms']:.1f} ms" in format_algorithms(a)
    )


def test_a_path_switched_off_says_so(tmp_path):
    f = tmp_path / "mwa-only.toml"
    f.write_text(load_calibration().only_paths("mwa", "sts").to_toml())
    a = algorithms_report(get_pulse("frontal-8mph"), str(f), False, None)
    assert a["paths"]["bit"]["enabled"] is False and a["paths"]["bit"]["closest_ratio"] is None
    assert "path bit            not crossed: off in this calibration" in format_algorithms(a)


def test_every_shipped_path_has_a_closeness():
    from sensing.calibrate import CLOSENESS_PATHS
    from sensing.paths import path_names

    assert set(path_names()) == set(CLOSENESS_PATHS)


def test_a_path_the_rough_road_gate_held_says_so_and_why():
    """The library's rough road: STS's plateau and stiff level cross their thresholds on its
    swings, but the gate holds it (the closeness counts a held sample as no chance to fire): the
    line says why, and how near it came had the gate been open."""
    a = algorithms_report(get_pulse("rough-road"), None, False, None)
    sts = a["paths"]["sts"]
    assert not sts["fired"] and sts["closest_ratio"] < 0.1
    assert sts["held_by"] == [
        "rough road before the wake-up",
        "its delta-V since the wake-up swung back",
    ]
    assert sts["held_ms"] > 900 and 0.5 < sts["ungated_ratio"] < 1.0
    text = format_algorithms(a)
    assert "by the rough-road gate (rough road before the wake-up, its delta-V" in text
    assert f"open, it came to {sts['ungated_ratio']:.2f} of its threshold at " in text
    # a crash STS decides: no gate
    pole = algorithms_report(get_pulse("pole-20mph"), None, False, None)["paths"]["sts"]
    assert pole["held_by"] == [] and "held" not in _path_text(pole)
