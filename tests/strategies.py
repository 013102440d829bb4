"""Hypothesis strategies shared by the test files."""

from __future__ import annotations

from hypothesis import strategies as st

from sensing.approximations import SLED_SHAPES


def sled_parameters(speed_kmh: tuple[float, float], duration_ms: tuple[float, float]):
    """(shape, speed km/h, duration ms) of a closed-form sled pulse (``sensing.approximations``
    ``sled_pulse``): every shape, speeds and durations in the ranges given."""
    return st.tuples(
        st.sampled_from(sorted(SLED_SHAPES)),
        st.floats(*speed_kmh),
        st.floats(*duration_ms),
    )
