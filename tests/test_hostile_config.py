"""Hostile configuration (helper 36's review): a calibration, spec or option that used to give a
silent wrong answer now ends in a clear error or the right result."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import can
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from acu.cli import main
from can_replay import codec
from can_replay.node import FirmwareNode
from can_replay.offline import CollectBus, feed, stream
from can_replay.session import ReplayOptions, replay_pulse
from sensing import library_pulse
from sensing.calibration import Calibration, calibration_from_dict, load_calibration
from sensing.errors import CalibrationError
from tests.test_cli_numeric_options import NUMBERS

SLOW = settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@pytest.fixture(scope="module")
def cal() -> Calibration:
    return load_calibration()


def _with_module(cal: Calibration, **changes) -> Calibration:
    return cal.with_section("module", dataclasses.replace(cal.module, **changes))


def _marker(counter: int, rate_hz: int) -> can.Message:
    return can.Message(
        arbitration_id=codec.ID_TEST_EVENT,
        data=codec.encode_message(
            codec.ID_TEST_EVENT, 0, EventCode=1, SampleCounter=counter, SampleRate=rate_hz
        ),
        is_extended_id=False,
    )


# ---- 1. the node checks the replayer's sample rate ------------------------------------------


def test_a_node_refuses_a_replay_at_another_sample_rate_over_the_virtual_bus(cal):
    """A 1 kHz module fed the shipped 2 kHz replay: its times would all be doubled (ttf 19.0 ms
    for 9.5, helper 36). It refuses the stream: a stream fault the summary names, no deploy,
    and the remote replay says the module refused it."""
    slow = _with_module(cal, fs_hz=1000.0)
    bus = can.Bus(interface="virtual", channel="test-h37-rate")
    node = FirmwareNode(bus, slow)
    notifier = can.Notifier(bus, [node], timeout=0.05)
    try:
        out = replay_pulse(
            library_pulse("frontal-30mph"),
            cal,
            {"interface": "virtual", "channel": "test-h37-rate"},
            ReplayOptions(realtime=False, node=False),
        )
    finally:
        notifier.stop()
        bus.shutdown()
    stats = node.can_stats()
    assert stats["stream_fault"] == "sample_rate"
    assert "2000 Hz" in stats["stream_fault_detail"] and "1000 Hz" in stats["stream_fault_detail"]
    assert node.counts["deploy_sent"] == 0 and node.engine.fired_k < 0
    assert node.state()[0] == 3  # STATE_FAULT in ACU_STATUS
    assert not out["deployed"]
    assert [f["channel"] for f in out["faults"]] == ["stream"]
    assert "refused the stream" in out["faults"][0]["fault"]


@SLOW
@given(rate_hz=st.one_of(st.integers(0, 65535), st.integers(1990, 2010)))
@example(rate_hz=2000)
@example(rate_hz=1000)
@example(rate_hz=0)
def test_property_a_marker_s_rate_is_taken_only_when_it_is_the_module_s(cal, rate_hz):
    """Over every SampleRate the frame can carry: the module's own rate (to the frame's 1 Hz
    rounding) decides as the module does, as does 0 (a sender that does not say its rate, as
    ``acu replay LOG`` reads it); any other rate is refused and decides nothing."""
    s = stream("frontal-30mph", cal)
    node = FirmwareNode(CollectBus(), cal)
    k = s.t0 * 2  # the marker after its sample's frame, as the replayer sends it
    feed(node, [*s.msgs[:k], _marker(s.t0, rate_hz), *s.msgs[k:]])
    if rate_hz == 0 or abs(rate_hz - cal.module.fs_hz) <= 0.5:
        assert node.stream_fault is None
        assert node.engine.fired_k >= 0
    else:
        assert node.stream_fault == "sample_rate"
        assert node.engine.fired_k < 0 and node.bus.deploys() == []
        assert node.counts["sample_rate_refused"] == 1


# ---- 2. every level a sensor must read is checked against what it can read -----------------

G0 = 9.80665


def _top_g(range_g: float, bits: int) -> float:
    """Restated here: the top count of a signed ``bits``-bit ADC times its LSB."""
    return (2 ** (bits - 1) - 1) * (2 * range_g / 2**bits)


def _window_kmh(range_g: float, bits: int, window_ms: float, fs_hz: float) -> float:
    n = max(1, int(round(window_ms * fs_hz / 1000.0)))
    return _top_g(range_g, bits) * G0 * n / fs_hz * 3.6


def _set(d: dict, key: str, value) -> None:
    *path, last = key.split(".")
    for p in path:
        d = d[p]
    d[last] = value


CENTRAL_LEVELS = {
    # key: (lowest, highest) of its own range
    "wakeup.threshold_g": (1.0, 20.0),
    "safing.bias_g": (0.0, 20.0),
    "side.safing_g": (0.2, 40.0),
    "rollover.safing_y_g": (0.05, 20.0),
    "rollover.safing_z_g": (0.05, 20.0),
    "thresholds.unbelted.sts_rise_g": (0.0, 40.0),
}


@settings(max_examples=200, deadline=None)
@given(
    key=st.sampled_from(sorted(CENTRAL_LEVELS)),
    range_g=st.floats(16.0, 22.0),
    bits=st.integers(8, 16),
    frac=st.floats(0.0, 1.0),
)
def test_property_a_central_level_beyond_the_accelerometer_s_reach_is_refused(
    key, range_g, bits, frac
):
    """Wake-up, safing bias, side and rollover safing, and the STS rise (over a plateau of at
    least sts_plateau_g): a level the central accelerometer can never read is refused, naming
    the key, the value and the sensor's largest reading (helper 36: range_g 15.5, 10 bit with
    a 16 g wake-up validated, and the module never woke)."""
    lo, hi = CENTRAL_LEVELS[key]
    v = round(lo + frac * (hi - lo), 3)
    d = Calibration().to_dict()
    d["module"]["range_g"], d["module"]["bits"] = range_g, bits
    _set(d, key, v)
    top = _top_g(range_g, bits)
    need = v + d["thresholds"]["unbelted"]["sts_plateau_g"] if key.endswith("sts_rise_g") else v
    if need < top:
        calibration_from_dict(d)
        return
    with pytest.raises(CalibrationError) as e:
        calibration_from_dict(d)
    assert key in e.value.key and "module.range_g" in e.value.key
    assert f"{need:g} g" in str(e.value) and f"{top:.4g} g" in str(e.value)


@settings(max_examples=200, deadline=None)
@given(
    window_ms=st.floats(0.5, 50.0),
    fs_hz=st.sampled_from([1000.0, 2000.0, 4000.0, 10_000.0, 20_000.0]),
    dv_kmh=st.floats(0.5, 200.0),
)
def test_property_a_ufs_level_beyond_the_satellite_s_window_is_refused(window_ms, fs_hz, dv_kmh):
    """The UFS path's window delta-V against the upfront satellite's (480 g, 10 bit) window sum
    at full scale: /tmp/h36/ufs_reach.toml (a 0.5 ms window, 8.46 km/h, for 11.14) validated
    and the UFS path was silently off."""
    d = Calibration().to_dict()
    d["module"]["fs_hz"] = fs_hz
    d["ufs"]["window_ms"] = window_ms
    v = round(dv_kmh, 3)
    for belt in ("unbelted", "belted"):
        d["thresholds"][belt]["ufs_dv_kmh"] = v
    reach = _window_kmh(480.0, 10, window_ms, fs_hz)
    if _refused_beyond_reach(d, v, reach, "ufs.window_ms, thresholds.unbelted.ufs_dv_kmh"):
        d["ufs"]["enabled"] = False  # a path that is off asks nothing of its sensor
        calibration_from_dict(d)


def _refused_beyond_reach(d: dict, v: float, reach: float, key: str) -> bool:
    """``d`` loads where ``v`` is below ``reach`` (False); else it is refused naming ``key``,
    the value and the reach (True)."""
    if v < reach:
        calibration_from_dict(d)
        return False
    with pytest.raises(CalibrationError) as e:
        calibration_from_dict(d)
    assert e.value.key == key
    assert f"{v:g} km/h" in str(e.value) and f"{reach:.2f} km/h" in str(e.value)
    return True


@settings(max_examples=200, deadline=None)
@given(window_ms=st.floats(0.5, 50.0), sat_dv_kmh=st.floats(0.1, 100.0))
def test_property_a_door_confirmation_beyond_the_side_satellite_s_window_is_refused(
    window_ms, sat_dv_kmh
):
    """The door path's confirmation is the side satellite's (240 g, 10 bit) window sum over
    side.window_ms: /tmp/h36/doorsat.toml (70 km/h over 8 ms, 67.65 at most) validated."""
    d = Calibration().to_dict()
    d["side"]["window_ms"] = window_ms
    d["side"]["dv_kmh"] = 0.5  # the side path's own level, reachable in any window
    v = round(sat_dv_kmh, 3)
    d["door"]["sat_dv_kmh"] = v
    reach = _window_kmh(240.0, 10, window_ms, d["module"]["fs_hz"])
    _refused_beyond_reach(d, v, reach, "door.sat_dv_kmh")


@pytest.mark.parametrize(
    ("name", "key"),
    [
        ("ufs_reach", "ufs_dv_kmh"),
        ("doorsat", "door.sat_dv_kmh"),
        ("wake", "wakeup.threshold_g"),
        ("safbias", "safing.bias_g"),
        ("sidesaf", "side.safing_g"),
    ],
)
def test_helper_36_s_reach_files_fail_validate_naming_the_key(name, key, tmp_path, capsys):
    path = Path("/tmp/h36") / f"{name}.toml"
    if not path.exists():
        pytest.skip("helper 36's reproduction files are not on this machine")
    assert main(["calibration", "validate", str(path)]) == 2
    assert key in capsys.readouterr().err


# ---- 3. acu node --idle-exit is a checked number of seconds --------------------------------


class _Accepted(Exception):
    """The command validated its options and would now run."""


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(value=NUMBERS)
def test_property_idle_exit_takes_only_finite_seconds_above_zero(value, monkeypatch, capsys):
    """-1 ended the node at its first frame (frontal-30mph read 'no deploy'), nan never ended
    it (helper 36): outside (0, inf) is exit 2 with one line naming the option; the domain is
    restated here, not read from the code."""
    import acu.commands.node as node_cmd

    def stop(*a, **k):
        raise _Accepted

    monkeypatch.setattr(node_cmd, "load_calibration", stop)
    try:
        code = main(["node", f"--idle-exit={value}"])
    except _Accepted:
        code = "accepted"
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    text = value.strip()
    try:
        v = float(text)
        in_domain = math.isfinite(v) and v > 0
    except ValueError:
        in_domain = False
    if value.strip() != value or "_" in value:  # Python's float() takes these; either is fine
        assert code in (2, "accepted")
        return
    if in_domain:
        assert code == "accepted", err
    else:
        assert code == 2
        said = [ln for ln in err.splitlines() if "error" in ln]
        assert len(said) == 1 and "--idle-exit" in said[0], err


# ---- 4. validate runs every integer conversion a run does -----------------------------------


def _conversion_error(cal: Calibration) -> str | None:
    """The key the firmware's conversions refuse (as acu run / matrix convert), or None."""
    from firmware_model.errors import FirmwareConfigError
    from firmware_model.intcal import to_int_calibration
    from firmware_model.lateral import to_lateral_int_calibration

    try:
        for belted in (False, True):
            to_int_calibration(cal, belted)
        to_lateral_int_calibration(cal)
    except FirmwareConfigError as e:
        return e.key
    return None


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    fs_hz=st.sampled_from([2000.0, 5000.0, 10_000.0, 20_000.0]),
    bits=st.integers(8, 12),
    track_m=st.floats(0.8, 3.0),
    cg_height_m=st.floats(0.2, 2.0),
)
@example(fs_hz=10_000.0, bits=8, track_m=3.0, cg_height_m=0.2)
def test_property_validate_fails_where_the_lateral_conversion_does(
    fs_hz, bits, track_m, cg_height_m, tmp_path_factory, capsys
):
    """/tmp/h36/lat10k.toml (10 kHz, a 3 m track over a 0.2 m CG: an 82.4 deg stability angle
    that the roll angle's 32 bits cannot hold) validated, then acu matrix failed: validate
    must fail the same way, naming the key."""
    d = Calibration().to_dict()
    d["module"]["fs_hz"], d["module"]["bits"] = fs_hz, bits
    d["rollover"]["track_m"], d["rollover"]["cg_height_m"] = track_m, cg_height_m
    try:
        cal = calibration_from_dict(d)
    except CalibrationError:
        return  # refused at load (an angle_fire_deg above the stability angle): another test's
    path = tmp_path_factory.mktemp("lat") / "cal.toml"
    cal.save(path)
    key = _conversion_error(cal)
    code = main(["calibration", "validate", str(path)])
    err = capsys.readouterr().err
    if key is None:
        assert code == 0, err
    else:
        assert code == 2 and f"'{key}'" in err, err


