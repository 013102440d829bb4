"""Door pressure channels in ISO-MME and NHTSA EV5 files: the same rules as CSV and MDF4.

Limits restated (``sensing.io.common``, ``sensing.io.mme``, ``sensing.io.ev5``): a pressure in
the left or right FRONT door feeds ``door_left``/``door_right`` in kPa above ambient (Pa, hPa,
mbar, bar, psi converted, said in the notes); a pressure without a pressure unit is refused
naming the channel, as are a sample beyond 500 kPa and a median before time zero beyond 20 kPa
(an absolute pressure); a rear door's, a sideless door's, an occupant's or any other pressure
feeds no input; a pressure is never negated (SAE J211 negates X, Y and Z only). ISO-MME: the code's
physical dimension ``PR``, main location ``DOOR``/``DOPA`` (ISO/TS 13499 RED B). EV5: sensor
type ``PR`` or a pressure unit or word, placed by its comment's words.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.runner import run_pulse
from sensing.calibration import load_calibration
from sensing.errors import PulseAxisError, PulseFormatError, PulsePlausibilityError
from sensing.io import load_ev5, load_mme, load_pulse
from sensing.io.common import PRESSURE_UNIT_SCALE_TO_KPA, is_pressure_unit, iso_placement
from sensing.io.ev5 import Ev5Curve, ev5_location, ev5_quantity
from sensing.lateral_pulses import vehicle_frame
from sensing.side_impact import side_pulse
from tests.test_import_channels import _csv, _mme_channel
from tests.test_importers import _ev5_fixture, make_mme, write

DOOR_FL = "10DOORLEFR00PR0P"  # vehicle 1, door, left, front, pressure, no direction
DOOR_RL = "10DOORLERE00PR0P"  # the left rear door's
UNIT_SCALE = dict(PRESSURE_UNIT_SCALE_TO_KPA)
UNITS = ["kPa", "Pa", "hPa", "mbar", "bar", "psi", "KPA", "PA", "PSI"]
HYPO = settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@functools.cache
def _pole():
    """The 32 km/h pole into the left side: the door path fires (library pulse, project axes)."""
    return vehicle_frame(side_pulse("side-pole-32kmh"))


def _record(lib=None, n=400, t0=20, door=None):
    """(fs, t0, x, y, sat_left, door kPa) in the project's axes: the pole crash, or a quiet
    record of ``n`` samples with the door pressure ``door``."""
    if lib is not None:
        n = lib.n_samples
        return (
            lib.fs_hz,
            lib.t0_index,
            np.zeros(n),
            np.asarray(lib.channel("y")),
            np.asarray(lib.channel("sat_left")),
            np.asarray(lib.channel("door_left")),
        )
    z = np.zeros(n)
    return 10_000.0, t0, z, z.copy(), z.copy(), np.zeros(n) if door is None else door


def _mme(folder, rec, unit="Pa", offset_kpa=0.0, code=DOOR_FL, name="Door pressure front left"):
    """An ISO-MME test (J211 signs): 001 tunnel X, 002 tunnel Y, 003 left B-pillar Y, 004 the
    door pressure in ``unit``. Returns the .mme file."""
    fs, t0, x, y, sat, door = rec
    root = make_mme(folder)
    (root / "Channel" / "T0001.001").unlink()
    dt, t_first = 1.0 / fs, -t0 / fs
    _mme_channel(root, 1, "10TUNL000000ACXP", "Vehicle tunnel X", "g", -x, dt, t_first)
    _mme_channel(root, 2, "10TUNL000000ACYP", "Vehicle tunnel Y", "g", -y, dt, t_first)
    _mme_channel(root, 3, "10BPILLE0000ACYP", "Left B-pillar Y", "g", -sat, dt, t_first)
    door_file = (door + offset_kpa) / UNIT_SCALE.get(unit.strip().lower(), 1.0)
    _mme_channel(root, 4, code, name, unit, door_file, dt, t_first)
    return root / "T0001.mme"


def _ev5(folder, rec, unit="PA", offset_kpa=0.0, comment="LEFT FRONT DOOR PRESSURE", kind="PR"):
    """An EV5 test (J211 signs): curves 1 tunnel X, 2 tunnel Y, 3 left B-pillar Y, 4 the door
    pressure in ``unit``. Returns curve 1's file."""
    fs, t0, x, y, sat, door = rec
    n, us = x.size, int(round(1e6 / fs))

    def row(c, typ, att, axis, units, text):
        return (
            f"1|{c}|{typ}|NA|{att}|{axis}|SEC|{units}|2800|MFG|01/JAN/2020|800|1|40.0|"
            f"{-t0}|{n - 1 - t0}|{us}|AM|P|{text}"
        )

    def curve(v):
        return "".join(f"{(k - t0) * us * 1e-6:.6f}\t{float(v[k])!r}\n" for k in range(n))

    rows = [
        row(1, "AC", "TUNL", "XG", "G'S", "TUNNEL X"),
        row(2, "AC", "TUNL", "YG", "G'S", "TUNNEL Y"),
        row(3, "AC", "OTHR", "YG", "G'S", "LEFT B-PILLAR Y"),
        row(4, kind, "OTHR", "NA", unit, comment),
    ]
    first = _ev5_fixture(folder, n=n, interval_us=us, rows=curve(-x), header_rows="\n".join(rows))
    write(folder / "v00042.002", curve(-y))
    write(folder / "v00042.003", curve(-sat))
    door_file = (door + offset_kpa) / UNIT_SCALE.get(unit.strip().lower(), 1.0)
    write(folder / "v00042.004", curve(door_file))
    return first


