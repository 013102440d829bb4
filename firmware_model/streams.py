"""A run's input streams, one rule for the four engines (frontal and lateral, reference and fast).

Codes and presence flags are one-dimensional sequences of the run's length, and every code lies
within its ADC's range. A stream that breaks this is an input error, never a reading: a column
of flags would count each row as present, a short array would be read past its end by a kernel,
and a code no sensor can send would overflow the kernels' 64-bit arithmetic where Python's
integers would not.
"""

from __future__ import annotations

import numpy as np


def one_dimensional(v, what: str = "a stream") -> None:
    if isinstance(v, np.ndarray) and v.ndim != 1:
        raise ValueError(f"{what} is one-dimensional: got an array of shape {v.shape}")


def codes(v, what: str = "a stream") -> np.ndarray:
    """ADC codes as int64: integers, or floats that are whole numbers (``np.round``'s output).
    Anything else is refused by name: a fraction is no code (g or m/s^2 passed for counts
    would truncate to a quiet stream, a silent no-fire), nor is NaN, a string or a complex."""
    a = np.asarray(v)
    one_dimensional(a, what)
    kind = a.dtype.kind
    if kind == "b":  # presence flags in a codes argument (counts_y given the flags)
        raise ValueError(f"{what}: booleans are not ADC codes (integer counts)")
    if kind == "u" and a.size and int(a.max()) >= 2**62:  # would wrap to a negative int64
        raise ValueError(f"{what}: codes outside its ADC range (beyond 2**62)")
    if kind in "iu":  # no copy where it is int64 and contiguous already (the kernels' input)
        return np.ascontiguousarray(a, dtype=np.int64)
    if kind == "O":  # Python objects: integers of any size (check_codes bounds them), whole floats
        ok = [
            (isinstance(x, int | np.integer) and not isinstance(x, bool | np.bool_))
            or (isinstance(x, float | np.floating) and float(x).is_integer())
            for x in a
        ]
        if not all(ok):
            k = ok.index(False)
            raise ValueError(f"{what}: sample {k} is {a[k]!r}, not an ADC code (an integer count)")
        if any(not -(2**62) < int(x) < 2**62 for x in a):  # far beyond any ADC: no int64 wrap
            raise ValueError(f"{what}: codes outside its ADC range (beyond 2**62)")
        return np.array([int(x) for x in a], np.int64)
    if kind != "f":
        raise ValueError(f"{what}: {a.dtype} values are not ADC codes (integer counts)")
    a = a.astype(np.float64)  # float16 would overflow in the range test below
    bad = ~(np.isfinite(a) & (a == np.trunc(a)))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{what}: sample {k} is {float(a[k])!r}, not an ADC code (an integer count: "
            "counts, not g; the sensor model converts)"
        )
    if a.size and np.abs(a).max() >= 2.0**62:  # far beyond any ADC: no undefined float -> int64
        raise ValueError(f"{what}: codes outside its ADC range (beyond 2**62)")
    return a.astype(np.int64)


def as_ints(v, what: str = "a stream") -> list[int]:
    """Python ints, by ``codes``'s rule (the reference engines' per-sample arithmetic is on
    Python integers)."""
    return codes(v, what).tolist()


def flags(v, what: str = "presence flags", n: int | None = None) -> np.ndarray:
    """Presence flags as bool: booleans, or 0 and 1 (any other value is refused: 0.5 or 2 is
    no flag, and reading it as True would count a missing sample as present); ``n`` given,
    exactly one flag per sample (``check_flags``)."""
    if n is not None:
        check_flags(v, n, what)
    a = np.asarray(v)
    one_dimensional(a, what)
    if a.dtype.kind == "b":
        return np.ascontiguousarray(a, dtype=np.bool_)
    if a.dtype.kind not in "iufO" or not np.all((a == 0) | (a == 1)):
        raise ValueError(f"{what}: flags are True/False (or 1/0), got {a.dtype} values")
    return a.astype(np.bool_)


def as_flags(v, what: str = "presence flags", n: int | None = None) -> list[bool]:
    return flags(v, what, n).tolist()


def check_flags(v, n: int, what: str) -> None:
    """Presence flags for ``n`` samples: one each (one flag is not broadcast to a stream, nor a
    longer list cut to fit)."""
    if np.shape(v) != (n,):
        raise ValueError(f"{what}: presence flags of shape {np.shape(v)} for {n} samples")


def check_codes(cols: dict, limits: dict, what: str = "channel") -> None:
    """Every code within its ADC's range. ``cols``: name -> a list or an array of codes;
    ``limits``: name -> (lo, hi, ...)."""
    for c, v in cols.items():
        if not len(v):
            continue
        lo, hi = limits[c][0], limits[c][1]
        low, high = (v.min(), v.max()) if isinstance(v, np.ndarray) else (min(v), max(v))
        if low < lo or high > hi:
            raise ValueError(f"{what} {c}: codes outside its ADC range {lo} .. {hi}")