def test_validate_refuses_helper_36_s_lat10k(tmp_path, capsys):
    d = Calibration().to_dict()
    d["module"]["fs_hz"], d["module"]["bits"] = 10_000.0, 8
    d["rollover"]["track_m"], d["rollover"]["cg_height_m"] = 3.0, 0.2
    d["rollover"]["roll_gyration_m"] = 0.9  # in proportion to the 3 m track (0.3 T)
    path = tmp_path / "lat10k.toml"
    calibration_from_dict(d).save(path)
    assert main(["calibration", "validate", str(path)]) == 2
    assert "'rollover'" in capsys.readouterr().err


# ---- 5. a name cannot change the Markdown report's structure -------------------------------


def _gfm_cells(line: str) -> list[str]:
    """A table row's cells as GFM splits them: at every ``|`` not escaped by a backslash (a
    backslash escapes the character after it, another backslash included)."""
    cells, cur, i = [], "", 0
    while i < len(line):
        ch = line[i]
        if ch == "\\" and i + 1 < len(line):
            cur += line[i : i + 2]
            i += 2
            continue
        if ch == "|":
            cells.append(cur)
            cur = ""
        else:
            cur += ch
        i += 1
    cells.append(cur)
    return cells[1:-1]  # the row's leading and trailing pipes