def _load(fmt, path, **kw):
    names = ["001", "002", "003", "004"] if fmt == "mme" else ["2", "3", "4"]
    return (load_mme if fmt == "mme" else load_ev5)(path, channel=names, **kw)


WRITE = {"mme": _mme, "ev5": _ev5}
DOOR_LABEL = {"mme": DOOR_FL, "ev5": "4"}
WHAT = {"mme": f"channel {DOOR_FL}", "ev5": "curve 4"}
PA = {"mme": "Pa", "ev5": "PA"}  # the writers' default unit for the door, as each spells it


# --- the pole crash: kPa from Pa, and the decision a CSV of the same pulse gives -------------


@pytest.mark.parametrize("fmt", ["mme", "ev5"])
def test_a_door_pressure_in_pa_reads_in_kpa_to_the_decision_of_the_same_csv(tmp_path, cal, fmt):
    """Central X and Y, the left B-pillar Y and the left front door in Pa: the door reads back in
    kPa (said in the notes, naming the channel) and the module decides as on the same pulse
    from a CSV: the door path fires the left thorax bag and curtain."""
    rec = _record(_pole())
    fs, t0, x, y, sat, door = rec
    got = _load(fmt, WRITE[fmt](tmp_path, rec))
    assert got.channel_names == ("x", "y", "sat_left", "door_left")
    assert np.allclose(got.channel("door_left"), door, rtol=1e-12, atol=1e-12)
    for n, want in (("x", x), ("y", y), ("sat_left", sat)):
        assert np.array_equal(got.channel(n), want), n  # J211 negated back
    assert f"{WHAT[fmt]}: units {PA[fmt]!r} converted to kPa" in got.meta.notes
    cols = {
        "accel_x_g": x,
        "accel_y_g": y,
        "sat_left [g]": sat,
        "door_pressure_left [Pa]": door * 1e3,
    }
    csv = load_pulse(_csv(tmp_path / "pole.csv", cols, fs, t0), polarity="decel-positive")
    a, b = run_pulse(csv, cal).lateral, run_pulse(got, cal).lateral
    assert b.door_index["left"] is not None and b.fired_by["thorax_left"] == "door"
    assert a.outputs == b.outputs and a.fired_by == b.fired_by and a.door_index == b.door_index


