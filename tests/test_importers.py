"""Importers: good files and every kind of bad file, for CSV, EV5, ISO-MME and TDMS."""

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sensing import load_pulse
from sensing.conditioning import condition
from sensing.errors import PulseFormatError
from sensing.io import load_csv, load_ev5, load_mme, load_tdms
from sensing.kinematics import delta_v


def write(path, text):
    path.write_text(text)
    return path


# ---- CSV ------------------------------------------------------------------------------


def csv_text(n=50, fs=10_000.0, header=True, y=False):
    lines = ["time_s,accel_g" + (",accel_y_g" if y else "")] if header else []
    for k in range(n):
        t = (k - 10) / fs
        lines.append(f"{t:.6f},{k * 0.1:.4f}" + (f",{-k * 0.01:.4f}" if y else ""))
    return "\n".join(lines) + "\n"


def test_csv_good_with_and_without_header(tmp_path):
    p = load_pulse(write(tmp_path / "a.csv", csv_text()))
    assert p.fs_hz == pytest.approx(10_000.0)
    assert p.t0_index == 10
    assert p.x_g[12] == pytest.approx(1.2)
    assert not p.meta.polarity_inverted
    q = load_csv(write(tmp_path / "b.csv", csv_text(header=False, y=True)))
    assert q.channel_names == ("x", "y")


def test_csv_units_and_polarity(tmp_path):
    path = write(tmp_path / "a.csv", csv_text())
    p = load_csv(path, units="m/s^2", polarity="acceleration-positive")
    assert p.x_g[12] == pytest.approx(-1.2 / 9.80665)
    assert p.meta.polarity_inverted
    with pytest.raises(PulseFormatError, match="not an acceleration unit"):
        load_csv(path, units="furlongs")


@pytest.mark.parametrize(
    ("body", "match", "line"),
    [
        ("0.0,1\n0.0001,abc\n", "not a number", 2),
        ("0.0,1\n0.0001,nan\n", "not finite", 2),
        ("0.0,1\n0.0001,inf\n", "not finite", 2),
        ("0.0,1\n0.0002,1\n0.0001,1\n", r"does not increase \(0\.0002 then 0\.0001\)", 3),
        ("0.0,1\n0.0001,1\n0.0005,1\n0.0006,1\n", "non-uniform", 3),
        ("0.0,1\n0.0001,1\n0.0002\n", "truncated", 3),
        ("0.0\n0.0001\n", "expected 2 or 3 columns", 1),
        ("0.0,1\n0.0001,1\n0.0002,1", "does not end with a newline", 3),
        ("time_s,accel_g\n", "no data rows", None),
        ("0.001,1\n0.0011,1\n", "time zero is outside", None),
    ],
)
def test_csv_bad_files_name_file_and_line(tmp_path, body, match, line):
    path = write(tmp_path / "bad.csv", body)
    with pytest.raises(PulseFormatError, match=match) as e:
        load_csv(path)
    assert e.value.line == line
    assert "bad.csv" in str(e.value)


def test_unknown_format_and_missing_file(tmp_path):
    with pytest.raises(PulseFormatError, match="unknown pulse format"):
        load_pulse(write(tmp_path / "x.xyz", "1"))
    with pytest.raises(PulseFormatError, match="no such file"):
        load_pulse(tmp_path / "missing.csv")


def test_binary_garbage_is_a_format_error(tmp_path):
    path = tmp_path / "g.csv"
    path.write_bytes(b"\xff\xfe\x00\x01" * 20)
    with pytest.raises(PulseFormatError):
        load_csv(path)


# ---- EV5: the real NHTSA files ------------------------------------------------------------


