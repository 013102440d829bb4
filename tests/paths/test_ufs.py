"""UFS: the upfront satellite's window sum of the last N corrected satellite samples (AU_u, no
division: the threshold is a sum), sat32 on every update. A hit is a push whose window sum
reaches the threshold while the window's N samples were all trusted (``u_ok``; N in a row since
power-up): it sets the hold counter to HOLD_N; any other push counts it down to 0. The path decides when hold > 0 while the central
dv (U_dv) >= the gate: a hit latched for HOLD_N samples, its own included. The satellite's
per-sample health is also the engine's AND (tests/test_upfront.py)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from firmware_model.paths import UfsPath

from .contract import A_MAX, INT32_MAX, INT32_MIN, PathContract, intcal

N = 3
THR = 500
GATE = 40  # central dv counts
HOLD_N = 4


def _ic(**over):
    return intcal(**{**TestUfs.CAL, **over})


class TestUfs(PathContract):
    PATH = UfsPath
    NAME = "ufs"
    CAL = dict(ufs_on=True, ufs_n=N, ufs_dv_thr=THR, ufs_min_dv_acc=GATE, ufs_hold_n=1)
    ENABLE = "ufs_on"
    THRESHOLD = THR
    WINDOW_N = N
    WINDOW_SEQ = (100, -7, 3, 401, -500, 2, 2, 1, -1, 250, 8, 0, 0, 5)

    def push(self, p, a: int) -> None:
        p.push(a, True)

    def decide_at(self, p, metric: int) -> bool:
        for a in (metric - 2, 1, 1):
            p.push(a, True)
        return p.step(0, GATE, 0)

    def window_metric(self, history):
        return sum(([0] * N + history)[-N:])

    def saturation_cases(self):
        hi = self.make(ufs_n=4096)
        for _ in range(4096):  # 4096 * 2**20 = 2**32: past INT32_MAX
            hi.push(A_MAX, True)
        hi.step(0, GATE, 0)
        lo = self.make(ufs_n=4096)
        for _ in range(4096):
            lo.push(-A_MAX, True)
        lo.step(0, GATE, 0)
        return [
            ("window sum above INT32_MAX", hi.value, INT32_MAX),
            ("window sum below INT32_MIN", lo.value, INT32_MIN),
        ]


def _trusted_window(p, last: int) -> None:
    for a in [0] * (p.n - 1) + [last]:
        p.push(a, True)


def test_the_central_gate_one_count_below_blocks():
    p = UfsPath(_ic())
    _trusted_window(p, THR)
    assert p.step(0, GATE - 1, 0) is False and p.value == THR
    assert p.step(0, GATE, 0) is True


def test_step_reads_the_window_not_its_own_argument():
    """The sample goes in through push; step's ``a`` is not added (the engine pushes first)."""
    p = UfsPath(_ic())
    _trusted_window(p, THR - 1)
    assert p.step(10**6, GATE, 0) is False and p.value == THR - 1


def test_d_is_not_read():
    p, q = UfsPath(_ic()), UfsPath(_ic())
    _trusted_window(p, THR)
    _trusted_window(q, THR)
    assert p.step(0, GATE, INT32_MIN) == q.step(0, GATE, INT32_MAX) is True


def test_power_up_state():
    p = UfsPath(_ic(ufs_hold_n=HOLD_N))
    assert (p.value, p.hold) == (0, 0)


def test_a_hit_is_held_for_hold_n_samples_its_own_included():
    p = UfsPath(_ic(ufs_n=1, ufs_hold_n=HOLD_N))
    p.push(THR, True)
    decided = [p.step(0, GATE, 0)]
    for _ in range(HOLD_N + 2):
        p.push(0, True)
        decided.append(p.step(0, GATE, 0))
    assert decided == [True] * HOLD_N + [False] * 3


def test_a_new_hit_restarts_the_hold():
    p = UfsPath(_ic(ufs_n=1, ufs_hold_n=HOLD_N))
    for a in (THR, 0, THR):
        p.push(a, True)
    assert p.hold == HOLD_N


def test_an_untrusted_sample_never_latches():
    """A clipped, missing or faulted satellite sample (u_ok false) with a window at the
    threshold sets nothing, and counts a held hit down like any other sample; nor does any
    window it is still in."""
    p = UfsPath(_ic(ufs_n=1, ufs_hold_n=HOLD_N))
    p.push(THR * 10, False)
    assert p.hold == 0 and p.step(0, GATE, 0) is False
    p.push(THR, True)
    p.push(THR * 10, False)
    assert p.hold == HOLD_N - 1
    q = UfsPath(_ic(ufs_hold_n=HOLD_N))  # N = 3
    for a, ok in ((THR, False), (0, True), (0, True)):
        q.push(a, ok)
    assert q.sum == THR and q.hold == 0  # the clipped sample is still in the window
    q.push(THR, True)
    assert q.hold == HOLD_N  # three trusted in a row


def test_the_hold_runs_asleep():
    """push alone (the module asleep) latches and counts down: a hit before the wake-up is
    still held at the first awake step if it is fresh enough."""
    p = UfsPath(_ic(ufs_n=1, ufs_hold_n=HOLD_N))
    p.push(THR, True)
    for _ in range(HOLD_N - 1):  # the last of the HOLD_N samples the hit is held for
        p.push(0, True)
    assert p.step(0, GATE, 0) is True
    p.push(0, True)
    assert p.step(0, GATE, 0) is False


@given(
    st.lists(st.tuples(st.integers(-2000, 2000), st.booleans()), min_size=1, max_size=40),
    st.integers(1, 6),
    st.integers(1, 5),
)
def test_property_held_exactly_when_a_trusted_hit_is_in_the_last_hold_n(seq, hold_n, n):
    """The rule restated on any sequence: decided at sample k iff some sample j in
    k - hold_n + 1 .. k had its window sum >= THR with samples j - n + 1 .. j all trusted (and
    all after power-up)."""
    p = UfsPath(_ic(ufs_n=n, ufs_hold_n=hold_n))
    hits = []
    for k, (a, ok) in enumerate(seq):
        p.push(a, ok)
        window = sum(([0] * n + [x for x, _ in seq[: k + 1]])[-n:])
        whole = k + 1 >= n and all(o for _, o in seq[k - n + 1 : k + 1])
        hits.append(whole and window >= THR)
        assert p.step(0, GATE, 0) == any(hits[max(0, k - hold_n + 1) :]), (k, seq)
