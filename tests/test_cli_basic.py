"""The command line: pulses, show, summary."""

import pytest

from acu.cli import main


def test_pulses_json(acu_json):
    data = acu_json("pulses", "--json")
    assert len(data) >= 30
    for row in data:
        assert {"name", "kind", "speed_kmh", "expected", "source"} <= set(row)


def test_show_library_pulse_json_and_plot(acu_json, tmp_path):
    png = tmp_path / "p.png"
    s = acu_json("show", "frontal-30mph", "--json", "--plot", str(png))
    assert s["name"] == "frontal-30mph" and s["fs_hz"] == 10_000.0
    assert png.stat().st_size > 10_000


def test_show_nhtsa_file(acu_json, nhtsa_dir):
    s = acu_json("show", str(nhtsa_dir / "v10146.093"), "--json")
    assert s["speed_kmh"] == pytest.approx(57.09)
    assert s["peak_g"] == pytest.approx(45, abs=1.5)
    assert s["delta_v_max_kmh"] == pytest.approx(66, abs=1)
    assert s["rttf_ms"] == pytest.approx(17.3, abs=0.3)


def test_show_unknown_pulse_exit_2(capsys):
    assert main(["show", "no-such-pulse"]) == 2
    assert "neither a library pulse nor a file" in capsys.readouterr().err


def test_summary_writes_report(capsys, tmp_path):
    assert main(["summary", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "library_summary.md").exists()
    assert "report written to" in capsys.readouterr().out


def test_run_and_replay_json_name_the_calibration_that_decided(acu_json, tmp_path):
    """A result kept for an audit names its calibration (helper 36: acu run --json did not)."""
    from sensing.calibration import load_calibration

    shipped = load_calibration()
    want = {"name": shipped.name, "sha256": shipped.sha256()}
    assert acu_json("run", "frontal-30mph", "--json")["calibration"] == want
    out = acu_json("replay", "frontal-30mph", "--fast", "--json")
    assert out["calibration"] == want
    other = tmp_path / "other.toml"
    other.write_text(shipped.to_toml().replace('name = "default"', 'name = "other"', 1))
    got = acu_json("run", "frontal-30mph", "--calibration", str(other), "--json")
    assert got["calibration"]["name"] == "other" and got["calibration"]["sha256"] != want["sha256"]
