"""Side and rollover files read wrongly: each corruption is refused, or it decides as the file
read rightly does (helper 35). Over every pulse of the side and rollover libraries, written as a
CSV in the project's axes:

* a B-pillar satellite with no unit is refused (a side record in m/s^2 read as g fired on a
  door slam and a 12 km/h pole: every channel off by one factor, nothing else can see it);
* the satellites or the central Y alone in the other unit (x 9.81, / 9.81): the satellite's
  delta-V over the first 30 ms must be 1/3 to 8 times the central Y's (``SAT_TO_Y_DV``: the
  library's struck sides 1.0 to 2.9, far sides 1.0);
* the lateral channels mirrored (satellites swapped and every lateral sign turned): a consistent
  crash on the other side, which only the door pressure tells (``DOOR_RISE_KPA`` 2 kPa within
  30 ms, 3 times the other door's);
* a roll rate in deg/s labelled rad/s: no contact force gives the roll acceleration
  (``ROLL_ALPHA_PER_F_MAX`` 11.9 per m of the specific force the Y and Z read);
* two channels for one satellite, the gyro or a door: the user chooses (one left out, that side
  could never fire); a satellite without the central Y (its safing): refused.
"""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.runner import run_pulse
from sensing.analysis import get_pulse, lateral_library_names
from sensing.calibration import load_calibration
from sensing.errors import PulseAxisError, PulseFormatError, PulsePlausibilityError
from sensing.io import load_pulse
from sensing.io.plausibility import DOOR_RISE_KPA, ROLL_ALPHA_PER_F_MAX, SAT_TO_Y_DV
from sensing.kinematics import G0

HEADERS = {
    "y": "accel_y_g",
    "z": "accel_z_g",
    "sat_left": "sat_left [g]",
    "sat_right": "sat_right [g]",
    "roll_rate_dps": "roll_rate [deg/s]",
    "door_left": "door_left [kPa]",
    "door_right": "door_right [kPa]",
}
SIDE = [n for n in lateral_library_names() if n.startswith("side-")]
ROLL = [n for n in lateral_library_names() if n.startswith("roll-")]


def test_the_limits_are_the_ones_stated():
    assert SAT_TO_Y_DV == (1.0 / 3.0, 8.0)
    assert DOOR_RISE_KPA == 2.0
    assert ROLL_ALPHA_PER_F_MAX == pytest.approx(2 * 1.2 / 0.45**2, abs=0.05)


def _write(path, pulse, columns: dict[str, np.ndarray], headers=HEADERS):
    t = pulse.time_s
    names = list(columns)
    data = np.column_stack([t, *(columns[n] for n in names)])
    with open(path, "w") as f:
        f.write(",".join(["time_s", *(headers.get(n, n) for n in names)]) + "\n")
        np.savetxt(f, data, delimiter=",", fmt="%.10g")
    return path


def _columns(pulse) -> dict[str, np.ndarray]:
    return {n: np.asarray(pulse.channel(n), dtype=float) for n in pulse.channel_names}


def _decision(pulse, cal) -> tuple:
    run = run_pulse(pulse, cal)
    return run.result.deployed, tuple(sorted(run.lateral.outputs.items()))


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


@pytest.fixture(scope="module")
def rightly(tmp_path_factory, cal):
    """Each library pulse read back from its CSV (no refusal: a false alarm fails here), with
    its decision."""
    out = {}
    d = tmp_path_factory.mktemp("right")
    for name in SIDE + ROLL:
        lib = get_pulse(name)
        p = load_pulse(_write(d / f"{name}.csv", lib, _columns(lib)))
        out[name] = (lib, _decision(p, cal))
    return out


def _refused_or_same(path, want, cal) -> str:
    try:
        p = load_pulse(path)
    except (PulsePlausibilityError, PulseAxisError, PulseFormatError) as e:
        return str(e)
    assert _decision(p, cal) == want, f"{path.name}: read without a word, decided otherwise"
    return ""


@pytest.mark.parametrize(
    ("what", "scales"),
    [
        ("satellites in g labelled m/s^2", {"sat_left": 1 / G0, "sat_right": 1 / G0}),
        ("satellites in m/s^2 labelled g", {"sat_left": G0, "sat_right": G0}),
        ("the central Y in m/s^2 labelled g", {"y": G0}),
        ("the central Y in g labelled m/s^2", {"y": 1 / G0}),
    ],
)
def test_one_channel_group_in_the_other_unit_is_refused_or_harmless(
    tmp_path, rightly, cal, what, scales
):
    refused = []
    for name in SIDE:
        lib, want = rightly[name]
        cols = {n: v * scales.get(n, 1.0) for n, v in _columns(lib).items()}
        said = _refused_or_same(_write(tmp_path / f"{name}.csv", lib, cols), want, cal)
        if said:
            refused.append(name)
    # every must-fire case is refused (each of them changed its decision: helper 35)
    must = [n for n in SIDE if get_pulse(n).meta.expected == "must-fire"]
    assert set(must) <= set(refused), what