def test_nhtsa_10146_ch093(nhtsa_dir):
    p = load_pulse(nhtsa_dir / "v10146.093")
    assert p.meta.impact_speed_kmh == pytest.approx(57.09)
    assert p.meta.test_number == "10146"
    assert p.meta.polarity_inverted
    assert "CAMRY" in p.meta.vehicle
    assert "CROSSMEMBER" in p.meta.sensor_location
    assert p.fs_hz == pytest.approx(10_000.0)
    assert p.time_s[0] == pytest.approx(-0.050)
    c = condition(p, 60)
    a = c.from_time_zero()
    assert a.max() == pytest.approx(45, abs=1.5)  # primer: about 45 g at 63 ms
    assert np.argmax(a) / p.fs_hz == pytest.approx(0.063, abs=0.002)
    assert delta_v(a, p.fs_hz).max() * 3.6 == pytest.approx(66, abs=1.0)


def test_nhtsa_7292_with_lateral_channel(nhtsa_dir):
    p = load_ev5(nhtsa_dir / "v07292.145", lateral=nhtsa_dir / "v07292.146")
    assert p.channel_names == ("x", "y")
    assert p.fs_hz == pytest.approx(12_500.0)
    assert p.meta.impact_speed_kmh == pytest.approx(113.4)
    a = condition(p, 60).from_time_zero()
    assert a.max() == pytest.approx(40, abs=1.5)


def test_nhtsa_7292_the_struck_car_is_at_rest(nhtsa_dir):
    """Each curve's speed is its vehicle's (the VEHICLE section's VEHSPD): the struck Taurus
    of 7292 was parked, and read the test's 113.4 km/h in `acu show` and its EDR (a 0.0 was
    taken for "none"; helper 32)."""
    from sensing.io.ev5 import VEHICLE_SPEED_FIELD

    assert VEHICLE_SPEED_FIELD == 41
    assert load_pulse(nhtsa_dir / "v07292.271").meta.impact_speed_kmh == 0.0
    assert load_pulse(nhtsa_dir / "v07292.145").meta.impact_speed_kmh == pytest.approx(113.4)
    assert load_pulse(nhtsa_dir / "v10146.093").meta.impact_speed_kmh == pytest.approx(57.09)


@pytest.mark.parametrize(
    "curve_speed,vehicle_row,want",
    [
        ("0.0", None, 0.0),  # the curve's own 0.0 is a speed, not a missing one
        ("31.0", None, 31.0),
        ("", None, 40.0),  # no curve speed: the test's
        ("40.0", "1|" + "|" * 40 + "0.0|", 0.0),  # the vehicle's own speed first
        ("40.0", "1|" + "|" * 40 + "x|", 40.0),  # an unreadable VEHSPD: the curve's
    ],
)
def test_ev5_speed_is_the_curve_s_vehicle_s(tmp_path, curve_speed, vehicle_row, want):
    rows = f"1|1|AC|NA|TUNL|XG|SEC|G'S|2800|MFG|01/JAN/2020|800|1|{curve_speed}|-5|14|100|AM|P|TUNNEL X"
    if vehicle_row is not None:
        rows = "----- VEHICLE -----\n" + vehicle_row + "\n----- INSTRUMENTATION -----\n" + rows
        path = _ev5_fixture(tmp_path, header_rows=rows)
        text = (tmp_path / "v00042.EV5").read_text()
        # the fixture's INSTRUMENTATION heading comes before the rows given: move VEHICLE up
        text = text.replace(
            "----- INSTRUMENTATION -----\n----- VEHICLE -----", "----- VEHICLE -----"
        )
        (tmp_path / "v00042.EV5").write_text(text)
    else:
        path = _ev5_fixture(tmp_path, header_rows=rows)
    assert load_pulse(path).meta.impact_speed_kmh == want


