"""A crash record that ends early: figures past its end are not made up, a missing RTTF says
why, and a must-fire case whose timing cannot be judged never passes.

Limits restated: the record is cut short when it ends with the pulse at >= 2 g
(``sensing.analysis.STILL_CRASHING_G``); delta-V is reported at 10/15/20/30 ms only where the
record has a sample there."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acu.cli import main
from acu.matrix.run import FAILURES, verdict
from sensing.analysis import STILL_CRASHING_G, summarise
from sensing.library import library_pulse

FULL = library_pulse("frontal-35mph")


def _cut(pulse, end_ms: float):
    """The pulse's record up to ``end_ms`` after time zero (every channel)."""
    n = pulse.t0_index + int(round(end_ms * pulse.fs_hz / 1000.0)) + 1
    return pulse.with_accel(pulse.accel_g[:, :n])


def _csv(path, pulse) -> str:
    x = pulse.accel_g[pulse.channel_names.index("x")]
    t = (np.arange(x.size) - pulse.t0_index) / pulse.fs_hz
    rows = "\n".join(f"{a!r},{b!r}" for a, b in zip(t.tolist(), x.tolist(), strict=True))
    path.write_text("time_s,accel_x_g\n" + rows + "\n")
    return path.as_posix()


def test_restated_limit():
    assert STILL_CRASHING_G == 2.0


@settings(max_examples=40, deadline=None)
@given(end_ms=st.floats(2.0, 140.0))
def test_property_no_figure_past_the_record_and_a_missing_rttf_says_why(end_ms):
    s = summarise(_cut(FULL, end_ms))
    full = summarise(FULL)
    end = s["record_end_ms"]
    assert end == pytest.approx(end_ms, abs=0.5 / FULL.fs_hz * 1000.0)
    for k, v in s["delta_v_kmh_at_ms"].items():
        assert (v is None) is (float(k) > end + 1e-9), (k, end)
        if v is not None and float(k) <= end - 15.0:  # clear of the CFC60 edge at the end
            assert v == pytest.approx(full["delta_v_kmh_at_ms"][k], abs=0.05)
    assert ("rttf_note" in s) is (s["rttf_ms"] is None)
    if s["rttf_ms"] is None:
        note = s["rttf_note"]
        assert note.startswith(f"no RTTF: the record ends {end:.1f} ms after time zero")
        assert f"at {s['occupant_displacement_max_mm']:.0f} mm of 127 mm" in note


def test_a_record_cut_mid_crash_says_so_and_an_abuse_event_does_not():
    cut = summarise(_cut(FULL, 20.0))  # frontal-35mph is at ~20 g at 20 ms
    assert cut["rttf_ms"] is None and "a record cut short mid-crash?" in cut["rttf_note"]
    hammer = summarise(library_pulse("hammer"))  # over and at rest long before its end
    assert hammer["rttf_ms"] is None
    assert "no RTTF: the record ends" in hammer["rttf_note"]
    assert "cut short" not in hammer["rttf_note"]
    assert "rttf_note" not in summarise(FULL)


def test_verdict_of_a_must_fire_without_a_required_time_is_unjudged_never_pass():
    assert verdict("must-fire", True, 10.0, None) == "unjudged"
    assert verdict("must-fire", True, 10.0, None, 2.0) == "unjudged"
    assert verdict("must-fire", False, None, None) == "missed"
    assert verdict("must-not-fire", False, None, None) == "pass"  # no time needed
    assert verdict("may-fire", True, 10.0, None) == "may-fire"
    assert "unjudged" in FAILURES


