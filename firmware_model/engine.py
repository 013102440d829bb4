"""The reference engine: the firmware's per-sample step in plain integer Python.

Time is the sample counter ``k`` (never the wall clock). One ``step(raw_x, raw_y, present,
raw_u, u_present)`` per ADC sample (``raw_u``: the upfront satellite's, when one is fitted);
``run`` feeds a whole stream. The fast engine (``firmware_model.fast``) must produce
the same trace, sample for sample (``TRACE_FIELDS``).

Order inside a step (it matters for bit-exactness and mirrors ``sensing.discriminator``):
front end -> X's plausibility mean -> wake-up test (or offset tracking, held on a sample at or below -wake) -> integrators (awake) -> continuous windows
(the ``push`` of every path that has a window, guard, safing) -> paths (awake: central ones,
then upfront ones, their conditions put back in registry order) -> fire logic -> stages ->
reset test. The crash paths are composed from ``firmware_model.paths.registry``.
"""

from __future__ import annotations

from dataclasses import dataclass

from sensing.calibration import Calibration

from .fixedpoint import INT32_MAX as I32_MAX
from .fixedpoint import INT32_MIN as I32_MIN
from .fixedpoint import sat32
from .frontend import FrontEnd, track_all
from .intcal import IntCalibration, to_int_calibration
from .paths import CurveLengthGuard, SafingPath
from .paths.registry import faults, registered, trace_fields
from .result import FirmwareResult
from .streams import as_flags, as_ints, check_codes, one_dimensional

MAX_EVENTS = (
    64  # wake-up events kept for the result (the first ones); the fast engine keeps as many
)

# The shipped trace layout (the registry's core columns, then each path's group); an engine
# built with an extra registered path has its own in ``ReferenceEngine.layout.trace_fields``.
TRACE_FIELDS = trace_fields()


@dataclass(frozen=True)
class Layout:
    """What the registry gave this engine at power-up: configuration, not state."""

    trace_fields: tuple[str, ...]
    fault_codes: dict[str, int]


