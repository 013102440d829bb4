"""The complete fire decision as a floating-point reference (numpy, one event at a time).

It runs on what the module samples (``SampledPulse.accel_g``: the ADC counts times the LSB) and
follows the firmware's semantics exactly, so that the two differ only by arithmetic:

* **offset tracking while asleep**: ``off[-1] = raw[0]`` (power-up), ``corr[k] = raw[k] - off[k-1]``; while asleep
  ``off[k] = off[k-1] + alpha (raw[k] - off[k-1])``, alpha = 2**-offset.gain_shift; frozen awake,
  and held on a sample with ``corr <= -wakeup.threshold_g`` (a rear impact is no offset).
* **wake-up** at the first sample with ``corr >= wakeup.threshold_g``: the firmware's time zero.
  **Reset** (when not deployed) once awake for ``max_awake_ms``, or when the MWA has stayed
  below ``quiet_g`` (in magnitude) for ``quiet_ms``; the offset tracker then resumes.
* integrators from wake-up, rectangle rule: ``dv[k] = g0 dt sum corr``, ``d[k] = dt sum dv``.
* paths (each a condition per sample; a path "fires" at its first true sample):
  - MWA: trailing N-sample mean >= a velocity-dependent threshold: the table ``mwa_table_g``
    at ``mwa.dv_breakpoints_kmh``, linear in between and constant beyond the ends;
  - RED (sensing form): ``dv^2/2 - red_slope g0 d >= e0`` (the trajectory in the (d, dv^2/2)
    plane crosses a line), dv > 0;
  - FEW: power rate density at the sliding window's centre (``sensing.few``) >= threshold, dv >=
    min, optionally with the soft-then-stiff sign pattern (a_1 > 0, a_2 < 0);
  - eBIT: ``s = max(0, s + (corr - bias) g0 dt)`` >= dv threshold (the heavily damped BIT);
  - STS (soft then stiff, ``sensing.stiffening``): the plateau level (lowest trailing average
    over a window that ended a gap ago) >= ``sts_plateau_g`` and the short average >=
    ``sts_stiff_g``, while delta-V < ``sts_max_dv_kmh`` (it judges the early part of an event);
* abuse guard: excess curve length over its window > ``guard_base + guard_slope dv_kmh`` blocks;
* safing (independent of wake-up and of the crash paths): its own biased integrator on the same
  channel, armed for ``dwell_ms`` after it last reached ``safing.dv_kmh``;
* first stage: first sample where (any enabled path) AND safing AND NOT guard AND data valid;
  latched. Second stage: dv >= stage2_dv within stage2_window after the first. Pretensioner
  (belted only): dv >= pretensioner_dv with safing and no guard, or with the first stage.

Sample windows and the MWA/FEW/guard buffers run continuously (asleep too), as in the firmware.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from .calibration import Calibration, Thresholds
from .curve_length import curve_length_segments_g
from .filters import lindley, moving_average, trailing_sum
from .kinematics import G0
from .paths import Awake, path_names, registered
from .pulse import Pulse
from .sensor import AccelerometerModel, SampledPulse, sample

__all__ = ["Decision", "DecisionIndices", "discriminate", "lindley", "path_names"]

STAGES = ("pretensioner", "first", "second")


@dataclass
class DecisionIndices:
    """What a decision is, in sample indices, and their conversion to ms: the fields the
    reference decision and the firmware's result share (``t0_index``: the crash's time zero)."""

    fs_hz: float
    t0_index: int
    belted: bool
    fire_index: int | None
    wake_index: int | None
    stages: dict[str, int | None]
    paths: dict[str, int | None]
    safing_index: int | None
    events: list[tuple[int, int]]

    @property
    def deployed(self) -> bool:
        return self.fire_index is not None

    def ms_from_t0(self, index: int | None) -> float | None:
        return None if index is None else 1000.0 * (index - self.t0_index) / self.fs_hz

    def ms_from_wake(self, index: int | None) -> float | None:
        if index is None or self.wake_index is None:
            return None
        return 1000.0 * (index - self.wake_index) / self.fs_hz

    @property
    def ttf_ms(self) -> float | None:
        return self.ms_from_t0(self.fire_index)


@dataclass
class Decision(DecisionIndices):
    traces: dict[str, np.ndarray] = field(repr=False)
    faults: list[str] = field(default_factory=list)


def module_model(cal: Calibration, **overrides) -> AccelerometerModel:
    m = cal.module
    return AccelerometerModel(range_g=m.range_g, bits=m.bits, fs_hz=m.fs_hz, **overrides)


def _tracked(x: np.ndarray, off: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """(x corrected, the offset each sample was corrected with): the tracker from ``off``,
    ``y[j] = alpha x[j] + (1 - alpha) y[j-1]``, applied to every sample."""
    y, _ = signal.lfilter([alpha], [1.0, -(1.0 - alpha)], x, zi=[(1.0 - alpha) * off])
    prev = np.concatenate([[off], y[:-1]])
    return x - prev, prev


def _asleep(
    raw: np.ndarray,
    raw_u: np.ndarray | None,
    off: float,
    off_u: float,
    alpha: float,
    wake_g: float,
) -> tuple:
    """A sleeping stretch (``raw`` from its first sample): (X corrected, X's offset before each
    sample, the same two for the satellite or None, the wake-up's index or None). The tracker
    holds on a sample at or below ``-wake_g``, both channels (the firmware's): a deceleration
    the other way (a rear impact) is no offset."""
    c, prev = _tracked(raw, off, alpha)
    cu, prev_u = (None, None) if raw_u is None else _tracked(raw_u, off_u, alpha)
    j, held = _first(c >= wake_g), _first(c <= -wake_g)
    if held is None or (j is not None and j < held):
        return c, prev, cu, prev_u, j
    # from the first held sample on, sample by sample: the recursion is no longer one filter
    # (rare: a rear impact, or an offset step of the wake level the other way)
    o, ou = prev[held], (None if prev_u is None else prev_u[held])
    for i in range(held, raw.size):
        prev[i], c[i] = o, raw[i] - o
        if ou is not None:
            prev_u[i], cu[i] = ou, raw_u[i] - ou
        if c[i] >= wake_g:
            return c, prev, cu, prev_u, i
        if c[i] > -wake_g:
            o += alpha * (raw[i] - o)
            if ou is not None:
                ou += alpha * (raw_u[i] - ou)
    return c, prev, cu, prev_u, None


def _first(mask: np.ndarray, start: int = 0, stop: int | None = None) -> int | None:
    idx = np.flatnonzero(mask[start:stop])
    return None if idx.size == 0 else int(idx[0]) + start


class _Awake(Awake):
    """Metrics of one awake stretch starting at wake index ``w`` (arrays over [w, n)): every
    registered path's condition and traces (``sensing.paths``), the guard and the stages' dv."""

    def __init__(
        self,
        corr: np.ndarray,
        w: int,
        cal: Calibration,
        th: Thresholds,
        fs: float,
        seg_g,
        corr_u: np.ndarray | None = None,
        u_valid: np.ndarray | None = None,
    ) -> None:
        super().__init__(corr, w, cal, th, fs, corr_u, u_valid)
        self.guard_excess = trailing_sum(seg_g, cal.samples(cal.guard.window_ms))[w:]
        self.guard_limit = th.guard_base_g + th.guard_slope_g_per_kmh * self.dv_kmh
        self.cond: dict[str, np.ndarray] = {}
        self.path_traces: dict[str, np.ndarray] = {}
        for spec in registered():
            c, tr = spec.reference(self)
            # a disabled path is still computed (its traces explain why it would have fired)
            self.cond[spec.name] = c if cal.section(spec.name).enabled else np.zeros_like(c)
            self.path_traces |= tr
        self.blocked = (
            (self.guard_excess > self.guard_limit)
            if cal.guard.enabled
            else np.zeros(self.a.size, bool)
        )


def discriminate(
    accel_g: np.ndarray,
    fs_hz: float,
    cal: Calibration,
    belted: bool = False,
    t0_index: int = 0,
    valid: np.ndarray | None = None,
    upfront_g: np.ndarray | None = None,
    upfront_valid: np.ndarray | None = None,
) -> Decision:
    """Run the reference decision on module-rate samples ``accel_g`` (g; (n,) or (channels, n),
    channel 0 longitudinal). ``valid`` (bool per sample) marks data the front end trusts.
    ``upfront_g``: the upfront satellite's samples (g, same time base), None when none is
    fitted (the central-only calibration); ``upfront_valid`` marks the ones it trusts.

    The satellite's offset is tracked like the central one, asleep only (the algorithm's
    state, which the central channel decides)."""
    raw = np.atleast_2d(np.asarray(accel_g, dtype=float))[0]
    n = raw.size
    raw_u = None if upfront_g is None else np.asarray(upfront_g, dtype=float).reshape(-1)
    if raw_u is not None and raw_u.size != n:
        raise ValueError(f"upfront samples ({raw_u.size}) and central samples ({n}) differ")
    u_valid = (
        None
        if raw_u is None
        else (np.ones(n, bool) if upfront_valid is None else np.asarray(upfront_valid, bool))
    )
    corr_u = None if raw_u is None else np.empty(n)
    off_u = 0.0 if raw_u is None else float(raw_u[0])
    fs = fs_hz
    th = cal.thresholds(belted)
    alpha = 2.0**-cal.offset.gain_shift
    valid = np.ones(n, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    corr = np.empty(n)
    awake = np.zeros(n, dtype=bool)
    max_awake = cal.samples(cal.wakeup.max_awake_ms)
    quiet_n = cal.samples(cal.wakeup.quiet_ms)
    n_mwa = cal.samples(cal.mwa.window_ms)
    events: list[tuple[int, int]] = []
    fire = wake_fire = None
    first_wake = None
    specs = registered()
    paths: dict[str, int | None] = {p.name: None for p in specs}
    path_traces = [t for p in specs for t in p.traces]
    traces = {
        name: np.full(n, np.nan)
        for name in ("dv_kmh", "d_mm", *path_traces, "guard_excess_g", "guard_limit_g")
    }
    off = float(raw[0])  # power-up: the offset starts at the first sample (firmware alike)
    k = 0
    segments: list[tuple[int, int, _Awake]] = []
    while k < n:
        c, prev, cu, prev_u, j = _asleep(
            raw[k:], None if raw_u is None else raw_u[k:], off, off_u, alpha, cal.wakeup.threshold_g
        )
        if j is None:
            corr[k:] = c
            if corr_u is not None:
                corr_u[k:] = cu
            break
        w = k + j
        corr[k : w + 1] = c[: j + 1]
        off = prev[j]
        corr[w:] = raw[w:] - off  # provisional: the offset stays frozen while awake
        if corr_u is not None:
            corr_u[k : w + 1] = cu[: j + 1]
            off_u = prev_u[j]
            corr_u[w:] = raw_u[w:] - off_u
        if first_wake is None:
            first_wake = w
        seg_g = curve_length_segments_g(corr, fs, cal.guard.kappa_g_per_ms)
        m = _Awake(corr, w, cal, th, fs, seg_g, corr_u, u_valid)
        any_path = np.zeros(n - w, dtype=bool)
        for cnd in m.cond.values():
            any_path |= cnd
        # reset (only matters if nothing fires first)
        quiet = np.abs(moving_average(corr, n_mwa, causal=True)[w:]) < cal.wakeup.quiet_g
        run = trailing_sum(quiet.astype(float), quiet_n) >= quiet_n
        r_quiet = _first(run)
        r = min(max_awake - 1, r_quiet if r_quiet is not None else n) + w
        r = min(r, n - 1)
        segments.append((w, r, m))
        armed = _safing(corr, fs, cal)
        ok = any_path & armed[w:] & ~m.blocked & valid[w:]
        f = _first(ok, 0, r - w + 1)
        if f is not None:
            fire = w + f
            wake_fire = w
            awake[w:] = True
            events.append((w, n - 1))
            break
        awake[w : r + 1] = True
        events.append((w, r))
        k = r + 1
    armed = _safing(corr, fs, cal)
    # traces and per-path first crossings over the awake stretches
    for w, r, m in segments:
        end = n if (fire is not None and w == wake_fire) else r + 1
        sl = slice(w, end)
        ln = end - w
        traces["dv_kmh"][sl] = m.dv_kmh[:ln]
        traces["d_mm"][sl] = m.d[:ln] * 1000.0
        for name in path_traces:
            traces[name][sl] = m.path_traces[name][:ln]
        traces["guard_excess_g"][sl] = m.guard_excess[:ln]
        traces["guard_limit_g"][sl] = m.guard_limit[:ln]
        for p in paths:
            hit = _first(m.cond[p], 0, ln)
            if hit is not None and paths[p] is None:
                paths[p] = w + hit
    stages: dict[str, int | None] = {s: None for s in STAGES}
    if fire is not None:
        stages["first"] = fire
        m = next(mm for ww, _, mm in segments if ww == wake_fire)
        w = wake_fire
        win = cal.samples(cal.stages.stage2_window_ms)
        s2 = _first(m.dv_kmh >= cal.stages.stage2_dv_kmh, fire - w, fire - w + win + 1)
        stages["second"] = None if s2 is None else w + s2
    if belted:
        for w, r, m in segments:
            end = n if (fire is not None and w == wake_fire) else r + 1
            ok = (m.dv_kmh >= cal.stages.pretensioner_dv_kmh) & armed[w:] & ~m.blocked & valid[w:]
            pt = _first(ok, 0, end - w)
            cand = [
                x
                for x in (None if pt is None else w + pt, fire if w == wake_fire else None)
                if x is not None
            ]
            if cand:
                stages["pretensioner"] = min(cand)
                break
    traces["corr_g"] = corr
    if corr_u is not None:
        traces["corr_u_g"] = corr_u
    traces["armed"] = armed.astype(float)
    traces["awake"] = awake.astype(float)
    return Decision(
        fs_hz=fs,
        t0_index=t0_index,
        belted=belted,
        fire_index=fire,
        wake_index=wake_fire if wake_fire is not None else first_wake,
        stages=stages,
        paths=paths,
        safing_index=_first(armed),
        events=events,
        traces=traces,
    )


def _safing(corr: np.ndarray, fs: float, cal: Calibration) -> np.ndarray:
    s = lindley((corr - cal.safing.bias_g) * G0 / fs) * 3.6
    hit = (s >= cal.safing.dv_kmh).astype(float)
    return trailing_sum(hit, cal.samples(cal.safing.dwell_ms)) > 0


def discriminate_sampled(sp: SampledPulse, cal: Calibration, belted: bool = False) -> Decision:
    """The decision on what the module sampled (with its upfront satellite, if it has one)."""
    up = sp.upfront
    return discriminate(
        sp.accel_g,
        sp.fs_hz,
        cal,
        belted,
        sp.t0_index,
        valid=~sp.clipped[0],
        upfront_g=None if up is None else up.accel_g[0],
        upfront_valid=None if up is None else ~up.clipped[0],
    )


def discriminate_pulse(
    pulse: Pulse, cal: Calibration, belted: bool = False, model: AccelerometerModel | None = None
) -> Decision:
    """The sensor model at the calibration's module rate, then the decision."""
    return discriminate_sampled(sample(pulse, model or module_model(cal)), cal, belted)
