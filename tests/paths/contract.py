"""The generic contract of an algorithm path, inherited by one test class per path (as panda's
``common.py`` mixins are): ``tests/paths/test_<path>.py`` subclasses ``PathContract`` and
restates its path's limits as numbers (``CAL``, ``THRESHOLD``, ``WINDOW_N``) and its rule as a
hand-written expectation (``window_metric``); nothing here reads a limit from the code under
test, so a changed limit or comparison fails the test instead of being read back from it.

The interface under contract (``firmware_model.paths``): a constructor taking the integer
calibration, ``reset()`` at wake-up, ``push(a)`` every sample asleep or awake (windowed paths),
``step(a, dv, d) -> bool`` when awake, ``value`` for the trace; the guard's ``blocked(dv)`` and
the safing's ``step(a)`` in place of ``step``.
"""

from __future__ import annotations

import copy
import dataclasses
from functools import cache
from typing import Any, ClassVar

import numpy as np
import pytest

# the firmware's 32-bit limits (fixedpoint.sat32), restated
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1
# the corrected sample's range (intcal's table: a = counts * 2**8 - offset, +/- 2**20 AU)
A_MAX = 1 << 20


@cache
def _base():
    """A complete IntCalibration to replace fields in (the tests set every field a path reads:
    ``test_reads_only_restated_fields`` proves it, so no shipped value leaks into a test)."""
    from firmware_model.intcal import to_int_calibration
    from sensing.calibration import load_calibration

    return to_int_calibration(load_calibration())


def intcal(**fields):
    """A small IntCalibration: the base with ``fields`` replaced."""
    return dataclasses.replace(_base(), **fields)


class _Recording:
    """An IntCalibration stand-in that records which fields are read."""

    def __init__(self, ic) -> None:
        self._ic = ic
        self.read: set[str] = set()

    def __getattr__(self, name: str):
        self.read.add(name)
        return getattr(self._ic, name)


def trunc_div(a: int, n: int) -> int:
    """C99 division restated: the quotient truncated toward zero."""
    q = abs(a) // abs(n)
    return -q if (a < 0) != (n < 0) else q


def snapshot(obj) -> dict:
    """The path's whole state, comparable (numpy arrays as lists)."""
    out = {}
    for k, v in vars(obj).items():
        out[k] = v.tolist() if isinstance(v, np.ndarray) else copy.deepcopy(v)
    return out


class PathContract:
    """Generic tests of one path. A subclass sets the class attributes and the hooks."""

    PATH: ClassVar[type]
    NAME: ClassVar[str]
    CAL: ClassVar[dict[str, Any]]  # every calibration field the path reads, restated
    ENABLE: ClassVar[str | None] = None  # the field that switches the path off
    THRESHOLD: ClassVar[int]  # the metric's limit, in the metric's unit
    STRICT: ClassVar[bool] = False  # False: decides at metric >= THRESHOLD; True: at > (guard)
    WINDOW_N: ClassVar[int | None] = None  # samples in the path's window (None: no window)
    WINDOW_SEQ: ClassVar[tuple[int, ...]] = ()  # pushed one by one: > 2 windows long
    RESET_CLEARS: ClassVar[bool] = False  # reset() clears the metric (event-bound state)

    # ---- hooks -----------------------------------------------------------------------------
    def make(self, **over):
        return self.PATH(intcal(**{**self.CAL, **over}))

    def decide_at(self, p, metric: int) -> bool:
        """Drive a fresh path with a hand vector to ``metric``; the decision at that sample."""
        raise NotImplementedError

    def metric(self, p) -> int:
        return p.value

    def push(self, p, a: int) -> None:
        """One sample in (a path that reads more than the sample overrides this)."""
        p.push(a)

    def excite(self, p) -> None:
        """Bring the path to a non-trivial state (for the reset tests)."""
        self.decide_at(p, self.THRESHOLD + 1)

    def saturation_cases(self) -> list[tuple[str, int, int]]:
        """(what, actual, expected) at the 32-bit limits, computed by the subclass."""
        raise NotImplementedError

    def window_metric(self, history: list[int]) -> int:
        """The metric the rule gives after the samples ``history`` (since power-up)."""
        raise NotImplementedError

    def probe(self, p) -> int:
        """The metric after the last push (a step where the path has one, dv = d = 0)."""
        p.step(0, 0, 0)
        return self.metric(p)

    # ---- generic tests ---------------------------------------------------------------------
    def test_name(self):
        assert self.make().name == self.NAME

    def test_reads_only_restated_fields(self):
        rec = _Recording(intcal(**self.CAL))
        self.PATH(rec)
        assert rec.read <= set(self.CAL), f"unrestated fields: {rec.read - set(self.CAL)}"

    def test_threshold_minus_one_lsb_does_not_decide(self):
        below = self.THRESHOLD if self.STRICT else self.THRESHOLD - 1
        p = self.make()
        assert self.decide_at(p, below) is False
        assert self.metric(p) == below

    def test_decides_exactly_at_the_threshold(self):
        at = self.THRESHOLD + 1 if self.STRICT else self.THRESHOLD
        p = self.make()
        assert self.decide_at(p, at) is True
        assert self.metric(p) == at

    def test_switched_off_never_decides_but_still_computes(self):
        if self.ENABLE is None:
            pytest.skip("this path cannot be switched off")
        p = self.make(**{self.ENABLE: False})
        assert self.decide_at(p, self.THRESHOLD + 1) is False
        assert self.metric(p) == self.THRESHOLD + 1

    def test_reset(self):
        p = self.make()
        self.excite(p)
        before = snapshot(p)
        p.reset()
        if self.RESET_CLEARS:
            assert self.metric(p) == 0
            after = snapshot(p)
            assert {k: v for k, v in after.items() if k != "value"} == {
                k: v for k, v in before.items() if k != "value"
            }
        else:  # a window that runs continuously: the wake-up leaves it alone
            assert snapshot(p) == before

    def test_push_while_asleep(self):
        if not hasattr(self.PATH, "push"):
            pytest.skip("no push: the path steps every sample")
        p = self.make()
        if self.WINDOW_N is None:  # no window: push takes nothing in
            self.excite(p)
            before = snapshot(p)
            for a in (A_MAX, -A_MAX, 12345, 0):
                self.push(p, a)
            assert snapshot(p) == before
            return
        # the window fills asleep (push only) exactly as awake (push and step every sample)
        awake = self.make()
        seq = list(self.WINDOW_SEQ)
        for a in seq:
            self.push(p, a)
            self.push(awake, a)
            self.probe(awake)
        assert self.probe(p) == self.probe(awake) == self.window_metric(seq)

    def test_window_edges_first_full_window_and_ring_wrap(self):
        if self.WINDOW_N is None:
            pytest.skip("no window")
        n = self.WINDOW_N
        seq = list(self.WINDOW_SEQ)
        assert len(seq) > 2 * n + 1, "the sequence must wrap the ring twice"
        p = self.make()
        for i, a in enumerate(seq):
            self.push(p, a)
            assert self.probe(p) == self.window_metric(seq[: i + 1]), f"after push {i}"

    def test_saturates_at_the_32_bit_limits(self):
        for what, actual, expected in self.saturation_cases():
            assert actual == expected, what

    def test_value_is_a_python_int(self):
        p = self.make()
        self.excite(p)
        assert type(self.metric(p)) is int