def _ev5_fixture(tmp_path, n=20, interval_us=100, rows=None, header_rows=None):
    header = (
        "\n".join(
            [
                "# Source: NHTSA Vehicle Database - Test Number: 00042",
                "----- TEST -----",
                "V5|TEST CAR INTO BARRIER|PURPOSE|01/JAN/2020|LAB|C|R|NCA|VTB|CON|DRY|22|OTH|OTH|40.0|0|0|0|1|X",
                "----- INSTRUMENTATION -----",
                header_rows
                or f"1|1|AC|NA|TUNL|XG|SEC|G'S|2800|MFG|01/JAN/2020|800|1|40.0|-5|{n - 6}|{interval_us}|AM|P|TUNNEL X",
            ]
        )
        + "\n"
    )
    write(tmp_path / "v00042.EV5", header)
    if rows is None:
        rows = "".join(f"{(k - 5) * interval_us * 1e-6:.6f}\t{-k * 0.5:.4f}\n" for k in range(n))
    return write(tmp_path / "v00042.001", rows)


def test_ev5_synthetic_good(tmp_path):
    p = load_pulse(_ev5_fixture(tmp_path))
    assert p.t0_index == 5 and p.x_g[7] == pytest.approx(3.5)  # negated: -3.5 in the file


@pytest.mark.parametrize(
    ("rows", "match"),
    [
        ("0.0\t1\n", "samples where the header promises"),
        ("".join(f"{(k - 5) * 1e-4:.6f}\t{k}\n" for k in range(19)), "truncated or padded"),
        (
            "".join(f"{(k - 5) * 1e-4:.6f}\t{'x' if k == 3 else k}\n" for k in range(20)),
            "not a number",
        ),
        (
            "".join(f"{(k - 5) * 1e-4:.6f}\t{'nan' if k == 3 else k}\n" for k in range(20)),
            "not finite",
        ),
        ("".join(f"{(k - 5) * 2e-4:.6f}\t{k}\n" for k in range(20)), "does not match the header"),
        ("".join(f"{(k - 5) * 1e-4:.6f}\t{k}\t9\n" for k in range(20)), "where 2 expected"),
    ],
)
def test_ev5_bad_channel_files(tmp_path, rows, match):
    with pytest.raises(PulseFormatError, match=match):
        load_pulse(_ev5_fixture(tmp_path, rows=rows))


def test_ev5_missing_header_and_unknown_curve(tmp_path):
    path = write(tmp_path / "v00099.001", "0.0\t1\n")
    with pytest.raises(PulseFormatError, match="no EV5 header"):
        load_pulse(path)
    ch = _ev5_fixture(tmp_path)
    other = ch.with_suffix(".007")
    other.write_text(ch.read_text())
    with pytest.raises(PulseFormatError, match="curve 7 is not in the header"):
        load_pulse(other)


def test_ev5_bad_instrumentation_line(tmp_path):
    with pytest.raises(PulseFormatError, match="INSTRUMENTATION"):
        load_pulse(_ev5_fixture(tmp_path, header_rows="1|1|AC|NA"))


# ---- ISO-MME ------------------------------------------------------------------------------


def _mme_field(name, value):
    return f"{name:<28s}:{value}"


def make_mme(tmp_path, n=30, dt=1e-4, t_first=-0.001, unit="m/s**2", values=None, n_header=None):
    root = tmp_path / "T0001"
    (root / "Channel").mkdir(parents=True)
    write(
        root / "T0001.mme",
        "\n".join(
            [
                _mme_field("Data format edition number", "1.6"),
                _mme_field("Laboratory name", "Test lab"),
                _mme_field("Test number", "T0001"),
                _mme_field("Type of the test", "FULL FRONTAL"),
                _mme_field("Name of test object 1", "Generic sedan"),
                _mme_field("Velocity test object 1", "15.6"),
            ]
        )
        + "\n",
    )
    write(
        root / "Channel" / "T0001.chn",
        "\n".join(
            [
                _mme_field("Instrumentation standard", "ISO 6487"),
                _mme_field("Number of channels", "1"),
                _mme_field("Name of channel 001", "10TUNL000000ACXP / vehicle tunnel X"),
            ]
        )
        + "\n",
    )
    values = values if values is not None else [f"{-9.80665 * k:.5f}" for k in range(n)]
    write(
        root / "Channel" / "T0001.001",
        "\n".join(
            [
                _mme_field("Instrumentation standard", "ISO 6487"),
                _mme_field("Channel code", "10TUNL000000ACXP"),
                _mme_field("Name of the channel", "Vehicle tunnel acceleration X"),
                _mme_field("Direction", "X"),
                _mme_field("Unit", unit),
                _mme_field("Time of first sample", f"{t_first}"),
                _mme_field("Sampling interval", f"{dt}"),
                _mme_field("Number of samples", f"{n_header or n}"),
                *values,
            ]
        )
        + "\n",
    )
    return root


