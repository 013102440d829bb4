"""The lateral event in the EDR: what the recorder takes from the lateral module (side impact and
rollover, ``firmware_model.lateral``), in integers, for ``Recorder``.

49 CFR 563 as applied to the lateral variant (the module records lateral delta-V, so the rules
"if recorded" apply):

* time zero, besides the frontal wake-up and the longitudinal 0.8 km/h in 20 ms: the first
  sample at which the lateral delta-V over the last 5 ms exceeds 0.8 km/h, the side path's
  wake-up (a satellite reaching ``side.wake_g``: the lateral algorithm is activated), or a
  lateral deployment (a non-reversible restraint: thorax bag, curtain, rollover pretensioner);
* trigger: lateral delta-V >= 8 km/h within 150 ms, or a lateral deployment (it locks the
  record as a frontal one does);
* lateral delta-V: the lateral module's central Y (its front end tracks the offset at rest only,
  where the frontal module's Y tracks it whenever the frontal algorithm sleeps, which it does
  through a side crash: that would erode the side crash's delta-V);
* recorded: the time to deploy of each lateral output from time zero, which the rollover path
  fired, the roll direction, the coded channels and those that faulted during the event, and
  the vehicle roll angle (Table II, Table III: +/-1080 deg, 10 deg resolution; stored in
  0.1 deg) at 10 Hz from -1.0 s to +6.0 s. The 10 Hz points lie on the module's own 100 ms grid
  (as the pre-crash points do): the one at "0 s" is the last grid point at or before time zero,
  ``roll_offset`` samples before it. Points after the 300 ms capture are kept by a *roll tail*
  that rewrites the record once the last point is in (or at power-down with what it has).
  Once the gyro has been on its rail (any sample since power-up), the points from then on are
  marked lower bounds (``EventRecord.roll_rail``: the module integrates the rail's value).

A frontal-only module (no lateral engine) records exactly what format 2 recorded.
"""

from __future__ import annotations

from collections import deque

from ..fixedpoint import round_shift
from ..lateral import LATERAL_OUTPUTS, LateralEngine
from ..lateral.engine import CHANNELS
from ..paths.registry import fault_code
from .record import (
    NO_TIME,
    NOT_RECORDED,
    ROLL_DIRECTIONS,
    ROLL_NO_RAIL,
    ROLL_POINTS,
    ROLL_PRE,
    T0_DEPLOYMENT,
    T0_LATERAL_DV,
    T0_SIDE_WAKE,
    EventRecord,
)

ROLL_MAX_DDEG = 10800  # Table III's +/-1080 deg
_ROLL_SHIFT = 40  # U_phi -> 0.1 deg: a Q40 factor (about 3.1e6 at 2 kHz; 64-bit product)


def _mask(names, on) -> int:
    return sum(1 << i for i, n in enumerate(names) if on(n))


