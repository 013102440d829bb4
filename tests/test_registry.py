"""The path registry and the calibration schema: a toy path added through the registry (in this
test only) is in the engine, the trace, the calibration validation and the report; every
calibration field carries its unit, range and doc; the defaults are the shipped TOML."""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field, fields

import numpy as np
import pytest

from acu.algorithms_view import algorithms_report
from acu.cli import main
from firmware_model.engine import TRACE_FIELDS, ReferenceEngine
from firmware_model.errors import FirmwareLayoutError
from firmware_model.intcal import to_int_calibration
from firmware_model.paths import registry
from firmware_model.result import algorithm_versions
from firmware_model.runner import sample_for_module, stream_of
from sensing import calibration as c
from sensing import paths
from sensing.calschema import SHIPPED, FieldSpec
from sensing.errors import CalibrationError
from sensing.library import library_pulse

TOY_G = 20.0  # the toy fires on one corrected sample at or above this (restated, not read)


@dataclass(frozen=True)
class Toy:
    enabled: bool = field(default=True, metadata={"spec": FieldSpec("bool", False, True, "on")})
    limit_g: float = field(
        default=TOY_G, metadata={"spec": FieldSpec("g", 0.5, 40.0, "one sample at or above")}
    )


def _toy_reference(m: paths.Awake):
    return m.a >= m.cal.section("toy").limit_g, {"toy_g": m.a.copy()}


class ToyPath:
    """The integer toy: a >= TOY_G in AU (IntCalibration has no toy field: it converts here)."""

    def __init__(self, ic) -> None:
        self.thr = int(round(TOY_G / ic.au_g))
        self.value = 0

    def reset(self) -> None:
        self.value = 0

    def push(self, a: int) -> None:
        pass

    def step(self, a: int, dv: int, d: int) -> bool:
        self.value = a
        return a >= self.thr


@pytest.fixture
def toy():
    spec = paths.PathSpec("toy", Toy, _toy_reference, ("toy_g",), "0.1")
    entry = registry.FirmwarePath("toy", ToyPath, (registry.Column("toy", lambda p: p.value),))
    with paths.extra_path(spec), registry.extra_path(entry):
        yield spec


def _only_toy():
    return c.Calibration().only_paths("toy")


def test_toy_path_fires_in_the_engine_and_fills_its_trace_columns(toy):
    cal = _only_toy()
    sp = sample_for_module(library_pulse("frontal-35mph"), cal)
    eng = ReferenceEngine(to_int_calibration(cal), trace=True)
    r = eng.run(*stream_of(sp), t0_index=sp.t0_index)
    assert r.deployed and r.paths["toy"] is not None
    assert all(r.paths[p] is None for p in ("mwa", "red", "few", "bit", "sts"))
    cols = eng.layout.trace_fields
    assert cols[-2:] == ("toy", "c_toy") and cols[: len(TRACE_FIELDS)] == TRACE_FIELDS
    tr = np.array(eng.trace)
    fired = np.flatnonzero(tr[:, cols.index("c_toy")])
    assert fired[0] == r.paths["toy"]
    assert tr[fired[0], cols.index("toy")] >= int(round(TOY_G / eng.ic.au_g))
    assert algorithm_versions()["toy"] == "0.1"


def test_toy_path_section_is_validated_by_its_field_ranges(toy):
    d = c.Calibration().to_dict()
    assert d["toy"] == {"enabled": True, "limit_g": TOY_G}
    assert c.calibration_from_dict(d).section("toy") == Toy()
    d["toy"]["limit_g"] = 41.0
    with pytest.raises(CalibrationError) as e:
        c.calibration_from_dict(d)
    assert e.value.key == "toy.limit_g"
    del d["toy"]
    with pytest.raises(CalibrationError, match="section missing"):
        c.calibration_from_dict(d)
    assert "toy.limit_g" in c.schema()


