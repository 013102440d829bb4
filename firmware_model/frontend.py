"""Sensor front end: offset tracking while asleep, clipping flags, plausibility faults.

Per channel and sample (``measure``, then ``track`` while the algorithm sleeps)::

    a = (raw << 8) - round_shift(off_q16, 8)                       corrected sample, AU
    off_q16 += round_shift((raw << 16) - off_q16, off_shift)       asleep only (alpha = 2**-shift),
                                                                   not on a frontal X sample at or
                                                                   below -wake (the engine's call)
    off_q16 = raw << 16 at the first present sample after power-up (the module's start-up offset)

Faults (latched until power-up; a faulted channel is never fired on):

* ``saturation``: ``sat_n`` consecutive samples on a rail (includes open/short to a supply);
* ``stuck``: ``stuck_n`` identical samples while awake with |a| >= the quiet level (a real
  accelerometer in a crash is never constant; at rest it may be, so that is not flagged);
* ``offset`` (X only, latched by the frontal engine, not here): the corrected X's mean over
  about 4 s beyond 1 g before a fire (``firmware_model.intcal.X_MEAN_S``);
* ``timeout``: ``missing_n`` consecutive missing samples (two sample periods by default), or a
  loss rate the leaky bucket catches: +``MISS_UP`` per missing sample, -1 per present one (floor
  0), fault at ``MISS_LIMIT``: a sustained loss rate above 1/(MISS_UP + 1) = 11 % faults (every
  other sample lost: after 3 losses, 2.5 ms at 2 kHz; one in four: within 8 ms), one in ten never
  does. It must be fast: the integrals hold the repeated samples, and a crash decided in 15 ms
  must not be decided on a quarter of its samples missing (v1.1 allowed 24 ms at one in four).

A sample on a rail is clipped: not trusted for a decision, though it is integrated (the best
estimate there is). A missing sample repeats the last one (zero-order hold) and is not trusted.
"""

from __future__ import annotations

from dataclasses import dataclass

from .intcal import IntCalibration


@dataclass(frozen=True)
class Fault:
    """A latched fault: its name (results, EDR, logs), its code (the trace's ``fault_x`` /
    ``fault_y`` column and the fast kernel's), its bit in the status frame's ``FaultBits``."""

    name: str
    code: int
    status_bit: int


# THE fault table (the front end's own faults; a path may declare more in its registry entry:
# firmware_model.paths.registry.FAULTS is the whole table). Bits 8..128 of FaultBits belong to
# the node (y channel, CRC, counter, timeout, stream).
FRONTEND_FAULTS = (
    Fault("saturation", 1, 1),
    Fault("stuck", 2, 2),
    Fault("timeout", 3, 4),
    # latched by the frontal engine on X alone (``firmware_model.intcal.X_MEAN_S``): an offset
    # the tracker cannot follow. FaultBits has no bit left; one X fault latches per power-up,
    # so bits 0-2 hold it as a code and 3 (saturation and stuck together) cannot be a mix
    Fault("offset", 4, 3),
)
FAULT_CODES = {f.name: f.code for f in FRONTEND_FAULTS}
MISS_UP, MISS_LIMIT = 8, 16


