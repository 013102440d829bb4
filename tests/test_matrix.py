"""Matrices: the spec, verdicts, local / process / Dask runs, over CAN, reports, sweep, audit."""

import json
import tomllib
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from acu.cli import main
from acu.matrix.audit import audit
from acu.matrix.lateral import is_lateral
from acu.matrix.run import FAILURES, resolve_calibration, run_matrix, verdict
from acu.matrix.spec import MatrixSpecError, default_spec_toml, load_spec, spec_from_dict
from acu.matrix.sweep import run_sweep, sweep_summary
from sensing.calibration import load_calibration
from sensing.library import library_pulse


@pytest.fixture(scope="module")
def spec():
    return load_spec()


@pytest.fixture(scope="module")
def cal(spec):
    return resolve_calibration(spec, None)


@pytest.fixture(scope="module")
def local(spec, cal):
    return run_matrix(spec, cal)


def test_shipped_default_matrix_is_the_generated_one(spec):
    from importlib import resources

    assert (
        resources.files("acu").joinpath("data/default_matrix.toml").read_text()
        == default_spec_toml()
    )
    assert len(spec.cases) >= 40
    kinds = {c.kind for c in spec.cases}
    assert {
        "frontal",
        "pole",
        "odb40",
        "angular30",
        "car-to-car",
        "underride",
        "abuse/hammer",
    } <= kinds


def test_nhtsa_cases_in_the_default_matrix(spec, nhtsa_dir):
    assert {"nhtsa-10146-093", "nhtsa-10146-094"} <= {c.name for c in spec.cases}


def test_verdict_rules():
    assert verdict("must-fire", True, 10.0, 12.0) == "pass"
    assert verdict("must-fire", True, 13.0, 12.0) == "late"
    assert verdict("must-fire", False, None, 12.0) == "missed"
    assert verdict("must-not-fire", True, 5.0, None) == "inadvertent"
    assert verdict("must-not-fire", False, None, None) == "pass"
    assert verdict("may-fire", True, 99.0, 1.0) == "may-fire"


@pytest.mark.parametrize(
    ("case", "where"),
    [
        ({"name": "a", "pulse": "frontal-30mph"}, "case 1 (a).expected"),
        ({"name": "a", "pulse": "nope", "expected": "must-fire"}, "case 1 (a).pulse"),
        (
            {"name": "a", "pulse": "frontal-30mph", "file": "x.csv", "expected": "must-fire"},
            "case 1 (a)",
        ),
        (
            {
                "name": "a",
                "pulse": "frontal-30mph",
                "expected": "must-fire",
                "params": {"speed": 3},
            },
            "case 1 (a).params.speed",
        ),
        (
            {"name": "a", "pulse": "frontal-30mph", "expected": "must-fire", "required_ms": -1},
            "case 1 (a).required_ms",
        ),
        (
            {"name": "a", "pulse": "frontal-30mph", "expected": "must-fire", "colour": 1},
            "case 1 (a).colour",
        ),
        ({"name": "a", "file": "/nonexistent.csv", "expected": "must-fire"}, "case 1 (a).file"),
        ({"pulse": "frontal-30mph", "expected": "must-fire"}, "case 1.name"),
    ],
)
def test_spec_errors_name_case_and_key(case, where):
    with pytest.raises(MatrixSpecError) as e:
        spec_from_dict({"case": [case]})
    assert e.value.where == where


def test_optional_missing_file_is_skipped_with_a_message():
    s = spec_from_dict(
        {
            "case": [
                {
                    "name": "x",
                    "file": "/nonexistent.csv",
                    "expected": "must-fire",
                    "optional": True,
                },
                {"name": "y", "pulse": "hammer", "expected": "must-not-fire"},
            ]
        }
    )
    assert [c.name for c in s.cases] == ["y"] and "not found" in s.skipped[0]


# What the shipped calibration does NOT yet achieve on the default matrix (issue 15 open): every
# must-not-fire case holds, but underride and the front-loaded 16 mph multi-mass pulses fire by
# their RTTF below the margin. Restated here so that a change in either direction is seen (and
# the README's known limits kept true).
KNOWN_FAILURES = {
    # the trailer bed passes over the satellite: the soft-then-stiff step comes at 17-20 ms
    "underride-30mph": "thin",
    "underride-35mph": "thin",
    # out of reach with the lumped model and the primer's conventions: the required time is
    # 1.8 ms at IIHS 60 km/h; the door path fires at 1.5 ms, 0.3 ms before it (the pole at
    # 32 km/h and IIHS at 50 km/h, late and thin on the B-pillar alone, now hold: the door)
    "side-iihs-60kmh": "thin",
}


