"""TDMS files with every kind of channel: the same pulse, and decision, as the same data in a CSV.

Limits restated (``sensing.io.tdms``, ``sensing.io.common``): every numeric channel of every
group is a candidate (``group/channel``, or the bare name), placed by its ISO code (property or
name), else its name's words, a channel whose unit is a pressure read as one; the module input
each feeds is ``map_axes``'s rule (two X channels are an error asking to choose; a side or
rollover record without X needs a B-pillar satellite or a roll rate and the central Y or Z); the
chosen channels share one time base (``wf_increment`` within 1e-9 relative, ``wf_start_offset``
within a quarter sample, one sample count) and the others are not checked; J211 signs (X, Y, Z
negated, a roll rate and a pressure kept) unless ``polarity="decel-positive"``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.runner import run_pulse
from sensing.analysis import get_pulse
from sensing.errors import PulseAxisError, PulseFormatError, PulsePlausibilityError
from sensing.io import load_csv, load_pulse, load_tdms
from sensing.io.common import MODULE_INPUTS
from sensing.io.tdms import tdms_placement
from tests.test_hostile_inputs import make_tdms
from tests.test_import_channels import CSV_NAMES, J211_SIGN, _csv, _quiet
from tests.test_import_pressure import _pole, _record

pytest.importorskip("nptdms", reason="TDMS needs the tdms extra (nptdms)")

G0 = 9.80665
SCALE = {"g": 1.0, "m/s^2": 1.0 / G0, "deg/s": 1.0, "rad/s": 180.0 / math.pi}
SCALE |= {"kPa": 1.0, "Pa": 1e-3}
UNITS = {"accel": ["g", "m/s^2"], "rate": ["deg/s", "rad/s"], "pressure": ["kPa", "Pa"]}
QUANTITY = {"roll_rate_dps": "rate", "door_left": "pressure", "door_right": "pressure"}
# the project's CSV names (tests/test_import_channels.py) with a bracketed unit
CSV_BASE = {
    "x": "accel_x",
    "y": "accel_y",
    "z": "accel_z",
    "ufs": "ufs",
    "sat_left": "sat_left",
    "sat_right": "sat_right",
    "roll_rate_dps": "roll_rate",
    "door_left": "door_left",
    "door_right": "door_right",
}
# how DIAdem/IIHS files name them: a name word, an ISO code as the name, or the name's words
# with the axis or the code in the properties (a door pressure by its unit alone: "DoorLeft")
TDMS_NAMES = {
    "x": [("TunnelX", {}), ("10TUNL000000ACXP", {}), ("Tunnel", {"Direction": "X"})],
    "y": [("TunnelY", {}), ("Accel_Y", {}), ("CentralLat", {"ISO code": "10TUNL000000ACYP"})],
    "z": [("AccelZ", {}), ("10VEHC000000ACZP", {}), ("Vertical", {"Axis": "Z"})],
    "ufs": [("UFS", {}), ("UpfrontX", {}), ("Radiator", {"ISO code": "10VEHC000000ACXP"})],
    "sat_left": [("SatLeft", {}), ("BPillarLeftY", {}), ("LH", {"ISO code": "10BPILLE0000ACYP"})],
    "sat_right": [
        ("SatRight", {}),
        ("BPillarRightY", {}),
        ("RH", {"ISO code": "10BPILRI0000ACYP"}),
    ],
    "roll_rate_dps": [("RollRate", {}), ("10VEHC000000AVXP", {}), ("Gyro", {"Direction": "X"})],
    "door_left": [("DoorLeftPressure", {}), ("10DOORLEFR00PR0P", {}), ("DoorLeft", {})],
    "door_right": [
        ("DoorRightPressure", {}),
        ("10DOORRIFR00PR0P", {}),
        ("Door", {"ISO code": "10DOORRI0000PR0P"}),
    ],
}
HYPO = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def _props(unit: str | None, fs: float = 10_000.0, t0: int = 20, **extra) -> dict:
    d = {"wf_increment": 1.0 / fs, "wf_start_offset": -t0 / fs}
    if unit is not None:
        d["unit_string"] = unit
    return d | extra


def _full_record() -> tuple[float, int, dict[str, np.ndarray]]:
    """(fs, t0, module input -> values in the project's axes and units): the 30 mph frontal's
    X and upfront satellite, the 54 km/h barrier's central Y, both satellites and the left door,
    and a slow roll rate, on one 10 kHz time base of 1400 samples."""
    front, side = get_pulse("frontal-30mph"), get_pulse("side-mdb-54kmh")
    n = side.n_samples
    assert front.fs_hz == side.fs_hz and front.t0_index == side.t0_index
    rec = {k: np.asarray(front.channel(k))[:n] for k in ("x", "ufs")}
    rec |= {k: np.asarray(side.channel(k)) for k in ("y", "sat_left", "sat_right", "door_left")}
    rec["roll_rate_dps"] = 20.0 * np.sin(np.linspace(0.0, np.pi, n))
    return side.fs_hz, side.t0_index, rec


def _same_pulse(a, b) -> None:
    assert a.channel_names == b.channel_names
    assert a.t0_index == b.t0_index and a.fs_hz == pytest.approx(b.fs_hz, rel=1e-9)
    for n in a.channel_names:
        assert np.array_equal(a.channel(n), b.channel(n)), n


def _frontal(run) -> tuple:
    r = run.result
    return r.deployed, r.stages, r.paths, r.upfront


def _same_decision(a, b) -> None:
    assert _frontal(a) == _frontal(b)
    la, lb = a.lateral, b.lateral
    assert la.outputs == lb.outputs and la.fired_by == lb.fired_by
    assert la.side_index == lb.side_index and la.door_index == lb.door_index


# --- every kind of channel: the CSV's pulse, the CSV's decision ------------------------------


def test_a_tdms_with_every_kind_of_channel_is_the_csv_pulse_to_the_same_decision(tmp_path, cal):
    """Central X (an ISO code, in m/s^2) and Y, the upfront satellite, both B-pillar
    satellites, the roll rate in rad/s and the left door in Pa, J211 signs, beside a junk
    channel: the same pulse as the project's CSV of the data, and the same frontal and
    lateral decision (the frontal bags and the left side's fire)."""
    fs, t0, rec = _full_record()
    spell = {
        "x": ("10TUNL000000ACXP", "m/s^2"),
        "y": ("TunnelY", "g"),
        "ufs": ("UFS", "g"),
        "sat_left": ("SatLeft", "g"),
        "sat_right": ("BPillarRightY", "g"),
        "roll_rate_dps": ("RollRate", "rad/s"),
        "door_left": ("10DOORLEFR00PR0P", "Pa"),
    }
    chans = [
        (name, J211_SIGN[k] * rec[k] / SCALE[unit], _props(unit, fs, t0))
        for k, (name, unit) in spell.items()
    ]
    chans.append(("Temperature", np.full(7, np.nan), {}))  # unitless, no time base, unread
    got = load_pulse(make_tdms(tmp_path / "full.tdms", chans))
    csv = load_pulse(_csv(tmp_path / "full.csv", {CSV_NAMES[k][0]: rec[k] for k in rec}, fs, t0))
    assert (
        got.channel_names
        == csv.channel_names
        == (
            "x",
            "y",
            "ufs",
            "sat_left",
            "sat_right",
            "roll_rate_dps",
            "door_left",
        )
    )
    assert got.t0_index == csv.t0_index == t0 and got.fs_hz == pytest.approx(csv.fs_hz)
    for n in got.channel_names:
        assert np.allclose(got.channel(n), csv.channel(n), rtol=1e-12, atol=1e-12), n
    assert got.meta.name == "tdms-full-10TUNL000000ACXP" and got.meta.polarity_inverted
    assert got.meta.source_channels[0] == "Vehicle/10TUNL000000ACXP"
    notes = " | ".join(got.meta.notes)
    assert "IIHS/DIAdem data follow SAE J211 signs" in notes
    assert "channel Vehicle/10DOORLEFR00PR0P: units 'Pa' converted to kPa" in notes
    assert "channel Vehicle/RollRate: units 'rad/s' converted to deg/s" in notes
    a, b = run_pulse(got, cal), run_pulse(csv, cal)
    _same_decision(a, b)
    assert a.result.deployed and a.result.upfront == "healthy"
    assert a.lateral.outputs["thorax_left"] is not None


def test_acu_run_on_the_tdms_gives_the_csv_decision(tmp_path, acu_json):
    fs, t0, rec = _full_record()
    names = {k: TDMS_NAMES[k][0][0] for k in rec}
    chans = [
        (names[k], J211_SIGN[k] * rec[k], _props(UNITS[QUANTITY.get(k, "accel")][0], fs, t0))
        for k in rec
    ]
    tdms = make_tdms(tmp_path / "full.tdms", chans)
    csv = _csv(tmp_path / "full.csv", {CSV_NAMES[k][0]: rec[k] for k in rec}, fs, t0)
    got, want = acu_json("run", str(tdms), "--json"), acu_json("run", str(csv), "--json")
    assert got["deployed"] and got["stages"] == want["stages"] and got["paths"] == want["paths"]
    assert got["lateral"]["outputs"] == want["lateral"]["outputs"]


# --- a side-impact record without X ----------------------------------------------------------


def _side_tdms(path, door_unit="Pa", offset_kpa=0.0, door_name="DoorLeftPressure"):
    """The 32 km/h pole into the left side as a TDMS file (J211): central Y, the left B-pillar
    satellite and the left front door, no X."""
    fs, t0, _, y, sat, door = _record(_pole())
    return make_tdms(
        path,
        [
            ("TunnelY", -y, _props("g", fs, t0)),
            ("BPillarLeftY", -sat, _props("g", fs, t0)),
            (door_name, (door + offset_kpa) / SCALE[door_unit], _props(door_unit, fs, t0)),
        ],
    )


def test_a_side_record_without_x_feeds_the_door_input_in_kpa(tmp_path, cal):
    fs, t0, _, y, sat, door = _record(_pole())
    got = load_pulse(_side_tdms(tmp_path / "pole.tdms"))
    assert got.channel_names == ("y", "sat_left", "door_left")
    assert got.meta.source_channels[-1] == "Vehicle/DoorLeftPressure"
    assert np.array_equal(got.channel("y"), y) and np.array_equal(got.channel("sat_left"), sat)
    assert np.allclose(got.channel("door_left"), door, rtol=1e-12, atol=1e-12)
    assert "channel Vehicle/DoorLeftPressure: units 'Pa' converted to kPa" in got.meta.notes
    assert any("frontal input is held at 0 g" in n for n in got.meta.notes)
    run = run_pulse(got, cal)
    assert run.lateral.door_index["left"] is not None
    assert run.lateral.fired_by["thorax_left"] == "door" and not run.result.deployed


@pytest.mark.parametrize("ambient_kpa", [101.325, 70.1])
def test_an_absolute_door_pressure_is_refused_naming_the_channel(tmp_path, ambient_kpa):
    path = _side_tdms(tmp_path / "abs.tdms", offset_kpa=ambient_kpa)
    with pytest.raises(PulsePlausibilityError, match=r"Vehicle/DoorLeftPressure: .*absolute"):
        load_pulse(path)


def test_a_pressure_by_its_unit_or_code_property_and_one_without_a_unit(tmp_path):
    fs, t0, _, y, sat, door = _record(_pole())
    for name, extra in (("DoorLeft", {}), ("Door", {"ISO code": "10DOORLEFR00PR0P"})):
        path = make_tdms(
            tmp_path / f"{name}.tdms",
            [
                ("TunnelY", -y, _props("g", fs, t0)),
                ("SatLeft", -sat, _props("g", fs, t0)),
                (name, door, _props("kPa", fs, t0, **extra)),
            ],
        )
        got = load_pulse(path)
        assert got.channel_names == ("y", "sat_left", "door_left"), name
        assert np.array_equal(got.channel("door_left"), door)  # a pressure is never negated
    path = make_tdms(
        tmp_path / "nounit.tdms",
        [("TunnelX", _quiet(), _props("g")), ("DoorLeftPressure", _quiet(), _props(None))],
    )
    with pytest.raises(PulseFormatError, match="Vehicle/DoorLeftPressure is a pressure with no"):
        load_pulse(path)
    path = make_tdms(
        tmp_path / "norate.tdms",
        [("TunnelX", _quiet(), _props("g")), ("RollRate", _quiet(), _props(None))],
    )
    with pytest.raises(PulseFormatError, match="Vehicle/RollRate is an angular rate with no"):
        load_pulse(path)
    assert load_pulse(path, channel="TunnelX").channel_names == ("x",)  # not chosen: not read


@pytest.mark.parametrize(
    "name,props,want",
    [
        ("LeftFrontDoorPressure", {}, (None, "door_left", "pressure")),  # no code in the text
        ("10DOORLERE00PR0P", {}, (None, "other", "pressure")),  # a rear door's
        ("DoorLeft", {"unit_string": "Pa"}, (None, "door_left", "pressure")),
        ("DoorLeft", {"unit_string": "g"}, (None, "other", "accel")),  # a door's accelerometer
        ("HeadX", {"ISO code": "11HEAD000000ACXA"}, ("x", "other", "accel")),  # a dummy's
        ("Tunnel", {"Direction": "Y", "ISO code": "10TUNL000000ACYP"}, ("y", None, "accel")),
        ("10TUNL000000ACXP", {}, ("x", None, "accel")),
        ("SatLeft", {}, ("y", "bpillar_left", "accel")),
        # an angular rate's unit makes it a rate, as in the CSV reader: about X by its roll word
        ("BodyRoll", {"unit_string": "rad/s"}, ("x", None, "rate")),
        ("Roll", {"unit_string": "deg/s"}, ("x", None, "rate")),
        # an acceleration's words win over a wrong unit (which resolve_units then refuses)
        ("AccelX", {"unit_string": "deg/s"}, ("x", None, "accel")),
    ],
)
def test_tdms_placement_from_the_properties_then_the_name(name, props, want):
    assert tdms_placement(name, props) == want


# --- time bases, unread channels, choices ----------------------------------------------------


@pytest.mark.parametrize(
    "other,why",
    [
        (_props("g", fs=5_000.0, t0=10), "wf_increment"),
        (_props("g", wf_start_offset=-0.0019), "wf_start_offset"),
        (_props("g"), "400 and 399 samples"),
    ],
)
def test_channels_of_different_time_bases_are_an_error_naming_both(tmp_path, other, why):
    y = _quiet(399 if "samples" in why else 400, seed=1)
    path = make_tdms(
        tmp_path / "t.tdms", [("TunnelX", -_quiet(), _props("g")), ("TunnelY", y, other)]
    )
    with pytest.raises(
        PulseAxisError,
        match=rf"channels Vehicle/TunnelX and Vehicle/TunnelY have different time bases \({why}",
    ):
        load_pulse(path)
    assert load_pulse(path, channel="TunnelX").channel_names == ("x",)


def test_time_bases_within_their_tolerance_are_one(tmp_path):
    near = _props("g", wf_start_offset=-0.002 + 0.2e-4, wf_increment=1e-4 * (1 + 1e-12))
    path = make_tdms(
        tmp_path / "t.tdms",
        [("TunnelX", -_quiet(), _props("g")), ("TunnelY", _quiet(seed=1), near)],
    )
    assert load_pulse(path).channel_names == ("x", "y")


@pytest.mark.parametrize(
    "props,data,match",
    [
        (
            _props("g", wf_increment=0.0),
            _quiet(),
            "Vehicle/TunnelY: wf_increment 0.0 is not positive",
        ),
        (_props("g"), np.ones(1), "Vehicle/TunnelY has 1 samples"),
        (
            _props("g"),
            np.r_[_quiet()[:-1], np.inf],
            "Vehicle/TunnelY: non-finite value at sample 399",
        ),
        ({"unit_string": "g"}, _quiet(), "Vehicle/TunnelY has no wf_increment"),
    ],
)
def test_a_chosen_channel_is_checked_naming_it(tmp_path, props, data, match):
    path = make_tdms(
        tmp_path / "t.tdms", [("TunnelX", -_quiet(), _props("g")), ("TunnelY", data, props)]
    )
    with pytest.raises(PulseFormatError, match=match):
        load_pulse(path)


def test_junk_channels_not_chosen_do_not_stop_the_load(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    path = tmp_path / "junk.tdms"
    with TdmsWriter(path) as w:
        w.write_segment(
            [
                ChannelObject("Vehicle", "TunnelX", -_quiet(), _props("g")),
                ChannelObject("Climate", "Temperature", np.full(9, np.nan), {}),  # no unit
                ChannelObject("Climate", "Humidity", np.ones(3), {"wf_increment": -1.0}),
                ChannelObject("Notes", "Operator", ["a", "b"], {}),  # a string channel
            ]
        )
    p = load_pulse(path)
    assert p.channel_names == ("x",) and p.meta.source_channels == ("Vehicle/TunnelX",)
    assert p.meta.name == "tdms-junk-TunnelX"


def test_two_x_channels_are_an_error_asking_to_choose(tmp_path):
    path = make_tdms(
        tmp_path / "xx.tdms",
        [("TunnelX", -_quiet(), _props("g")), ("10TUNL000000ACXP", -_quiet(seed=1), _props("g"))],
    )
    with pytest.raises(PulseAxisError, match="2 X channels.*choose one with --channel"):
        load_pulse(path)
    assert load_pulse(path, channel="Vehicle/10TUNL000000ACXP").meta.source_channels == (
        "Vehicle/10TUNL000000ACXP",
    )


def test_channel_pairs_map_by_group_path_or_bare_name(tmp_path, capsys, acu_json):
    from acu.cli import main

    fs, t0, rec = _full_record()
    x, y = rec["x"], rec["y"]
    path = make_tdms(
        tmp_path / "m.tdms",
        [("ChA", -x, _props("g", fs, t0)), ("ChB", -y, _props("g", fs, t0))],
    )
    with pytest.raises(PulseAxisError, match=r"no X channel \(channels: Vehicle/ChA \(\?\)"):
        load_pulse(path)
    p = load_tdms(path, channel=["ChA", "Vehicle/ChB"], as_axis=["x", "y"])
    assert p.channel_names == ("x", "y") and p.meta.axis_source == "user"
    assert p.meta.source_channels == ("Vehicle/ChA", "Vehicle/ChB")
    assert np.array_equal(p.x_g, x) and np.array_equal(p.channel("y"), y)  # J211, negated
    assert any("Vehicle/ChB (file axis UNKNOWN) mapped to Y" in n for n in p.meta.notes)
    args = ["--channel", "ChA", "--as-axis", "x", "--channel", "ChB", "--as-axis", "y"]
    s = acu_json("show", str(path), *args, "--json")
    assert s["axis"]["channels"] == {"x": "Vehicle/ChA", "y": "Vehicle/ChB"}
    assert s["axis"]["source"] == "user"
    assert main(["run", str(path), "--channel", "ChA", "--as-axis", "x", "--channel", "ChB"]) == 2
    assert "give them in pairs" in capsys.readouterr().err


# --- the class: any subset, any units, either signs ------------------------------------------


def _kinds_of(chosen: list[str]) -> list[str]:
    """``chosen`` made a loadable record: an X unless it is a side or rollover record, and a
    satellite's safing, the central Y, in a side record (``sensing.io.common.map_axes``)."""
    lateral = {"sat_left", "sat_right", "roll_rate_dps"} & set(chosen) and {"y", "z"} & set(chosen)
    kinds = chosen if "x" in chosen or lateral else [*chosen, "x"]
    side_only = {"sat_left", "sat_right"} & set(kinds) and not {"y", "x", "roll_rate_dps"} & set(
        kinds
    )
    return [*kinds, "y"] if side_only else kinds


@HYPO
@given(
    chosen=st.lists(st.sampled_from(MODULE_INPUTS), min_size=1, max_size=9, unique=True),
    spelling=st.lists(st.integers(0, 2), min_size=9, max_size=9),
    unit_pick=st.lists(st.integers(0, 1), min_size=9, max_size=9),
    j211=st.booleans(),
    junk=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_property_tdms_and_csv_loads_of_the_same_data_agree(
    tmp_path_factory, chosen, spelling, unit_pick, j211, junk, seed
):
    """Any subset of the channel kinds, each spelt as DIAdem/IIHS files do, in any of its units,
    in J211 signs (read by default) or the project's (``polarity="decel-positive"``), with or
    without a junk channel: the TDMS and the CSV of the same file values give the same pulse,
    and it is the data in the project's axes and units."""
    folder = tmp_path_factory.mktemp("t")
    kinds = _kinds_of(chosen)
    truth, tdms_chans, csv_cols = {}, [], {}
    for i, k in enumerate(kinds):
        unit = UNITS[QUANTITY.get(k, "accel")][unit_pick[i]]
        truth[k] = _quiet(seed=seed + i)  # each its own values: a swap would show
        values = (J211_SIGN[k] if j211 else 1) * truth[k] / SCALE[unit]
        name, extra = TDMS_NAMES[k][spelling[i]]
        tdms_chans.append((name, values, _props(unit, **extra)))
        csv_cols[f"{CSV_BASE[k]} [{unit}]"] = values
    if junk:
        tdms_chans.append(("Temperature", np.full(5, 21.0), {}))
    tdms = load_tdms(
        make_tdms(folder / "p.tdms", tdms_chans), polarity=None if j211 else "decel-positive"
    )
    csv = load_csv(_csv(folder / "p.csv", csv_cols), polarity="j211" if j211 else None)
    _same_pulse(tdms, csv)
    assert set(tdms.channel_names) == set(kinds)
    for k in kinds:
        assert np.allclose(tdms.channel(k), truth[k], rtol=1e-12, atol=1e-12), k
    assert tdms.meta.polarity_inverted == csv.meta.polarity_inverted


# --- review 25: what a group says, ambiguous names, scaling, start times, own door names ----


def _grouped(path, channels):
    """channels: (group, name, data, properties)."""
    from nptdms import ChannelObject, TdmsWriter

    with TdmsWriter(path) as w:
        w.write_segment([ChannelObject(g, n, d, p) for g, n, d, p in channels])
    return path


@pytest.mark.parametrize(
    ("group", "name"),
    [("Dummy", "ChestY"), ("LeftFrontDoor", "AccelY"), ("Driver", "HeadY"), ("ATD", "AccelY")],
)
def test_a_dummy_or_door_group_feeds_no_vehicle_input(tmp_path, group, name):
    """The group's words place a channel as its name's do: a dummy's chest or a door's
    accelerometer is never the module's Y (the side path's safing)."""
    assert tdms_placement(name, {}, group)[1] == "other"
    path = _grouped(
        tmp_path / "g.tdms",
        [
            ("Vehicle", "TunnelX", -_quiet(), _props("g")),
            (group, name, _quiet(seed=2), _props("g")),
        ],
    )
    p = load_pulse(path)
    assert p.channel_names == ("x",), p.meta.source_channels


def test_a_bare_name_in_two_groups_is_an_error_naming_both(tmp_path):
    path = _grouped(
        tmp_path / "two.tdms",
        [
            ("Vehicle", "AccelX", -_quiet(), _props("g")),
            ("Sled", "AccelX", -_quiet(seed=3), _props("g")),
        ],
    )
    with pytest.raises(PulseAxisError, match="'AccelX' names 2 channels.*Sled/AccelX.*full name"):
        load_pulse(path, channel="AccelX")
    assert load_pulse(path, channel="Vehicle/AccelX").meta.source_channels == ("Vehicle/AccelX",)


def test_a_scaling_nptdms_cannot_apply_is_an_error_not_the_raw_values(tmp_path):
    """nptdms logs a warning and returns the unscaled values: read, they were a quarter of the
    crash (no deploy on a 30 mph barrier)."""
    props = _props("g") | {
        "NI_Number_Of_Scales": 1,
        "NI_Scale[0]_Scale_Type": "Bogus",
    }
    path = _grouped(tmp_path / "s.tdms", [("Vehicle", "TunnelX", -_quiet() / 4, props)])
    with pytest.raises(PulseFormatError, match="Vehicle/TunnelX: cannot be read as scaled"):
        load_pulse(path)


def test_a_lower_case_code_property_places_the_channel(tmp_path):
    assert tdms_placement("Accel_Y", {"ISO code": "11chst0000h3acyp"})[1] == "other"
    assert tdms_placement("Accel_Y", {"ISO code": "10bpille0000acyp"})[1] == "bpillar_left"


def test_channels_of_different_start_times_are_an_error(tmp_path):
    t = np.datetime64("2026-12-24T10:00:00.000000", "us")
    path = _grouped(
        tmp_path / "st.tdms",
        [
            ("Vehicle", "TunnelX", -_quiet(), _props("g", wf_start_time=t)),
            (
                "Vehicle",
                "TunnelY",
                _quiet(seed=4),
                _props("g", wf_start_time=t + np.timedelta64(5, "ms")),
            ),
        ],
    )
    with pytest.raises(PulseAxisError, match="different time bases \\(wf_start_time"):
        load_pulse(path)


@pytest.mark.parametrize("unit", [None, "N/m^2"])
def test_the_module_s_own_door_name_without_a_pressure_unit_is_an_error(tmp_path, unit):
    """``door_left`` is the module's door sensor: without a unit, or in one no reader knows,
    it is refused naming it (as the CSV reader does), not dropped from a side record."""
    path = _grouped(
        tmp_path / "d.tdms",
        [
            ("Vehicle", "TunnelX", -_quiet(), _props("g")),
            ("Vehicle", "door_left", np.zeros(_quiet().size), _props(unit)),
        ],
    )
    with pytest.raises(PulseFormatError, match="door_left"):
        load_pulse(path)
