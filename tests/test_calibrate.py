"""The calibration search's machinery, and the shipped calibration's claims on its own case set
(nominal cases and their robustness corners; `docs/calibration.md` lists the margins)."""

import numpy as np
import pytest

from sensing.calibrate import (
    SEARCH_BOUNDS,
    _corner_case,
    _set,
    library_cases,
    margins,
    monotone_table,
    score,
)
from sensing.calibration import Calibration, load_calibration
from sensing.library import LIBRARY

# what the shipped calibration does not meet on its corners (README: Known limits)
KNOWN_CORNER_FAILURES = {"frontal-8mph@corner"}


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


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


def test_corner_keeps_the_class_of_its_speed(cal):
    calls = []
    e8, e30 = LIBRARY["frontal-8mph"], LIBRARY["frontal-30mph"]

    def maker(e):
        def make(speed=1.0, stiffness=1.0):
            calls.append((e.name, speed, stiffness))
            return e.pulse(speed_kmh=e.speed_kmh * speed, stiffness=stiffness)

        return make

    _corner_case(cal, "frontal-8mph", "must-not-fire", maker(e8), True, "frontal", e8.speed_kmh)
    _corner_case(cal, "frontal-30mph", "must-fire", maker(e30), True, "frontal", e30.speed_kmh)
    # 8 mph faster would be may-fire: only stiffness moves; 30 mph goes 5 % slower and softer
    assert calls == [("frontal-8mph", 1.0, 1.1), ("frontal-30mph", 0.95, 0.9)]


def test_shipped_calibration_meets_its_claims_on_the_search_cases(cal, nhtsa_dir):
    cases = library_cases(cal)
    assert sum("nhtsa" in c.name for c in cases) == 4  # both 10146 channels, nominal and corner
    res = margins(cal, cases)
    failed = {name for name, m, _ in res if m < 0}
    assert failed == KNOWN_CORNER_FAILURES
    s = score(cal, cases)
    assert s[0] == 0 and s[1] == -len(KNOWN_CORNER_FAILURES)
    nominal = np.array([m for name, m, _ in res if "@corner" not in name])
    assert nominal.min() > 0