def test_default_matrix_results(local, nhtsa_dir):
    by = {r["name"]: r for r in local}
    assert by["frontal-30mph"]["verdict"] == "pass" and by["frontal-8mph"]["verdict"] == "pass"
    # every misuse event of the library holds
    for n in ("hammer", "door-slam", "rough-road", "deer", "pothole", "curb-strike"):
        assert by[n]["verdict"] == "pass"
    failed = {r["name"]: r["verdict"] for r in local if r["verdict"] in FAILURES}
    assert failed == KNOWN_FAILURES
    for n in ("underride-30mph", "underride-35mph", "pole-35mph"):  # soft then stiff, on time
        assert by[n]["margin_ms"] > 0


def _library_csv(path, name: str):
    """A library pulse as a crash-test CSV (X and its satellite): a file case, which the
    library's classes do not bind."""
    p = library_pulse(name)
    head = {"x": "accel_x_g", "ufs": "ufs_accel_x_g"}
    cols = [p.time_s] + [p.channel(c) for c in p.channel_names]
    rows = "\n".join(",".join(repr(float(v)) for v in r) for r in zip(*cols, strict=True))
    path.write_text("time_s," + ",".join(head[c] for c in p.channel_names) + "\n" + rows + "\n")
    return path


def test_wrong_expectations_fail_with_the_right_verdict_and_exit_status(tmp_path, capsys):
    # a library case's class may not contradict the primer's: the wrong ones are files
    _library_csv(tmp_path / "low.csv", "frontal-8mph")
    _library_csv(tmp_path / "hard.csv", "frontal-35mph")
    spec = tmp_path / "wrong.toml"
    spec.write_text(
        '[matrix]\nname = "wrong"\n'
        '[[case]]\nname = "low"\nfile = "low.csv"\nexpected = "must-fire"\n'
        '[[case]]\nname = "hard"\nfile = "hard.csv"\nexpected = "must-not-fire"\n'
        '[[case]]\nname = "tight"\npulse = "frontal-30mph"\nexpected = "must-fire"\nrequired_ms = 5.0\n'
        '[[case]]\nname = "ok"\npulse = "hammer"\nexpected = "must-not-fire"\n'
    )
    assert main(["matrix", str(spec), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    v = {c["name"]: c["verdict"] for c in out["cases"]}
    assert v == {"low": "missed", "hard": "inadvertent", "tight": "late", "ok": "pass"}
    assert set(out["summary"]["failed"]) == {"low", "hard", "tight"}
    for c in out["cases"]:
        assert {"name", "expected", "deployed", "ttf_ms", "rttf_ms", "margin_ms", "verdict"} <= set(
            c
        )
    spec.write_text('[[case]]\nname = "ok"\npulse = "hammer"\nexpected = "must-not-fire"\n')
    assert main(["matrix", str(spec)]) == 0


def test_process_workers_equal_local(spec, cal, local):
    assert run_matrix(spec, cal, workers=2) == local


def test_dask_local_cluster_equals_local(spec, cal, local):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", processes=True, dashboard_address=None
    ) as cluster:
        dask_results = run_matrix(spec, cal, scheduler=cluster.scheduler_address)
        sweep_dask = run_sweep(spec, cal, 2, scheduler=cluster.scheduler_address)
    assert dask_results == local
    assert sweep_dask == run_sweep(spec, cal, 2)


def test_over_can_gives_the_same_verdicts_and_times(cal):
    s = spec_from_dict(
        {
            "case": [
                {"name": n, "pulse": n, "expected": e}
                for n, e in (
                    ("frontal-30mph", "must-fire"),
                    ("pole-25mph", "must-fire"),
                    ("frontal-8mph", "must-not-fire"),
                    ("deer", "must-not-fire"),
                )
            ]
        }
    )
    fast = run_matrix(s, cal)
    can = run_matrix(s, cal, over_can=True, bus={"interface": "virtual", "channel": "mx-test"})
    for a, b in zip(fast, can, strict=True):
        assert (a["verdict"], a["ttf_ms"], a["deployed"]) == (
            b["verdict"],
            b["ttf_ms"],
            b["deployed"],
        )
        assert b["can"]["frames_lost"] == 0


def test_reports(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(
        '[matrix]\nname = "r"\n[[case]]\nname = "f"\npulse = "frontal-30mph"\nexpected = "must-fire"\n'
        '[[case]]\nname = "h"\npulse = "hammer"\nexpected = "must-not-fire"\n'
    )
    assert main(["matrix", str(spec), "--out", str(tmp_path / "o")]) == 0
    o = tmp_path / "o"
    data = json.loads((o / "matrix.json").read_text())
    meta = data["meta"]
    assert meta["calibration_sha256"] == resolve_calibration(load_spec(spec), None).sha256()
    assert meta["tool_version"] and "mwa" in meta["algorithm_versions"]
    suite = ET.parse(o / "junit.xml").getroot()
    assert suite.get("tests") == "2" and suite.get("failures") == "0"
    page = (o / "matrix.html").read_text()
    assert (
        page.count("data:image/png;base64") == 4
    )  # a figure per case (2), margins, DBC and meta["calibration_sha256"] in page
    assert "| f |" in (o / "matrix.md").read_text()
    assert "report written to" in capsys.readouterr().out


def test_sweep_is_reproducible_and_finds_the_fragile(cal):
    s = spec_from_dict(
        {
            "case": [
                {"name": "f", "pulse": "frontal-30mph", "expected": "must-fire"},
                {"name": "u", "pulse": "underride-35mph", "expected": "must-fire"},
                {"name": "e", "pulse": "frontal-8mph", "expected": "must-not-fire"},
            ]
        }
    )
    a = run_sweep(s, cal, 6, threshold_scale=(1.0, 1.3))
    assert a == run_sweep(s, cal, 6, threshold_scale=(1.0, 1.3))
    summ = {(x["case"], x["threshold_scale"]): x for x in sweep_summary(s, a)}
    # thresholds 30 % higher make the soft-then-stiff underride late in some samples; the 8 mph
    # barrier (the must-not-fire boundary) holds in both
    assert not summ[("e", 1.0)]["fragile"] and not summ[("e", 1.3)]["fragile"]
    assert summ[("u", 1.3)]["fragile"]
    assert summ[("u", 1.3)]["failures"] >= summ[("u", 1.0)]["failures"]
    assert summ[("e", 1.3)]["fire_probability"] <= summ[("e", 1.0)]["fire_probability"]
    assert {r["gain"] for r in a} != {1.0}


def test_audit(local):
    a = audit(local)
    assert a["first_path_counts"] and a["margin_distribution_ms"]["n"] > 20
    row = next(x for x in a["deployments"] if x["case"] == "frontal-30mph")
    # the upfront satellite decides a rigid frontal first; the fire is that path's crossing
    assert row["first_path"] == "ufs"
    assert row["stages_ms"]["first"] == row["paths_ms"][row["first_path"]]


def test_acu_audit_over_can_latency_budget(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('[[case]]\nname = "f"\npulse = "frontal-30mph"\nexpected = "must-fire"\n')
    assert (
        main(["audit", str(spec), "--over-can", "--channel", "audit-test", "--out", str(tmp_path)])
        == 0
    )
    a = json.loads((tmp_path / "audit.json").read_text())
    lat = a["deployments"][0]["latency_us"]
    assert (
        lat["deciding_frame_to_deploy_frame"] is not None
        and lat["sample_to_decision_p99"] is not None
    )


def test_shipped_belted_matrix_is_the_generated_one():
    """Beside the default matrix: the same crashes, belted classes (>= 16 mph BEV must-fire),
    the margin required from 30 mph BEV only."""
    from importlib import resources

    text = resources.files("acu").joinpath("data/belted_matrix.toml").read_text()
    assert text == default_spec_toml(belted=True)
    belted = spec_from_dict(tomllib.loads(text))
    default = load_spec()
    # the same crashes but the lateral ones (the belt changes nothing in them)
    assert [c.name for c in belted.cases] == [
        c.name for c in default.cases if not is_lateral(c.pulse)
    ]
    by_name = {c.name: c for c in belted.cases}
    assert all(c.belt == "belted" for c in belted.cases)
    assert by_name["frontal-14mph"].expected == "may-fire"  # unbelted must-fire, belted not yet
    assert by_name["frontal-16mph"].expected == "must-fire" and not by_name["frontal-16mph"].margin
    assert by_name["frontal-30mph"].margin and by_name["frontal-35mph"].margin
    assert by_name["frontal-8mph"].expected == "must-not-fire"
    # unbelted: every must-fire case carries the margin but a rollover's (its requirement is
    # to fire before the static stability angle)
    for c in default.cases:
        if c.expected == "must-fire":
            assert c.margin == (not c.pulse or not c.pulse.startswith("roll-")), c.name


@pytest.mark.parametrize(
    ("ttf", "required", "expected_verdict"),
    [(10.0, 20.0, "pass"), (18.5, 20.0, "thin"), (17.9, 20.0, "pass"), (20.5, 20.0, "late")],
)
def test_margin_verdict_is_max_2ms_or_10_percent(ttf, required, expected_verdict):
    """RTTF 20 ms: the margin needed is max(2, 2.0) = 2 ms; at RTTF 40 ms it would be 4 ms."""
    from acu.matrix.run import verdict
    from acu.matrix.spec import required_margin_ms

    assert required_margin_ms(20.0) == 2.0 and required_margin_ms(40.0) == 4.0
    assert required_margin_ms(5.0) == 2.0
    need = required_margin_ms(required)
    assert verdict("must-fire", True, ttf, required, need) == expected_verdict


def test_margin_key_is_checked():
    base = {"name": "a", "pulse": "frontal-30mph", "expected": "must-fire"}
    with pytest.raises(MatrixSpecError, match="margin"):
        spec_from_dict({"case": [dict(base, margin="yes")]})
    with pytest.raises(MatrixSpecError, match="must-fire cases only"):
        spec_from_dict({"case": [dict(base, expected="must-not-fire", margin=True)]})
    with pytest.raises(MatrixSpecError, match="matrix.margin"):
        spec_from_dict({"matrix": {"margin": 1}, "case": [base]})
    s = spec_from_dict({"matrix": {"margin": True}, "case": [base]})
    assert s.cases[0].margin


# The central-only fallback (satellite faulted) on the default matrix: the must-fire cases it
# fires after their RTTF (issue 15 asks for none; restated so a change is seen). All are
# multi-mass pulses whose tunnel sees the crash late: front-loaded, and the SUV behind its
# body mounts.
CENTRAL_ONLY_LATE = {
    "mm-small-car-front-loaded-16mph",
    "mm-small-car-front-loaded-30mph",
    "mm-midsize-front-loaded-16mph",
    "mm-midsize-front-loaded-30mph",
}


# ... and the must-not-fire cases it fires (issue 15 asks for none; the module with its satellite
# keeps each quiet: docs/calibration.md, tests/test_calibrate.py::KNOWN_FALLBACK_FIRES)
CENTRAL_ONLY_FIRES = {
    "mm-small-car-8mph",
    "mm-midsize-8mph",
    "mm-large-suv-8mph",
    "mm-small-car-into-large-suv-20mph-struck",
    "mm-large-suv-into-small-car-20mph-striking",
}


def test_central_only_fallback_on_the_default_matrix(spec, cal):
    from acu.matrix.run import case_pulse
    from firmware_model.runner import run_pulse
    from sensing.analysis import summarise
    from sensing.sensor import central_only

    late, fired = set(), set()
    for c in spec.cases:
        if c.expected == "may-fire" or c.file is not None or is_lateral(c.pulse):
            continue  # a lateral case has no upfront satellite to lose
        p = case_pulse(c)
        assert "ufs" in p.channel_names, c.name  # every library pulse has its satellite
        central = central_only(p)
        r = run_pulse(central, cal).result
        assert r.upfront == "not fitted", c.name
        if c.expected == "must-not-fire":
            if r.deployed:
                fired.add(c.name)
                assert not run_pulse(p, cal).result.deployed, c.name  # quiet with its satellite
            continue
        assert r.deployed, c.name
        if r.ttf_ms > summarise(p)["rttf_ms"]:
            late.add(c.name)
    assert late == CENTRAL_ONLY_LATE
    assert fired == CENTRAL_ONLY_FIRES


def test_default_matrix_has_side_and_rollover_cases_of_every_class(spec, local):
    lateral = [c for c in spec.cases if is_lateral(c.pulse)]
    for prefix in ("side-", "roll-"):
        got = {c.expected for c in lateral if c.pulse.startswith(prefix)}
        assert got == {"must-fire", "may-fire", "must-not-fire"}, prefix
    by = {r["name"]: r for r in local}
    for c in lateral:
        r = by[c.name]
        assert r["lateral"] is not None and r["rttf_ms"] is None  # no 5 in - 30 ms rule
        if c.name.startswith("roll-") and c.expected == "must-fire":
            # before the roll angle reaches the static stability angle
            assert r["verdict"] == "pass" and r["ttf_ms"] < r["required_ms"], c.name
        if c.expected == "must-not-fire":
            assert r["verdict"] == "pass", c.name


def test_a_lateral_case_fails_on_the_far_side_or_a_frontal_fire():
    """A side crash that fires the far side's bags, or the frontal bags, is inadvertent
    whatever its class; a rollover case's time is the rollover path's."""
    from acu.matrix.run import case_result
    from acu.matrix.spec import Case

    case = Case("side-mdb-54kmh", "must-fire", pulse="side-mdb-54kmh", margin=True)
    base = {"deployed": False, "ttf_ms": None, "stages": {}, "paths": {}}
    ok = {"deployed": True, "ttf_ms": 2.5, "required_ms": 6.3, "wrong_side": False}
    r = case_result(case, {**base, "lateral_decision": {**ok, "frontal_deployed": False}}, None, 54)
    assert r["verdict"] == "pass" and r["required_ms"] == 6.3 and r["margin_ms"] == 3.8
    for bad in ({"wrong_side": True}, {"frontal_deployed": True}):
        d = {**ok, "frontal_deployed": False, **bad}
        assert case_result(case, {**base, "lateral_decision": d}, None, 54)["verdict"] == (
            "inadvertent"
        )
    missed = {**ok, "ttf_ms": None, "frontal_deployed": False}  # fired only another output
    assert case_result(case, {**base, "lateral_decision": missed}, None, 54)["verdict"] == "missed"


def test_sweep_of_lateral_cases_varies_the_gyro_and_keeps_misuse_quiet(cal):
    """The sweep's side and rollover branch: every sample of a misuse case stays quiet, a
    must-fire rollover fires in every sample, and the gyro's drift and noise move its fire
    time between samples (they reach the decision)."""
    from dataclasses import replace

    base = load_spec()
    keep = ("roll-soil-40kmh", "roll-misuse-two-wheel", "side-misuse-curb-slide", "side-mdb-54kmh")
    spec = replace(base, cases=tuple(c for c in base.cases if c.name in keep))
    rows = run_sweep(spec, cal, 6)
    by = {}
    for r in rows:
        by.setdefault(r["case"], []).append(r)
    assert set(by) == set(keep)
    for name in ("roll-misuse-two-wheel", "side-misuse-curb-slide"):
        assert all(r["verdict"] == "pass" and not r["deployed"] for r in by[name]), name
    roll = by["roll-soil-40kmh"]
    assert all(r["verdict"] == "pass" for r in roll)
    assert len({r["ttf_ms"] for r in roll}) > 1
    assert all(-1.0 <= r["gyro_drift_dps"] <= 1.0 for r in roll)


def test_the_threshold_grid_scales_every_lateral_threshold():
    """``--threshold-grid`` scales every crash-path threshold: the side path's delta-V, the door
    path's pressure rise and satellite confirmation, the rollover rate margin (the door's two
    were left at 1 before: a grid row claimed a door path it had not moved)."""
    from acu.matrix.sweep import scaled_lateral
    from sensing.calibration import load_calibration

    cal = load_calibration()
    s = scaled_lateral(cal, 1.2)
    assert s.side.dv_kmh == pytest.approx(cal.side.dv_kmh * 1.2)
    assert s.door.rise_kpa == pytest.approx(cal.door.rise_kpa * 1.2)
    assert s.door.sat_dv_kmh == pytest.approx(cal.door.sat_dv_kmh * 1.2)
    assert s.rollover.rate_margin == pytest.approx(cal.rollover.rate_margin * 1.2)
    low = scaled_lateral(cal, 0.01)  # clipped to the schema's ranges, never refused
    assert (low.door.rise_kpa, low.door.sat_dv_kmh, low.side.dv_kmh) == (0.5, 0.1, 0.5)


def test_relative_paths_in_a_spec_are_the_spec_s_own_directory_s(tmp_path, monkeypatch, capsys):
    """``file`` and ``[matrix] calibration`` given relative are read beside the spec file, as a
    config file's paths are: run from another directory that holds a same-named file (here a
    must-not-fire 8 mph crash under the name of the spec's 35 mph one), the spec's own is read,
    not that one."""
    from sensing.library import library_pulse

    def csv(path, pulse):
        x = pulse.accel_g[0]
        t = (np.arange(x.size) - pulse.t0_index) / pulse.fs_hz
        rows = "\n".join(f"{a!r},{b!r}" for a, b in zip(t.tolist(), x.tolist(), strict=True))
        path.write_text("time_s,accel_x_g\n" + rows + "\n")

    spec_dir, elsewhere = tmp_path / "spec", tmp_path / "elsewhere"
    (spec_dir / "data").mkdir(parents=True)
    elsewhere.mkdir()
    (elsewhere / "data").mkdir()
    csv(spec_dir / "data" / "crash.csv", library_pulse("frontal-35mph"))
    csv(elsewhere / "data" / "crash.csv", library_pulse("frontal-8mph"))
    (spec_dir / "cal.toml").write_text(load_calibration().to_toml().replace(
        'name = "default"', 'name = "beside-the-spec"', 1))  # fmt: skip
    spec = spec_dir / "m.toml"
    spec.write_text(
        '[matrix]\nname = "rel"\ncalibration = "cal.toml"\n'
        '[[case]]\nname = "c"\nfile = "data/crash.csv"\nexpected = "must-fire"\n'
    )
    monkeypatch.chdir(elsewhere)
    loaded = load_spec(spec)
    assert loaded.cases[0].file == str(spec_dir.resolve() / "data" / "crash.csv")
    assert resolve_calibration(loaded, None).name == "beside-the-spec"
    assert main(["matrix", str(spec), "--json"]) == 0
    case = json.loads(capsys.readouterr().out)["cases"][0]
    assert case["verdict"] == "pass" and case["deployed"]  # the 35 mph crash, not the 8 mph
    # nhtsa: names and absolute paths as they are; a spec given as a table keeps the cwd
    nhtsa = [c.file for c in load_spec(None).cases if c.file is not None]
    assert nhtsa and all(f.startswith("nhtsa:") for f in nhtsa)


def _side_csv(path, doors: bool):
    """side-mdb-54kmh as a crash-test CSV: X at 0 g, the central Y, both satellites and, with
    ``doors``, both door pressures."""
    from sensing.analysis import get_pulse

    p = get_pulse("side-mdb-54kmh")
    head = {"y": "accel_y_g", "sat_left": "sat_left_g", "sat_right": "sat_right_g"}
    if doors:
        head |= {"door_left": "door_left [kPa]", "door_right": "door_right [kPa]"}
    cols = [p.time_s, np.zeros(p.n_samples)] + [p.channel(n) for n in head]
    rows = "\n".join(",".join(repr(float(v)) for v in r) for r in zip(*cols, strict=True))
    path.write_text("time_s,accel_x_g," + ",".join(head.values()) + "\n" + rows + "\n")
    return path


def test_a_crash_test_file_with_side_sensors_is_judged_by_both_modules(tmp_path, capsys):
    """A file case is judged on its frontal decision, but the lateral module runs on the side
    satellites, doors and gyro the file carries, as in the vehicle: its fire makes a
    must-not-fire case inadvertent (helper 27: it passed, the side bags fired unseen), fast
    engine and over CAN alike; a must-fire case keeps its frontal verdict, the lateral
    outputs reported beside it."""

    # side-mdb-54kmh fires the left thorax bag and curtain at 1.5 ms
    f = _side_csv(tmp_path / "side.csv", doors=True)
    spec = tmp_path / "s.toml"
    spec.write_text(
        '[matrix]\nname = "side-file"\n'
        f'[[case]]\nname = "quiet"\nfile = "{f.as_posix()}"\nexpected = "must-not-fire"\n'
        f'[[case]]\nname = "fire"\nfile = "{f.as_posix()}"\nexpected = "must-fire"\n'
    )
    for extra in ([], ["--over-can"]):
        assert main(["matrix", str(spec), "--json", *extra]) == 1
        cases = {c["name"]: c for c in json.loads(capsys.readouterr().out)["cases"]}
        assert cases["quiet"]["verdict"] == "inadvertent" and cases["quiet"]["deployed"], extra
        assert cases["fire"]["verdict"] == "missed", extra  # the frontal bags did not fire
    results = run_matrix(load_spec(spec), load_calibration())
    lat = {r["name"]: r["lateral"] for r in results}
    assert lat["quiet"]["outputs"]["thorax_left"] == 1.5 == lat["fire"]["outputs"]["thorax_left"]


def test_the_sweep_judges_a_side_file_s_lateral_module_too(tmp_path):
    """The sweep's samples of a must-not-fire file case with side sensors count the lateral
    module's fires: inadvertent in every sample of a crash that fires the side bags."""

    f = _side_csv(tmp_path / "side.csv", doors=False)
    spec = tmp_path / "s.toml"
    spec.write_text(
        '[matrix]\nname = "side-sweep"\n'
        f'[[case]]\nname = "quiet"\nfile = "{f.as_posix()}"\nexpected = "must-not-fire"\n'
    )
    sp = load_spec(spec)
    rows_ = run_sweep(sp, load_calibration(), 3)
    assert [r["verdict"] for r in rows_] == ["inadvertent"] * 3
    assert sweep_summary(sp, rows_)[0]["failures"] == 3


@pytest.mark.parametrize("polarity", ["inverted", "j211"])
def test_a_file_case_s_polarity_reaches_the_importer(tmp_path, capsys, polarity):
    """A CSV that records deceleration as negative (J211) fails the importer's polarity check
    as it is; the case's polarity ("inverted": the other of the format's own, or "j211" as
    --polarity names it) is the importer's option, so the case runs (helper 27: "inverted" was
    applied after the import, which had already refused the file)."""
    from sensing.library import library_pulse

    p = library_pulse("frontal-35mph")
    t = (np.arange(p.n_samples) - p.t0_index) / p.fs_hz
    rows = "\n".join(f"{a!r},{-b!r}" for a, b in zip(t.tolist(), p.x_g.tolist(), strict=True))
    f = tmp_path / "j211.csv"
    f.write_text("time_s,accel_x_g\n" + rows + "\n")
    spec = tmp_path / "s.toml"
    case = f'[[case]]\nname = "c"\nfile = "{f.as_posix()}"\nexpected = "must-fire"\n'
    spec.write_text('[matrix]\nname = "pol"\n' + case)
    assert main(["matrix", str(spec), "--json"]) == 2
    assert "wrong polarity" in capsys.readouterr().err
    spec.write_text('[matrix]\nname = "pol"\n' + case + f'polarity = "{polarity}"\n')
    assert main(["matrix", str(spec), "--json"]) == 0
    c = json.loads(capsys.readouterr().out)["cases"][0]
    assert (c["verdict"], c["ttf_ms"]) == ("pass", run_pulse_ttf("frontal-35mph"))


def run_pulse_ttf(name: str) -> float:
    """The library pulse's first stage, central-only (the CSV carries X alone)."""
    from firmware_model.runner import run_pulse
    from sensing.library import library_pulse
    from sensing.sensor import central_only

    return run_pulse(central_only(library_pulse(name)), load_calibration()).result.ttf_ms


def test_the_threshold_grid_scales_every_frontal_threshold_and_says_what_it_held(capsys):
    """Every belt threshold is scaled or named as not a level to reach (helper 29: x10 left the
    UFS, STS plateau and rise, eBIT bias, RED slope and both delta-V gates at x1, and clipped
    the MWA table at 40 g, about x3.4, unsaid: frontal-14mph 'not fragile' at x10). A value held
    at its schema bound is reported; the MWA table's 40 g switch-off stays switched off."""
    from dataclasses import fields

    from acu.matrix.sweep import (
        NOT_SCALED,
        SCALED_DOWN,
        SCALED_UP,
        scaled_thresholds,
        threshold_scale_limits,
    )
    from sensing.calibration import Thresholds, load_calibration

    names = [f.name for f in fields(Thresholds)]
    assert sorted(names) == sorted((*SCALED_UP, *SCALED_DOWN, *NOT_SCALED))
    cal = load_calibration()
    for f in (0.9, 1.2):
        s = scaled_thresholds(cal, f)
        for belt in ("unbelted", "belted"):
            a, b = getattr(cal, belt), getattr(s, belt)
            for k in SCALED_UP:
                if k == "mwa_table_g":
                    for v, w in zip(a.mwa_table_g, b.mwa_table_g, strict=True):
                        assert w == (v if v >= 40.0 else pytest.approx(v * f))
                else:
                    assert getattr(b, k) == pytest.approx(getattr(a, k) * f), k
            assert b.sts_max_dv_kmh == pytest.approx(a.sts_max_dv_kmh / f)
            for k in NOT_SCALED:
                assert getattr(b, k) == getattr(a, k)
        assert threshold_scale_limits(cal, f) == []
    held = threshold_scale_limits(cal, 10.0)
    assert "thresholds.unbelted.mwa_table_g[2] 118 held at 40" in held
    assert any(h.startswith("side.dv_kmh") for h in held) or cal.side.dv_kmh * 10 <= 100.0


def test_acu_sweep_says_which_thresholds_a_factor_could_not_scale(tmp_path, capsys):
    from acu.cli import main

    spec = tmp_path / "s.toml"
    spec.write_text('[[case]]\nname = "f"\npulse = "frontal-14mph"\nexpected = "must-fire"\n')
    assert main(["sweep", str(spec), "--samples", "1", "--threshold-grid", "1,10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "thresholds.unbelted.mwa_table_g[2] 118 held at 40" in out["thresholds_held"]["10"]
    assert "1" not in out["thresholds_held"]
    assert main(["sweep", str(spec), "--samples", "1", "--threshold-grid", "1,10"]) == 0
    assert "x10: " in capsys.readouterr().out


@pytest.mark.parametrize(
    "pulse,params,belt,expected,refused",
    [
        ("frontal-35mph", {}, "unbelted", "must-not-fire", True),
        ("frontal-8mph", {"speed_kmh": 56.3}, "unbelted", "must-not-fire", True),
        ("frontal-8mph", {}, "unbelted", "must-fire", True),
        ("pothole", {}, "unbelted", "must-fire", True),  # an abuse event never must fire
        ("frontal-35mph", {}, "unbelted", "may-fire", False),  # narrowing: left unjudged
        ("frontal-14mph", {}, "belted", "must-not-fire", False),  # belted: may-fire < 16 mph
        ("frontal-16mph", {}, "belted", "must-not-fire", True),
        ("pole-15mph", {}, "unbelted", "must-not-fire", False),  # pole: must-fire from 20 mph
    ],
)
def test_a_library_case_s_class_may_not_contradict_the_primer_s(
    pulse, params, belt, expected, refused
):
    """helper 29: frontal-35mph called may-fire and an 8 mph barrier at 56.3 km/h called
    must-not-fire made a calibration that missed both pass; the second contradicts the primer's
    classes (restated in the error) and is refused, the first narrows nothing and is allowed."""
    from sensing.library import LIBRARY

    if pulse not in LIBRARY:
        pytest.skip(f"{pulse} is not in this library")
    case = {"name": "c", "pulse": pulse, "expected": expected, "belt": belt}
    if params:
        case["params"] = params
    if refused:
        with pytest.raises(MatrixSpecError, match="contradicts the primer's class"):
            spec_from_dict({"case": [case]})
    else:
        spec_from_dict({"case": [case]})


def _failing_spec(tmp_path) -> str:
    """A must-fire case the module cannot fire (a 10 km/h barrier called must-fire would be a
    spec error, so: the 30 mph barrier given a required time it cannot meet), and a passing
    must-not-fire one."""
    spec = tmp_path / "fail.toml"
    spec.write_text(
        '[[case]]\nname = "late"\npulse = "frontal-30mph"\nexpected = "must-fire"\n'
        "required_ms = 5.0\n"
        '[[case]]\nname = "rest"\npulse = "rough-road"\nexpected = "must-not-fire"\n'
    )
    return str(spec)


def test_acu_audit_exits_1_on_a_failed_case_and_names_a_missed_one(tmp_path, capsys):
    """`acu audit` returned 0 whatever the verdicts, and left a missed must-fire case out of
    its table without a word (helper 32): it exits 1 as the matrix does, and lists a failed
    case that has no deployment to time."""
    from acu.matrix.audit import audit

    spec = _failing_spec(tmp_path)
    assert main(["audit", spec, "--out", str(tmp_path / "a"), "--no-figures"]) == 1
    out = capsys.readouterr().out
    assert "FAILED: late" in out
    a = json.loads((tmp_path / "a" / "audit.json").read_text())
    assert a["failed"] == ["late"] and a["failed_not_deployed"] == []
    html = (tmp_path / "a" / "audit.html").read_text()
    assert "FAILED: late" in html
    missed = {"name": "m", "expected": "must-fire", "verdict": "missed", "deployed": False}
    passed = {"name": "n", "expected": "must-not-fire", "verdict": "pass", "deployed": False}
    a = audit([missed, passed])
    assert a["failed"] == ["m"] and a["deployments"] == []
    assert a["failed_not_deployed"] == [{"case": "m", "expected": "must-fire", "verdict": "missed"}]


def test_acu_sweep_exits_1_when_a_case_breaks_its_rule(tmp_path, capsys):
    """`acu sweep` returned 0 with 20 failures of 20 (helper 32). Its rule: no must-not-fire
    sample fires, no must-fire case late or missed in more than 2 % of its samples."""
    from acu.matrix.sweep import LATE_SHARE_LIMIT, sweep_failures

    assert LATE_SHARE_LIMIT == 0.02
    assert main(["sweep", _failing_spec(tmp_path), "--samples", "2"]) == 1
    assert "FAILED: late: late or missed in 2 of 2 samples" in capsys.readouterr().out

    def row(case, expected, failures, samples=200, scale=1.0):
        return {
            "case": case,
            "expected": expected,
            "failures": failures,
            "samples": samples,
            "threshold_scale": scale,
        }

    assert sweep_failures([row("a", "must-fire", 4), row("b", "may-fire", 200)]) == []
    assert sweep_failures([row("a", "must-fire", 5)]) == [
        "a: late or missed in 5 of 200 samples (2.5 % > 2 %)"
    ]
    assert sweep_failures([row("c", "must-not-fire", 1)]) == ["c: fired in 1 of 200 samples"]
    # a grid's other scales are explored, not judged, where scale 1 is in it
    assert (
        sweep_failures([row("c", "must-not-fire", 0), row("c", "must-not-fire", 9, 200, 1.1)]) == []
    )
    assert sweep_failures([row("c", "must-not-fire", 9, 200, 1.1)]) == [
        "c at x1.1: fired in 9 of 200 samples"
    ]


def test_the_sweep_draws_an_abuse_pulse_anew_unless_the_spec_names_its_seed(cal, monkeypatch):
    """The library's rough road is one 1 s draw of its vibration; the sweep swept that one draw
    and saw no fire, while 49 of 200 draws of the same model fired the default module (README;
    the STS rough-road gate since, tests/test_rough_road.py).
    Each sample now draws the abuse pulse's own seed; a case whose params name one keeps it."""
    import acu.matrix.sweep as sweep_mod

    seen = []
    real = sweep_mod.case_pulse

    def spy(case):
        seen.append((case.name, case.params.get("seed")))
        return real(case)

    monkeypatch.setattr(sweep_mod, "case_pulse", spy)
    s = spec_from_dict(
        {
            "case": [
                {"name": "rr", "pulse": "rough-road", "expected": "must-not-fire"},
                {
                    "name": "rr-pinned",
                    "pulse": "rough-road",
                    "expected": "must-not-fire",
                    "params": {"seed": 24031},
                },
            ]
        }
    )
    run_sweep(s, cal, 4)
    drawn = [seed for name, seed in seen if name == "rr"]
    assert len(drawn) == 4 and len(set(drawn)) == 4 and all(0 <= x < 1 << 16 for x in drawn)
    assert [seed for name, seed in seen if name == "rr-pinned"] == [24031] * 4
    assert drawn == [sweep_mod.draw("rr", i)["abuse_seed"] for i in range(4)]
