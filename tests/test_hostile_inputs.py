"""Issue 12, "Inputs" (findings 7-10): every importer knows each channel's axis, units and
polarity, refuses what it cannot make sense of, and says what it did.

One regression test per finding, named after it, and hypothesis property tests over each class
(header spellings, units, axis columns, polarity, outlier magnitudes). Files are built in
``tmp_path``; the NHTSA channels are read in place (and the tests that need them skip without).
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from acu.cli import main
from sensing.errors import (
    PulseAxisError,
    PulseFormatError,
    PulsePlausibilityError,
)
from sensing.io import classify_replay_input, load_pulse
from sensing.kinematics import G0
from sensing.library import library_pulse

PROPS = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def _crash(name: str = "frontal-30mph"):
    """A must-fire library crash, decel-positive X, 10 kHz."""
    return library_pulse(name)


def write_csv(path: Path, columns: dict[str, np.ndarray], units_row: list[str] | None = None):
    names = list(columns)
    lines = [",".join(names)]
    if units_row is not None:
        lines.append(",".join(units_row))
    data = np.column_stack([columns[n] for n in names])
    lines += [",".join(f"{v:.7g}" for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n")
    return path


def crash_columns(p=None):
    p = p or _crash()
    return p.time_s, p.x_g


def cli(capsys, *argv):
    """Run ``acu ARGV``: (exit status, stdout, stderr)."""
    rc = main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def assert_one_line_error(rc, err, *needles):
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ": error: " in ln]
    assert len(errors) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in errors[0], errors[0]


# ---- synthetic EV5, ISO-MME and TDMS files ------------------------------------------------


def make_ev5(
    folder: Path,
    values: np.ndarray,
    axis="XG",
    units="G'S",
    curve=1,
    interval_us=100,
    first=-200,
    extra_curves=(),
):
    """An EV5 header and channel file ``v00042.CCC`` (values as recorded, J211 signs)."""
    n = values.size
    rows = [
        f"1|{curve}|AC|NA|TUNL|{axis}|SEC|{units}|2800|MFG|01/JAN/2020|2000|1|48.0|{first}|"
        f"{first + n - 1}|{interval_us}|AM|P|TUNNEL"
    ]
    for c, ax in extra_curves:
        rows.append(
            f"1|{c}|AC|NA|TUNL|{ax}|SEC|G'S|2800|MFG|01/JAN/2020|2000|1|48.0|{first}|"
            f"{first + n - 1}|{interval_us}|AM|P|TUNNEL"
        )
    (folder / "v00042.EV5").write_text(
        "\n".join(
            [
                "# Source: NHTSA Vehicle Database - Test Number: 00042",
                "----- TEST -----",
                "V5|TEST CAR|P|01/JAN/2020|LAB|C|R|NCA|VTB|CON|DRY|22|OTH|OTH|48.0|0|0|0|1|X",
                "----- INSTRUMENTATION -----",
                *rows,
            ]
        )
        + "\n"
    )
    t = (first + np.arange(n)) * interval_us * 1e-6
    path = folder / f"v00042.{curve:03d}"
    path.write_text("".join(f"{a:.6f}\t{v:.6g}\n" for a, v in zip(t, values, strict=True)))
    return path


def _mme_field(name, value):
    return f"{name:<28s}:{value}"


def make_mme(
    tmp_path: Path,
    values_g: np.ndarray,
    code="10TUNL000000ACXP",
    direction="X",
    unit="g",
    t_first=-0.02,
    dt=1e-4,
    number="001",
):
    root = tmp_path / "T0001"
    (root / "Channel").mkdir(parents=True, exist_ok=True)
    (root / "T0001.mme").write_text(
        "\n".join(
            [
                _mme_field("Data format edition number", "1.6"),
                _mme_field("Test number", "T0001"),
                _mme_field("Name of test object 1", "Generic sedan"),
                _mme_field("Velocity test object 1", "13.4"),
            ]
        )
        + "\n"
    )
    head = [
        _mme_field("Channel code", code),
        _mme_field("Name of the channel", "Vehicle tunnel acceleration"),
        *([_mme_field("Direction", direction)] if direction is not None else []),
        _mme_field("Unit", unit),
        _mme_field("Time of first sample", f"{t_first}"),
        _mme_field("Sampling interval", f"{dt}"),
        _mme_field("Number of samples", f"{values_g.size}"),
    ]
    (root / "Channel" / f"T0001.{number}").write_text(
        "\n".join(head + [f"{v:.6g}" for v in values_g]) + "\n"
    )
    return root


def make_tdms(path: Path, channels: list[tuple[str, np.ndarray, dict]]):
    from nptdms import ChannelObject, TdmsWriter

    with TdmsWriter(path) as w:
        w.write_segment(
            [
                ChannelObject("Vehicle", name, np.asarray(d, dtype=float), properties=props)
                for name, d, props in channels
            ]
        )
    return path


def tdms_props(p, **extra):
    d = {"wf_increment": 1.0 / p.fs_hz, "wf_start_offset": float(p.time_s[0]), "unit_string": "g"}
    d.update(extra)
    return d


# ---- finding 7: axis ------------------------------------------------------------------------


def test_f07_ev5_lateral_channel_is_not_run_as_x(tmp_path, capsys):
    p = _crash()
    path = make_ev5(tmp_path, p.x_g, axis="YG", first=-p.t0_index)
    with pytest.raises(PulseAxisError, match=r"no X channel \(channels: 1 \(Y\)\)"):
        load_pulse(path)
    rc, out, err = cli(capsys, "run", path)
    assert_one_line_error(rc, err, "v00042.001", "no X channel", "--as-axis x")
    assert "DEPLOY" not in out
    # mapped explicitly it runs, and says so
    q = load_pulse(path, channel="1", as_axis="x")
    assert q.channel_names == ("x",) and q.meta.axis_source == "user"
    assert np.allclose(q.x_g, p.x_g, atol=1e-5)  # a Y channel keeps its recorded sign
    assert not q.meta.polarity_inverted
    rc, out, err = cli(capsys, "run", path, "--channel", "1", "--as-axis", "x")
    assert rc == 0 and "mapped to X by --as-axis" in out and "DEPLOY" in out
    # J211 signs asked for explicitly: negated, and here then the wrong way round
    with pytest.raises(PulsePlausibilityError, match="--polarity decel-positive"):
        load_pulse(
            make_ev5(tmp_path, -p.x_g, axis="YG", first=-p.t0_index), channel="1", as_axis="x"
        )


def test_f07_nhtsa_7292_ch146_is_an_error_naming_the_channels(nhtsa_dir, capsys):
    rc, out, err = cli(capsys, "run", nhtsa_dir / "v07292.146")
    assert_one_line_error(rc, err, "v07292.146", "146 (Y)", "v07292.145")
    rc, out, err = cli(capsys, "show", nhtsa_dir / "v07292.146")
    assert_one_line_error(rc, err, "no X channel")
    rc, out, _ = cli(capsys, "show", nhtsa_dir / "v07292.146", "--channel", "146", "--as-axis", "x")
    assert rc == 0 and "YG, mapped by --as-axis" in out


def test_f07_show_prints_the_axis(nhtsa_dir, capsys, acu_json):
    rc, out, _ = cli(capsys, "show", nhtsa_dir / "v07292.145")
    assert rc == 0 and "X = channel 145 (file axis XG" in out
    s = acu_json("show", str(nhtsa_dir / "v07292.145"), "--json")
    assert s["axis"] == {"file_axis": "XG", "channels": {"x": "145"}, "source": "file"}


def test_f07_mme_y_channel_is_not_run_as_x(tmp_path, capsys):
    p = _crash()
    root = make_mme(
        tmp_path, p.x_g, code="10TUNL000000ACYP", direction="Y", t_first=float(p.time_s[0])
    )
    for path in (root / "T0001.mme", root / "Channel" / "T0001.001"):
        with pytest.raises(PulseAxisError, match="no X") as e:
            load_pulse(path)
        assert "10TUNL000000ACYP" in str(e.value)
        rc, out, err = cli(capsys, "run", path)
        assert_one_line_error(rc, err, "10TUNL000000ACYP (Y)")
    q = load_pulse(root / "T0001.mme", channel="10TUNL000000ACYP", as_axis="x")
    assert q.meta.source_channels == ("10TUNL000000ACYP",)


def test_f07_mme_channel_without_direction_is_not_assumed_x(tmp_path):
    p = _crash()
    root = make_mme(
        tmp_path, -p.x_g, code="10TUNL000000AC00", direction=None, t_first=float(p.time_s[0])
    )
    with pytest.raises(PulseAxisError, match=r"\(\?\)"):
        load_pulse(root / "Channel" / "T0001.001")


def test_f07_tdms_first_channel_y_or_unitless_is_not_run_as_x(tmp_path, capsys):
    p = _crash()
    ypath = make_tdms(
        tmp_path / "y.tdms",
        [("TunnelY", -p.x_g, tdms_props(p)), ("TunnelX", -0.5 * p.x_g, tdms_props(p))],
    )
    q = load_pulse(ypath)  # the X input is the X channel, not the first one; Y is the Y one
    assert q.channel_names == ("x", "y")
    assert q.meta.source_channels == ("Vehicle/TunnelX", "Vehicle/TunnelY")
    assert np.allclose(q.x_g, 0.5 * p.x_g)
    assert np.allclose(q.channel("y"), p.x_g)  # J211 Y negated into the module's
    only_y = make_tdms(tmp_path / "oy.tdms", [("TunnelY", -p.x_g, tdms_props(p))])
    rc, out, err = cli(capsys, "run", only_y)
    assert_one_line_error(rc, err, "Vehicle/TunnelY (Y)")
    props = tdms_props(p)
    del props["unit_string"]
    nounit = make_tdms(tmp_path / "nu.tdms", [("Ch0", -p.x_g, props)])
    with pytest.raises(PulseAxisError, match=r"Vehicle/Ch0 \(\?\)"):
        load_pulse(nounit)
    with pytest.raises(PulseFormatError, match="no unit_string"):
        load_pulse(nounit, channel="Ch0", as_axis="x")
    r = load_pulse(nounit, channel="Ch0", as_axis="x", units="g")
    assert np.allclose(r.x_g, p.x_g)


def test_f07_csv_accel_g_in_the_third_column_is_x(tmp_path):
    t, x = crash_columns()
    path = write_csv(tmp_path / "c.csv", {"time_s": t, "accel_y_g": 0.1 * x, "accel_g": x})
    p = load_pulse(path)
    assert p.channel_names == ("x", "y")
    assert np.allclose(p.x_g, x, atol=1e-5) and np.allclose(p.y_g, 0.1 * x, atol=1e-5)
    assert p.meta.source_channels == ("accel_g", "accel_y_g")


def test_f07_csv_without_an_x_column_lists_the_columns(tmp_path, capsys):
    t, x = crash_columns()
    path = write_csv(tmp_path / "c.csv", {"time_s": t, "accel_y_g": x, "sensor_2": x})
    rc, out, err = cli(capsys, "run", path)
    assert_one_line_error(rc, err, "accel_y_g (Y)", "sensor_2 (?)", "--channel NAME --as-axis x")
    rc, out, err = cli(capsys, "run", path, "--channel", "sensor_2", "--as-axis", "x")
    assert rc == 0 and "DEPLOY" in out


_X_NAMES = [
    "accel_x",
    "accel_x_g",
    "ax",
    "a_x",
    "Accel X (g)",
    "acc_x [g]",
    "x",
    "ACCEL_X",
    "longitudinal_g",
    "10TUNL000000ACXP",
]
_Y_NAMES = ["accel_y", "accel_y_g", "ay", "Accel Y (g)", "lateral", "y", "10TUNL000000ACYP"]
_T_NAMES = [
    ("time_s", 1.0),
    ("time", 1.0),
    ("t", 1.0),
    ("Time [s]", 1.0),
    ("time_ms", 1e-3),
    ("t (ms)", 1e-3),
]


@PROPS
@given(
    st.sampled_from(_X_NAMES),
    st.sampled_from(_Y_NAMES),
    st.sampled_from(_T_NAMES),
    st.permutations([0, 1, 2]),
)
def test_f07_property_csv_header_axis_spellings_and_column_order(tmp_path, xn, yn, tn, order):
    p = _crash("frontal-20mph")
    t_name, t_scale = tn
    cols = [(t_name, p.time_s / t_scale), (xn, p.x_g), (yn, -0.25 * p.x_g)]
    path = write_csv(tmp_path / "h.csv", dict(cols[i] for i in order))
    q = load_pulse(path)
    assert q.channel_names == ("x", "y")
    assert np.allclose(q.x_g, p.x_g, atol=1e-5)
    assert np.allclose(q.y_g, -0.25 * p.x_g, atol=1e-5)
    assert q.t0_index == p.t0_index


# ---- finding 8: units and polarity ----------------------------------------------------------


def test_f08_csv_j211_polarity_of_a_crash_is_an_error_naming_the_option(tmp_path, capsys):
    t, x = crash_columns()
    path = write_csv(tmp_path / "j211.csv", {"time_s": t, "accel_g": -x})
    rc, out, err = cli(capsys, "run", path)
    assert_one_line_error(rc, err, "j211.csv", "wrong polarity", "--polarity j211")
    assert "no deploy" not in out
    rc, out, _ = cli(capsys, "run", path, "--polarity", "j211")
    assert rc == 0 and "DEPLOY" in out
    assert np.allclose(load_pulse(path, polarity="j211").x_g, x, atol=1e-5)


def test_f08_csv_j211_polarity_nhtsa_10146(nhtsa_dir, tmp_path, capsys):
    p = load_pulse(nhtsa_dir / "v10146.093")
    path = write_csv(tmp_path / "10146.csv", {"time_s": p.time_s, "accel_g": -p.x_g})
    rc, out, err = cli(capsys, "run", path)
    assert_one_line_error(rc, err, "--polarity j211")
    rc, out, _ = cli(capsys, "run", path, "--polarity", "j211")
    assert rc == 0 and "DEPLOY" in out


def test_f08_explicit_polarity_turns_the_error_into_a_warning(tmp_path, capsys):
    # a rear impact does speed the vehicle up: stated explicitly, it runs with a warning
    t, x = crash_columns()
    path = write_csv(tmp_path / "rear.csv", {"time_s": t, "accel_g": -x})
    rc, out, err = cli(capsys, "run", path, "--polarity", "decel-positive")
    assert rc == 0 and "acu run: warning:" in err and "wrong polarity" in err


def test_f08_csv_m_s2_column_read_as_g_is_an_error(tmp_path, capsys):
    t, x = crash_columns()
    path = write_csv(tmp_path / "ms2.csv", {"time_s": t, "accel_g": x * G0})
    rc, out, err = cli(capsys, "run", path)
    assert_one_line_error(rc, err, "ms2.csv", "--units")
    assert "DEPLOY" not in out
    rc, out, err = cli(capsys, "run", path, "--units", "m/s^2")
    assert rc == 0 and "warning:" in err and "converted to g" in out


@pytest.mark.parametrize(
    "header",
    [
        ["time_s", "accel_x [m/s^2]"],
        ["time_s", "accel_x_m/s^2"],
        ["time [s]", "ax (m/s**2)"],
        ["time_s", "accel_x_mps2"],
    ],
)
def test_f08_csv_header_units_are_used(tmp_path, header):
    t, x = crash_columns()
    path = write_csv(tmp_path / "u.csv", {header[0]: t, header[1]: x * G0})
    p = load_pulse(path)
    assert np.allclose(p.x_g, x, atol=1e-5)
    assert any("converted to g" in n for n in p.meta.notes)


def test_f08_csv_units_row(tmp_path):
    t, x = crash_columns()
    path = write_csv(
        tmp_path / "r.csv", {"time": t * 1e3, "accel_x": x * G0}, units_row=["ms", "m/s^2"]
    )
    p = load_pulse(path)
    assert p.fs_hz == pytest.approx(10_000.0)
    assert np.allclose(p.x_g, x, atol=1e-5)


def test_f08_unmappable_units_are_errors(tmp_path):
    t, x = crash_columns()
    with pytest.raises(PulseFormatError, match="not an acceleration unit"):
        load_pulse(write_csv(tmp_path / "v.csv", {"time_s": t, "accel_x [V]": x}))
    with pytest.raises(PulseFormatError, match="not an acceleration unit"):
        load_pulse(make_ev5(tmp_path, -x, units="VOLTS", first=-200))


def test_f08_ev5_m_s2_is_converted_and_said(tmp_path, capsys):
    p = _crash()
    path = make_ev5(tmp_path, -p.x_g * G0, units="M/S**2", first=-p.t0_index)
    q = load_pulse(path)
    assert np.allclose(q.x_g, p.x_g, atol=1e-4)
    assert any("'M/S**2' converted to g" in n for n in q.meta.notes)
    rc, out, _ = cli(capsys, "show", path)
    assert rc == 0 and "converted to g" in out


def test_f08_single_1e30_sample_is_an_error_naming_the_sample(tmp_path, capsys):
    t, x = crash_columns()
    x = x.copy()
    x[700] = 1e30
    path = write_csv(tmp_path / "o.csv", {"time_s": t, "accel_g": x})
    with pytest.raises(PulsePlausibilityError, match="sample 700") as e:
        load_pulse(path)
    assert e.value.line == 702  # header + 1-based
    rc, out, err = cli(capsys, "run", path)
    assert_one_line_error(rc, err, "o.csv:702", "sample 700", "2000 g")


def test_f08_negative_rttf_is_an_error(tmp_path):
    # 40 g from first contact: the occupant would travel 5 in within 26 ms (RTTF -4.6 ms)
    fs = 10_000.0
    t = np.arange(-200, 1000) / fs
    a = np.where((t >= 0) & (t < 0.040), 40.0, 0.0)
    path = write_csv(tmp_path / "severe.csv", {"time_s": t, "accel_g": a})
    with pytest.raises(PulsePlausibilityError, match="RTTF -4.[0-9] ms is negative"):
        load_pulse(path)
    q = load_pulse(path, units="g")  # stated: a warning, not an error
    assert q.n_samples == t.size


@PROPS
@given(
    st.sampled_from(["j211", "decel-positive"]),
    st.sampled_from(["j211", "decel-positive"]),
    st.sampled_from(["csv", "ev5", "mme", "tdms"]),
)
def test_f08_property_polarity(tmp_path, caplog, recorded, told, fmt):
    """Whatever the format and the recorded signs: read by the format's default or with the
    right --polarity the pulse comes out decel-positive; the wrong default is an error naming
    the --polarity that fixes it; a wrong --polarity given explicitly is a warning (never a
    silent no-deploy)."""
    p = _crash("frontal-25mph")
    sub = tmp_path / f"{fmt}-{recorded}-{told}"
    sub.mkdir(exist_ok=True)
    v = -p.x_g if recorded == "j211" else p.x_g
    if fmt == "csv":
        path = write_csv(sub / "p.csv", {"time_s": p.time_s, "accel_x_g": v})
    elif fmt == "ev5":
        path = make_ev5(sub, v, first=-p.t0_index)
    elif fmt == "mme":
        path = make_mme(sub, v, t_first=float(p.time_s[0])) / "T0001.mme"
    else:
        path = make_tdms(sub / "p.tdms", [("TunnelX", v, tdms_props(p))])
    default = "decel-positive" if fmt == "csv" else "j211"
    if default == recorded:
        assert np.allclose(load_pulse(path).x_g, p.x_g, atol=1e-4)
    else:
        with pytest.raises(PulsePlausibilityError, match=f"--polarity {recorded}"):
            load_pulse(path)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="sensing"):
        q = load_pulse(path, polarity=told)
    if told == recorded:
        assert np.allclose(q.x_g, p.x_g, atol=1e-4)
        assert not caplog.records
    else:
        assert np.allclose(q.x_g, -p.x_g, atol=1e-4)
        assert any("wrong polarity" in r.getMessage() for r in caplog.records)


@PROPS
@given(
    st.floats(min_value=-1e300, max_value=1e300, allow_nan=False),
    st.integers(min_value=0, max_value=3199),
    st.sampled_from(["csv", "ev5", "tdms"]),
)
def test_f08_property_single_outlier(tmp_path, value, k, fmt):
    """One sample of any magnitude: beyond the bound it is an error naming that sample."""
    p = _crash()
    x = p.x_g.copy()
    x[k] = value
    sub = tmp_path / f"{fmt}-{k}"
    sub.mkdir(exist_ok=True)
    if fmt == "csv":
        path = write_csv(sub / "p.csv", {"time_s": p.time_s, "accel_g": x})
        x = np.array([float(f"{v:.7g}") for v in x])
    elif fmt == "ev5":
        path = make_ev5(sub, -x, first=-p.t0_index)
        x = -np.array([float(f"{-v:.6g}") for v in x])
    else:
        path = make_tdms(sub / "p.tdms", [("TunnelX", -x, tdms_props(p))])
    if abs(x[k]) > 2000.0:
        with pytest.raises(PulsePlausibilityError, match=f"sample {k} "):
            load_pulse(path)
    else:
        try:
            q = load_pulse(path)
        except PulsePlausibilityError as e:  # a big enough spike can still be implausible
            # (in the pre-trigger, 1000 g or more averages 5 g over its 20 ms: no rest)
            assert any(w in str(e) for w in ("delta-V", "RTTF", "not a vehicle at rest"))
        else:
            assert q.x_g[k] == pytest.approx(x[k], rel=1e-6, abs=1e-6)


@PROPS
@given(
    st.sampled_from(["m/s^2", "m/s**2", "m/s2", "M/S**2", "m/s²", "mps2"]),
    st.sampled_from(["[{}]", "({})", "_{}", "row"]),
)
def test_f08_property_csv_units_spellings(tmp_path, unit, style):
    p = _crash("frontal-20mph")
    if style == "row":
        path = write_csv(
            tmp_path / "u.csv", {"time_s": p.time_s, "accel_x": p.x_g * G0}, units_row=["s", unit]
        )
    else:
        sep = " " if style != "_{}" else ""
        name = "accel_x" + sep + style.format(unit)
        path = write_csv(tmp_path / "u.csv", {"time_s": p.time_s, name: p.x_g * G0})
    q = load_pulse(path)
    assert np.allclose(q.x_g, p.x_g, atol=1e-5)


# ---- finding 9: files -----------------------------------------------------------------------


def test_f09_truncated_tdms_is_an_error(tmp_path, capsys):
    p = _crash()
    full = make_tdms(tmp_path / "full.tdms", [("TunnelX", -p.x_g, tdms_props(p))])
    blob = full.read_bytes()
    cut = tmp_path / "cut.tdms"
    cut.write_bytes(blob[: len(blob) - (p.n_samples - 600) * 8])
    with pytest.raises(PulseFormatError, match="truncated"):
        load_pulse(cut)
    rc, out, err = cli(capsys, "run", cut)
    assert_one_line_error(rc, err, "cut.tdms", "truncated")
    assert "[nptdms" not in err  # nptdms's own console output is not shown on top


@pytest.mark.parametrize("offset", [float("inf"), float("-inf"), float("nan"), 1e300])
def test_f09_tdms_start_offset_not_finite_is_an_error(tmp_path, capsys, offset):
    p = _crash()
    path = make_tdms(
        tmp_path / "o.tdms", [("TunnelX", -p.x_g, tdms_props(p, wf_start_offset=offset))]
    )
    rc, out, err = cli(capsys, "run", path)
    assert_one_line_error(rc, err, "o.tdms")


def test_f09_mme_directory_channel_gives_no_traceback(tmp_path, capsys):
    p = _crash()
    root = make_mme(tmp_path, -p.x_g, t_first=float(p.time_s[0]))
    (root / "Channel" / "T0001.000").mkdir()
    rc, out, err = cli(capsys, "run", root / "T0001.mme")
    assert rc == 0 and "warning:" in err and "T0001.000: not a file" in err
    rc, out, err = cli(capsys, "run", root / "Channel" / "T0001.000")
    assert_one_line_error(rc, err, "T0001.000", "directory")


def test_f09_unreadable_files_give_clear_errors(tmp_path, capsys, monkeypatch):
    p = _crash()
    root = make_mme(tmp_path, -p.x_g, t_first=float(p.time_s[0]))
    csv = write_csv(tmp_path / "c.csv", {"time_s": p.time_s, "accel_g": p.x_g})
    real_read_text, real_open = Path.read_text, open

    def read_text(self, *a, **k):
        if self.name == "T0001.001":
            raise PermissionError(13, "Permission denied", str(self))
        return real_read_text(self, *a, **k)

    def fake_open(file, *a, **k):
        if str(file).endswith("c.csv"):
            raise PermissionError(13, "Permission denied", str(file))
        return real_open(file, *a, **k)

    monkeypatch.setattr(Path, "read_text", read_text)
    monkeypatch.setattr("builtins.open", fake_open)
    rc, out, err = cli(capsys, "run", root / "T0001.mme")
    assert_one_line_error(rc, err, "T0001.001", "cannot read", "Permission denied")
    rc, out, err = cli(capsys, "run", csv)
    assert_one_line_error(rc, err, "c.csv", "cannot read", "Permission denied")


def test_f09_dangling_channel_link_in_mme_gives_no_traceback(tmp_path, capsys):
    p = _crash()
    root = make_mme(
        tmp_path, -p.x_g, code="10TUNL000000ACYP", direction="Y", t_first=float(p.time_s[0])
    )
    (root / "Channel" / "T0001.002").symlink_to(tmp_path / "missing")
    rc, out, err = cli(capsys, "run", root / "T0001.mme")
    assert_one_line_error(rc, err, "no X acceleration channel")


def test_f09_csv_with_bom_and_no_header_keeps_its_first_row(tmp_path):
    p = _crash()
    body = "".join(f"{a:.6f},{b:.6g}\n" for a, b in zip(p.time_s, p.x_g, strict=True))
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + body.encode())
    q = load_pulse(path)
    assert q.n_samples == p.n_samples
    assert q.x_g[0] == pytest.approx(float(f"{p.x_g[0]:.6g}"))


def test_f09_progress_bar_only_on_a_terminal(tmp_path, monkeypatch):
    from sensing.io import csv as csv_mod

    path = tmp_path / "big.csv"
    path.write_bytes(b"0" * (csv_mod.BLOCK_CHARS + 1))
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    assert csv_mod._progress(path) is None

    class Tty:
        def isatty(self):
            return True

        def write(self, s):
            return len(s)

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stderr", Tty())
    bar = csv_mod._progress(path)
    assert bar is not None and bar.delay >= 2.0  # shown only past a few seconds
    bar.close()


# The probe runs in a grandchild started by a small launcher: a child forked from pytest itself
# would start its ru_maxrss at pytest's own size (fork copies the page tables before exec).
MEMORY_LAUNCHER = textwrap.dedent(
    """
    import resource, subprocess, sys
    probe = "import sys; from sensing.io import load_pulse; print(load_pulse(sys.argv[1]).n_samples)"
    if sys.argv[1] == "--imports-only":
        probe = "import sensing.io; print(0)"
    r = subprocess.run([sys.executable, "-c", probe, sys.argv[1]], capture_output=True, text=True)
    sys.stderr.write(r.stderr)
    print(r.returncode, r.stdout.strip(), resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    """
)


def _write_long_csv(path: Path, n: int) -> None:
    rng = np.random.default_rng(1)
    with open(path, "w") as f:
        f.write("time_s,accel_g,accel_y_g\n")
        step = 200_000
        for s in range(0, n, step):
            k = np.arange(s, min(n, s + step))
            block = np.column_stack(
                ((k - 500) / 10_000.0, rng.normal(0, 0.5, k.size), rng.normal(0, 0.2, k.size))
            )
            np.savetxt(f, block, fmt=["%.6f", "%.5f", "%.5f"], delimiter=",")


def test_f09_large_csv_peak_memory_within_3x_file_size(tmp_path):
    """A 30 MB CSV (the 203 MB one of the issue scaled down) is read within 3x its size,
    measured in a child process (ru_maxrss of the children: the importer, not pytest). The
    interpreter's own import footprint (~30 MB, a tenth of the issue's file) is measured the
    same way and not counted: at 30 MB it would otherwise dominate."""
    path = tmp_path / "long.csv"
    _write_long_csv(path, 1_100_000)
    size = path.stat().st_size
    assert size > 25e6

    def peak(arg: str) -> tuple[int, int]:
        r = subprocess.run(
            [sys.executable, "-c", MEMORY_LAUNCHER, arg],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parents[1],
            timeout=120,
        )
        rc, n, peak_kib = r.stdout.split()
        assert rc == "0", r.stderr
        return int(n), int(peak_kib) * 1024  # Linux: KiB

    _, base_bytes = peak("--imports-only")
    t = time.perf_counter()
    n, peak_bytes = peak(str(path))
    elapsed = time.perf_counter() - t
    assert n == 1_100_000
    used = peak_bytes - base_bytes
    assert used < 3 * size, f"{used / 1e6:.0f} MB over the imports for a {size / 1e6:.0f} MB file"
    assert elapsed < 30


# ---- finding 10: pulse file or bus log ------------------------------------------------------


def test_f10_replay_of_a_pulse_csv_is_read_as_a_pulse(tmp_path, capsys):
    t, x = crash_columns()
    path = write_csv(tmp_path / "pulse.csv", {"time_s": t, "accel_g": x})
    assert classify_replay_input(path) == "pulse"
    rc, out, err = cli(capsys, "replay", path, "--fast")
    assert rc == 0, err
    assert "DEPLOY" in out


def test_f10_replay_error_says_it_took_a_pulse(tmp_path, capsys):
    t, x = crash_columns()
    path = write_csv(tmp_path / "pulse.csv", {"time_s": t, "accel_g": -x})
    rc, out, err = cli(capsys, "replay", path, "--fast")
    assert_one_line_error(rc, err, "taken as a crash-pulse file", "--polarity j211")


def test_f10_bus_logs_are_logs_by_content(tmp_path):
    import can

    for suffix in (".csv", ".asc", ".log", ".blf", ".trc"):
        path = tmp_path / f"bus{suffix}"
        with can.Logger(str(path)) as w:
            for i in range(3):
                w.on_message_received(
                    can.Message(
                        timestamp=i * 1e-3, arbitration_id=0x80, data=bytes(8), is_extended_id=False
                    )
                )
        assert classify_replay_input(path) == "log", suffix


def test_f10_neither_pulse_nor_log_is_an_error_naming_both(tmp_path, capsys):
    path = tmp_path / "x.csv"
    path.write_text("hello there\ngeneral kenobi\n")
    with pytest.raises(PulseFormatError, match="neither a crash-pulse file .* nor a CAN bus log"):
        classify_replay_input(path)
    rc, out, err = cli(capsys, "replay", path, "--fast")
    assert_one_line_error(rc, err, "x.csv", "neither")


@PROPS
@given(
    st.sampled_from(["time_s,accel_g", "time,accel_x_g,accel_y_g", "t [ms],ax [m/s^2]", None]),
    st.booleans(),
)
def test_f10_property_pulse_csvs_are_pulses(tmp_path, header, bom):
    body = "".join(
        f"{(k - 5) * 1e-4:.6f},{k * 0.1:.3f}"
        + (",0.0" if header and header.count(",") == 2 else "")
        + "\n"
        for k in range(20)
    )
    text = (header + "\n" if header else "") + body
    path = tmp_path / "p.csv"
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
    assert classify_replay_input(path) == "pulse"


def test_f10_missing_file_is_left_to_get_pulse(tmp_path):
    assert classify_replay_input(tmp_path / "nope.csv") == "pulse"
    assert classify_replay_input("frontal-30mph") == "pulse"


def test_fxx_library_and_nhtsa_x_channels_import_as_before(nhtsa_dir):
    """The decisions must not move: NHTSA X channels keep the old values and sign handling."""
    p = load_pulse(nhtsa_dir / "v10146.093")
    raw = np.loadtxt(nhtsa_dir / "v10146.093")
    assert np.array_equal(p.x_g, -raw[:, 1])
    assert p.meta.polarity_inverted and p.channel_names == ("x",)
    q = load_pulse(nhtsa_dir / "v07292.145", lateral=nhtsa_dir / "v07292.146")
    assert q.channel_names == ("x", "y")
    # NHTSA's Y (J211) is positive to the right, the module's to the left (the primer): negated
    assert np.array_equal(q.y_g, -np.loadtxt(nhtsa_dir / "v07292.146")[:, 1])
    assert os.environ.get("ACU_NHTSA_DIR", "") == "" or nhtsa_dir.exists()


def test_an_mme_channel_whose_direction_contradicts_its_code_is_refused(tmp_path, capsys):
    """A Y sill channel coded ...ACYP under `Direction :X` was read as X (the field first) and,
    with the --polarity the error suggested, decided on lateral data (helper 33)."""
    p = _crash()
    root = make_mme(
        tmp_path, p.x_g, code="10TUNL000000ACYP", direction="X", t_first=float(p.time_s[0])
    )
    with pytest.raises(PulseAxisError, match="Direction field says X and its channel code Y"):
        load_pulse(root / "T0001.mme")
    for path in (root / "T0001.mme", root / "Channel" / "T0001.001"):
        rc, out, err = cli(capsys, "run", path, "--polarity", "decel-positive")
        assert_one_line_error(rc, err, "Direction field says X")


def test_an_mme_channel_s_speed_is_its_own_test_object_s(tmp_path):
    """A struck vehicle's channel (test object 2) read test object 1's speed (helper 33)."""
    p = _crash()
    root = make_mme(tmp_path, -p.x_g, code="20TUNL000000ACXP", t_first=float(p.time_s[0]))
    test = root / "T0001.mme"
    test.write_text(
        test.read_text()
        + _mme_field("Velocity test object 2", "0.0")
        + "\n"
        + _mme_field("Name of test object 2", "Parked sedan")
        + "\n"
    )
    got = load_pulse(root / "Channel" / "T0001.001")
    assert got.meta.impact_speed_kmh == 0.0 and got.meta.vehicle == "Parked sedan"
    one = load_pulse(make_mme(tmp_path / "b", -p.x_g, t_first=float(p.time_s[0])) / "T0001.mme")
    assert one.meta.impact_speed_kmh == pytest.approx(13.4 * 3.6)


def test_an_mme_test_with_two_x_channels_of_the_vehicle_says_which_it_took(tmp_path, capsys):
    """Two of object 1's X accelerations: the first file was taken without a word (helper 33).
    It is still the one taken (a real test carries several: tunnel, sills, crossmembers), and a
    note, on `acu run`'s input line too, names it and the others; --channel takes another."""
    p = _crash()
    make_mme(tmp_path, -p.x_g, code="10TUNL000000ACXP", t_first=float(p.time_s[0]), number="001")
    root = make_mme(
        tmp_path, -0.9 * p.x_g, code="10CRMBLE0000ACXP", t_first=float(p.time_s[0]), number="002"
    )
    got = load_pulse(root / "T0001.mme")
    assert got.x_g.max() == pytest.approx(p.x_g.max(), rel=1e-3)
    note = next(n for n in got.meta.notes if n.startswith("X channels: "))
    assert "10TUNL000000ACXP" in note and "the first of 2" in note and "10CRMBLE0000ACXP" in note
    rc, out, _ = cli(capsys, "run", root / "T0001.mme")
    assert rc == 0 and "X channels: T0001.001 10TUNL000000ACXP (X) taken" in out
    other = load_pulse(root / "T0001.mme", channel="10CRMBLE0000ACXP")
    assert other.x_g.max() == pytest.approx(0.9 * p.x_g.max(), rel=1e-3)
    assert not any(n.startswith("X channels: ") for n in other.meta.notes)
