"""Fuzzing every decoder with hypothesis: only the documented error types may come out, and each
example must finish within a time bound (no hang).

Documented errors: PulseFormatError / PulseDataError (pulse files), FrameError (CAN frames),
CalibrationError (calibration TOML), MatrixSpecError (matrix TOML), EdrStorageError (EDR images);
the UDS handler never raises: it answers with a negative response.
"""

import struct
import time
from contextlib import contextmanager

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from acu.matrix.spec import MatrixSpecError, spec_from_dict
from can_replay import codec
from can_replay.errors import FrameError
from firmware_model.edr.record import MAGIC, RECORD_SIZE
from firmware_model.edr.storage import IMAGE_SIZE, EdrStore
from firmware_model.errors import EdrStorageError
from sensing.calibration import Calibration, calibration_from_dict, loads_calibration
from sensing.errors import CalibrationError, PulseDataError, PulseFormatError
from sensing.io import load_pulse

FUZZ = settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
TIME_BOUND_S = 15.0  # a hang detector, not a speed test (the host stalls under coverage)
PULSE_ERRORS = (PulseFormatError, PulseDataError)


@contextmanager
def bounded():
    t = time.perf_counter()
    yield
    assert time.perf_counter() - t < TIME_BOUND_S, "an example took too long (hang?)"


# text that looks like the formats, mutated
csv_lines = st.lists(
    st.one_of(
        st.tuples(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True)).map(
            lambda t: f"{t[0]},{t[1]}"
        ),
        st.text(alphabet="0123456789.,-e \tnaif#x", max_size=30),
    ),
    max_size=40,
)


@FUZZ
@given(csv_lines, st.booleans())
@example(["0.0,0.0", "2.982439642767603e-196,0.0"], True)  # CI found it: 3.4e195 Hz
def test_fuzz_csv(tmp_path, lines, newline):
    p = tmp_path / "f.csv"
    p.write_text("\n".join(lines) + ("\n" if newline else ""))
    with bounded():
        try:
            load_pulse(p)
        except PULSE_ERRORS:
            pass


@FUZZ
@given(st.binary(max_size=400))
def test_fuzz_csv_binary(tmp_path, blob):
    p = tmp_path / "b.csv"
    p.write_bytes(blob)
    with bounded():
        try:
            load_pulse(p)
        except PULSE_ERRORS:
            pass


EV5_HEAD = (
    "----- TEST -----\nV5|T|P|D|L|C|R|NCA|VTB|CON|DRY|22|OTH|OTH|40.0\n----- INSTRUMENTATION -----\n"
    "1|1|AC|NA|TUNL|XG|SEC|G'S|2800|M|D|800|1|40.0|-5|{last}|100|AM|P|X\n"
)


@FUZZ
@given(
    st.integers(-3, 40),
    st.lists(st.text(alphabet="0123456789.-\t e", max_size=20), max_size=40),
    st.text(alphabet="|0123456789ABCXG'S.-\n", max_size=200),
)
def test_fuzz_ev5(tmp_path, last, rows, header_noise):
    (tmp_path / "v00001.EV5").write_text(EV5_HEAD.format(last=last) + header_noise)
    (tmp_path / "v00001.001").write_text("\n".join(rows) + "\n")
    with bounded():
        try:
            load_pulse(tmp_path / "v00001.001")
        except PULSE_ERRORS:
            pass


@FUZZ
@given(
    st.lists(st.text(alphabet="abcdefghinoprstuvwxyz :0123456789.-*/", max_size=40), max_size=30)
)
def test_fuzz_mme(tmp_path, lines):
    root = tmp_path / "T"
    (root / "Channel").mkdir(parents=True, exist_ok=True)
    (root / "T.mme").write_text("Data format edition number  :1.6\n" + "\n".join(lines[:5]) + "\n")
    (root / "Channel" / "T.001").write_text("\n".join(lines) + "\n")
    with bounded():
        try:
            load_pulse(root / "T.mme")
        except PULSE_ERRORS:
            pass


@FUZZ
@given(st.binary(max_size=600))
def test_fuzz_tdms(tmp_path, blob):
    p = tmp_path / "f.tdms"
    p.write_bytes(b"TDSm" + blob)
    with bounded():
        try:
            load_pulse(p)
        except PULSE_ERRORS:
            pass


