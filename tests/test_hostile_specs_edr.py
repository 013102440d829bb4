"""Issue 12, "Trust at the edges": specs, calibrations, EDR images and exit codes.

One regression test per finding (``test_f11_...``, ``test_f12_...``, ``test_f13_...``,
``test_f14_...``, ``test_exit_...``), then hypothesis property tests over each class: hostile
values for every numeric matrix-spec and calibration field give an ``AcuError`` naming the key;
a single bit flip anywhere in an EDR image never shows a wrong value as valid and every slot's
state is named.
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from dataclasses import fields
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from acu.cli import main
from acu.edr_report import exit_status, html_report, image_report, text_report
from acu.matrix.spec import PARAM_RANGES, MatrixSpecError, spec_from_dict
from firmware_model.edr import EdrStore
from firmware_model.edr.record import MAGIC, RECORD_SIZE
from firmware_model.edr.storage import HEADER_SIZE, IMAGE_SIZE, SLOT_STATES
from firmware_model.errors import EdrStorageError
from firmware_model.runner import record_pulse
from sensing import library_pulse
from sensing.calibration import Calibration, calibration_from_dict, load_calibration
from sensing.errors import AcuError, CalibrationError

PROPS = settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def _one_line_error(err: str, *needles: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in err, (n, err)


def _spec_file(tmp_path: Path, case_toml: str) -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(
        '[[case]]\nname = "c"\npulse = "frontal-30mph"\nexpected = "must-fire"\n' + case_toml
    )
    return p


# ---- 11: matrix specs and sweep options -----------------------------------------------------


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "-5.0", "0.0"])
def test_f11_required_ms_nan_is_rejected(tmp_path, capsys, value):
    spec = _spec_file(tmp_path, f"required_ms = {value}\n")
    out = tmp_path / "out"
    assert main(["matrix", str(spec), "--out", str(out)]) == 2
    _one_line_error(capsys.readouterr().err, "case 1 (c).required_ms")
    assert not (out / "matrix.json").exists()  # no NaN written into a report


def test_f11_speed_zero_is_a_clear_error(tmp_path, capsys):
    spec = _spec_file(tmp_path, "params = { speed_kmh = 0 }\n")
    assert main(["matrix", str(spec)]) == 2
    _one_line_error(capsys.readouterr().err, "case 1 (c).params.speed_kmh")


def test_f11_fractional_seed_is_a_clear_error(tmp_path, capsys):
    spec = _spec_file(tmp_path, "params = { seed = 1.5 }\n")
    assert main(["matrix", str(spec)]) == 2
    _one_line_error(capsys.readouterr().err, "case 1 (c).params.seed", "integer")


def test_f11_channel_is_rejected_not_ignored(tmp_path, capsys):
    spec = _spec_file(tmp_path, 'channel = "y"\n')
    assert main(["matrix", str(spec)]) == 2
    _one_line_error(capsys.readouterr().err, "case 1 (c).channel", "not supported")


@pytest.mark.parametrize("n", ["0", "-1"])
def test_f11_sweep_samples_zero_or_negative_exits_2(tmp_path, capsys, n):
    spec = _spec_file(tmp_path, "")
    with pytest.raises(SystemExit) as e:
        main(["sweep", str(spec), "--samples", n])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--samples" in err and "Traceback" not in err


def test_f11_sweep_library_call_rejects_zero_samples():
    from acu.matrix.spec import load_spec
    from acu.matrix.sweep import SweepError, run_sweep

    with pytest.raises(SweepError):
        run_sweep(load_spec(), Calibration(), 0)


def test_f11_parameter_of_the_wrong_pulse_family_is_named():
    raw = {"case": [{"name": "c", "pulse": "door-slam", "expected": "must-not-fire"}]}
    raw["case"][0]["params"] = {"stiffness": 1.0}  # abuse events take no stiffness
    with pytest.raises(MatrixSpecError, match=r"case 1 \(c\)\.params\.stiffness"):
        spec_from_dict(raw)


# ---- 12: calibrations -----------------------------------------------------------------------


def test_f12_dv_breakpoints_out_of_range_rejected():
    d = Calibration().to_dict()
    d["mwa"]["dv_breakpoints_kmh"] = [-50.0, -40.0, -20.0, 0.0, 100.0, 500.0, 900.0]
    with pytest.raises(CalibrationError) as e:
        calibration_from_dict(d)
    assert e.value.key == "mwa.dv_breakpoints_kmh"
    d["mwa"]["dv_breakpoints_kmh"] = [0.0, 2.0, 4.0, 6.0, 8.0, 12.0, 900.0]
    with pytest.raises(CalibrationError, match="outside"):
        calibration_from_dict(d)


def test_f12_every_crash_path_disabled_is_an_error(tmp_path, capsys):
    cal = Calibration().only_paths()  # still allowed for studies: built, not loaded
    p = tmp_path / "off.toml"
    p.write_text(cal.to_toml())
    with pytest.raises(CalibrationError, match="every crash path is disabled"):
        load_calibration(p)
    assert main(["run", "frontal-30mph", "--calibration", str(p)]) == 2
    _one_line_error(capsys.readouterr().err, "mwa.enabled", "never deploy")


def test_f12_every_numeric_calibration_field_has_a_range():
    """The mechanism: a numeric key without a range would be accepted whatever its value."""
    from sensing import calibration as c

    for section, cls in c.sections().items():
        for name, spec in c.field_specs(cls).items():
            assert spec.unit and spec.doc and spec.lo <= spec.hi, f"{section}.{name}"
    assert set(c.field_specs(c.Thresholds)) == {f.name for f in fields(c.Thresholds)}


def test_f12_default_calibration_is_unchanged():
    assert load_calibration().sha256() == (
        "f1c75723bc72f16471e7cc03399d754432300c47457b581de972b314ee0f6833"
    )


# ---- 13: EDR show never writes ----------------------------------------------------------------


def test_f13_edr_show_missing_image_never_writes(tmp_path, capsys):
    img = tmp_path / "missing.img"
    assert main(["edr", "show", str(img)]) == 2
    _one_line_error(capsys.readouterr().err, str(img), "no such EDR image")
    assert not img.exists()
    assert main(["edr", "show", str(img), "--json"]) == 2
    assert not img.exists()


def test_f13_edr_show_path_in_missing_folder_exits_2(tmp_path, capsys):
    img = tmp_path / "nowhere" / "x.img"
    assert main(["edr", "show", str(img)]) == 2
    _one_line_error(capsys.readouterr().err, "does not exist")
    assert not img.parent.exists()


def test_f13_edr_show_leaves_an_existing_image_untouched(images, tmp_path, capsys):
    img = tmp_path / "e.img"
    img.write_bytes(images["full"])
    before = img.stat().st_mtime_ns
    assert main(["edr", "show", str(img)]) == 0
    assert img.read_bytes() == images["full"] and img.stat().st_mtime_ns == before


def test_f13_readonly_store_refuses_a_missing_image(tmp_path):
    with pytest.raises(EdrStorageError, match="no such EDR image"):
        EdrStore(tmp_path / "x.img", create=False)
    assert not (tmp_path / "x.img").exists()


# ---- 14: EDR corruption is reported -----------------------------------------------------------


@pytest.fixture(scope="module")
def images(tmp_path_factory):
    """``one``: a locked 30 mph deployment (slot 1, copies A trigger-time and B complete);
    ``full``: that plus two non-deployment events (every copy written)."""
    cal = load_calibration()
    d = tmp_path_factory.mktemp("edr")
    one = d / "one.img"
    record_pulse(library_pulse("frontal-30mph"), cal, EdrStore(one, fsync=False))
    full = d / "full.img"
    store = EdrStore(full, fsync=False)
    record_pulse(library_pulse("frontal-30mph"), cal, store)
    for _ in range(2):
        record_pulse(library_pulse("frontal-8mph"), cal, store)
    return {"one": one.read_bytes(), "full": full.read_bytes()}


def _copy_offset(slot: int, copy: int) -> int:
    return 2 * HEADER_SIZE + (2 * slot + copy) * RECORD_SIZE


def _flip(image: bytes, offset: int, bit: int = 0) -> bytes:
    b = bytearray(image)
    b[offset] ^= 1 << bit
    return bytes(b)


def _show(tmp_path, capsys, image: bytes, *extra: str) -> tuple[int, str, str]:
    p = tmp_path / "img.bin"
    p.write_bytes(image)
    code = main(["edr", "show", str(p), *extra])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_f14_both_copies_corrupt_is_reported(images, tmp_path, capsys):
    bad = _flip(_flip(images["one"], _copy_offset(0, 0) + 100), _copy_offset(0, 1) + 200)
    code, text, _ = _show(tmp_path, capsys, bad)
    assert code == 1
    assert "slot 1: both copies corrupt" in text and "DATA LOST" in text
    code, out, _ = _show(tmp_path, capsys, bad, "--json")
    rep = json.loads(out)
    assert code == 1 and rep["data_lost"] and rep["slots"][0]["state"] == "both copies corrupt"
    html = tmp_path / "r.html"
    _show(tmp_path, capsys, bad, "--html", str(html))
    assert "both copies corrupt" in html.read_text() and "DATA LOST" in html.read_text()


def test_f14_flip_in_newest_copy_is_shown_as_older_copy(images, tmp_path, capsys):
    intact = image_report_of(images["one"], tmp_path)
    assert intact["events"][0]["complete"] and intact["events"][0]["copy"] == "B"
    code, text, _ = _show(tmp_path, capsys, _flip(images["one"], _copy_offset(0, 1) + 300))
    assert code == 1
    assert "OLDER COPY" in text and "may be OLDER" in text
    assert "power lost" not in text  # not blamed on a power loss: the newer copy is unreadable
    rep = image_report_of(_flip(images["one"], _copy_offset(0, 1) + 300), tmp_path)
    (e,) = rep["events"]
    assert not e["newest_copy"] and rep["slots"][0]["state"] == "corrupt copy"


def test_f14_flip_in_older_copy_of_a_final_record_hides_nothing(images, tmp_path, capsys):
    code, text, _ = _show(tmp_path, capsys, _flip(images["one"], _copy_offset(0, 0) + 300))
    assert code == 0 and "slot 1: corrupt copy" in text and "newest write" in text
    assert "max delta-V 54.6" in text


def test_f14_unknown_version_magic_is_unsupported_version(images, tmp_path, capsys):
    import zlib

    b = bytearray(images["one"])
    o = _copy_offset(0, 1)
    b[o : o + 6] = b"EDRv9\0"  # a record of a newer format, with its own valid CRC
    b[o + RECORD_SIZE - 4 : o + RECORD_SIZE] = zlib.crc32(
        bytes(b[o : o + RECORD_SIZE - 4])
    ).to_bytes(4, "little")
    code, text, _ = _show(tmp_path, capsys, bytes(b))
    assert code == 1 and "unsupported version" in text and "EDRv9" in text
    # both copies of the newer format: nothing readable in the slot
    o0 = _copy_offset(0, 0)
    b[o0 : o0 + RECORD_SIZE] = b[o : o + RECORD_SIZE]
    rep = image_report_of(bytes(b), tmp_path)
    assert rep["slots"][0]["state"] == "unsupported version" and rep["data_lost"]


def test_f14_unknown_image_version_is_unsupported(images, tmp_path, capsys):
    import zlib

    b = bytearray(images["one"])
    for c in range(2):
        o = c * HEADER_SIZE
        if b[o : o + HEADER_SIZE] == b"\xff" * HEADER_SIZE:
            continue
        b[o : o + 8] = b"ACUEDR9\0"
        b[o + 22 : o + 26] = zlib.crc32(bytes(b[o : o + 22])).to_bytes(4, "little")
    for s in range(3):  # records of that format too
        for c in range(2):
            o = _copy_offset(s, c)
            if b[o : o + 6] == MAGIC:
                b[o : o + 6] = b"EDRv9\0"
                b[o + RECORD_SIZE - 4 : o + RECORD_SIZE] = zlib.crc32(
                    bytes(b[o : o + RECORD_SIZE - 4])
                ).to_bytes(4, "little")
    code, _, err = _show(tmp_path, capsys, bytes(b))
    assert code == 2
    _one_line_error(err, "unsupported EDR image version")


def test_f14_random_bytes_are_not_an_edr_image(tmp_path, capsys):
    import random

    rnd = random.Random(12).randbytes(IMAGE_SIZE)
    code, _, err = _show(tmp_path, capsys, rnd)
    assert code == 2
    _one_line_error(err, "not an EDR image")
    code, _, _ = _show(tmp_path, capsys, b"\0" * IMAGE_SIZE)
    assert code == 2


def test_f14_flipped_header_is_noticed(images, tmp_path, capsys):
    for c in range(2):
        code, text, _ = _show(tmp_path, capsys, _flip(images["full"], c * HEADER_SIZE + 12))
        assert code == 1, text
        assert "header: corrupt copy" in text
    # padding is not covered by the CRC; a flip there is noticed too (the counts are intact)
    code, text, _ = _show(tmp_path, capsys, _flip(images["full"], HEADER_SIZE + 40))
    assert code == 0 and "header: valid" in text and "padding bytes damaged" in text


def test_f14_full_memory_run_does_not_claim_the_event_was_stored(tmp_path, capsys):
    img = tmp_path / "full.img"
    for i in range(3):
        assert main(["run", "frontal-35mph", "--edr-out", str(img)]) == 0
        assert f"EDR record written to {img} (slot {i + 1}" in capsys.readouterr().out
    assert main(["run", "frontal-35mph", "--edr-out", str(img)]) == 0
    out = capsys.readouterr().out
    assert "EDR image written" not in out and "EDR record written" not in out
    assert "memory full" in out and "NOT recorded" in out
    assert main(["run", "frontal-35mph", "--edr-out", str(img), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["edr"]["stored"] is False


def image_report_of(image: bytes, tmp_path: Path) -> dict:
    p = tmp_path / "rep.bin"
    p.write_bytes(image)
    return image_report(p)


# ---- exit codes ---------------------------------------------------------------------------------


def test_exit_edr_read_no_module_answering_is_exit_2(tmp_path, capsys, monkeypatch):
    import udsoncan.exceptions

    import acu.commands.edr as edr_cmd

    def no_answer(bus, out):
        raise udsoncan.exceptions.TimeoutException(
            "Did not receive response in time. Global request timeout time has expired"
        )

    monkeypatch.setattr(edr_cmd, "download_image", no_answer)
    out = tmp_path / "dl.img"
    assert main(["edr", "read", "-i", "virtual", "-c", "nobody", "--out", str(out)]) == 2
    _one_line_error(capsys.readouterr().err, "no module answered", "virtual channel nobody")
    assert not out.exists()


def test_exit_edr_read_unwritable_out_is_exit_2_before_the_bus(tmp_path, capsys):
    out = tmp_path / "missing" / "dl.img"
    assert main(["edr", "read", "-i", "virtual", "-c", "nobody", "--out", str(out)]) == 2
    _one_line_error(capsys.readouterr().err, "does not exist")


@pytest.mark.parametrize("command", ["matrix", "sweep"])
def test_exit_scheduler_without_dask_names_the_extra(tmp_path, capsys, monkeypatch, command):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    spec = _spec_file(tmp_path, "")
    argv = [command, str(spec), "--scheduler", "tcp://127.0.0.1:8786"]
    if command == "sweep":
        argv += ["--samples", "1"]
    assert main(argv) == 2
    _one_line_error(capsys.readouterr().err, "pip install acu-emulator[dask]")


def test_exit_unreachable_scheduler_names_the_address(tmp_path, capsys):
    pytest.importorskip("distributed")
    import dask

    spec = _spec_file(tmp_path, "")
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["matrix", str(spec), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    _one_line_error(capsys.readouterr().err, "tcp://127.0.0.1:9", "cannot connect")
    assert main(["matrix", str(spec), "--scheduler", "nonsense"]) == 2
    _one_line_error(capsys.readouterr().err, "--scheduler nonsense")


def test_exit_permission_errors_are_one_line_exit_2(tmp_path, capsys, monkeypatch):
    spec = _spec_file(tmp_path, "")
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    # a folder that cannot be created (its parent is a file): exit 2, one line, no traceback
    assert main(["matrix", str(spec), "--out", str(blocker / "out")]) == 2
    _one_line_error(capsys.readouterr().err, str(blocker / "out"))
    # PermissionError as a non-root user sees it (the tests may run as root, who may write anywhere)
    real_mkdir = Path.mkdir

    def denied(self, *a, **k):
        if self.name == "locked-out":
            raise PermissionError(13, "Permission denied", str(self))
        return real_mkdir(self, *a, **k)

    monkeypatch.setattr(Path, "mkdir", denied)
    for argv in (
        ["matrix", str(spec), "--out", str(tmp_path / "locked-out")],
        ["audit", str(spec), "--out", str(tmp_path / "locked-out")],
        ["sweep", str(spec), "--samples", "1", "--out", str(tmp_path / "locked-out")],
    ):
        assert main(argv) == 2, argv
        _one_line_error(capsys.readouterr().err, "Permission denied", "locked-out")
    # an unreadable calibration
    real_read = Path.read_text

    def unreadable(self, *a, **k):
        if self.name == "secret.toml":
            raise PermissionError(13, "Permission denied", str(self))
        return real_read(self, *a, **k)

    monkeypatch.setattr(Path, "read_text", unreadable)
    assert main(["matrix", str(spec), "--calibration", str(tmp_path / "secret.toml")]) == 2
    _one_line_error(capsys.readouterr().err, "secret.toml", "Permission denied")
    assert main(["run", "frontal-30mph", "--calibration", str(tmp_path)]) == 2  # a folder
    _one_line_error(capsys.readouterr().err, "cannot read")


# ---- property tests ---------------------------------------------------------------------------

HOSTILE_NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 0, -1, -0.0, 1e308, 10**18, 2**63 - 1]),
    st.integers(-(2**63), 2**63 - 1),
    st.booleans(),
    st.text(max_size=5),
    st.lists(st.integers(), max_size=2),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)
# (where in the case table, the key named in the error, the pulse it applies to)
SPEC_NUMERIC_FIELDS = [
    ("required_ms", "required_ms", "frontal-30mph"),
    ("params.speed_kmh", "params.speed_kmh", "frontal-30mph"),
    ("params.stiffness", "params.stiffness", "frontal-30mph"),
    ("params.seed", "params.seed", "frontal-30mph"),
    ("params.severity", "params.severity", "door-slam"),
    ("params.speed_kmh", "params.speed_kmh", "deer"),
]


def _in_range(field: str, v) -> bool:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        return False
    if field == "required_ms":
        return 0 < v <= 1000
    key = field.split(".")[1]
    lo, hi, lo_ok = PARAM_RANGES[key]
    if key == "seed" and not isinstance(v, int):
        return False
    return (lo <= v if lo_ok else lo < v) and v <= hi


@PROPS
@given(st.sampled_from(SPEC_NUMERIC_FIELDS), HOSTILE_NUMBERS)
def test_prop_spec_numeric_fields_hostile_values(field, value):
    where, key, pulse = field
    case = {"name": "c", "pulse": pulse, "expected": "may-fire"}
    if where.startswith("params."):
        case["params"] = {where.split(".")[1]: value}
    else:
        case[where] = value
    try:
        spec = spec_from_dict({"case": [case]})
    except MatrixSpecError as e:
        assert f"case 1 (c).{key}" in str(e), str(e)
        assert not _in_range(where, value), (value, str(e))
        return
    assert _in_range(where, value), value  # accepted only inside its range
    (c,) = spec.cases
    v = c.required_ms if where == "required_ms" else c.params[where.split(".")[1]]
    assert math.isfinite(v)


STRING_FIELDS = ("name", "pulse", "file", "expected", "belt", "polarity", "optional")


@PROPS
@given(
    st.sampled_from(STRING_FIELDS),
    st.one_of(HOSTILE_NUMBERS, st.text(max_size=12), st.just("frontal-30mph")),
)
def test_prop_spec_other_fields_hostile_values(key, value):
    case = {"name": "c", "pulse": "frontal-30mph", "expected": "may-fire"}
    if key == "file":
        del case["pulse"]
    case[key] = value
    try:
        spec_from_dict({"case": [case]})
    except MatrixSpecError as e:
        assert key in str(e) or "exactly one of" in str(e), str(e)
    except AcuError:
        pytest.fail("only MatrixSpecError documents a bad spec")


@PROPS
@given(
    st.sampled_from(["matrix", "sweep"]),
    st.sampled_from(["--workers", "--samples", "--threshold-grid"]),
    st.one_of(
        st.sampled_from(["nan", "inf", "-inf", "0", "-1", "1e9", "99999999999", "", "x", "1.5"]),
        st.floats(allow_nan=True).map(str),
        st.integers(-(10**12), 10**12).map(str),
        st.lists(st.floats(allow_nan=True).map(str), min_size=1, max_size=3).map(",".join),
    ),
)
def test_prop_matrix_sweep_numeric_options(command, option, text):
    """Every numeric option is range-checked at parse time: a bad value is argparse's exit 2."""
    from acu.cli import build_parser

    if command == "matrix" and option != "--workers":
        return  # an option matrix does not have
    try:
        ns = build_parser().parse_args([command, f"{option}={text}"])
    except SystemExit as e:
        assert e.code == 2
        return
    v = getattr(ns, option[2:].replace("-", "_"))
    values = v if isinstance(v, tuple) else (v,)
    assert values and all(math.isfinite(x) and x > 0 for x in values)
    if option == "--workers":
        assert 1 <= v <= 256
    if option == "--samples":
        assert 1 <= v <= 1_000_000