NAMES = st.text(
    alphabet=st.one_of(
        st.sampled_from(list("|\\`#\n\r\t\x0b\x0c\x85\u2028\u2029*_<>[]()- ")),
        st.characters(codec="utf-8", exclude_categories=("Cs",)),
    ),
    max_size=40,
)


def _row(name: str, note: str) -> dict:
    return {
        "name": name,
        "kind": "frontal",
        "expected": "must-fire",
        "speed_kmh": 48.3,
        "speed_mph": 30.0,
        "belt": "unbelted",
        "deployed": True,
        "fallback_decided": False,
        "first_path": "mwa",
        "ttf_ms": 9.5,
        "ttf_wakeup_ms": 7.0,
        "rttf_ms": 22.3,
        "required_ms": 22.3,
        "margin_ms": 12.8,
        "required_margin_ms": None,
        "closeness": None,
        "verdict": "unjudged",
        "unjudged_note": note,
    }


@settings(max_examples=150, deadline=None)
@given(matrix=NAMES, calibration=NAMES, case=NAMES, note=NAMES, skipped=NAMES)
def test_property_no_name_adds_a_cell_a_line_or_a_heading_to_the_matrix_markdown(
    matrix, calibration, case, note, skipped
):
    """Whatever the spec and the calibration are named: the report has its own lines only,
    one heading, and every table row its 16 cells (helper 36: spec3.toml's case name added
    cells, evilname.toml's calibration name wrote a ``# Matrix `x`: PASS`` heading)."""
    from acu.matrix.report import markdown

    meta = {
        "matrix": matrix,
        "calibration": calibration,
        "calibration_sha256": "0" * 64,
        "tool_version": "0",
        "mode": "fast-engine",
        "generated_utc": "now",
        "skipped": [skipped],
        "algorithm_versions": {"mwa": "1"},
    }
    summ = {"passed": False, "verdicts": {"unjudged": 1}}
    text = markdown(meta, [_row(case, note), _row("plain", None)], summ)
    clean = markdown(
        {**meta, "matrix": "m", "calibration": "c", "skipped": ["s"]},
        [_row("c", "n"), _row("plain", None)],
        summ,
    )
    assert len(text.splitlines()) == len(clean.splitlines())
    assert [ln for ln in text.splitlines() if ln.startswith("#")] == text.splitlines()[:1]
    assert not any(ch in text for ch in "\r\x0b\x0c\x85\u2028\u2029")
    rows = [ln for ln in text.splitlines() if ln.startswith("| ")]
    assert len(rows) == 3 and all(len(_gfm_cells(r)) == 16 for r in rows)


