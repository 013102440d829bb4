"""The event data recorder, fed by the same samples as the algorithm (integer arithmetic).

49 CFR Part 563 rules as implemented (sample counts at the module rate):

* time zero: the algorithm's wake-up, or (when the algorithm is asleep for a deceleration the
  other way, a rear impact, or already awake, e.g. latched after a deployment) the first sample
  at which the longitudinal delta-V over the last 20 ms exceeds 0.8 km/h in magnitude;
* trigger: longitudinal delta-V of 8 km/h or more in magnitude within 150 ms of time zero, or a
  deployment. An event that never triggers is not recorded. The maximum delta-V is the largest
  in magnitude, signed (a rear impact's is negative: it was recorded as a frontal +26-89 km/h
  event, the positive-only rules reading the offset tracker's error; helper 39);
* end of event: the resultant delta-V over the last 20 ms is <= 0.8 km/h; the delta-V table (every
  10 ms, 0-250 ms) is kept up to end of event + 30 ms or 250 ms, whichever comes first, and marked
  not recorded beyond; maximum delta-V and its time over 0-300 ms or 0 to end of event + 30 ms,
  whichever is shorter (Table III);
* an X channel with the offset fault (the engine's plausibility mean, ``intcal.X_MEAN_S``) or
  the stuck fault starts no event by these rules (the lateral module's may; a capture under
  way goes on and records the fault);
* a wake-up within the 300 ms capture belongs to the same event; events that begin <= 5 s after
  the previous one are numbered 2, 3, ... with the time from event 1;
* pre-crash: vehicle speed, accelerator, service brake every 500 ms from -5.0 to 0 s (11
  points) or, ``precrash="2024"``, every 100 ms over 20 s (201 points); belt status and warning
  lamp at -1.0 s; ignition cycles at the crash (and at download, added by the reader);
* UN R160 option: longitudinal acceleration at 500 Hz over 0-250 ms, +/-50 g, 1 g resolution;
* sensing: the upfront satellite's status during the event (not fitted, healthy, or faulted with
  its fault: a fault latched at any sample of the capture makes it faulted) and the time the
  UFS path's condition was first met, from time zero, beside the stage times;
* the lateral module (when it is fitted: ``sample(eng, lat)``): its time-zero and trigger
  rules, lateral deployment times, roll direction, channel faults and the vehicle roll angle
  (``firmware_model.edr.lateral``). A lateral deployment after the 300 ms capture of another
  event starts an event of its own (time zero: the deployment), numbered 2, 3, ... when it
  begins within 5 s: a frontal crash followed by a rollover gives a two-event record.

Capture rules (``choose_slot``): three slots; a deployment event is locked and never overwritten;
at most two non-deployment events are kept, a newer one overwriting the oldest unlocked record;
an event that finds every slot locked is not stored and counted in the image header
(``events_not_recorded_full``); a record stored by overwriting carries ``FLAG_MEMORY_FULL``.
A record is written when the event triggers (``complete`` clear) and again at the end of the
capture (``complete`` set), so a power loss in between leaves an honest incomplete record.
"""

from __future__ import annotations

from collections import deque
from math import isqrt

from sensing.calibration import Calibration

from ..engine import upfront_status
from ..errors import EdrStorageError
from ..fixedpoint import c_div, sat32
from ..intcal import to_int_calibration
from ..paths.registry import fault_code, fault_status_bit
from .lateral import LateralTrack
from .record import (
    DV_POINTS,
    FLAG_COMPLETE,
    FLAG_DEPLOYMENT,
    FLAG_LOCKED,
    FLAG_MEMORY_FULL,
    FLAG_MULTI,
    FLAG_R160,
    NO_TIME,
    R160_POINTS,
    ROLL_POINTS,
    SPEED_NOT_AVAILABLE,
    SPEED_NOT_AVAILABLE_KMH,
    T0_LONG_DV,
    T0_WAKE,
    UPFRONT_STATES,
    EventRecord,
)
from .storage import SLOTS, EdrStore

Y_FAULT_BIT = 8  # a fault of the lateral channel, whatever it is (ACU_STATUS FaultBits)
X_NOT_A_CRASH = ("offset", "stuck")  # X faults after which X's data start no event
X_FAULT_MASK = 7  # FaultBits 0-2: the X channel's latched fault (the fault table's status bits)