class LateralTrack:
    """The recorder's view of the lateral engine: its 5 ms window, side wake-up edge and 10 Hz
    roll-angle ring (inspectable integers, as the rest of the recorder's state)."""

    def __init__(self, n5: int, n100: int, end_acc: int) -> None:
        self.n5, self.n100, self.end_acc = n5, n100, end_acc
        self._q40: tuple[float, int] | None = None  # (phi unit, Q40 factor) of the calibration
        self.reset()

    def reset(self) -> None:
        self.win = [0] * self.n5
        self.win_i = 0
        self.win_sum = 0
        self.side_awake_before = 0
        # (sample, 0.1 deg, the gyro railed at or before it) on the grid
        self.roll_ring: deque = deque(maxlen=ROLL_PRE + 1)
        # the gyro has been on its rail since power-up: the integrated angle is a lower bound
        # (the leak forgets the error only slowly, and nothing resets the angle)
        self.gyro_railed = False
        # False after the input's data end (``Recorder.roll_data``): no roll point is taken
        self.data_live = True

    # ---- per sample ----------------------------------------------------------------------
    @staticmethod
    def lateral_y_au(lat: LateralEngine) -> int:
        """The lateral module's offset-corrected central Y (AU) of the sample just stepped,
        from its front end's public state (the engine keeps no copy of it)."""
        fe = lat.fe["y"]
        return (fe.last_raw << 8) - round_shift(fe.off_q16, 8)

    def roll_ddeg(self, lat: LateralEngine) -> int:
        """The integrated roll angle in 0.1 deg (rounded; clamped to Table III's range)."""
        unit = lat.lic.phi_unit_deg
        if self._q40 is None or self._q40[0] != unit:
            self._q40 = (unit, int(round(unit * 10 * (1 << _ROLL_SHIFT))))
        d = (lat.phi * self._q40[1] + (1 << (_ROLL_SHIFT - 1))) >> _ROLL_SHIFT
        return max(-ROLL_MAX_DDEG, min(ROLL_MAX_DDEG, d))

    def observe(self, k: int, lat: LateralEngine) -> tuple[int | None, int | None]:
        """After the engines stepped sample ``k``: (the lateral delta-V's acceleration in AU,
        None without a coded Y; the time-zero cause the lateral module gives at ``k``, None)."""
        a_y = self.lateral_y_au(lat) if lat.fitted["y"] else None
        v = 0 if a_y is None else a_y
        self.win_sum += v - self.win[self.win_i]
        self.win[self.win_i] = v
        self.win_i = self.win_i + 1 if self.win_i + 1 < self.n5 else 0
        if lat.fitted["gyro"]:
            self.gyro_railed = self.gyro_railed or lat.fe["gyro"].clipped
            if k % self.n100 == 0:
                self.roll_ring.append((k, self.roll_ddeg(lat), self.gyro_railed))
        woke = lat.side_awake > 0 and self.side_awake_before == 0
        self.side_awake_before = lat.side_awake
        cause = None
        if abs(self.win_sum) > self.end_acc:
            cause = T0_LATERAL_DV
        elif woke:
            cause = T0_SIDE_WAKE
        elif any(v == k for v in lat.outputs.values()):
            cause = T0_DEPLOYMENT
        return a_y, cause

    # ---- the event's record --------------------------------------------------------------
    def start(self, rec: EventRecord, k: int, lat: LateralEngine) -> None:
        """A capture starts at ``k``: the coded channels, and the roll points up to 0 s."""
        rec.lat_fitted = _mask(CHANNELS, lambda c: lat.fitted[c])
        if not lat.fitted["gyro"]:
            return
        pre = [p for p in self.roll_ring if p[0] <= k]
        # before the ring filled (just after power-up) the early points were never sampled
        rec.roll_ddeg = [NOT_RECORDED] * (ROLL_PRE + 1 - len(pre)) + [d for _, d, _ in pre]
        railed = [i for i, p in enumerate(pre) if p[2]]
        rec.roll_rail = ROLL_PRE + 1 - len(pre) + railed[0] if railed else ROLL_NO_RAIL
        # no point yet: the grid's last point at or before time zero is still k - k % n100
        rec.roll_offset = k - pre[-1][0] if pre else k % self.n100

    @staticmethod
    def deployed_since(lat: LateralEngine, t0: int) -> bool:
        return any(v is not None and v >= t0 for v in lat.outputs.values())

    def update(self, rec: EventRecord, t0: int, lat: LateralEngine) -> None:
        """During the 300 ms capture: times to deploy, who fired, faults, direction."""
        for i, o in enumerate(LATERAL_OUTPUTS):
            idx = lat.outputs[o]
            if idx is not None and idx >= t0 and rec.t_lateral[i] == NO_TIME:
                rec.t_lateral[i] = idx - t0
                if lat.fired_by[o] == "rollover":
                    rec.lat_by_roll |= 1 << i
                elif lat.fired_by[o] == "door":
                    rec.lat_by_door |= 1 << i
        if lat.rollover_index is not None and lat.rollover_index >= t0:
            rec.roll_direction = ROLL_DIRECTIONS.index(lat.roll_direction or "none")
        for i, c in enumerate(CHANNELS):  # latched: the first fault of a channel stays
            fault = lat.fe[c].fault
            if lat.fitted[c] and fault is not None and rec.lat_faults[i] == 0:
                rec.lat_faults[i] = fault_code(fault)

    def roll_point(self, rec: EventRecord, t0: int, k: int, lat: LateralEngine) -> bool:
        """The next 10 Hz roll point when ``k`` (after time zero ``t0``: the grid point at or
        before it is the 0 s one) is on the grid; True when all are in."""
        if not rec.roll_ddeg:  # no gyro at the event's start: no roll angle recorded
            return False
        if not self.data_live:  # the record keeps what the data gave
            return True
        if k > t0 and k % self.n100 == 0 and len(rec.roll_ddeg) < ROLL_POINTS:
            rec.roll_ddeg.append(self.roll_ddeg(lat))
            if self.gyro_railed and rec.roll_rail == ROLL_NO_RAIL:
                rec.roll_rail = len(rec.roll_ddeg) - 1
        return len(rec.roll_ddeg) >= ROLL_POINTS


__all__ = ["LateralTrack"]