@settings(max_examples=100, deadline=None)
@given(case=NAMES)
def test_property_no_case_name_adds_a_cell_or_a_line_to_the_audit_markdown(case):
    from acu.matrix.audit import audit_markdown

    dep = {
        "case": case,
        "verdict": "pass",
        "stages_ms": {"first": 9.5, "second": None, "pretensioner": 8.0},
        "required_ms": 22.3,
        "margin_ms": 12.8,
        "first_path": "mwa",
        "lead_over_next_path_ms": 1.0,
    }
    a = {
        "deployments": [dep],
        "margin_distribution_ms": None,
        "first_path_counts": {"mwa": 1},
        "failed": [case],
        "failed_not_deployed": [{"case": case, "verdict": "missed"}],
    }
    text = audit_markdown(a)
    clean = audit_markdown(
        {
            **a,
            "deployments": [{**dep, "case": "c"}],
            "failed": ["c"],
            "failed_not_deployed": [{"case": "c", "verdict": "missed"}],
        }
    )
    assert len(text.splitlines()) == len(clean.splitlines())
    assert [ln for ln in text.splitlines() if ln.startswith("#")] == ["# Timing audit"]
    rows = [ln for ln in text.splitlines() if ln.startswith("| ")]
    assert all(len(_gfm_cells(r)) == 12 for r in rows)