def fault_bits(fault_x: str | None, fault_y: str | None) -> int:
    """The record's fault byte: the status frame's FaultBits layout, from the one fault table
    (``firmware_model.paths.registry``): the X channel's fault bit, and bit 3 for a Y fault."""
    return fault_status_bit(fault_x) | (Y_FAULT_BIT if fault_y else 0)


def decode_fault_bits(bits: int) -> list[str]:
    """Names of the faults in a record's fault byte."""
    from ..paths.registry import faults

    # bits 0-2 hold the X fault as a code (one latches per power-up; 3 is the offset fault)
    x = bits & X_FAULT_MASK
    out = [f"x {f.name}" for f in faults() if x and f.status_bit == x]
    if x and not out:
        out.append(f"x fault code {x}")
    if bits & Y_FAULT_BIT:
        out.append("y fault")
    return out


def choose_slot(slots, deployment: bool) -> tuple[int | None, bool]:
    """(slot to write, whether an unlocked record is overwritten). None when memory is full."""
    unlocked = [
        (s.record.event_id, i)
        for i, s in enumerate(slots)
        if s.record is not None and not s.record.has(FLAG_LOCKED)
    ]
    free = [i for i, s in enumerate(slots) if s.record is None]
    if free and (deployment or len(unlocked) < 2):
        return free[0], False
    if unlocked:
        return min(unlocked)[1], True
    return None, False