def test_toy_path_is_in_the_algorithms_report(toy, tmp_path, capsys):
    f = tmp_path / "toy.toml"
    _only_toy().save(f)
    out = algorithms_report(library_pulse("frontal-35mph"), str(f), False, None)
    assert out["paths"]["toy"]["fired"] and out["deployed"]
    assert main(["show", "frontal-35mph", "--algorithms", "--calibration", str(f), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["algorithms"]["paths"]["toy"]["fired"]


def test_fast_engine_layout_check_names_the_missing_kernel_path(toy):
    from firmware_model import fast

    with pytest.raises(FirmwareLayoutError, match="KERNEL_PATHS"):
        fast.check_layout()


def test_fast_engine_layout_matches_the_shipped_registry():
    from firmware_model import fast

    fast.check_layout()  # no error
    assert fast.KERNEL_TRACE == registry.trace_fields() == TRACE_FIELDS


def test_a_path_without_its_firmware_entry_is_a_layout_error():
    spec = paths.PathSpec("lonely", Toy, _toy_reference, (), "0.1")
    with paths.extra_path(spec), pytest.raises(FirmwareLayoutError, match="lonely"):
        registry.registered()


def test_one_fault_table_for_trace_codes_and_status_bits():
    table = registry.faults()
    assert [(f.name, f.code, f.status_bit) for f in table] == [
        ("saturation", 1, 1),
        ("stuck", 2, 2),
        ("timeout", 3, 4),
        ("offset", 4, 3),  # FaultBits 0-2 as a code: saturation and stuck never latch together
    ]
    assert registry.fault_status_bit("timeout") == 4 and registry.fault_status_bit(None) == 0
    assert registry.fault_name(2) == "stuck"


# ---- the calibration schema ----------------------------------------------------------------


def test_every_calibration_field_has_unit_range_and_doc():
    """Enumerates every field: one declared without param()/flag() fails here (and at import)."""
    classes = [*c.sections().values(), c.Thresholds]
    for cls in classes:
        for f in fields(cls):
            spec = f.metadata.get("spec")
            assert spec is not None, f"{cls.__name__}.{f.name} has no unit/range/doc"
            assert spec.unit and spec.doc and spec.lo <= spec.hi, f"{cls.__name__}.{f.name}"


def test_a_field_without_metadata_cannot_be_declared():
    from sensing.calschema import shipped

    with pytest.raises(TypeError, match="param"):

        @dataclass(frozen=True)
        @shipped("module")
        class Bad:
            fs_hz: float = 1.0


def test_defaults_are_the_shipped_toml():
    assert c.Calibration() == c.load_calibration()
    assert tomllib.loads(c.Calibration().to_toml()) == SHIPPED


def test_default_calibration_hash_is_unchanged():
    assert c.load_calibration().sha256() == (
        "f1c75723bc72f16471e7cc03399d754432300c47457b581de972b314ee0f6833"
    )


def test_key_spec_resolves_dotted_and_bare_threshold_names():
    assert c.key_spec("mwa.window_ms").range == (1.0, 50.0)
    assert c.key_spec("mwa_table_g[3]").unit == "g"
    assert c.key_spec("thresholds.belted.red_e0_j_per_kg").unit == "J/kg"


# ---- acu calibration ----------------------------------------------------------------------


def test_calibration_show_lists_every_key(capsys):
    assert main(["calibration", "show", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {r["key"] for r in out["keys"]} == set(c.schema())
    row = next(r for r in out["keys"] if r["key"] == "mwa.window_ms")
    assert row == {
        "key": "mwa.window_ms",
        "value": 8.0,
        "unit": "ms",
        "range": [1.0, 50.0],
        "doc": row["doc"],
    }


def test_calibration_validate_exit_status_names_the_key(tmp_path, capsys):
    good = tmp_path / "good.toml"
    c.load_calibration().save(good)
    assert main(["calibration", "validate", str(good)]) == 0
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace("n_terms = 4", "n_terms = 9"))
    assert main(["calibration", "validate", str(bad)]) == 2
    assert "few.n_terms" in capsys.readouterr().err


def test_calibration_diff_lists_keys_with_units_and_changed_cases(tmp_path, capsys):
    b = tmp_path / "b.toml"
    cal = c.load_calibration()
    c.replace(cal, unbelted=c.replace(cal.unbelted, mwa_table_g=(2.5,) * 7)).save(b)
    assert main(["calibration", "diff", "default", str(b), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["changed_keys"] == [
        {
            "key": "thresholds.unbelted.mwa_table_g",
            "unit": "g",
            "old": list(cal.unbelted.mwa_table_g),
            "new": [2.5] * 7,
        }
    ]
    changed = {case["name"]: case for case in out["changed_cases"]}
    # a 2.5 g MWA table (5 g where the satellite judges: mwa_sat_scale 2) fires on the 8 mph
    # crash, which must not fire
    assert changed["frontal-8mph"]["verdict"] == ["pass", "inadvertent"]
    assert "underride-35mph" not in changed  # MWA does not decide it (RED/FEW do)
    for case in out["changed_cases"]:
        assert (
            case["verdict"][0] != case["verdict"][1] or case["margin_ms"][0] != case["margin_ms"][1]
        )


def test_firmware_entry_reads_name_and_version_from_its_float_entry():
    mwa = registry.registered()[0]
    assert mwa.spec is paths.path("mwa") and mwa.version == paths.path("mwa").version


def test_fault_codes_both_ways_and_an_unknown_code_is_a_layout_error():
    assert registry.fault_code("timeout") == 3 and registry.fault_code(None) == 0
    with pytest.raises(FirmwareLayoutError):
        registry.fault_name(99)


def test_a_path_fault_that_reuses_a_code_is_a_layout_error():
    from firmware_model.frontend import Fault

    spec = paths.PathSpec("toy", Toy, _toy_reference, ("toy_g",), "0.1")
    clash = registry.FirmwarePath(
        "toy", ToyPath, (registry.Column("toy", lambda p: p.value),), (Fault("toy", 3, 128),)
    )
    with paths.extra_path(spec), registry.extra_path(clash):
        with pytest.raises(FirmwareLayoutError, match="share a code"):
            registry.faults()
