"""C integer semantics: corner cases, and the numba helpers equal to the Python ones."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model import fast
from firmware_model.fixedpoint import (
    INT16_MAX,
    INT16_MIN,
    INT32_MAX,
    INT32_MIN,
    asr,
    c_div,
    c_mod,
    isqrt,
    mul_shift_sat32,
    round_shift,
    sat,
    sat16,
    sat32,
)


def test_c_division_truncates_toward_zero():
    assert c_div(-7, 2) == -3 and -7 // 2 == -4
    assert c_div(7, -2) == -3 and c_div(-7, -2) == 3 and c_div(7, 2) == 3
    assert c_mod(-7, 2) == -1 and c_div(-7, 2) * 2 + c_mod(-7, 2) == -7
    with pytest.raises(ZeroDivisionError):
        c_div(1, 0)


def test_most_negative_value_corners():
    # INT32_MIN / -1 overflows in C; here the quotient is exact and saturation stores INT32_MAX
    assert sat32(c_div(INT32_MIN, -1)) == INT32_MAX
    assert sat32(-INT32_MIN) == INT32_MAX
    assert abs(INT32_MIN) > INT32_MAX  # why |a| is never stored unsaturated
    assert c_div(INT32_MIN, 2) == -(1 << 30)


def test_saturation_not_wrap():
    assert sat32(INT32_MAX + 1) == INT32_MAX and sat32(INT32_MIN - 1) == INT32_MIN
    assert sat16(40000) == INT16_MAX and sat16(-40000) == INT16_MIN
    assert sat(2048, 12) == 2047 and sat(-2049, 12) == -2048
    assert mul_shift_sat32(INT32_MAX, INT32_MAX, 0) == INT32_MAX
    assert mul_shift_sat32(1 << 20, 1 << 20, 16) == 1 << 24


def test_shifts():
    assert asr(-7, 1) == -4 and asr(7, 1) == 3 and asr(-1, 5) == -1
    assert round_shift(5, 1) == 3 and round_shift(-5, 1) == -2 and round_shift(4, 1) == 2
    assert round_shift(7, 0) == 7


def test_isqrt_exact():
    for x in (0, 1, 2, 3, 4, 15, 16, 17, (1 << 40) - 1, 1 << 40, (1 << 62) - 1):
        r = isqrt(x)
        assert r * r <= x < (r + 1) * (r + 1)
    with pytest.raises(ValueError):
        isqrt(-1)


@given(st.integers(-(1 << 40), 1 << 40), st.integers(-(1 << 20), 1 << 20).filter(lambda b: b != 0))
def test_numba_c_div_equals_python(a, b):
    assert fast._c_div(a, b) == c_div(a, b)


@given(st.integers(-(1 << 30) + 1, (1 << 30) - 1), st.integers(-(1 << 30) + 1, (1 << 30) - 1))
def test_numba_root_of_a_sum_of_squares_equals_math_isqrt(a, b):
    assert fast._isqrt_sum_sq(a, b) == math.isqrt(a * a + b * b)


@pytest.mark.parametrize("a", [0, 1, 2, 3, 2185, (1 << 30) - 1])
def test_numba_root_of_a_sum_of_squares_at_the_edges(a):
    # exact squares, one below and one above them, the ratio 1 (the bound's worst case), zero
    for b in (0, 1, -1, a, -a, a - 1, a + 1, 3 * a // 4, (1 << 30) - 1):
        assert fast._isqrt_sum_sq(a, b) == math.isqrt(a * a + b * b), (a, b)


@given(st.integers(-(1 << 50), 1 << 50), st.integers(0, 20))
def test_numba_shift_and_saturation_equal_python(x, n):
    assert fast._round_shift(x, n) == round_shift(x, n)
    assert fast._sat32(x) == sat32(x)
    assert (x >> n) == asr(x, n)


@settings(max_examples=60, deadline=None)
@given(
    bits=st.integers(8, 16),
    fs_hz=st.sampled_from([500.0, 1000.0, 2000.0, 4000.0, 8000.0, 20000.0]),
    range_g=st.sampled_from([10.0, 50.0, 120.0, 250.0, 1000.0]),
)
def test_property_a_module_whose_integers_cannot_hold_the_crash_is_refused(bits, fs_hz, range_g):
    """A calibration the schema accepts but whose 32-bit formats would clamp the occupant
    travel under twice the 127 mm point, or RED's energy under a 100 km/h delta-V, is refused
    (helper 30: module.bits = 16 clamped d at 75 mm and RED never fired, unsaid); one that is
    taken holds both."""
    from dataclasses import replace

    from firmware_model.errors import FirmwareConfigError
    from firmware_model.intcal import (
        D_CEILING_MIN_M,
        INT32_MAX,
        RED_DV_CEILING_MIN_KMH,
        to_int_calibration,
    )
    from sensing.calibration import load_calibration

    cal = load_calibration()
    cal = replace(cal, module=replace(cal.module, bits=bits, fs_hz=fs_hz, range_g=range_g))
    try:
        ic = to_int_calibration(cal)
    except FirmwareConfigError as e:  # a key that does not fit, or the module's formats
        assert e.key
        return
    assert INT32_MAX * ic.u_d_m >= D_CEILING_MIN_M
    assert (2.0 * INT32_MAX) ** 0.5 * ic.u_v_mps * 3.6 >= RED_DV_CEILING_MIN_KMH


def test_the_helper_s_16_bit_module_is_refused_by_validate(tmp_path, capsys):
    from acu.cli import main
    from sensing.calibration import load_calibration

    text = load_calibration().to_toml().replace("bits = 12", "bits = 16")
    p = tmp_path / "b16.toml"
    p.write_text(text)
    assert main(["calibration", "validate", str(p)]) == 2
    assert "the occupant-travel integer saturates at 75 mm, under 254 mm" in capsys.readouterr().err