def test_mme_good_by_test_file_and_by_channel_file(tmp_path):
    root = make_mme(tmp_path)
    p = load_pulse(root / "T0001.mme")
    assert p.fs_hz == pytest.approx(10_000.0)
    assert p.t0_index == 10
    assert p.x_g[4] == pytest.approx(4.0)  # m/s^2 -> g, X negated
    assert p.meta.impact_speed_kmh == pytest.approx(15.6 * 3.6)
    assert p.meta.vehicle == "Generic sedan"
    q = load_pulse(root / "Channel" / "T0001.001")
    assert np.array_equal(p.accel_g, q.accel_g)
    r = load_mme(root / "T0001.mme", channel="10TUNL000000ACXP")
    assert np.array_equal(p.accel_g, r.accel_g)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(n_header=40), "where the header says 40"),
        (dict(values=["1.0"] * 10 + ["oops"] + ["1.0"] * 19), "not a number"),
        (dict(values=["1.0"] * 10 + ["nan"] + ["1.0"] * 19), "not finite"),
        (dict(unit="volts"), "not an acceleration unit"),
        (dict(dt=0), "not positive"),
        (dict(t_first=0.5), "time zero is outside"),
    ],
)
def test_mme_bad(tmp_path, kwargs, match):
    root = make_mme(tmp_path, **kwargs)
    with pytest.raises(PulseFormatError, match=match):
        load_pulse(root / "T0001.mme")


def test_mme_not_an_mme_file(tmp_path):
    with pytest.raises(PulseFormatError, match="not an ISO-MME"):
        load_pulse(write(tmp_path / "x.mme", "hello : world\n"))


# ---- TDMS ---------------------------------------------------------------------------------


def make_tdms(path, data, props):
    from nptdms import ChannelObject, TdmsWriter

    with TdmsWriter(path) as w:
        w.write_segment(
            [ChannelObject("Vehicle", "TunnelX", np.asarray(data, dtype=float), properties=props)]
        )
    return path


def test_tdms_good(tmp_path):
    path = make_tdms(
        tmp_path / "t.tdms",
        -np.arange(100) * 0.1,
        {"wf_increment": 1e-4, "wf_start_offset": -0.002, "unit_string": "g"},
    )
    p = load_pulse(path, channel="Vehicle/TunnelX")
    assert p.fs_hz == pytest.approx(10_000.0) and p.t0_index == 20
    assert p.x_g[30] == pytest.approx(3.0)


@pytest.mark.parametrize(
    ("props", "data", "match"),
    [
        ({"wf_start_offset": 0.0}, np.ones(10), "no wf_increment"),
        ({"wf_increment": 1e-4}, [1.0, np.nan, 1.0], "non-finite"),
        ({"wf_increment": 1e-4, "unit_string": "V"}, np.ones(10), "not an acceleration unit"),
        ({"wf_increment": -1.0}, np.ones(10), "not positive"),
    ],
)
def test_tdms_bad(tmp_path, props, data, match):
    path = make_tdms(tmp_path / "t.tdms", data, props)
    with pytest.raises(PulseFormatError, match=match):
        load_pulse(path)