def test_helper_36_s_forged_names_leave_the_matrix_markdown_whole(tmp_path):
    """End to end, as helper 36 ran it: ``acu matrix spec3.toml --calibration evilname.toml``."""
    d = Calibration().to_dict()
    d["name"] = "ok`\n\n# Matrix `x`: PASS\n\n`"
    calibration_from_dict(d).save(tmp_path / "evil.toml")
    case = "f8 | frontal | must-not-fire | 12.9 | 8.0 | unbelted | no | - | pass |"
    (tmp_path / "spec.toml").write_text(
        f'[matrix]\nname = "evil"\n[[case]]\nname = "{case}"\npulse = "frontal-8mph"\n'
        'expected = "must-not-fire"\n',
        encoding="utf-8",
    )
    out = tmp_path / "out"
    argv = ["matrix", str(tmp_path / "spec.toml"), "--calibration", str(tmp_path / "evil.toml")]
    main([*argv, "--out", str(out), "--no-figures"])
    md = (out / "matrix.md").read_text(encoding="utf-8")
    assert [ln for ln in md.splitlines() if ln.startswith("#")] == ["# Matrix `evil`: PASS"]
    rows = [ln for ln in md.splitlines() if ln.startswith("| ")]
    assert len(rows) == 2 and all(len(_gfm_cells(r)) == 16 for r in rows)


# ---- 6. the sweep's required time is the vehicle's, not the rotated sensor's ------------------


@settings(max_examples=8, deadline=None)
@given(speed_kmh=st.floats(40.0, 64.0), duration_ms=st.floats(70.0, 120.0))
def test_property_the_sweep_s_required_time_does_not_move_with_the_mounting_angle(
    speed_kmh, duration_ms
):
    """A sled pulse is swept over the sensor and mounting only: its vehicle motion is the same
    in every sample, so is its required time, the unrotated pulse's RTTF (helper 36: 25.04 ..
    25.68 ms with the angle for sw_d.toml's file case)."""
    from acu.matrix.run import case_pulse
    from acu.matrix.spec import Case
    from acu.matrix.sweep import run_sweep_batch
    from sensing.analysis import summarise

    case = Case(
        name="sled", expected="must-fire", pulse=f"halfsine:{speed_kmh:.1f}:{duration_ms:.0f}"
    )
    rttf = summarise(case_pulse(case))["rttf_ms"]
    assert rttf is not None
    items = [(case.to_dict(), 0, si, 1.0) for si in range(6)]
    rows = run_sweep_batch(items, Calibration().to_dict())
    assert len({r["angle_deg"] for r in rows}) == 6  # six mounting angles
    assert [r["required_ms"] for r in rows] == [rttf] * 6