def _numeric_keys() -> list[tuple[str, ...]]:
    d = Calibration().to_dict()
    out = []
    for section, body in d.items():
        if section == "thresholds":
            for belt, th in body.items():
                out += [("thresholds", belt, k) for k in th]
        elif isinstance(body, dict):
            out += [
                (section, k)
                for k, v in body.items()
                if not isinstance(v, bool) and isinstance(v, int | float | list | tuple)
            ]
    return out


CAL_NUMERIC = _numeric_keys()
HOSTILE_CAL = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, -1, -1e9, 1e9, 10**400, 0, "3", True, None]),
    st.floats(allow_nan=True),
    st.integers(),
    st.lists(st.one_of(st.floats(allow_nan=True), st.integers(-1000, 1000)), max_size=8),
    st.text(max_size=4),
)


@PROPS
@given(st.sampled_from(CAL_NUMERIC), HOSTILE_CAL)
def test_prop_calibration_numeric_fields_hostile_values(path, value):
    d = Calibration().to_dict()
    node = d
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    dotted = ".".join(path)
    try:
        cal = calibration_from_dict(d)
    except CalibrationError as e:
        # the error names this key (or, for cross-field checks, the table it must agree with)
        assert dotted in e.key or "mwa_table_g" in e.key or "few.window_ms" in e.key, (
            dotted,
            e.key,
        )
        return
    # accepted: the value is a finite number (or list of them) within its range
    v = cal.to_dict()
    for p in path:
        v = v[p]
    for x in v if isinstance(v, list | tuple) else (v,):
        assert isinstance(x, int | float) and math.isfinite(x)