def test_acu_run_on_an_iso_mme_door_pressure_gives_the_csv_decision(tmp_path, acu_json):
    rec = _record(_pole())
    fs, t0, x, y, sat, door = rec
    mme = _mme(tmp_path, rec)
    chans = [a for c in ("001", "002", "003", "004") for a in ("--channel", c)]
    got = acu_json("run", str(mme), *chans, "--json")["lateral"]
    cols = {
        "accel_x_g": x,
        "accel_y_g": y,
        "sat_left [g]": sat,
        "door_pressure_left [Pa]": door * 1e3,
    }
    path = _csv(tmp_path / "pole.csv", cols, fs, t0)
    want = acu_json("run", str(path), "--polarity", "decel-positive", "--json")["lateral"]
    assert got["outputs"] == want["outputs"] and got["door"] == want["door"]
    assert got["door"]["left"] is not None and got["fitted"]["door_left"]


# --- signs and units: a pressure is never negated, and needs a pressure unit -----------------


@HYPO
@given(
    fmt=st.sampled_from(["mme", "ev5"]),
    unit=st.sampled_from(UNITS),
    polarity=st.sampled_from([None, "j211", "decel-positive"]),
    peak=st.floats(-450.0, 450.0, allow_nan=False),
    seed=st.integers(0, 2**32 - 1),
)
def test_property_a_door_pressure_is_never_negated_in_any_unit_or_polarity(
    tmp_path_factory, fmt, unit, polarity, peak, seed
):
    """Any gauge pressure (a rise or a suction, to 450 kPa), in any pressure unit, under either
    sign convention: read back as written, in kPa; the notes name no pressure as negated."""
    n, t0 = 400, 20
    rng = np.random.default_rng(seed)
    door = rng.normal(0.0, 0.3, n)
    door[t0:] += peak * np.sin(np.linspace(0.0, np.pi, n - t0))
    got = _load(
        fmt,
        WRITE[fmt](tmp_path_factory.mktemp(fmt), _record(door=door), unit=unit),
        polarity=polarity,
    )
    assert np.allclose(got.channel("door_left"), door, rtol=1e-12, atol=1e-12)
    assert not any("door" in m and "negated" in m for m in got.meta.notes)
    assert any("converted to kPa" in m for m in got.meta.notes) == (unit.lower() != "kpa")


NOT_PRESSURE = st.text(alphabet="abcdefgkmnpsuvwGKMNPSVW/*^-", min_size=1, max_size=6).filter(
    lambda u: not is_pressure_unit(u) and u.strip().upper() != "NOVALUE"
)


@HYPO
@given(fmt=st.sampled_from(["mme", "ev5"]), unit=st.one_of(st.just(""), NOT_PRESSURE))
def test_property_a_door_pressure_without_a_pressure_unit_is_refused_naming_it(
    tmp_path_factory, fmt, unit
):
    """No unit, or a unit that is no pressure (g, V, N, any other word): refused, the error
    naming the channel (the ISO code, the EV5 curve) and what is wrong."""
    path = WRITE[fmt](tmp_path_factory.mktemp(fmt), _record(), unit=unit)
    why = "is a pressure with no unit" if not unit.strip() else "is not a pressure"
    with pytest.raises(PulseFormatError, match=rf"{WHAT[fmt]}.*{why}"):
        _load(fmt, path)


def test_iso_mme_novalue_is_a_pressure_without_a_unit(tmp_path):
    with pytest.raises(PulseFormatError, match=rf"channel {DOOR_FL} is a pressure with no unit"):
        _load("mme", _mme(tmp_path, _record(), unit="NOVALUE"))


@pytest.mark.parametrize("fmt", ["mme", "ev5"])
@pytest.mark.parametrize("ambient_kpa", [101.325, 70.1])
def test_an_absolute_door_pressure_is_refused_naming_the_channel(tmp_path, fmt, ambient_kpa):
    """The pole's door in absolute pressure (sea level, 3,000 m), in Pa: refused."""
    path = WRITE[fmt](tmp_path, _record(_pole()), offset_kpa=ambient_kpa)
    with pytest.raises(PulsePlausibilityError, match=rf"channel {DOOR_LABEL[fmt]}: .*absolute"):
        _load(fmt, path)


@pytest.mark.parametrize("fmt", ["mme", "ev5"])
def test_pa_labelled_kpa_is_refused_naming_the_sample(tmp_path, fmt):
    door = np.zeros(400)
    door[300] = 101_325.0
    path = WRITE[fmt](tmp_path, _record(door=door), unit="kPa")
    with pytest.raises(PulsePlausibilityError, match="sample 300.*door pressure sensor"):
        _load(fmt, path)