# ---- 7. a case's samples are its own, whatever other cases ran or were skipped --------------


def _sweep_spec(tmp_path: Path, name: str, with_other: bool) -> Path:
    other = (
        '[[case]]\nname = "test-file"\nfile = "absent/v99999.001"\nexpected = "must-fire"\n'
        "optional = true\n"
    )
    f14 = '[[case]]\nname = "f14"\npulse = "frontal-14mph"\nexpected = "must-fire"\n'
    path = tmp_path / f"{name}.toml"
    path.write_text(f'[matrix]\nname = "sw"\n{other if with_other else ""}{f14}', encoding="utf-8")
    return path


def test_a_case_s_sweep_samples_do_not_depend_on_a_case_skipped_or_run_before_it(tmp_path):
    """sw_a.toml (an optional case absent, skipped) and sw_b.toml (the same case present) drew
    other samples for f14, seeded by its index among the cases that ran (helper 36)."""
    from acu.matrix.spec import Case, MatrixSpec, load_spec
    from acu.matrix.sweep import run_sweep

    cal = Calibration()
    f14 = Case(name="f14", expected="must-fire", pulse="frontal-14mph")
    alone = run_sweep(MatrixSpec("a", "", (f14,)), cal, 4)
    other = Case(name="f8", expected="must-not-fire", pulse="frontal-8mph")
    after = [r for r in run_sweep(MatrixSpec("b", "", (other, f14)), cal, 4) if r["case"] == "f14"]
    assert after == alone
    skipped = load_spec(_sweep_spec(tmp_path, "sw_a", True))
    assert skipped.skipped and [c.name for c in skipped.cases] == ["f14"]


@settings(max_examples=200, deadline=None)
@given(name=NAMES, other=NAMES, si=st.integers(0, 10**6))
def test_property_a_case_s_draw_is_its_name_s_alone(name, other, si):
    """The seed is the name's stable hash (not Python's per-process ``hash()``): two names
    that differ draw differently, one name always the same."""
    import zlib

    from acu.matrix.sweep import case_seed, draw

    assert case_seed(name) == zlib.crc32(name.encode("utf-8"))
    assert draw(name, si) == draw(name, si)
    if name != other and case_seed(name) != case_seed(other):
        assert draw(name, si) != draw(other, si)


@pytest.mark.parametrize("command", ["sweep", "audit"])
def test_sweep_and_audit_say_what_the_spec_skipped(command, tmp_path, capsys):
    spec = _sweep_spec(tmp_path, "sw_a", True)
    argv = [command, str(spec)]
    argv += ["--samples", "1"] if command == "sweep" else ["--out", str(tmp_path / "out")]
    main(argv)
    err = capsys.readouterr().err
    assert "skipped: test-file: " in err and "optional case skipped" in err


# ---- 8. calibration diff counts stage times, and the name --------------------------------------


def _result(verdict="pass", margin=12.0, first=9.5, second=50.0, pret=None, mwa=20.0, lat=None):
    return {
        "name": "c",
        "verdict": verdict,
        "margin_ms": margin,
        "ttf_ms": first,
        "stages": {"first": first, "second": second, "pretensioner": pret},
        "paths": {"mwa": {"fired": mwa is not None, "t_ms": mwa}},
        "lateral": None if lat is None else {"outputs": {"thorax_left": lat}},
    }


TIMES = st.one_of(st.none(), st.floats(0.0, 200.0, allow_nan=False))