@FUZZ
@given(st.binary(min_size=0, max_size=64))
def test_fuzz_can_codec(data):
    with bounded():
        for fn in (codec.decode_sample, codec.decode_samples_fd):
            try:
                fn(data)
            except FrameError:
                pass
        for fid in (codec.ID_VEHICLE, codec.ID_STATUS, codec.ID_DEPLOY):
            try:
                codec.decode_message(fid, data)
            except FrameError:
                pass


@FUZZ
@given(st.binary(max_size=40))
def test_fuzz_uds_handler(payload):
    from can_replay.uds import Diagnostics

    class Node:
        recorder = None

        def power_cycle(self):
            pass

        def reset_refusal(self):
            return None

    diag = Diagnostics(Node())
    with bounded():
        resp = diag.handle(payload)
        functional = diag.handle(payload, functional=True)
    if resp is None:  # only a positive response may be suppressed, by the 0x80 bit
        assert len(payload) >= 2 and payload[1] & 0x80
    else:
        assert isinstance(resp, bytes) and len(resp) >= 2
        assert resp[0] == 0x7F or (payload and resp[0] == payload[0] + 0x40)
    assert functional is None or functional[0] in (0x7F, 0x7E, 0x62)


@FUZZ
@given(
    st.binary(min_size=RECORD_SIZE, max_size=RECORD_SIZE),
    st.integers(0, IMAGE_SIZE - RECORD_SIZE),
    st.booleans(),
)
def test_fuzz_edr_image_parser(tmp_path, blob, offset, fix_crc):
    import zlib

    p = tmp_path / "e.bin"
    image = bytearray(b"\xff" * IMAGE_SIZE)
    if fix_crc:  # a CRC-valid but arbitrary record: the parser must still cope
        b = bytearray(blob)
        b[:6] = MAGIC
        struct.pack_into("<I", b, RECORD_SIZE - 4, zlib.crc32(bytes(b[: RECORD_SIZE - 4])))
        blob = bytes(b)
    image[offset : offset + RECORD_SIZE] = blob
    p.write_bytes(bytes(image))
    with bounded():
        store = EdrStore(p)
        store.header()
        store.slots()
        from acu.edr_report import image_report

        image_report(p)


@FUZZ
@given(st.binary(max_size=IMAGE_SIZE + 10))
def test_fuzz_edr_image_size(tmp_path, blob):
    p = tmp_path / "e.bin"
    p.write_bytes(blob)
    with bounded():
        try:
            EdrStore(p).slots()
        except EdrStorageError:
            pass


toml_values = st.recursive(
    st.one_of(
        st.booleans(), st.integers(-(10**6), 10**6), st.floats(allow_nan=True), st.text(max_size=8)
    ),
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=4),
    max_leaves=12,
)


@FUZZ
@given(st.data())
def test_fuzz_calibration_loader(data):
    d = Calibration().to_dict()
    section = data.draw(st.sampled_from(sorted(d)))
    if isinstance(d[section], dict):
        key = data.draw(st.sampled_from(sorted(d[section]) + ["bogus"]))
        d[section][key] = data.draw(toml_values)
    else:
        d[section] = data.draw(toml_values)
    with bounded():
        try:
            calibration_from_dict(d)
        except CalibrationError:
            pass


@FUZZ
@given(st.text(max_size=300))
def test_fuzz_calibration_text(text):
    with bounded():
        try:
            loads_calibration(text)
        except CalibrationError:
            pass


@FUZZ
@given(
    st.dictionaries(st.sampled_from(["matrix", "case", "x"]), toml_values, max_size=3),
    st.lists(
        st.dictionaries(
            st.sampled_from(
                [
                    "name",
                    "pulse",
                    "expected",
                    "params",
                    "file",
                    "belt",
                    "required_ms",
                    "optional",
                    "z",
                ]
            ),
            toml_values,
            max_size=6,
        ),
        max_size=4,
    ),
)
def test_fuzz_matrix_loader(top, cases):
    d = dict(top)
    if cases:
        d["case"] = cases
    with bounded():
        try:
            spec_from_dict(d)
        except MatrixSpecError:
            pass


def test_fuzz_is_not_vacuous(tmp_path):
    # the strategies do reach the success paths too
    (tmp_path / "ok.csv").write_text("-0.0001,0\n0,1\n0.0001,2\n")
    assert load_pulse(tmp_path / "ok.csv").n_samples == 3
    with pytest.raises(FrameError):
        codec.decode_sample(b"\0" * 8)