# --- placement: only a front door's pressure feeds a door input ------------------------------


@pytest.mark.parametrize(
    "code,name,want",
    [
        (DOOR_FL, "", "door_left"),
        ("10DOORRI0000PR0P", "Door pressure front right", "door_right"),
        ("10DOPALE0000PR0P", "", "door_left"),  # the door panel
        ("10DOOR000000PR0P", "Door pressure front left", "door_left"),  # the side by name
        ("100000000000PR0P", "Door pressure front left", "door_left"),  # undefined: the name
        (DOOR_RL, "", "other"),  # the rear door's
        ("10DOORLE0000PR0P", "Door pressure rear", "other"),
        ("10DOOR000000PR0P", "Door pressure", "other"),  # no side
        ("10DOORLE0000PR0P", "Door pressure right", "other"),  # two sides
        ("100000000000PR0P", "Pressure front left", "other"),  # not a door
        ("10AIRB000000PR0P", "Door airbag pressure left", "other"),  # the code says airbag
        ("13DOORLE0000PR0P", "", "other"),  # an occupant's position
    ],
)
def test_iso_pressure_codes_place_only_a_front_door(code, name, want):
    assert iso_placement(code, name) == (None, want, "pressure")


def test_the_iso_accelerometer_and_rate_codes_read_as_before():
    assert iso_placement("10BPILLE0000ACYP", "") == ("y", "bpillar_left", "accel")
    assert iso_placement("10VEHC000000AVXP", "") == ("x", None, "rate")
    assert iso_placement("", "Door pressure front left") == (None, None, None)


CODE_CHAR = st.sampled_from("0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ?")


@settings(max_examples=300, deadline=None)
@given(
    seat=st.text(CODE_CHAR, min_size=2, max_size=2),
    main=st.one_of(
        st.sampled_from(["DOOR", "DOPA", "0000", "????"]),
        st.text(CODE_CHAR, min_size=4, max_size=4),
    ),
    fine=st.lists(
        st.sampled_from(["LE", "RI", "FR", "RE", "00", "MI", "UP"]), min_size=3, max_size=3
    ),
    direction=CODE_CHAR,
)
def test_property_an_iso_pressure_code_feeds_a_door_only_from_the_front_door(
    seat, main, fine, direction
):
    """Any PR code: no axis; a door input only for the vehicle structure (position 0), a door or
    undefined main location, one side and no rear among the fine locations."""
    code = f"{seat}{main}{''.join(fine)}PR{direction}P"
    axis, loc, q = iso_placement(code, "")
    assert axis is None and q == "pressure" and loc in ("door_left", "door_right", "other")
    sides = {"LE", "RI"} & set(fine)
    front_door = (
        seat[1] in "0?" and main in ("DOOR", "DOPA") and len(sides) == 1 and "RE" not in fine
    )
    assert (loc != "other") == front_door
    if front_door:
        assert loc == {"LE": "door_left", "RI": "door_right"}[sides.pop()]


def _curve(comment, kind="PR", units="KPA", occupant="NA", attachment="OTHR"):
    return Ev5Curve(1, 4, kind, attachment, "NA", units, -20, 379, 100.0, comment, None, occupant)


EV5_WORDS = [
    (["LEFT", "FRONT", "DOOR", "PRESSURE"], "door_left"),
    (["RH", "FRONT", "DOOR", "PRESSURE"], "door_right"),
    (["DOOR", "FL", "PRESSURE"], "door_left"),
    (["LEFT", "REAR", "DOOR", "PRESSURE"], "other"),
    (["RIGHT", "DOOR", "RR", "PRESSURE"], "other"),
    (["FRONT", "DOOR", "PRESSURE"], "other"),
    (["LEFT", "RIGHT", "DOOR", "PRESSURE"], "other"),
    (["DRIVER", "DOOR", "PRESSURE"], "other"),  # a driver's side is not read as a side
    (["LEFT", "FRONT", "AIRBAG", "PRESSURE"], "other"),
]