@settings(max_examples=300, deadline=None)
@given(
    a=st.tuples(
        st.sampled_from(["pass", "late", "missed"]), TIMES, TIMES, TIMES, TIMES, TIMES, TIMES
    ),
    b=st.tuples(
        st.sampled_from(["pass", "late", "missed"]), TIMES, TIMES, TIMES, TIMES, TIMES, TIMES
    ),
)
def test_property_a_case_changed_where_its_verdict_margin_stage_or_lateral_time_did(a, b):
    """Restated: a case is changed when its verdict, margin, any stage time or any lateral
    output time differs; a path time alone is shown, not counted (stage2.toml: the second stage
    no longer fired on frontal-35mph and diff said 0 cases changed, helper 36)."""
    from acu.calibration_view import case_change

    x, y = _result(*a), _result(*b)
    c = case_change(x, y)
    expect = a[:5] != b[:5] or a[6] != b[6]
    assert (c is not None) == expect
    if c is not None:
        assert c["stages_ms"] == [x["stages"], y["stages"]]
        assert ("stages" in c["changed"]) == (a[2:5] != b[2:5])


def test_diff_reports_a_stage_time_that_moved(monkeypatch, tmp_path, capsys):
    """stage2_dv_kmh 30 -> 200: frontal-35mph's second stage no longer fires."""
    import acu.matrix.spec as spec_mod
    from acu.matrix.spec import Case, MatrixSpec

    small = MatrixSpec(
        "s", "", (Case(name="frontal-35mph", expected="must-fire", pulse="frontal-35mph"),)
    )
    monkeypatch.setattr(spec_mod, "load_spec", lambda path=None: small)
    cal = Calibration()
    b = tmp_path / "stage2.toml"
    cal.with_section("stages", dataclasses.replace(cal.stages, stage2_dv_kmh=200.0)).save(b)
    assert main(["calibration", "diff", "default", str(b)]) == 0
    out = capsys.readouterr().out
    assert "1 keys changed" in out and "default matrix: 1 cases changed" in out
    assert "stages: second " in out and "-> - ms" in out


def test_a_name_only_change_is_a_key_changed(tmp_path, capsys):
    """Two sha256 and '0 keys changed' contradicted each other: the name is counted, and no
    matrix is run for it (no decision can differ)."""
    cal = Calibration()
    b = tmp_path / "renamed.toml"
    dataclasses.replace(cal, name="renamed").save(b)
    assert main(["calibration", "diff", "default", str(b)]) == 0
    out = capsys.readouterr().out
    assert "1 keys changed" in out and "name [-]" in out and '"renamed"' in out
    assert "not run (only the name changed" in out


# ---- 9. the class check covers every generated pulse that carries a class ------------------


def _generated_pulses() -> list[tuple[str, str]]:
    """(name, the library's own class) of every multi-mass, side and rollover entry."""
    from sensing.multimass_library import MULTIMASS
    from sensing.rollover_library import ROLLOVER_LIBRARY
    from sensing.side_impact import SIDE_LIBRARY

    out = [(n, e.expected) for n, e in MULTIMASS.items()]
    out += [(n, e.expected) for n, e in {**SIDE_LIBRARY, **ROLLOVER_LIBRARY}.items()]
    return sorted(out)


OPPOSITE = {"must-fire": "must-not-fire", "must-not-fire": "must-fire"}


@settings(max_examples=150, deadline=None)
@given(
    entry=st.sampled_from(_generated_pulses()),
    expected=st.sampled_from(sorted(OPPOSITE) + ["may-fire"]),
)
def test_property_a_generated_case_may_not_contradict_its_library_class(entry, expected):
    """spec1.toml: a 35 mph multi-mass crash and a side MDB at 54 km/h passed as must-not-fire,
    an 8 mph multi-mass crash and a side hammer misuse as must-fire (helper 36). Restated: an
    unbelted case contradicts its entry's class when one is must-fire and the other
    must-not-fire; may-fire narrows nothing and is always taken."""
    from acu.matrix.spec import MatrixSpecError, spec_from_dict

    name, cls = entry
    case = {"name": "c", "pulse": name, "expected": expected}
    if OPPOSITE.get(cls) == expected:
        with pytest.raises(MatrixSpecError, match="contradicts"):
            spec_from_dict({"case": [case]})
    else:
        spec_from_dict({"case": [case]})