def test_acu_run_says_why_there_is_no_rttf(tmp_path, capsys):
    assert main(["run", _csv(tmp_path / "cut.csv", _cut(FULL, 20.0))]) == 0
    out = capsys.readouterr().out
    assert "RTTF - ms; margin - ms" in out
    assert "  no RTTF: the record ends 20.0 ms after time zero" in out
    assert main(["run", _csv(tmp_path / "cut.csv", _cut(FULL, 20.0)), "--json"]) == 0
    assert "a record cut short" in json.loads(capsys.readouterr().out)["rttf_note"]
    assert main(["run", "frontal-35mph", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rttf_note"] is None
    assert main(["show", _csv(tmp_path / "cut.csv", _cut(FULL, 20.0))]) == 0
    show = capsys.readouterr().out
    assert "delta-V at 10/15/20/30 ms" in show and "/ - km/h (- past the record's end" in show


def test_a_matrix_case_cut_short_is_unjudged_and_fails_unless_the_matrix_gives_a_time(
    tmp_path, capsys
):
    """The must-fire case fires on the 20 ms it has, but its RTTF (the occupant's 127 mm) lies
    past the record: "unjudged" (a failure, exit 1) in every report, with why; the same file
    with a required_ms from the matrix is judged by it."""
    f = _csv(tmp_path / "cut.csv", _cut(FULL, 20.0))
    spec = tmp_path / "s.toml"
    spec.write_text(
        f'[matrix]\nname = "cut"\n[[case]]\nname = "cut"\nfile = "{f}"\nexpected = "must-fire"\n'
        f'[[case]]\nname = "timed"\nfile = "{f}"\nexpected = "must-fire"\nrequired_ms = 16.0\n'
    )
    o = tmp_path / "o"
    assert main(["matrix", str(spec), "--out", str(o), "--no-figures"]) == 1
    console = capsys.readouterr().out
    assert "FAILED: cut" in console and "unjudged cut: no RTTF: the record ends 20.0 ms" in console
    data = json.loads((o / "matrix.json").read_text())
    by = {r["name"]: r for r in data["cases"]}
    assert by["cut"]["verdict"] == "unjudged" and by["cut"]["deployed"]
    assert "a record cut short mid-crash?" in by["cut"]["unjudged_note"]
    assert by["timed"]["verdict"] == "pass" and by["timed"]["unjudged_note"] is None
    md = (o / "matrix.md").read_text()
    assert "| unjudged (no RTTF: the record ends 20.0 ms" in md
    case = ET.fromstring((o / "junit.xml").read_text()).find("testcase[@name='cut']")
    assert case.find("failure") is not None
    assert "verdict unjudged (no RTTF" in ET.tostring(case, encoding="unicode")
    assert "unjudged (no RTTF: the record ends" in (o / "matrix.html").read_text()


# ---- the EDR of a record that ends early --------------------------------------------------------


@settings(max_examples=8, deadline=None)
@given(end_ms=st.floats(min_value=3.0, max_value=60.0))
def test_property_no_edr_record_of_a_crash_cut_mid_pulse(tmp_path_factory, end_ms):
    """frontal-35mph cut where its pulse is still at 2 g or more (held over the last 5 ms): an
    EDR record would be made up past the data end, so ``--edr-out`` is an error that says so
    and writes nothing; cut where it is not, the record is written."""
    from sensing.analysis import cut_mid_crash

    cut = _cut(FULL, end_ms)
    tmp = tmp_path_factory.mktemp("cut")
    path, img = _csv(tmp / "cut.csv", cut), tmp / "e.img"
    s = summarise(cut)
    end, last_5ms = s["record_end_g"], s["record_end_5ms_g"]
    held = min(abs(end), abs(last_5ms)) >= STILL_CRASHING_G and end * last_5ms > 0
    assert (cut_mid_crash(cut) is not None) == held
    code = main(["run", path, "--edr-out", str(img)])
    assert code == (2 if held else 0)
    assert img.exists() is (not held)


def test_the_edr_after_the_data_end_is_the_vehicle_at_rest(tmp_path, capsys, nhtsa_dir):
    """NHTSA 10146 cut at 100 ms ends on 3 g of ringing, the crash over (65.7 of 65.9 km/h):
    the module after the data end is fed the vehicle at rest, not the last sample held (helper
    29: held for 0.4 s it recorded 77.9 km/h at 300 ms, an x stuck fault and a second event)."""
    from sensing.io import load_pulse

    p = load_pulse(nhtsa_dir / "v10146.093")
    cut = _cut(p, 100.0)
    assert abs(summarise(cut)["record_end_g"]) >= STILL_CRASHING_G  # the ringing at the end
    img = tmp_path / "e.img"
    assert main(["run", _csv(tmp_path / "c.csv", cut), "--edr-out", str(img)]) == 0
    capsys.readouterr()
    assert main(["edr", "show", str(img), "--json"]) == 0
    (ev,) = json.loads(capsys.readouterr().out)["events"]
    assert not ev["faults_during_event"]
    dv = summarise(cut)["delta_v_max_kmh"]
    # the module's own accelerometer, from its wake-up: within 1 km/h of the data's
    assert abs(ev["max_delta_v_long_kmh"]) == pytest.approx(dv, abs=1.0)


def test_a_fire_before_time_zero_is_unjudged_and_said(tmp_path, capsys):
    """A record whose time zero is 200 ms late (the crash before it, the rest before that
    zero at rest): the module fires some 190 ms 'before time zero'. That is no pass of a must-fire
    case (its RTTF, also from that zero, means nothing): unjudged, with why, and acu run says
    it (it passed before with any required time, the margin huge)."""
    p = FULL
    t = (np.arange(p.n_samples) - p.t0_index) / p.fs_hz - 0.2
    x = p.accel_g[p.channel_names.index("x")]
    rows = "\n".join(f"{a!r},{b!r}" for a, b in zip(t.tolist(), x.tolist(), strict=True))
    path = tmp_path / "late.csv"
    path.write_text("time_s,accel_x_g\n" + rows + "\n")
    assert main(["run", str(path)]) == 0
    out = capsys.readouterr().out
    assert "caution: fired " in out and "before time zero: no crash is sensed" in out
    assert verdict("must-fire", True, -187.5, 30.0) == "unjudged"
    spec = tmp_path / "s.toml"
    spec.write_text(
        f'[[case]]\nname = "late"\nfile = "{path.name}"\nexpected = "must-fire"\nrequired_ms = 30.0\n'
    )
    assert main(["matrix", str(spec), "--json"]) == 1
    (case,) = json.loads(capsys.readouterr().out)["cases"]
    assert case["verdict"] == "unjudged"
    assert main(["matrix", str(spec)]) == 1
    out = capsys.readouterr().out
    assert "unjudged late: fired " in out and " ms before time zero: no crash is sensed" in out
    assert "(check the record's time zero)" in out