@settings(max_examples=60, deadline=None)
@given(
    case=st.sampled_from(EV5_WORDS).flatmap(
        lambda c: st.tuples(st.permutations(c[0]), st.just(c[1]))
    ),
    kind=st.sampled_from(["PR", "OT"]),
)
def test_property_ev5_comment_words_place_only_a_front_door_pressure(case, kind):
    """Whatever the words' order, and whether the sensor type says PR or the comment pressure."""
    words, want = case
    curve = _curve(" ".join(words), kind=kind)
    assert ev5_quantity(curve) == "pressure"
    assert ev5_location(curve) == want
    assert ev5_location(_curve(" ".join(words), occupant="01")) == "other"  # a dummy's


def test_ev5_pressure_by_type_unit_or_word_and_other_sensors_still_refused(tmp_path):
    assert ev5_quantity(_curve("LEFT FRONT DOOR", kind="OT", units="PSI")) == "pressure"
    assert ev5_quantity(_curve("LEFT FRONT DOOR", kind="PR", units="")) == "pressure"
    assert ev5_quantity(_curve("LEFT FEMUR", kind="LC", units="NWT")) is None
    first = _ev5(tmp_path, _record(), kind="LC", unit="NWT", comment="LEFT FEMUR")
    with pytest.raises(PulseFormatError, match=r"curve 4 is a LC, not an accelerometer.*\(PR\)"):
        _load("ev5", first)


@pytest.mark.parametrize("fmt", ["mme", "ev5"])
def test_a_rear_door_pressure_feeds_no_input(tmp_path, fmt):
    """The left rear door's pressure named with the others: refused as a channel no input reads
    (not run as the front door's); the file's other channels load without it."""
    rear = (
        _mme(tmp_path, _record(), code=DOOR_RL, name="Door pressure rear left")
        if fmt == "mme"
        else _ev5(tmp_path, _record(), comment="LEFT REAR DOOR PRESSURE")
    )
    with pytest.raises(PulseAxisError, match=r"pressure at other: no input.*no module input"):
        _load(fmt, rear)
    names = ["001", "002", "003"] if fmt == "mme" else ["2", "3"]
    p = (load_mme if fmt == "mme" else load_ev5)(rear, channel=names)
    assert p.channel_names == ("x", "y", "sat_left")


@pytest.mark.parametrize("code", ["10DOORLE0000ACYP", "10DOORRIFR00ACXP", "10DOPALE0000ACYP"])
def test_a_door_accelerometer_in_an_iso_code_feeds_no_input(code):
    """It moves with the door (intrusion), not with the module: not the central Y or X."""
    from sensing.io.common import module_input_of

    axis, loc, quantity = iso_placement(code, "Door Y")
    assert loc == "other" and module_input_of(axis, loc, quantity) is None


@pytest.mark.parametrize("comment", ["LEFT FRONT DOOR Y", "RIGHT REAR DOOR UPPER Y"])
def test_a_door_accelerometer_in_an_ev5_curve_feeds_no_input(comment):
    from sensing.io.common import module_input_of

    c = _curve(comment, kind="AC", units="G'S")
    assert ev5_location(c) == "other"
    assert module_input_of("y", ev5_location(c), "accel") is None


@pytest.mark.parametrize(
    "comment, axis, feeds",
    [
        ("LEFT FRONT DOOR SILL X", "x", "x"),  # the body beside the door, as before
        ("LEFT FRONT DOOR SILL Y", "y", "y"),
        ("LEFT B-PILLAR AT FRONT DOOR STRIKER", "y", "sat_left"),
        ("RIGHT FRONT DOOR HINGE PILLAR X", "x", "x"),
    ],
)
def test_the_body_around_a_door_still_feeds_its_input(comment, axis, feeds):
    from sensing.io.common import module_input_of

    c = _curve(comment, kind="AC", units="G'S")
    assert module_input_of(axis, ev5_location(c), "accel") == feeds


def test_a_load_cell_saying_press_is_no_pressure():
    assert ev5_quantity(_curve("BRAKE PEDAL PRESS FORCE", kind="LC", units="NWT")) is None
    assert ev5_quantity(_curve("LEFT FRONT DOOR PRESSURE", kind="OT", units="KPA")) == "pressure"


