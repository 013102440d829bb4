"""Soft-then-stiff path (``sensing.stiffening``): a sustained plateau, then a sharp rise.

Three rings, all running continuously from power-up with zeros in them:

* ``avg``: the last ``n_avg`` corrected samples (AU); ``m = c_div(sum, n_avg)``;
* ``hist``: the last ``n_gap + n_plateau`` values of ``m``; the plateau level is the minimum of
  those aged ``n_gap .. n_gap + n_plateau - 1`` samples: a scan of the window at every awake
  sample, as a module would do it (22 compares at the default 11 ms; a monotonic deque would
  cost more code than it saves);
* ``short``: the last ``n_short`` corrected samples; ``s = c_div(sum, n_short)``.

Where the upfront satellite judges (the engine sets ``satellite_ok`` every sample: fitted, no
latched fault, the UFS path on) the path also asks ``stiff - newest >= rise_thr``, ``newest`` being the plateau
window's newest mean (the ``hist`` entry ``n_gap`` samples old): a step, not a ramp.

**Rough-road gate** (``sensing.stiffening.ROUGH_MS``): the path does not decide an event
that began with the corrected sample swinging about its own slow mean: ``slow += round_shift(a
<< 8 - slow, slow_shift)``, ``act += round_shift(|a << 8 - slow| - act, act_shift)`` every sample
(Q8 AU), ``act`` taken at the wake-up, against ``sts_rough_limit_q8``. A rough road of 4 g rms
met the plateau and the stiff level on its swings; the library crashes this path decides come
with a quarter of the limit or less (with the sweep's noise).
A rough road that starts at full strength out of rest wakes the module before the activity has
built up; a test of the event holds most of it: a delta-V since the wake-up short of half the
absolute integral (``dv < abs_sum >> ONE_SIDED_SHIFT``, 1; ``abs_sum`` saturates at 2**31 - 1
as ``dv`` does). ``held`` (the trace's ``sts_held``) says which holds the event, 0 none.

All values are AU in 32 bits (a window sum of +/-2**20 AU samples fits for windows below 2**11
samples, which the calibration's ranges guarantee at module rates up to 20 kHz).
"""

from __future__ import annotations

from sensing.stiffening import HELD_ACTIVITY, HELD_SWUNG_BACK, ONE_SIDED_SHIFT

from ..fixedpoint import INT32_MAX
from ..intcal import IntCalibration


class StsPath:
    name = "sts"
    reads_satellite_health = True  # the engine keeps ``satellite_ok`` current

    def __init__(self, ic: IntCalibration) -> None:
        self.enabled = ic.sts_on
        self.n_avg = ic.sts_avg_n
        self.n_plateau = ic.sts_plateau_n
        self.n_gap = ic.sts_gap_n
        self.n_short = ic.sts_short_n
        self.plateau_thr = ic.sts_plateau_au
        self.stiff_thr = ic.sts_stiff_au
        self.max_dv = ic.sts_max_dv_acc
        self.rise_thr = ic.sts_rise_au
        self.satellite_ok = False
        self.avg = [0] * self.n_avg
        self.avg_idx = 0
        self.avg_sum = 0
        self.n_hist = self.n_gap + self.n_plateau
        self.hist = [0] * self.n_hist
        self.hist_idx = 0  # where the newest m was written
        self.short = [0] * self.n_short
        self.short_idx = 0
        self.short_sum = 0
        self.stiff = 0
        # the rough-road gate (``sensing.stiffening.ROUGH_MS``): the activity before the wake-up
        self._slow_shift, self._act_shift = ic.sts_rough_slow_shift, ic.sts_rough_shift
        self._slow_half = 1 << (self._slow_shift - 1)
        self._act_half = 1 << (self._act_shift - 1)
        self.rough_limit = ic.sts_rough_limit_q8
        self.slow_q8 = 0
        self.activity_q8 = 0
        self.activity_at_wake = 0
        self.abs_sum = 0
        # why the gate holds the event (the trace's sts_held: sensing.stiffening.HELD_*), 0 open
        self.held_at_wake = 0
        self.held = 0

    def reset(self) -> None:
        """At the wake-up (before its sample is pushed): the activity that led to it; the
        absolute integral starts. The windows run on, continuously."""
        self.activity_at_wake = act = self.activity_q8
        self.held_at_wake = HELD_ACTIVITY if act >= self.rough_limit else 0
        self.abs_sum = 0

    def push(self, a: int) -> None:
        i = self.avg_idx
        self.avg_sum = avg_sum = self.avg_sum + a - self.avg[i]
        self.avg[i] = a
        self.avg_idx = i + 1 if i + 1 < self.n_avg else 0
        i = self.hist_idx + 1 if self.hist_idx + 1 < self.n_hist else 0
        self.hist_idx = i
        n = self.n_avg  # c_div inlined (n > 0): truncation toward zero
        self.hist[i] = avg_sum // n if avg_sum >= 0 else -(-avg_sum // n)
        i = self.short_idx
        self.short_sum = short_sum = self.short_sum + a - self.short[i]
        self.short[i] = a
        self.short_idx = i + 1 if i + 1 < self.n_short else 0
        n = self.n_short
        self.stiff = short_sum // n if short_sum >= 0 else -(-short_sum // n)
        # the rough-road activity: |a - its slow mean|, smoothed (round_shift written out)
        a8 = a << 8
        slow = self.slow_q8 = self.slow_q8 + (
            (a8 - self.slow_q8 + self._slow_half) >> self._slow_shift
        )
        dev = a8 - slow if a8 >= slow else slow - a8
        self.activity_q8 += (dev - self.activity_q8 + self._act_half) >> self._act_shift

    def plateau_level(self) -> int:
        """Minimum of the plateau window (evaluated when awake: only then is it used)."""
        # the ring holds exactly n_gap + n_plateau values: the plateau window is every entry
        # except the n_gap newest, at indices i - n_gap + 1 .. i (mod n_hist)
        h, i, n_gap, n_hist = self.hist, self.hist_idx, self.n_gap, self.n_hist
        lo = i - n_gap + 1
        if n_gap == 0:
            return min(h)
        if lo > 0:
            return min(min(h[:lo]), min(h[i + 1 :])) if i + 1 < n_hist else min(h[:lo])
        if lo == 0:
            return min(h[i + 1 :])
        return min(h[i + 1 : n_hist + lo])

    def newest(self) -> int:
        """The plateau window's newest mean (``n_gap`` samples old)."""
        j = self.hist_idx - self.n_gap
        return self.hist[j + self.n_hist if j < 0 else j]

    def rise(self) -> int:
        """The short mean's rise over the plateau window's newest mean (AU, 32-bit safe: both
        are means of 20-bit samples)."""
        return self.stiff - self.newest()

    @property
    def value(self) -> int:
        return self.stiff

    def step(self, a: int, dv: int, d: int) -> bool:
        v = self.abs_sum + (a if a >= 0 else -a)  # every awake sample, as dv
        self.abs_sum = abs_sum = v if v <= INT32_MAX else INT32_MAX
        # the event began on a rough road, or its velocity swung back (a vibration, not a crash)
        held = self.held_at_wake
        if held == 0 and dv < abs_sum >> ONE_SIDED_SHIFT:
            held = HELD_SWUNG_BACK
        self.held = held
        # the plateau scan only where it can decide (the trace asks for it on every awake sample)
        if held or not (self.enabled and self.stiff >= self.stiff_thr and dv < self.max_dv):
            return False
        if self.satellite_ok and self.rise() < self.rise_thr:
            return False
        return self.plateau_level() >= self.plateau_thr