class ReferenceEngine:
    def __init__(
        self,
        cal: Calibration | IntCalibration,
        belted: bool = False,
        trace: bool = False,
        upfront: bool = False,
    ) -> None:
        """``upfront``: an upfront satellite is fitted (the module's variant coding); without
        one the module decides central-only and reports no satellite fault."""
        self.ic = cal if isinstance(cal, IntCalibration) else to_int_calibration(cal, belted)
        self.tracing = trace
        self._upfront_fitted = upfront
        self.power_up()

    @property
    def upfront_fitted(self) -> bool:
        return self._upfront_fitted

    @upfront_fitted.setter
    def upfront_fitted(self, fitted: bool) -> None:
        """The variant coding (before the first sample: ``run`` and the node set it)."""
        self._upfront_fitted = fitted
        self._set_tracked()
        self._set_judges(fitted and self.ic.ufs_on and self.fe_u.fault is None)

    def _set_tracked(self) -> None:
        """Whose offsets track while asleep: X, Y and a fitted satellite."""
        fes = (self.fe_x, self.fe_y)
        self._tracked = (*fes, self.fe_u) if self._upfront_fitted else fes

    def _set_judges(self, judges: bool) -> None:
        """The satellite judges (fitted, its path on, no latched fault): the paths that read its
        health are told when this changes, not every sample."""
        self.u_judges = judges
        for p in self._health_readers:
            p.satellite_ok = judges

    def power_up(self) -> None:
        ic = self.ic
        self.k = 0
        self.fe_x = FrontEnd(ic, "x")
        self.fe_y = FrontEnd(ic, "y")
        self.fe_u = FrontEnd(ic, "u")
        self._set_tracked()
        self.entries = registered()
        self.layout = Layout(trace_fields(), {f.name: f.code for f in faults()})
        self.crash_paths = tuple(e.cls(ic) for e in self.entries)
        for e, p in zip(self.entries, self.crash_paths, strict=True):
            setattr(self, e.name, p)  # eng.mwa, eng.sts, ...: inspectable by name
        # bound methods, looked up once: the step is the engine's hot loop
        self.guard = CurveLengthGuard(ic)
        self.safing = SafingPath(ic)
        # the central windows, the guard's included (a path without a window has no push)
        self._pushes = (
            *(
                p.push
                for e, p in zip(self.entries, self.crash_paths, strict=True)
                if e.sensor != "upfront" and hasattr(p, "push")
            ),
            self.guard.push,
        )
        self._u_pushes = tuple(
            p.push
            for e, p in zip(self.entries, self.crash_paths, strict=True)
            if e.sensor == "upfront" and hasattr(p, "push")
        )
        # paths whose condition depends on the satellite's health (``satellite_ok``)
        self._health_readers = tuple(
            p for p in self.crash_paths if getattr(p, "reads_satellite_health", False)
        )
        self._on_u = on_u = tuple(e.sensor == "upfront" for e in self.entries)
        self._set_steps(tuple(p.step for p in self.crash_paths))
        # the conditions are evaluated central paths first, then upfront ones; ``_order`` puts
        # them back in registry order (None: they already are, as in the shipped registry)
        evaluated = [i for i, u in enumerate(on_u) if not u] + [i for i, u in enumerate(on_u) if u]
        self._order = (
            None
            if evaluated == sorted(evaluated)
            else [evaluated.index(i) for i in range(len(on_u))]
        )
        self._set_judges(self.upfront_fitted and ic.ufs_on)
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
        self.last_a = self.last_a_y = self.last_a_u = 0
        self.cur_event = [0, 0]
        self.x_mean_q8 = 0
        self._x_mean_half = 1 << (ic.x_mean_shift - 1)

    def _set_steps(self, steps: tuple) -> None:
        """Each path's step, in registry order, split into the central and the upfront ones."""
        on_u = self._on_u
        self._central_steps = tuple(s for s, u in zip(steps, on_u, strict=True) if not u)
        self._upfront_steps = tuple(s for s, u in zip(steps, on_u, strict=True) if u)

    def _rest_crossed(self) -> None:
        """After the first stage fired, a path whose first crossing is recorded is not stepped
        again (untraced): the engine then stays awake to the end of the power-up (no reset
        test), the result keeps each path's first crossing, and nothing but the trace reads a
        path's metric (the FEW fit after its crossing was a third of the engine's time on the
        library). Traced, every path steps every sample (the trace shows each one)."""
        self._set_steps(
            tuple(
                _crossed if k >= 0 else p.step
                for p, k in zip(self.crash_paths, self.path_k, strict=True)
            )
        )

    # ---- one sample -----------------------------------------------------------------------
    def step(
        self,
        raw_x: int,
        raw_y: int = 0,
        present: bool = True,
        raw_u: int = 0,
        u_present: bool = True,
    ) -> bool:
        """Process one sample; True when the first stage fires at this sample. ``raw_u`` and
        ``u_present`` are read only when a satellite is fitted."""
        ic, k, awake = self.ic, self.k, self.awake
        a, valid = self.fe_x.measure(raw_x, present, awake, k)
        a_y, _ = self.fe_y.measure(raw_y, present, awake, k)
        if self._upfront_fitted:
            a_u, u_ok = self.fe_u.measure(raw_u, u_present, awake, k)
        else:
            raw_u, a_u, u_ok = 0, 0, False
        # X's plausibility (``intcal.X_MEAN_S``): its mean over seconds, every sample; an offset
        # the tracker cannot follow kept the module waking every 150 ms, each wake-up an EDR
        # event of +21 km/h (a 2 g step), with no fault and the lamp off
        m = self.x_mean_q8
        m += ((a << 8) - m + self._x_mean_half) >> ic.x_mean_shift
        self.x_mean_q8 = m
        lim = ic.x_mean_limit_q8
        if (m >= lim or m <= -lim) and self.fired_k < 0 and self.fe_x.fault is None:
            self.fe_x.latch("offset", k)  # from the next sample on (this one was measured)
        # for the EDR, which records the same samples
        self.last_a, self.last_a_y, self.last_a_u = a, a_y, a_u
        if not awake:
            if a >= ic.wake_au:
                awake = True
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
            elif a > -ic.wake_au:
                # a deceleration the other way at the wake level (a rear impact) is no offset:
                # tracked, it pulled the offset along and the corrected signal stepped up at its
                # end, read as a crash (helper 39: a 50 km/h rear impact fired the first stage)
                track_all(self._tracked)
        if awake:
            # sat32 written out (three calls a sample in the hot loop)
            v = self.dv + a
            self.dv = dv = v if I32_MIN <= v <= I32_MAX else sat32(v)
            v = self.d + dv
            self.d = v if I32_MIN <= v <= I32_MAX else sat32(v)
            v = self.dv_y + a_y
            self.dv_y = v if I32_MIN <= v <= I32_MAX else sat32(v)
        for push in self._pushes:
            push(a)
        for push in self._u_pushes:
            push(a_u, u_ok)
        if self.u_judges and self.fe_u.fault is not None:  # a fault latches: once per power-up
            self._set_judges(False)
        armed = self.safing.step(a)
        if armed and self.safing_k < 0:
            self.safing_k = k
        fired_now = False
        conds = None
        blocked = False
        awake_here = awake
        if awake:
            dv, d = self.dv, self.d
            # every path steps (their integrators run whether or not another has fired)
            conds = [step(a, dv, d) for step in self._central_steps]
            conds += [step(a_u, dv, d) and u_ok for step in self._upfront_steps]
            if self._order is not None:
                conds = [conds[i] for i in self._order]
            decided = any(conds)
            crossed = False
            if decided:
                path_k = self.path_k
                for i, c in enumerate(conds):
                    if c and path_k[i] < 0:
                        path_k[i] = k
                        crossed = True
            blocked = self.guard.blocked(dv)
            ok = armed and not blocked and valid
            fired_k = self.fired_k
            if fired_k < 0 and ok and decided:
                self.fired_k = fired_k = k
                fired_now = True
            if (crossed or fired_now) and fired_k >= 0 and not self.tracing:
                self._rest_crossed()
            if (
                fired_k >= 0
                and self.second_k < 0
                and k - fired_k <= ic.s2_win_n
                and dv >= ic.s2_dv_acc
            ):
                self.second_k = k
            if ic.belted and self.pret_k < 0 and (fired_now or (ok and dv >= ic.pt_dv_acc)):
                self.pret_k = k
            self.cur_event[1] = k
            if fired_k < 0:
                # the quiet test reads the MWA path's mean: the reset needs the mwa entry
                self.quiet_run = self.quiet_run + 1 if abs(self.mwa.value) < ic.quiet_au else 0
                if self.quiet_run >= ic.quiet_n or k - self.wake_k + 1 >= ic.max_awake_n:
                    self.awake = False
        if self.tracing:
            self._record(raw_x, a, valid, awake_here, conds, blocked, a_y, raw_u, a_u, u_ok)
        self.k = k + 1
        return fired_now

    def _record(self, raw_x, a, valid, aw, conds, blocked, a_y, raw_u, a_u, u_ok) -> None:
        codes = self.layout.fault_codes
        row = [
            self.k,
            raw_x,
            a,
            int(valid),
            int(aw),
            self.dv if aw else 0,
            self.d if aw else 0,
            self.guard.value,
            self.guard.limit if aw else 0,
            self.safing.value,
            int(self.safing.armed),
            int(blocked),
            int(self.fired_k >= 0),
            int(self.second_k >= 0),
            int(self.pret_k >= 0),
            self.fe_x.off_q16,
            codes.get(self.fe_x.fault, 0),
            codes.get(self.fe_y.fault, 0),
            a_y,
            raw_u,
            a_u,
            int(u_ok),
            codes.get(self.fe_u.fault, 0),
            int(self.u_judges),
        ]
        for i, (e, p) in enumerate(zip(self.entries, self.crash_paths, strict=True)):
            row += [c.get(p) if aw or not c.awake_only else 0 for c in e.columns]
            row.append(int(conds[i]) if conds else 0)
        self.trace.append(tuple(row))

    # ---- a whole stream -------------------------------------------------------------------
    def run(
        self,
        counts_x,
        counts_y=None,
        present=None,
        t0_index: int = 0,
        counts_u=None,
        u_present=None,
    ) -> FirmwareResult:
        """A whole stream from power-up; ``counts_u`` given: a satellite is fitted."""
        if self.k:
            raise RuntimeError("run() feeds a stream from power-up: call power_up() first")
        self.upfront_fitted = counts_u is not None
        xs = as_ints(counts_x, "stream x")
        ys = [0] * len(xs) if counts_y is None else as_ints(counts_y, "stream y")
        pr = [True] * len(xs) if present is None else as_flags(present, "stream present")
        us = [0] * len(xs) if counts_u is None else as_ints(counts_u, "stream u")
        upr = [True] * len(xs) if u_present is None else as_flags(u_present, "stream u_present")
        check_streams(self.ic, xs, ys, us, (("present", pr), ("u_present", upr)))
        step = self.step
        for x, y, p, u, up in zip(xs, ys, pr, us, upr, strict=True):
            step(x, y, p, u, up)
        return self.result(t0_index)

    def result(self, t0_index: int = 0) -> FirmwareResult:
        wake = self.wake_k if self.fired_k >= 0 else self.first_wake_k
        faults = []
        for fe in (self.fe_x, self.fe_y, self.fe_u):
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
            paths={e.name: _opt(v) for e, v in zip(self.entries, self.path_k, strict=True)},
            safing_index=_opt(self.safing_k),
            events=[tuple(e) for e in self.events],
            faults=faults,
            n_samples=self.k,
            upfront=upfront_status(self.upfront_fitted, self.fe_u.fault),
        )


def _crossed(a: int, dv: int, d: int) -> bool:
    """A crossed path's step after the first stage fired (``ReferenceEngine._rest_crossed``)."""
    return True


def check_streams(ic: IntCalibration, xs, ys, us, flags=()) -> None:
    """The frontal run's streams (``firmware_model.streams``): one-dimensional, of one length,
    every code within its ADC's range; ``flags``: (name, presence flags) pairs. Both frontal
    engines' ``run`` check their inputs here."""
    n = len(xs)
    for name, v in (("x", xs), ("y", ys), ("u", us), *flags):
        one_dimensional(v)
        if len(v) != n:
            raise ValueError(f"stream {name} has {len(v)} samples, stream x {n}")
    adc, u_adc = (ic.counts_min, ic.counts_max), (ic.u_counts_min, ic.u_counts_max)
    check_codes({"x": xs, "y": ys, "u": us}, {"x": adc, "y": adc, "u": u_adc}, "stream")


def upfront_status(fitted: bool, fault: str | None) -> str:
    if not fitted:
        return "not fitted"
    return "healthy" if fault is None else "faulted"


def _opt(v: int) -> int | None:
    return None if v < 0 else v