@pytest.mark.parametrize("header", [["door", "left", "y"], ["accel", "door", "right", "x"]])
def test_a_door_accelerometer_in_a_name_feeds_no_input(header):
    from sensing.io.common import module_input_of, word_placement

    axis, loc, quantity = word_placement(header, header[-1], False)
    assert loc == "other" and module_input_of(axis, loc, quantity) is None


def test_a_door_sill_name_still_feeds_the_central_input():
    from sensing.io.common import module_input_of, word_placement

    assert module_input_of(*word_placement(["door", "sill", "x"], "x", False)) == "x"


@pytest.mark.parametrize(
    ("header", "rate", "pressure"),
    [
        (["chest", "y"], False, False),
        (["dummy", "head", "x"], False, False),
        (["driver", "pelvis", "z"], False, False),
        (["head", "roll", "rate"], True, False),  # a dummy's head rate: not the roll rate
        (["driver", "door", "pressure"], False, True),  # a door on no side, and an occupant's word
        (["atd", "abdomen", "pressure"], False, True),
    ],
)
def test_an_occupant_s_sensor_in_a_name_feeds_no_input(header, rate, pressure):
    """A dummy's chest Y was read as the module's Y (the side path's safing), its head X as the
    central X; in a CSV header, an MDF4 or a TDMS name, an occupant's word feeds no input."""
    from sensing.io.common import module_input_of, word_placement

    axis, loc, quantity = word_placement(
        header, header[-1] if not pressure else None, rate, pressure
    )
    assert loc == "other" and module_input_of(axis, loc, quantity) is None


def test_an_occupant_s_column_in_a_csv_is_not_the_module_s_y(tmp_path):
    from tests.test_import_channels import _csv, _quiet

    path = _csv(tmp_path / "c.csv", {"accel_x [g]": -_quiet(), "chest_y [g]": _quiet(seed=1)})
    assert load_pulse(path).channel_names == ("x",)


@pytest.mark.parametrize("fmt", ["csv", "mf4"])
def test_a_door_pressure_named_by_its_iso_code_feeds_its_door(tmp_path, fmt):
    """A CSV header or an MDF4 channel named by the door's ISO/TS 13499 pressure code
    ("10DOORLEFR00PR0P [kPa]") is that door's pressure, as in TDMS and ISO-MME (helper 28: CSV
    and MDF4 dropped it unsaid, and the pole crash fired by the satellite alone, 4.5 ms later);
    the pole crash so read decides as the library pulse does."""
    fs, t0, x, y, sat, door = _record(_pole())
    t = (np.arange(x.size) - t0) / fs
    cols = {"accel_x_g": (x, "g"), "accel_y_g": (y, "g"), "sat_left_g": (sat, "g")}
    cols["10DOORLEFR00PR0P"] = (door, "kPa")
    if fmt == "csv":
        head = ",".join(["time_s", *(k if k != "10DOORLEFR00PR0P" else k + " [kPa]" for k in cols)])
        rows = zip(t.tolist(), *(v.tolist() for v, _ in cols.values()), strict=True)
        path = tmp_path / "door.csv"
        path.write_text(head + "\n" + "\n".join(",".join(repr(c) for c in r) for r in rows) + "\n")
        p = load_pulse(path, polarity="decel-positive")
    else:
        asammdf = pytest.importorskip("asammdf", reason="MDF4 needs the mf4 extra (asammdf)")
        mdf = asammdf.MDF(version="4.10")
        names = {"accel_x_g": "AccelX", "accel_y_g": "AccelY", "sat_left_g": "SatLeftY"}
        mdf.append(
            [asammdf.Signal(v, t, name=names.get(k, k), unit=u) for k, (v, u) in cols.items()]
        )
        path = tmp_path / "door.mf4"
        mdf.save(str(path), overwrite=True)
        mdf.close()
        p = load_pulse(path, polarity="decel-positive")
    assert "door_left" in p.channel_names, p.channel_names
    lib = run_pulse(_pole(), load_calibration()).lateral
    got = run_pulse(p, load_calibration()).lateral
    assert got.door_index["left"] is not None
    assert got.outputs["thorax_left"] == lib.outputs["thorax_left"]
