"""The reference engine: the firmware's per-sample step in plain integer Python.

Time is the sample counter ``k`` (never the wall clock). One ``step(raw_x, raw_y, present)`` per
ADC sample; ``run`` feeds a whole stream. The fast engine (``firmware_model.fast``) must produce
the same trace, sample for sample (``TRACE_FIELDS``).

Order inside a step (it matters for bit-exactness and mirrors ``sensing.discriminator``):
front end -> wake-up test (or offset tracking) -> integrators (awake) -> continuous windows
(MWA, FEW, STS, guard, safing) -> paths (awake) -> fire logic -> stages -> reset test.
"""

from __future__ import annotations

from sensing.calibration import Calibration

from .fixedpoint import sat32
from .frontend import FAULT_CODES, FrontEnd
from .intcal import IntCalibration, to_int_calibration
from .paths import BitPath, CurveLengthGuard, FewPath, MwaPath, RedPath, SafingPath, StsPath
from .result import PATHS, FirmwareResult

MAX_EVENTS = (
    64  # wake-up events kept for the result (the first ones); the fast engine keeps as many
)

TRACE_FIELDS = (
    "k",
    "raw_x",
    "a",
    "valid",
    "awake",
    "dv",
    "d",
    "mwa",
    "mwa_thr",
    "red",
    "prd",
    "bit",
    "guard_excess",
    "guard_limit",
    "safe_s",
    "armed",
    "c_mwa",
    "c_red",
    "c_few",
    "c_bit",
    "blocked",
    "first",
    "second",
    "pretensioner",
    "off_q16",
    "fault_x",
    "fault_y",
    "a_y",
    "sts_plateau",
    "sts_short",
    "c_sts",
)