def test_tdms_garbage_and_unknown_channel(tmp_path):
    with pytest.raises(PulseFormatError, match="not a readable TDMS"):
        load_pulse(write(tmp_path / "g.tdms", "not tdms at all"))
    path = make_tdms(tmp_path / "t.tdms", np.ones(10), {"wf_increment": 1e-4})
    with pytest.raises(PulseFormatError, match="no channel 'nope'"):
        load_tdms(path, channel="nope")


def test_a_time_base_in_ms_read_as_s_is_named(tmp_path, capsys):
    """Milliseconds in a column the header calls seconds make a 10 kHz record 10 Hz: below the
    module's 2 kHz, an error that says what the likely mistake is and how to state it."""
    from acu.cli import main

    t_ms = np.arange(-10, 150) / 10.0  # 10 kHz, in ms
    rows = "\n".join(f"{t!r},{(5.0 if t >= 0 else 0.0)!r}" for t in t_ms.tolist())
    path = write(tmp_path / "ms.csv", "time_s,accel_x_g\n" + rows + "\n")
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert "input rate 10 Hz is below the module rate 2000 Hz" in err
    assert "(a time base in ms read as s? 10000 Hz if so: name the CSV column time_ms)" in err
    fixed = write(tmp_path / "ms2.csv", "time_ms,accel_x_g\n" + rows + "\n")
    assert main(["run", str(fixed)]) == 0


@settings(max_examples=30, deadline=None)
@given(step_s=st.floats(min_value=1e-300, max_value=0.99e-7), starts_at_zero=st.booleans())
def test_property_a_rate_no_record_has_is_refused_by_name(tmp_path_factory, step_s, starts_at_zero):
    """A time step under 0.1 us (above MAX_INPUT_RATE_HZ, 10 MHz) is a time base in the wrong
    unit or a corrupt file: a clear error naming the rate, never an array too big to allocate
    (CI's fuzz found 3.4e195 Hz reaching the 20 ms rest lead before time zero as a ValueError)."""
    k = np.arange(4) - (0 if starts_at_zero else 1)
    rows = "\n".join(f"{t!r},0.0" for t in (k * step_s).tolist())
    path = write(tmp_path_factory.mktemp("fast") / "fast.csv", "time_s,accel_x_g\n" + rows + "\n")
    with pytest.raises(PulseFormatError, match=r"sample rate .* Hz is not a crash record's"):
        load_csv(path)


def test_a_1_mhz_record_is_read(tmp_path):
    """The bound leaves room for a shock rig's 1 MHz."""
    rows = "\n".join(f"{t!r},0.0" for t in ((np.arange(3000) - 1000) / 1e6).tolist())
    path = write(tmp_path / "mhz.csv", "time_s,accel_x_g\n" + rows + "\n")
    assert load_csv(path).fs_hz == pytest.approx(1e6)


def test_a_2_khz_record_with_rounded_times_is_at_the_module_rate(tmp_path, capsys):
    """Times written with 4 decimals make a 2 kHz record's span-over-samples rate
    1999.9999999999998 Hz: that is the module's rate, not a rate below it (helper 27)."""
    from acu.cli import main

    k = np.arange(536) - 40
    rows = "\n".join(f"{t:.4f},{(20.0 if 0 <= t < 0.1 else 0.0)!r}" for t in (k / 2000.0).tolist())
    path = write(tmp_path / "f2000.csv", "time_s,accel_x_g\n" + rows + "\n")
    assert load_csv(path).fs_hz < 2000.0  # the span says so; the module takes it
    assert main(["run", str(path)]) == 0
    assert ": DEPLOY (" in capsys.readouterr().out