class Recorder:
    def __init__(
        self, store: EdrStore, cal: Calibration, r160: bool = False, precrash: str = "part563"
    ) -> None:
        self.store = store
        ic = to_int_calibration(cal)
        self.ic = ic
        fs = ic.fs_hz
        ms = lambda v: int(round(v * fs / 1000.0))  # noqa: E731 (load time, not per sample)
        self.n10, self.n20, self.n30 = ms(10), ms(20), ms(30)
        self.n150, self.n300, self.n5s = ms(150), ms(300), ms(5000)
        kmh = lambda v: int(round(v / 3.6 / ic.u_dv_mps))  # noqa: E731
        self.trig_acc, self.end_acc = kmh(8.0), kmh(0.8)
        # dv_acc -> 0.1 km/h: multiply by a Q28 factor (about 10846 at 2 kHz, 12 bit: relative
        # error 5e-5; Q16 would be 3, 13 % off) and shift by 28 with rounding; 64-bit product
        self.dv_q28 = int(round(ic.u_dv_mps * 3.6 * 10 * (1 << 28)))
        self.au_per_g = int(round(1.0 / ic.au_g))
        self.r160 = r160
        # the R160 points are every n-th sample: 500 Hz exactly only at a multiple of 500 Hz
        # (it was every 4th whatever the rate: 1 kHz data over 0-125 ms at 4 kHz, said 500 Hz)
        self.r160_every = int(round(fs / 500.0))
        if r160 and abs(fs - 500.0 * self.r160_every) > 1e-9:
            raise EdrStorageError(
                f"UN R160 recording needs a module rate that is a multiple of 500 Hz (its points "
                f"are 500 Hz samples); the calibration's module.fs_hz is {fs:g} Hz"
            )
        if precrash == "2024":
            self.pre_period, self.pre_n = ms(100), 201
        else:
            self.pre_period, self.pre_n = ms(500), 11
        self.pre_ms = int(round(self.pre_period * 1000 / fs))
        # history the pre-crash buffer needs: its span plus the -1.0 s belt/lamp point
        self.history_s = (self.pre_n - 1) * self.pre_ms / 1000.0 + 1.0
        self.ring: deque = deque(maxlen=self.pre_n + int(round(1000 / self.pre_ms)) + 1)
        self.vehicle = {
            "VehicleSpeed": SPEED_NOT_AVAILABLE_KMH,  # until a VEHICLE_STATE frame says
            "Accelerator": 0.0,
            "ServiceBrake": 0,
            "BeltDriver": 0,
            "BeltPassenger": 0,
            "IgnitionCycle": 0,
        }
        self.cap: dict | None = None
        self.event_starts: list[int] = []
        self.win = [0] * self.n20  # last 20 ms of samples, for the 0.8 km/h time-zero rule
        self.win_i = 0
        self.win_sum = 0
        self.k = 0
        self.lateral = LateralTrack(ms(5), ms(100), self.end_acc)
        # records of ended captures still taking roll-angle points (up to +6.0 s)
        self.roll_tails: list[dict] = []

    # ---- inputs ------------------------------------------------------------------------------
    def vehicle_frame(self, k: int, decoded: dict) -> None:
        self.vehicle = dict(decoded)

    def _dv_dkmh(self, dv_acc: int) -> int:
        return max(-32767, min(32767, (dv_acc * self.dv_q28 + (1 << 27)) >> 28))

    def sample(self, eng, lat=None) -> None:
        """Called once after every firmware step (``eng`` is the ReferenceEngine; ``lat`` the
        LateralEngine of a module with the lateral module, stepped on the same sample)."""
        k = eng.k - 1
        self.k = k
        a_y, lat_cause = eng.last_a_y, None
        if lat is not None:
            a_lat, lat_cause = self.lateral.observe(k, lat)
            a_y = a_y if a_lat is None else a_lat
            self._roll_tails(k, lat)
        if k % self.pre_period == 0:
            v = self.vehicle
            lamp = int(
                bool(eng.fe_x.fault or eng.fe_y.fault or (eng.upfront_fitted and eng.fe_u.fault))
                or (lat is not None and any(lat.fitted[c] and f.fault for c, f in lat.fe.items()))
            )
            self.ring.append(
                (
                    min(SPEED_NOT_AVAILABLE, int(round(v["VehicleSpeed"] * 100))),
                    int(round(v["Accelerator"] * 2)),
                    int(v["ServiceBrake"]),
                    int(v["BeltDriver"]),
                    int(v["BeltPassenger"]),
                    lamp,
                    int(v["IgnitionCycle"]),
                )
            )
        self.win_sum += eng.last_a - self.win[self.win_i]
        self.win[self.win_i] = eng.last_a
        self.win_i = self.win_i + 1 if self.win_i + 1 < self.n20 else 0
        cap = self.cap
        if cap is None:
            # an X the engine found offset (``intcal.X_MEAN_S``) or stuck starts no event: its
            # wake-ups and its delta-V are the offset's or the frozen value's (a 2 g step
            # recorded a +21 km/h event every 300 ms, each overwriting the oldest unlocked record)
            x_ok = eng.fe_x.fault not in X_NOT_A_CRASH
            if eng.wake_k == k and x_ok:
                cause = T0_WAKE
            elif x_ok and abs(self.win_sum) > self.end_acc:  # either sign: a rear impact too
                cause = T0_LONG_DV
            elif lat_cause is not None:
                cause = lat_cause
            else:
                return
            cap = self._start(k, eng, cause, lat)
        j = k - cap["t0"]
        faults = (eng.fe_x.fault, eng.fe_y.fault)  # latched: the bits change only with them
        if faults != cap["fault_src"]:  # the diagnostic codes active during the event
            cap["fault_src"] = faults
            cap["faults"] |= fault_bits(*faults)
        rec = cap["rec"]
        u_fault = eng.fe_u.fault if eng.upfront_fitted else None
        if u_fault is not None and rec.upfront_fault == 0:  # latched: the first one stays
            rec.upfront_fault = fault_code(u_fault)
        state = UPFRONT_STATES.index(upfront_status(eng.upfront_fitted, u_fault))
        rec.upfront = max(rec.upfront, state)  # faulted once during the event: faulted
        cap["dv"] = sat32(cap["dv"] + eng.last_a)
        cap["dv_y"] = sat32(cap["dv_y"] + a_y)
        hist = cap["hist"]
        hist.append((cap["dv"], cap["dv_y"]))
        if cap["end"] is None and j >= self.n20:
            dx = cap["dv"] - hist[0][0]
            dy = cap["dv_y"] - hist[0][1]
            if isqrt(dx * dx + dy * dy) <= self.end_acc:
                cap["end"] = j
        if j % self.n10 == 0 and j // self.n10 < DV_POINTS:
            i = j // self.n10
            if cap["end"] is None or j <= cap["end"] + self.n30:
                rec.dv_long_dkmh[i] = self._dv_dkmh(cap["dv"])
                rec.dv_lat_dkmh[i] = self._dv_dkmh(cap["dv_y"])
        # Table III: the maximum over 0-300 ms or 0 to end of event + 30 ms, whichever is
        # shorter (a dolly rollover's second lateral impulse at 100-286 ms was recorded as its
        # maximum, 32.3 km/h at 286 ms, past a delta-V table that stopped at 70 ms; helper 32)
        if j <= self.n300 and (cap["end"] is None or j <= cap["end"] + self.n30):
            if abs(cap["dv"]) > abs(cap["max"]):  # signed: a rear impact's is negative
                cap["max"], rec.t_max_dv_long = cap["dv"], j
            if abs(cap["dv_y"]) > abs(cap["max_y"]):
                cap["max_y"], rec.t_max_dv_lat = cap["dv_y"], j
        if self.r160 and j % self.r160_every == 0 and j // self.r160_every < R160_POINTS:
            rec.r160_accel_g.append(self._r160_g(eng.last_a))
            rec.r160_lat_g.append(self._r160_g(a_y))  # the lateral delta-V's acceleration
        for attr, idx in (
            ("t_first", eng.fired_k),
            ("t_second", eng.second_k),
            ("t_pretensioner", eng.pret_k),
            ("t_ufs", self._ufs_k(eng)),
        ):
            if idx >= cap["t0"] and getattr(rec, attr) == NO_TIME:
                setattr(rec, attr, idx - cap["t0"])
        deployed = eng.fired_k >= cap["t0"]
        dv_trig = abs(cap["dv"]) >= self.trig_acc
        if lat is not None:
            self.lateral.update(rec, cap["t0"], lat)
            self.lateral.roll_point(rec, cap["t0"], k, lat)
            deployed = deployed or self.lateral.deployed_since(lat, cap["t0"])
            dv_trig = dv_trig or abs(cap["dv_y"]) >= self.trig_acc  # lateral too (recorded)
        if not cap["triggered"] and ((j <= self.n150 and dv_trig) or deployed):
            cap["triggered"] = True
            self._commit(cap, deployed, complete=False)
        elif cap["triggered"] and deployed and not rec.has(FLAG_DEPLOYMENT):
            self._commit(cap, True, complete=False)  # a later deployment locks the event's record
        if j >= self.n300:
            if cap["triggered"]:
                self._commit(cap, deployed, complete=True)
                if rec.roll_ddeg and cap["slot"] is not None and len(rec.roll_ddeg) < ROLL_POINTS:
                    self.roll_tails.append(cap)  # the roll angle goes on to +6.0 s
            self.cap = None

    def _roll_tails(self, k: int, lat) -> None:
        """Roll points of ended captures; a record is rewritten once its last one is in."""
        for cap in list(self.roll_tails):
            if self.lateral.roll_point(cap["rec"], cap["t0"], k, lat):
                self.roll_tails.remove(cap)
                self._rewrite(cap)

    def _rewrite(self, cap: dict) -> None:
        """A roll tail's final write, unless a newer event took the (unlocked) slot since: the
        capture rules let it, and its record must never be overwritten by an older one."""
        rec: EventRecord = cap["rec"]
        held = self.store.slots()[cap["slot"]].record
        if held is not None and held.event_id == rec.event_id:
            self.store.write_record(cap["slot"], rec)

    def _r160_g(self, a: int) -> int:
        """AU to R160's 1 g resolution: rounded half away from zero (C division), +/-50 g."""
        g = c_div(a + (self.au_per_g // 2 if a >= 0 else -(self.au_per_g // 2)), self.au_per_g)
        return max(-50, min(50, g))

    @staticmethod
    def _ufs_k(eng) -> int:
        """The sample at which the UFS path's condition was first met (-1: not, or no path)."""
        for e, k in zip(eng.entries, eng.path_k, strict=True):
            if e.name == "ufs":
                return k
        return -1

    # ---- event life ------------------------------------------------------------------------------
    def _start(self, k: int, eng, cause: int = T0_WAKE, lat=None) -> dict:
        rec = EventRecord(
            wake_sample=k, fs_hz=int(self.ic.fs_hz), precrash_period_ms=self.pre_ms, t0_cause=cause
        )
        if lat is not None:
            self.lateral.start(rec, k, lat)
        if self.r160:
            rec.flags |= FLAG_R160
        ring = list(self.ring)
        pre = ring[-self.pre_n :]
        rec.precrash_speed = [p[0] for p in pre]
        rec.precrash_accel = [p[1] for p in pre]
        rec.precrash_brake = [p[2] for p in pre]
        back = int(round(1000 / self.pre_ms))  # -1.0 s
        at_minus_1 = (
            ring[-1 - back] if len(ring) > back else (ring[0] if ring else (0, 0, 0, 0, 0, 0, 0))
        )
        rec.belt_driver, rec.belt_passenger, rec.warning_lamp = (
            at_minus_1[3],
            at_minus_1[4],
            at_minus_1[5],
        )
        rec.ignition_at_crash = ring[-1][6] if ring else 0
        recent = [s for s in self.event_starts if k - s <= self.n5s]
        if recent:
            rec.event_number = len(recent) + 1
            rec.t_from_event1_ms = min(
                NO_TIME - 1, int(round((k - recent[0]) * 1000 / self.ic.fs_hz))
            )
            rec.flags |= FLAG_MULTI
        self.event_starts = [*recent, k]
        self.cap = {
            "t0": k,
            "dv": 0,
            "dv_y": 0,
            "max": 0,
            "max_y": 0,
            "end": None,
            "triggered": False,
            "rec": rec,
            "slot": None,
            "no_room": False,
            "faults": 0,
            "fault_src": (None, None),
            "hist": deque(maxlen=self.n20 + 1),
        }
        self.cap["hist"].append((0, 0))
        return self.cap

    def _commit(self, cap: dict, deployed: bool, complete: bool) -> None:
        rec: EventRecord = cap["rec"]
        rec.max_dv_long_dkmh = self._dv_dkmh(cap["max"])
        rec.max_dv_lat_dkmh = self._dv_dkmh(cap["max_y"])
        rec.fault_bits = cap["faults"]
        if deployed:
            rec.flags |= FLAG_DEPLOYMENT | FLAG_LOCKED
        if complete:
            rec.flags |= FLAG_COMPLETE
        store = self.store
        if cap["slot"] is None and not cap["no_room"]:
            h = store.header()
            h.events_seen += 1
            rec.event_id = h.events_seen
            slot, overwrote = choose_slot(store.slots(), deployed)
            if slot is None:
                cap["no_room"] = True
                h.events_not_recorded_full += 1
                store.write_header(h)
                return
            if overwrote:
                rec.flags |= FLAG_MEMORY_FULL
            cap["slot"] = slot
            store.write_header(h)
        elif cap["slot"] is None and cap["no_room"] and deployed:
            # a non-deployment event that found no room, turning into a deployment: try again
            slot, overwrote = choose_slot(store.slots(), True)
            if slot is None:
                return
            cap["slot"], cap["no_room"] = slot, False
            if overwrote:
                rec.flags |= FLAG_MEMORY_FULL
        if cap["slot"] is not None:
            store.write_record(cap["slot"], rec)

    def flush(self) -> None:
        """End of data (power down with energy reserve): finish a capture in progress."""
        cap = self.cap
        self.cap = None  # first: a failed commit must not leave a capture behind
        tails, self.roll_tails = self.roll_tails, []
        if cap is not None and cap["triggered"]:
            self._commit(cap, cap["rec"].has(FLAG_DEPLOYMENT), complete=True)
        for t in tails:  # the roll angle as far as it got
            self._rewrite(t)

    @property
    def capturing(self) -> bool:
        """An event is being captured, or a record still takes roll-angle points (the module
        must not be reset now)."""
        return self.cap is not None or bool(self.roll_tails)

    def roll_data(self, live: bool) -> None:
        """Whether the samples are the input's data (``record_pulse``: False after its end, where
        the module is fed the vehicle at rest to finish a capture): the roll angle takes points
        only from data, so a record never shows an angle held by the at-rest samples as the
        vehicle's. Captures in progress still run on them; a record taking roll points keeps
        those it has."""
        self.lateral.data_live = live

    def power_cycle(self) -> None:
        """The module restarts: a capture in progress is finished from the energy reserve, then
        everything in RAM (capture, pre-crash ring, time-zero window, event times) starts again,
        so no sample index of the old power cycle meets one of the new (the engine's sample
        count starts again at 0). The EDR memory persists."""
        self.flush()
        self.ring.clear()
        self.event_starts = []
        self.win = [0] * self.n20
        self.win_i = 0
        self.win_sum = 0
        self.k = 0
        self.lateral.reset()


__all__ = ["SLOTS", "Recorder", "choose_slot"]
