"""Integer arithmetic as the module's C code does it, stated and tested.

* Widths: samples are 16-bit, state and accumulators 32-bit and **saturate** (never wrap) at
  ``INT32_MIN .. INT32_MAX``; products that need it are formed in 64 bits (a 32x32->64 multiply,
  ARM ``SMULL``) and saturated back to 32 bits where they are stored. The FEW dot products and the
  power-rate term are 64-bit accumulations (``SMLAL``); they are bounded well inside 63 bits.
* Division: ``c_div`` truncates toward zero like C99 ``/`` (``-7 / 2 == -3``); Python's ``//``
  floors (``-7 // 2 == -4``) and is never used on signed values here.
* Right shift of a negative number: arithmetic, i.e. floor (``-7 >> 1 == -4``), which is what
  GCC, Clang, IAR and armcc do (C leaves it implementation-defined); Python's ``>>`` is the same.
* Rounding shift ``round_shift(x, n) = (x + 2**(n-1)) >> n``: rounds half up (toward +inf).
* ``isqrt`` is the exact floor square root of a non-negative integer.
"""

from __future__ import annotations

import math

INT16_MIN, INT16_MAX = -(1 << 15), (1 << 15) - 1
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1
INT64_MIN, INT64_MAX = -(1 << 63), (1 << 63) - 1


def sat(x: int, bits: int) -> int:
    lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    return lo if x < lo else hi if x > hi else x


def sat16(x: int) -> int:
    return INT16_MIN if x < INT16_MIN else INT16_MAX if x > INT16_MAX else x


def sat32(x: int) -> int:
    return INT32_MIN if x < INT32_MIN else INT32_MAX if x > INT32_MAX else x


def c_div(a: int, b: int) -> int:
    """C99 integer division: the quotient truncated toward zero. ``b`` must not be 0."""
    if b == 0:
        raise ZeroDivisionError("c_div by zero")
    q = abs(a) // abs(b)
    return -q if (a < 0) != (b < 0) else q


def c_mod(a: int, b: int) -> int:
    """C99 remainder: ``a == c_div(a, b) * b + c_mod(a, b)``, sign of the dividend."""
    return a - c_div(a, b) * b


def asr(x: int, n: int) -> int:
    """Arithmetic shift right (floor), as the supported compilers implement ``x >> n``."""
    return x >> n


def round_shift(x: int, n: int) -> int:
    """Shift right by n with rounding half up: ``(x + 2**(n-1)) >> n``."""
    return (x + (1 << (n - 1))) >> n if n > 0 else x


def mul_shift_sat32(a: int, b: int, n: int) -> int:
    """``(a * b) >> n`` with a 64-bit product, saturated to 32 bits (SMULL then SSAT)."""
    return sat32((a * b) >> n)


def isqrt(x: int) -> int:
    """Floor square root of ``x >= 0`` (exact)."""
    if x < 0:
        raise ValueError("isqrt of a negative number")
    return math.isqrt(x)