class ReferenceEngine:
    def __init__(
        self, cal: Calibration | IntCalibration, belted: bool = False, trace: bool = False
    ) -> None:
        self.ic = cal if isinstance(cal, IntCalibration) else to_int_calibration(cal, belted)
        self.tracing = trace
        self.power_up()

    def power_up(self) -> None:
        ic = self.ic
        self.k = 0
        self.fe_x = FrontEnd(ic, "x")
        self.fe_y = FrontEnd(ic, "y")
        self.mwa = MwaPath(ic)
        self.red = RedPath(ic)
        self.few = FewPath(ic)
        self.bit = BitPath(ic)
        self.sts = StsPath(ic)
        self.guard = CurveLengthGuard(ic)
        self.safing = SafingPath(ic)
        self.crash_paths = (self.mwa, self.red, self.few, self.bit, self.sts)
        self.awake = False
        self.wake_k = -1
        self.dv = self.d = self.dv_y = 0
        self.quiet_run = 0
        self.fired_k = -1
        self.second_k = -1
        self.pret_k = -1
        self.path_k = [-1] * len(self.crash_paths)
        self.safing_k = -1
        self.first_wake_k = -1
        self.events: list[list[int]] = []
        self.trace: list[tuple] = []
        self.last_a = self.last_a_y = 0
        self.cur_event = [0, 0]

    # ---- one sample -----------------------------------------------------------------------
    def step(self, raw_x: int, raw_y: int = 0, present: bool = True) -> bool:
        """Process one sample; True when the first stage fires at this sample."""
        ic, k = self.ic, self.k
        a, valid = self.fe_x.measure(raw_x, present, self.awake, k)
        a_y, _ = self.fe_y.measure(raw_y, present, self.awake, k)
        self.last_a, self.last_a_y = a, a_y  # for the EDR, which records the same samples
        if not self.awake:
            if a >= ic.wake_au:
                self.awake = True
                self.wake_k = k
                if self.first_wake_k < 0:
                    self.first_wake_k = k
                self.dv = self.d = self.dv_y = 0
                self.quiet_run = 0
                for p in self.crash_paths:
                    p.reset()
                self.cur_event = [k, k]
                if len(self.events) < MAX_EVENTS:  # bounded, as in the module (and the fast engine)
                    self.events.append(self.cur_event)
            else:
                self.fe_x.track()
                self.fe_y.track()
        if self.awake:
            self.dv = sat32(self.dv + a)
            self.d = sat32(self.d + self.dv)
            self.dv_y = sat32(self.dv_y + a_y)
        self.mwa.push(a)
        self.few.push(a)
        self.sts.push(a)
        self.guard.push(a)
        armed = self.safing.step(a)
        if armed and self.safing_k < 0:
            self.safing_k = k
        fired_now = False
        conds = (False, False, False, False, False)
        blocked = False
        awake_here = self.awake
        if awake_here:
            dv, d = self.dv, self.d
            conds = (
                self.mwa.step(a, dv, d),
                self.red.step(a, dv, d),
                self.few.step(a, dv, d),
                self.bit.step(a, dv, d),
                self.sts.step(a, dv, d),
            )
            if any(conds):
                for i in range(5):
                    if conds[i] and self.path_k[i] < 0:
                        self.path_k[i] = k
            blocked = self.guard.blocked(dv)
            ok = armed and not blocked and valid
            if self.fired_k < 0 and ok and any(conds):
                self.fired_k = k
                fired_now = True
            if (
                self.fired_k >= 0
                and self.second_k < 0
                and k - self.fired_k <= ic.s2_win_n
                and dv >= ic.s2_dv_acc
            ):
                self.second_k = k
            if ic.belted and self.pret_k < 0 and (fired_now or (ok and dv >= ic.pt_dv_acc)):
                self.pret_k = k
            self.cur_event[1] = k
            if self.fired_k < 0:
                self.quiet_run = self.quiet_run + 1 if abs(self.mwa.value) < ic.quiet_au else 0
                if self.quiet_run >= ic.quiet_n or k - self.wake_k + 1 >= ic.max_awake_n:
                    self.awake = False
        if self.tracing:
            self._record(raw_x, a, valid, awake_here, conds, blocked, a_y)
        self.k = k + 1
        return fired_now

    def _record(self, raw_x, a, valid, aw, conds, blocked, a_y) -> None:
        self.trace.append(
            (
                self.k,
                raw_x,
                a,
                int(valid),
                int(aw),
                self.dv if aw else 0,
                self.d if aw else 0,
                self.mwa.value if aw else 0,
                self.mwa.threshold if aw else 0,
                self.red.value if aw else 0,
                self.few.value if aw else 0,
                self.bit.value if aw else 0,
                self.guard.value,
                self.guard.limit if aw else 0,
                self.safing.value,
                int(self.safing.armed),
                int(conds[0]),
                int(conds[1]),
                int(conds[2]),
                int(conds[3]),
                int(blocked),
                int(self.fired_k >= 0),
                int(self.second_k >= 0),
                int(self.pret_k >= 0),
                self.fe_x.off_q16,
                FAULT_CODES.get(self.fe_x.fault, 0),
                FAULT_CODES.get(self.fe_y.fault, 0),
                a_y,
                self.sts.plateau_level() if aw else 0,
                self.sts.stiff,
                int(conds[4]),
            )
        )

    # ---- a whole stream -------------------------------------------------------------------
    def run(self, counts_x, counts_y=None, present=None, t0_index: int = 0) -> FirmwareResult:
        xs = [int(v) for v in counts_x]
        ys = [0] * len(xs) if counts_y is None else [int(v) for v in counts_y]
        pr = [True] * len(xs) if present is None else [bool(v) for v in present]
        step = self.step
        for x, y, p in zip(xs, ys, pr, strict=True):
            step(x, y, p)
        return self.result(t0_index)

    def result(self, t0_index: int = 0) -> FirmwareResult:
        wake = self.wake_k if self.fired_k >= 0 else self.first_wake_k
        faults = []
        for fe in (self.fe_x, self.fe_y):
            if fe.fault:
                faults.append({"channel": fe.channel, "fault": fe.fault, "index": fe.fault_index})
        return FirmwareResult(
            fs_hz=self.ic.fs_hz,
            t0_index=t0_index,
            belted=self.ic.belted,
            fire_index=None if self.fired_k < 0 else self.fired_k,
            wake_index=None if wake < 0 else wake,
            stages={
                "pretensioner": _opt(self.pret_k),
                "first": _opt(self.fired_k),
                "second": _opt(self.second_k),
            },
            paths={name: _opt(v) for name, v in zip(PATHS, self.path_k, strict=True)},
            safing_index=_opt(self.safing_k),
            events=[tuple(e) for e in self.events],
            faults=faults,
            n_samples=self.k,
        )


def _opt(v: int) -> int | None:
    return None if v < 0 else v