@settings(max_examples=60, deadline=None)
@given(
    unit=st.sampled_from(["m/s^2", "m/s2", "ms2", "mps2", "ft/s^2", "g", "mg", "km/h/ms"]),
    form=st.sampled_from(
        ["accel_x [{u}]", "Accel X ({u}) CFC60", "accel_x [{u}] filtered", "accel_x {{{u}}}",
         "accel_x_{u}", "accel_x_{u}_cfc60", "ax ({u})"]
    ),
)  # fmt: skip
def test_property_a_unit_in_a_header_is_read_wherever_it_stands(tmp_path_factory, unit, form):
    """A unit stated anywhere in a header cell (a bracket mid-name, braces, a word before a
    filter note) is the column's unit: converted and said, or an error naming it. Never g
    assumed (helper 27: an 8 mph crash in m/s^2 under 'Accel X (m/s^2) CFC60' fired)."""
    from sensing.io.common import UNIT_SCALE_TO_G, unit_key

    header = form.format(u=unit)
    if "_{u}" in form and "/" in unit:
        return  # a quotient is not a word of an underscored name ("accel_x_m/s^2_cfc60")
    t = np.arange(-20, 300) / 10_000.0
    v = np.where(t >= 0, 3.0, 0.0)
    body = "\n".join(f"{a!r},{b!r}" for a, b in zip(t.tolist(), v.tolist(), strict=True))
    path = write(tmp_path_factory.mktemp("u") / "u.csv", f"time_s,{header}\n{body}\n")
    scale = UNIT_SCALE_TO_G.get(unit_key(unit))
    if scale is None:
        with pytest.raises(PulseFormatError, match=f"unit '{re.escape(unit)}' is not"):
            load_csv(path)
        return
    p = load_csv(path)
    assert p.x_g[-1] == pytest.approx(3.0 * scale, rel=1e-12), header
    if unit != "g":
        assert any("converted to g" in n for n in p.meta.notes), header


def _ev5_half_sine(
    tmp_path, v0_kmh: float, dv_kmh: float, unit: str, scale: float, test_type: str = "VTB"
) -> str:
    """An EV5 pair: a barrier test at ``v0_kmh`` whose tunnel X is a 100 ms half-sine of
    ``dv_kmh`` (J211: deceleration negative), written times ``scale`` under ``unit``."""
    fs, dur = 10_000.0, 0.100
    n_pre, n = 200, 4000
    t = (np.arange(n) - n_pre) / fs
    peak_g = dv_kmh / 3.6 / 9.80665 * np.pi / (2 * dur)
    a = np.where((t >= 0) & (t < dur), peak_g * np.sin(np.pi * t / dur), 0.0)
    header = "\n".join(
        [
            "# Source: NHTSA Vehicle Database - Test Number: 00043",
            "----- TEST -----",
            f"V5|CAR INTO BARRIER|P|01/JAN/2020|LAB|C|R|NCA|{test_type}|CON|DRY|22|OTH|OTH|{v0_kmh}|0|0|0|1|X",
            "----- INSTRUMENTATION -----",
            f"1|1|AC|NA|TUNL|XG|SEC|{unit}|2800|MFG|01/JAN/2020|800|1|{v0_kmh}|-{n_pre}|"
            f"{n - n_pre - 1}|100|AM|P|TUNNEL X",
        ]
    )
    write(tmp_path / "v00043.EV5", header + "\n")
    rows = "".join(f"{ti:.6f}\t{-ai * scale:.6f}\n" for ti, ai in zip(t, a, strict=True))
    return write(tmp_path / "v00043.001", rows)


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(v0=st.floats(10.0, 120.0), e=st.floats(0.0, 0.5))
def test_property_a_unit_label_off_by_g_is_caught_by_the_file_s_own_speed(tmp_path, v0, e):
    """A barrier crash changes the vehicle's speed by (1 + e) v0: read right it loads; its
    m/s^2 under a g label (9.81 times) or its g under an m/s^2 label (0.102 times) is refused
    naming the impact speed, where both had given a plausible wrong decision (a 12.9 km/h
    barrier fired; 10146 did not; helper 33). Limits restated: 0.3 to 2.5 times the speed."""
    from sensing.errors import PulsePlausibilityError
    from sensing.io.plausibility import DV_PER_SPEED_MAX, DV_PER_SPEED_MIN

    assert (DV_PER_SPEED_MIN, DV_PER_SPEED_MAX) == (0.3, 2.5)
    dv = v0 * (1 + e)
    p = load_pulse(_ev5_half_sine(tmp_path, v0, dv, "G'S", 1.0))
    assert delta_v(condition(p, 60).from_time_zero(), p.fs_hz).max() * 3.6 == pytest.approx(
        dv, rel=0.02
    )
    with pytest.raises(PulsePlausibilityError, match=r"m/s\^2 read as g"):
        load_pulse(_ev5_half_sine(tmp_path, v0, dv, "G'S", 9.80665))
    with pytest.raises(PulsePlausibilityError, match=r"g read as m/s\^2"):
        load_pulse(_ev5_half_sine(tmp_path, v0, dv, "M/S**2", 1.0))
    # stated, the units are taken as they are (a warning, not an error)
    assert load_pulse(_ev5_half_sine(tmp_path, v0, dv, "M/S**2", 1.0), units="g").fs_hz == 10_000.0