class FrontEnd:
    """One channel's front end; ``channel`` "u" is the upfront satellite (its own ADC range
    and quiet level in its own AU; the same offset tracker and fault tests)."""

    def __init__(
        self,
        ic: IntCalibration,
        channel: str,
        limits: tuple[int, int, int] | None = None,
        sat_n: int | None = None,
        stuck_n: int | None = None,
    ) -> None:
        self.channel = channel
        if limits is not None:  # another sensor (the lateral module's): (cmin, cmax, quiet_au)
            self.cmin, self.cmax, self.quiet_au = limits
        elif channel == "u":
            self.cmin, self.cmax = ic.u_counts_min, ic.u_counts_max
            self.quiet_au = ic.u_quiet_au
        else:
            self.cmin, self.cmax = ic.counts_min, ic.counts_max
            self.quiet_au = ic.quiet_au
        self.shift = ic.off_shift
        self._half = 1 << (self.shift - 1)  # the tracker's rounding (shift >= 2: the schema)
        # a gyro on its rail is still reading a roll: its fault needs a longer run (``sat_n``)
        self.sat_n = ic.sat_n if sat_n is None else sat_n
        self.stuck_n = ic.stuck_n if stuck_n is None else stuck_n
        self.missing_n = ic.missing_n
        self.off_q16 = 0
        self.last_raw = 0
        self.powered = False  # the offset starts at the first sample after power-up
        self.rail_run = self.stuck_run = self.missing_run = self.miss_score = 0
        self.fault: str | None = None
        self.fault_index: int | None = None
        self.clipped = False
        # powered, and every counter at rest (not clipped, no rail, missing or stuck run, no
        # miss score): a present sample inside the rails then changes none of them, and
        # ``measure`` takes its short way (most samples of every channel)
        self.steady = False

    def _set_fault(self, name: str, k: int) -> None:
        if self.fault is None:
            self.fault, self.fault_index = name, k

    def latch(self, name: str, k: int) -> None:
        """Latch a fault a caller's own plausibility test found (the first one stays)."""
        self._set_fault(name, k)

    def measure(self, raw: int, present: bool, awake: bool, k: int) -> tuple[int, bool]:
        """Corrected sample (AU) and whether it may be used for a decision."""
        # the short way: what ``_measure`` does for a steady channel's present sample inside
        # the rails that the stuck test does not count (the long way does the counting)
        if present and self.steady and self.cmin < raw < self.cmax:
            a = (raw << 8) - ((self.off_q16 + 128) >> 8)
            if not (awake and raw == self.last_raw and abs(a) >= self.quiet_au):
                self.last_raw = raw
                return a, self.fault is None
        return self._measure(raw, present, awake, k)

    def _measure(self, raw: int, present: bool, awake: bool, k: int) -> tuple[int, bool]:
        if not present:
            self.missing_run += 1
            self.miss_score += MISS_UP
            if self.missing_run >= self.missing_n or self.miss_score >= MISS_LIMIT:
                self._set_fault("timeout", k)
            raw = self.last_raw
            self.clipped = False
        else:
            if not self.powered:
                self.off_q16 = raw << 16
                self.powered = True
            # the counters are written only when they change: this runs for every channel and
            # sample, and most samples change none of them
            if self.missing_run:
                self.missing_run = 0
            if self.miss_score > 0:
                self.miss_score -= 1
            if raw <= self.cmin or raw >= self.cmax:
                self.clipped = True
                self.rail_run += 1
                if self.rail_run >= self.sat_n:
                    self._set_fault("saturation", k)
            else:
                if self.clipped:
                    self.clipped = False
                if self.rail_run:
                    self.rail_run = 0
        # round_shift(off_q16, 8) written out
        a = (raw << 8) - ((self.off_q16 + 128) >> 8)
        if present and awake and raw == self.last_raw and abs(a) >= self.quiet_au:
            self.stuck_run += 1
            if self.stuck_run >= self.stuck_n:
                self._set_fault("stuck", k)
        elif self.stuck_run:
            self.stuck_run = 0
        self.last_raw = raw
        self.steady = (
            self.powered
            and not self.clipped
            and not (self.rail_run or self.missing_run or self.miss_score or self.stuck_run)
        )
        return a, present and not self.clipped and self.fault is None

    def track(self) -> None:
        """Offset tracker step (asleep only), on the sample just measured."""
        track_all((self,))


def track_all(front_ends: tuple[FrontEnd, ...]) -> None:
    """The offset tracker step of each front end, in one call (the engines track two to seven
    channels a sample: a method call each was a tenth of the lateral engine's time)."""
    for fe in front_ends:
        # round_shift((raw << 16) - off_q16, shift), written out (every channel, asleep)
        fe.off_q16 += ((fe.last_raw << 16) - fe.off_q16 + fe._half) >> fe.shift