def test_a_unit_stated_with_units_makes_the_ratio_finding_a_warning(tmp_path, caplog):
    lib = get_pulse("side-pole-24kmh")
    cols = _columns(lib)
    cols["sat_left"] = cols["sat_left"] / G0
    path = _write(tmp_path / "p.csv", lib, cols)
    with pytest.raises(PulsePlausibilityError, match="times the central Y's"):
        load_pulse(path)
    # read so, the late left satellite's onset makes the right side look struck, against the
    # left door: --polarity stated makes that a warning too
    load_pulse(path, units="g", polarity="decel-positive")
    assert "times the central Y's" in caplog.text and "door's pressure rises" in caplog.text


def test_a_satellite_without_a_unit_is_refused_and_with_one_reads(tmp_path):
    lib = get_pulse("side-misuse-door-slam")
    plain = {**HEADERS, "sat_left": "sat_left", "sat_right": "sat_right"}
    path = _write(tmp_path / "a.csv", lib, _columns(lib), plain)
    with pytest.raises(PulseFormatError, match="B-pillar satellite with no unit"):
        load_pulse(path)
    assert load_pulse(path, units="g").channel_names == lib.channel_names
    ms2 = {n: v * G0 if not n.startswith("door") else v for n, v in _columns(lib).items()}
    # the whole record in m/s^2, stated: converted, the door slam's decision
    got = load_pulse(_write(tmp_path / "b.csv", lib, ms2, plain), units="m/s^2")
    assert not run_pulse(got, load_calibration()).lateral.deployed


def test_mirrored_lateral_channels_are_refused_by_the_doors(tmp_path, rightly, cal):
    """Satellites swapped and every lateral sign turned: a left crash fired the right side's
    bags without a word; the door whose pressure rises says which side was struck."""
    for name in SIDE:
        lib, want = rightly[name]
        c = _columns(lib)
        mirrored = {**c, "y": -c["y"], "sat_left": -c["sat_right"], "sat_right": -c["sat_left"]}
        said = _refused_or_same(_write(tmp_path / f"{name}.csv", lib, mirrored), want, cal)
        if lib.meta.expected == "must-fire":
            assert "door's pressure rises" in said, name


def test_swapped_door_channels_are_refused_or_harmless(tmp_path, rightly, cal):
    for name in SIDE:
        lib, want = rightly[name]
        c = _columns(lib)
        swapped = {**c, "door_left": c["door_right"], "door_right": c["door_left"]}
        said = _refused_or_same(_write(tmp_path / f"{name}.csv", lib, swapped), want, cal)
        if lib.meta.expected == "must-fire":
            assert "door's pressure rises" in said, name


def test_a_lone_satellite_against_its_door_is_refused(tmp_path):
    """A J211 file read in the project's axes with the struck satellite only: the satellite read
    a crash on the far side, the struck door's pressure rose (the pole ran as no deploy)."""
    lib = get_pulse("side-pole-32kmh")
    c = _columns(lib)
    one = {"y": -c["y"], "sat_left": -c["sat_left"], "door_left": c["door_left"]}
    one["door_right"] = c["door_right"]
    with pytest.raises(PulsePlausibilityError, match="lone satellite read a crash on the right"):
        load_pulse(_write(tmp_path / "a.csv", lib, one))


def test_a_roll_rate_in_deg_s_labelled_rad_s_is_refused_or_harmless(tmp_path, rightly, cal):
    """The curb slide, slope, two-wheel and washboard misuse, and the must-not-fire curb 14,
    soil 20, ramp 20 and embankment 20 cases fired with their rate read 57.3 times."""
    refused = []
    for name in ROLL:
        lib, want = rightly[name]
        rad = {**HEADERS, "roll_rate_dps": "roll_rate [rad/s]"}
        said = _refused_or_same(
            _write(tmp_path / f"{name}.csv", lib, _columns(lib), rad), want, cal
        )
        if said:
            # this check's, or a rate beyond any vehicle rate sensor (a dolly's 350 deg/s)
            assert "no contact force rolls a vehicle" in said or "deg/s range" in said, said
            refused.append(name)
    assert {"roll-misuse-curb-slide", "roll-misuse-slope", "roll-curb-14kmh"} <= set(refused)


def test_two_channels_for_a_deciding_lateral_input_are_the_user_s_choice(tmp_path):
    lib = get_pulse("side-pole-24kmh")
    c = _columns(lib)
    cols = {**c, "bpillar_left [g]": c["sat_left"]}
    path = _write(tmp_path / "a.csv", lib, cols)
    with pytest.raises(PulseAxisError, match="2 sat_left channels"):
        load_pulse(path)
    got = load_pulse(path, channel="bpillar_left [g]", as_axis="sat_left")
    assert np.allclose(got.channel("sat_left"), c["sat_left"], rtol=1e-9, atol=1e-12)
    roll = get_pulse("roll-curb-28kmh")
    r = _columns(roll)
    two = {**r, "gyro_x [deg/s]": r["roll_rate_dps"]}
    with pytest.raises(PulseAxisError, match="2 roll_rate_dps channels"):
        load_pulse(_write(tmp_path / "b.csv", roll, two))


def test_a_satellite_without_the_central_y_is_refused(tmp_path):
    lib = get_pulse("side-pole-24kmh")
    c = _columns(lib)
    # the central Y written as Z: the side path's safing is gone
    cols = {"z": c["y"], "sat_left": c["sat_left"], "sat_right": c["sat_right"]}
    with pytest.raises(PulseAxisError, match="without the central Y"):
        load_pulse(_write(tmp_path / "a.csv", lib, cols))