@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(fs=st.sampled_from([1000.0, 2000.0, 10_000.0, 20_000.0]), unit=st.sampled_from(["ms", "us"]))
def test_property_a_time_in_s_under_an_ms_label_is_refused(tmp_path, fs, unit):
    """10146 written with its time in s under `time [ms]` read at 10 MHz, 0.35 ms long, and
    ran to 'no deploy' (helper 33): a time column in ms or us spanning under 2 of its units
    is refused; the same record in that unit loads at its rate. Limit restated: 2 units."""
    from sensing.io.csv import MIN_SPAN_UNITS

    assert MIN_SPAN_UNITS == 2.0
    t = np.arange(-int(0.02 * fs), int(0.3 * fs)) / fs
    x = np.where((t >= 0) & (t < 0.1), 20.0 * np.sin(np.pi * np.clip(t, 0, 0.1) / 0.1), 0.0)
    scale = {"ms": 1e3, "us": 1e6}[unit]
    good = tmp_path / "good.csv"
    good.write_text(
        f"time [{unit}],accel_x [g]\n"
        + "".join(f"{a * scale!r},{b!r}\n" for a, b in zip(t.tolist(), x.tolist(), strict=True))
    )
    assert load_csv(good).fs_hz == pytest.approx(fs)
    bad = tmp_path / "bad.csv"
    bad.write_text(
        f"time [{unit}],accel_x [g]\n"
        + "".join(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), x.tolist(), strict=True))
    )
    with pytest.raises(PulseFormatError, match=f"a time in s under an {unit} label"):
        load_csv(bad)


@pytest.mark.parametrize("v0,dv", [(20.0, 3.0), (70.0, 4.0), (50.0, 14.0)])
def test_a_small_delta_v_at_speed_is_refused_only_in_a_barrier_test(tmp_path, v0, dv):
    """The floor holds where the vehicle must stop (NHTSA VTB); an abuse run, a deer at speed
    or a heavy striker changes its speed far less, and loads (helper 34: the floor refused
    them all, naming the wrong cause)."""
    from sensing.errors import PulsePlausibilityError

    for test_type in ("VTV", "OTH"):
        assert load_pulse(_ev5_half_sine(tmp_path, v0, dv, "G'S", 1.0, test_type)).fs_hz > 0
    with pytest.raises(PulsePlausibilityError, match="times the impact speed"):
        load_pulse(_ev5_half_sine(tmp_path, v0, dv, "G'S", 1.0, "VTB"))


def test_stated_units_keep_the_other_checks(tmp_path):
    """With --units stated the speed finding is a warning, and the polarity check still runs
    (it had returned before it: a pulse of the wrong sign loaded; helper 34)."""
    from sensing.errors import PulsePlausibilityError

    path = _ev5_half_sine(tmp_path, 50.0, 14.0, "G'S", -1.0)  # decel-positive under J211
    with pytest.raises(PulsePlausibilityError, match="wrong polarity"):
        load_pulse(path, units="g")