@PROPS
@given(st.data())
def test_prop_edr_single_bit_flip_never_shows_a_wrong_value_as_valid(images, data):
    name = data.draw(st.sampled_from(["one", "full"]))
    intact_bytes = images[name]
    offset = data.draw(st.integers(0, IMAGE_SIZE - 1))
    bit = data.draw(st.integers(0, 7))
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "i.bin"
        p.write_bytes(intact_bytes)
        intact = image_report(p)
        p.write_bytes(_flip(intact_bytes, offset, bit))
        rep = image_report(p)  # a single flip never makes the image unreadable as a whole
        text = text_report(rep)
    assert rep["header"]["state"] in SLOT_STATES
    for s in rep["slots"]:
        assert s["state"] in SLOT_STATES
        assert f"slot {s['slot']}: {s['state']}" in text
    by_slot = {e["slot"]: e for e in intact["events"]}
    for e in rep["events"]:
        if e["newest_copy"]:
            # shown as current: it must be exactly what the intact image shows
            assert e == by_slot[e["slot"]], (offset, bit)
        else:
            assert "OLDER COPY" in text
    if rep["header"]["newest"]:
        assert rep["events_seen"] == intact["events_seen"]
        assert rep["events_not_recorded_memory_full"] == intact["events_not_recorded_memory_full"]
    # where was the flip? in a written header copy or the copy a slot showed: it is noticed
    if offset < 2 * HEADER_SIZE:
        c = offset // HEADER_SIZE
        if intact["header"]["copies"][c]["state"] == "valid":
            if offset % HEADER_SIZE >= 26:  # padding, outside the CRC: noted, counts intact
                assert "padding bytes damaged" in rep["header"]["detail"]
            else:
                assert rep["header"]["copies"][c]["state"] != "valid"
                assert rep["header"]["state"] != "valid"
    else:
        slot, copy = divmod((offset - 2 * HEADER_SIZE) // RECORD_SIZE, 2)
        s0 = intact["slots"][slot]
        if s0["shown_copy"] == "AB"[copy]:
            s1 = rep["slots"][slot]
            assert s1["state"] != "valid" and s1["shown_copy"] != "AB"[copy]
            assert exit_status(rep) == 1  # the newest copy of a slot is lost: non-zero exit
    assert exit_status(rep) in (0, 1)


@PROPS
@given(
    st.binary(min_size=1, max_size=64),
    st.integers(0, IMAGE_SIZE - 1),
    st.sampled_from(["one", "full", "erased"]),
)
def test_prop_edr_random_damage_is_an_error_or_a_named_state(images, blob, offset, name):
    base = b"\xff" * IMAGE_SIZE if name == "erased" else images[name]
    b = bytearray(base)
    b[offset : offset + len(blob)] = blob
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "i.bin"
        p.write_bytes(bytes(b[:IMAGE_SIZE]))
        try:
            rep = image_report(p)
        except EdrStorageError:
            return
        text_report(rep)
    assert all(s["state"] in SLOT_STATES for s in rep["slots"])
    assert exit_status(rep) in (0, 1)


def test_html_report_names_slot_states_and_older_copies(images, tmp_path):
    rep = image_report_of(_flip(images["full"], _copy_offset(0, 1) + 5), tmp_path)
    out = tmp_path / "r.html"
    html_report(rep, out)
    text = out.read_text()
    assert "Image state" in text and "corrupt copy" in text and "OLDER COPY" in text


def test_f14_recording_into_a_foreign_file_is_refused(tmp_path, capsys):
    import random

    p = tmp_path / "not-edr.bin"
    blob = random.Random(3).randbytes(IMAGE_SIZE)
    p.write_bytes(blob)
    assert main(["run", "frontal-30mph", "--edr-out", str(p)]) == 2
    _one_line_error(capsys.readouterr().err, "not an EDR image")
    with pytest.raises(EdrStorageError, match="not an EDR image"):
        EdrStore(p)
    assert p.read_bytes() == blob


@pytest.mark.parametrize("range_g", [10.0, 11.0, 12.0, 13.0, 20.0])
def test_f12_a_threshold_beyond_the_accelerometer_s_full_scale_is_an_error(range_g):
    """A central accelerometer of 10 g passed with the shipped thresholds (MWA 11.8 g, eBIT
    bias 12.3 g), and those paths were silently off (helper 29); every level an enabled path
    must reach is checked, the MWA table's 40 g switch-off apart."""
    d = Calibration().to_dict()
    d["module"]["range_g"] = range_g
    th = load_calibration()
    levels = [
        *[v for v in th.unbelted.mwa_table_g if v < 40.0],
        th.unbelted.bit_bias_g,
        th.unbelted.sts_stiff_g,
        *[v for v in th.belted.mwa_table_g if v < 40.0],
        th.belted.bit_bias_g,
    ]
    if max(levels) < range_g:
        calibration_from_dict(d)
        return
    with pytest.raises(CalibrationError, match="full scale") as e:
        calibration_from_dict(d)
    assert e.value.key.startswith("module.range_g, thresholds.")


def test_f12_a_power_rate_written_in_mw_is_refused():
    """0.1449 (MW/(kg s)) for 144.9 kW/(kg s) fired every 8 mph crash; 10 is below any crash
    and the library's pothole (12) alike."""
    d = Calibration().to_dict()
    d["thresholds"]["unbelted"]["few_prd_kw_per_kg_s"] = 0.1449
    with pytest.raises(CalibrationError, match="outside 10.0"):
        calibration_from_dict(d)
