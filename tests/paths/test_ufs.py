"""UFS: the upfront satellite's window sum of the last N corrected satellite samples (AU_u, no
division: the threshold is a sum), sat32 on every update; fires at sum >= threshold while the
central dv (U_dv) >= the gate. The satellite's health is the engine's AND (tests/test_upfront.py),
not the path's."""

from __future__ import annotations

from firmware_model.paths import UfsPath

from .contract import A_MAX, INT32_MAX, INT32_MIN, PathContract, intcal

N = 3
THR = 500
GATE = 40  # central dv counts


def _ic(**over):
    return intcal(**{**TestUfs.CAL, **over})


class TestUfs(PathContract):
    PATH = UfsPath
    NAME = "ufs"
    CAL = dict(ufs_on=True, ufs_n=N, ufs_dv_thr=THR, ufs_min_dv_acc=GATE)
    ENABLE = "ufs_on"
    THRESHOLD = THR
    WINDOW_N = N
    WINDOW_SEQ = (100, -7, 3, 401, -500, 2, 2, 1, -1, 250, 8, 0, 0, 5)

    def decide_at(self, p, metric: int) -> bool:
        for a in (metric - 2, 1, 1):
            p.push(a)
        return p.step(0, GATE, 0)

    def window_metric(self, history):
        return sum(([0] * N + history)[-N:])

    def saturation_cases(self):
        hi = self.make(ufs_n=4096)
        for _ in range(4096):  # 4096 * 2**20 = 2**32: past INT32_MAX
            hi.push(A_MAX)
        hi.step(0, GATE, 0)
        lo = self.make(ufs_n=4096)
        for _ in range(4096):
            lo.push(-A_MAX)
        lo.step(0, GATE, 0)
        return [
            ("window sum above INT32_MAX", hi.value, INT32_MAX),
            ("window sum below INT32_MIN", lo.value, INT32_MIN),
        ]


def test_the_central_gate_one_count_below_blocks():
    p = UfsPath(_ic())
    p.push(THR)
    assert p.step(0, GATE - 1, 0) is False and p.value == THR
    assert p.step(0, GATE, 0) is True


def test_step_reads_the_window_not_its_own_argument():
    """The sample goes in through push; step's ``a`` is not added (the engine pushes first)."""
    p = UfsPath(_ic())
    p.push(THR - 1)
    assert p.step(10**6, GATE, 0) is False and p.value == THR - 1


def test_d_is_not_read():
    p, q = UfsPath(_ic()), UfsPath(_ic())
    p.push(THR)
    q.push(THR)
    assert p.step(0, GATE, INT32_MIN) == q.step(0, GATE, INT32_MAX) is True


def test_power_up_state():
    assert UfsPath(_ic()).value == 0