def _sled_class(kmh: float, belted: bool) -> str:
    """Restated: a rigid barrier at the sled's delta-V, <= 8 mph must-not-fire, >= 14 mph (16
    belted) must-fire, each boundary met within 0.05 km/h (half the 0.1 km/h shown)."""
    mph = kmh / 1.609344
    if mph <= 8.0 + 0.05 / 1.609344:
        return "must-not-fire"
    return "must-fire" if mph >= (16.0 if belted else 14.0) - 0.05 / 1.609344 else "may-fire"


@settings(max_examples=150, deadline=None)
@given(
    shape=st.sampled_from(["halfsine", "haversine", "square"]),
    kmh=st.floats(5.0, 100.0).map(lambda v: round(v, 1)),
    belted=st.booleans(),
    expected=st.sampled_from(["must-fire", "must-not-fire", "may-fire"]),
)
def test_property_a_sled_case_may_not_contradict_its_delta_v_class(shape, kmh, belted, expected):
    """halfsine:56.3:100 passed as must-not-fire (helper 36)."""
    from acu.matrix.spec import MatrixSpecError, spec_from_dict

    case = {"name": "s", "pulse": f"{shape}:{kmh:g}:100", "expected": expected}
    case["belt"] = "belted" if belted else "unbelted"
    cls = _sled_class(kmh, belted)
    if OPPOSITE.get(cls) == expected:
        with pytest.raises(MatrixSpecError, match="contradicts"):
            spec_from_dict({"case": [case]})
    else:
        spec_from_dict({"case": [case]})


@pytest.mark.parametrize(("k_m", "ok"), [(0.6, True), (0.4, True), (1.97, False), (0.25, False)])
def test_a_roll_gyration_radius_out_of_proportion_to_the_track_is_refused(k_m, ok):
    """helper 36: 0.6 m written in feet (1.97) passed the 0.1-2.0 m range and halved the
    critical roll rate. K is 0.2 to 0.7 times the track (a box: sqrt((T^2 + h^2) / 12))."""
    import tomllib

    from sensing.calibration import ROLL_GYRATION_PER_TRACK, calibration_from_dict

    assert ROLL_GYRATION_PER_TRACK == (0.2, 0.7)
    d = tomllib.loads(load_calibration().to_toml())
    d["rollover"]["roll_gyration_m"] = k_m  # the shipped track: 1.55 m
    if ok:
        calibration_from_dict(d)
    else:
        with pytest.raises(CalibrationError, match="times the track"):
            calibration_from_dict(d)


def test_validate_and_show_say_what_the_module_holds_otherwise(tmp_path, capsys):
    """helper 36: at 500 Hz the STS gap of 1 ms ran as 0 and a 0.5 ms window as 2 ms, and a
    5.8 s leak as 8.192 s, while show printed the file's values. The realised values are
    restated: a duration on the sample grid (a range from 0: may round to none), the leak on
    its power of two in samples."""
    import json

    from acu.calibration_view import realised

    shipped = load_calibration()
    assert [r["key"] for r in realised(shipped)] == ["rollover.angle_leak_s"]  # 4 -> 4.096 s
    d = Calibration().to_dict()
    d["module"]["fs_hz"] = 500.0
    d["few"]["n_terms"] = 3  # its window holds too few samples for 4 at 500 Hz
    d["sts"]["gap_ms"], d["sts"]["short_ms"] = 1.0, 0.5
    d["rollover"]["angle_leak_s"] = 5.8
    path = tmp_path / "c500.toml"
    calibration_from_dict(d).save(path)
    got = {r["key"]: r["realised"] for r in realised(load_calibration(path))}
    assert got["sts.gap_ms"] == 0.0 and got["sts.short_ms"] == 2.0
    assert got["rollover.angle_leak_s"] == pytest.approx(4096 / 500.0 * 1.0)  # 2**12 samples
    assert main(["calibration", "validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "sts.gap_ms 1 -> 0 ms (-100.0%)" in out
    assert main(["calibration", "show", str(path), "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)["realised"]
    assert {r["key"] for r in shown} == set(got)
