"""The lateral module's reference engine: integer only, one sample per ``step``.

Per sample, in order (the fast kernel ``fast.py`` repeats it line for line)::

    front ends: a_y, a_z (central, AU), s_l, s_r (satellites, AU_s), p (gyro, AU_p), each
        with its offset, rails and faults (``firmware_model.frontend``; the stuck test while
        the side path is awake, not on the gyro; the gyro's rail is a lower bound of the rate,
        trusted, and a fault only after p_sat_n samples; a gyro code stepping by more than
        p_slew_max is ``implausible``); the left satellite is read inboard-positive:
        s_l = -a_sl (vehicle -Y), s_r = +a_sr
    side path, per side: sum += s - s[k - N]; safe = dwell_n when the central Y reads
        >= side_safe_au inboard for that side, else safe - 1 (floor 0); it fires that side's
        thorax bag and curtain when sum >= side_thr, safe > 0, and the satellite's sample and
        the central Y are trusted (the satellites' offsets track while no satellite has reached
        side_wake_au for side_awake_n samples)
    door path, per side (a door pressure sensor fitted): rise = d - d[k - door_n]; a sample
        qualifies when it and the door_n before it were trusted (run > door_n), rise >=
        door_rise_au and d >= door_rise_au (a return from a dip or a rail is no rise); hold
        counts qualifying samples on end (saturating at door_hold_n); armed = door_dwell_n
        while hold >= door_hold_n (a one-sample glitch never arms), else armed - 1 (floor 0); it fires that side's thorax bag and curtain when armed, the door sensor is not
        faulted, and that side's satellite is trusted with its window sum (the side path's)
        >= door_sat_thr: the pressure and the B-pillar agree (no central safing: the central Y
        reads a pole crash milliseconds too late); the doors' offsets track with the satellites'
    rollover: phi = sat(phi + p, +/-INT32_MAX); phi -= round_shift(phi, leak_shift) while |p| is below
        leak_below (a leaky integrator: the gyro's residual offset cannot wind the angle up,
        and a real roll is integrated whole: a leak during it would leave the angle off by
        degrees when the vehicle falls back, the wrong way); at rest (|p|, |a_y|, |a_z| below
        their rest levels for rest_n samples, the fitted channels only) the gyro's, Y's and
        Z's offsets track;
        safe = dwell_n when |a_y| >= safe_y or |a_z| >= safe_z (trusted), else safe - 1;
        with d = sign(p), it fires when d phi >= min_u (rolling away from level, past the angle a
        fall-back's landing or the leak's error reaches), safe > 0, the gyro's sample is trusted and
        d p >= thr(d phi) (the critical-rate table, linear between points, 64-bit product and
        C division) or d phi >= angle_u and d p >= floor: both curtains, the pretensioners

A faulted channel is never fired on; an output fires once (the first path to reach it).
"""

from __future__ import annotations

import numpy as np

from ..fixedpoint import INT32_MAX, c_div
from ..frontend import FAULT_CODES, Fault, FrontEnd, track_all
from ..streams import as_flags, as_ints, check_codes, one_dimensional
from .intcal import LateralIntCal
from .result import LATERAL_OUTPUTS, LateralResult

CHANNELS = ("y", "z", "sat_left", "sat_right", "gyro", "door_left", "door_right")
# the roll angle saturates symmetrically (|INT32_MIN| does not fit 32 bits)
PHI_MAX = INT32_MAX
# The lateral module's faults beyond the front end's (its own table: it has its own result)
IMPLAUSIBLE = Fault("implausible", 8, 0)  # the gyro's code stepped beyond the slew limit
LATERAL_FAULT_CODES = {**FAULT_CODES, IMPLAUSIBLE.name: IMPLAUSIBLE.code}
TRACE_COLUMNS = (
    "k",
    "a_y",
    "a_z",
    "s_l",
    "s_r",
    "sum_l",
    "sum_r",
    "safe_l",
    "safe_r",
    "p",
    "phi",
    "roll_thr",  # 0 where the rate is below the floor (no lookup)
    "roll_safe",
    "rest_run",
    "d_l",
    "d_r",
    "door_arm_l",
    "door_arm_r",
    "fired_bits",
)


def roll_threshold(lic: LateralIntCal, phi_d: int) -> int:
    """The critical-rate table at roll angle ``phi_d`` >= 0 (U_phi): linear between points
    (64-bit product, C division), its last point (theta_c: the floor) beyond."""
    t = lic.roll_thr_au
    step = lic.roll_step_u
    i = phi_d // step  # phi_d >= 0: floor is truncation
    if i >= len(t) - 1:
        return t[-1]
    return t[i] + c_div((t[i + 1] - t[i]) * (phi_d - i * step), step)


class LateralEngine:
    """``fitted``: which channels the module has (an unfitted channel's path never fires)."""

    def __init__(self, lic: LateralIntCal, fitted: dict[str, bool], trace: bool = False) -> None:
        self.lic = lic
        self.fitted = fitted_channels(fitted)
        c = (lic.c_counts_min, lic.c_counts_max, lic.c_quiet_au)
        s = (lic.s_counts_min, lic.s_counts_max, lic.s_quiet_au)
        p = (lic.p_counts_min, lic.p_counts_max, lic.p_quiet_au)
        d = (lic.d_counts_min, lic.d_counts_max, lic.d_quiet_au)
        self.limits = {
            "y": c,
            "z": c,
            "sat_left": s,
            "sat_right": s,
            "gyro": p,
            "door_left": d,
            "door_right": d,
        }
        self.fe = {
            "y": FrontEnd(lic, "y", c),  # type: ignore[arg-type]
            "z": FrontEnd(lic, "z", c),  # type: ignore[arg-type]
            "sat_left": FrontEnd(lic, "sl", s),  # type: ignore[arg-type]
            "sat_right": FrontEnd(lic, "sr", s),  # type: ignore[arg-type]
            "gyro": FrontEnd(lic, "p", p, sat_n=lic.p_sat_n),  # type: ignore[arg-type]
            # a crash holds a door on its rail for milliseconds: neither test before 50 ms
            "door_left": FrontEnd(
                lic,  # type: ignore[arg-type]
                "dl",
                d,
                sat_n=lic.d_sat_n,
                stuck_n=lic.d_sat_n,
            ),
            "door_right": FrontEnd(
                lic,  # type: ignore[arg-type]
                "dr",
                d,
                sat_n=lic.d_sat_n,
                stuck_n=lic.d_sat_n,
            ),
        }
        # the per-sample path reads these attributes, not the dicts (a dict lookup per channel
        # and sample is a third of the reference engine's time)
        self._fe_y, self._fe_z = self.fe["y"], self.fe["z"]
        self._fe_l, self._fe_r, self._fe_p = (
            self.fe["sat_left"],
            self.fe["sat_right"],
            self.fe["gyro"],
        )
        self._fe_dl, self._fe_dr = self.fe["door_left"], self.fe["door_right"]
        # whose offsets track while the side path sleeps, and at rest (in this order)
        self._side_fes = (self._fe_l, self._fe_r, self._fe_dl, self._fe_dr)
        self._rest_fes = (self._fe_p, self._fe_y, self._fe_z)
        f = self.fitted
        self._fit = tuple(f[c] for c in CHANNELS)
        # the step's constants in the order it unpacks them
        self._consts = (
            lic.side_n,
            lic.side_safe_au,
            lic.side_safe_dwell_n,
            lic.side_wake_au,
            lic.side_awake_n,
            lic.side_on,
            lic.side_thr,
            lic.door_n,
            lic.door_rise_au,
            lic.door_hold_n,
            lic.door_dwell_n,
            lic.door_on,
            lic.door_sat_thr,
            lic.roll_leak_below_au,
            lic.roll_leak_shift,
            lic.roll_rest_c_au,
            lic.roll_rest_p_au,
            lic.roll_rest_n,
            lic.roll_safe_y_au,
            lic.roll_safe_z_au,
            lic.roll_safe_dwell_n,
            lic.roll_floor_au,
            lic.roll_angle_u,
            lic.roll_min_u,
            lic.roll_on,
            lic.p_slew_max,
        )
        self.k = 0
        n = lic.side_n
        self.buf_l = [0] * n
        self.buf_r = [0] * n
        self.ring = 0  # the windows' ring index (not k % n: k grows without bound)
        self.sum_l = self.sum_r = 0
        self.safe_l = self.safe_r = 0
        self.side_awake = 0
        self.dbuf_l = [0] * lic.door_n
        self.dbuf_r = [0] * lic.door_n
        self.door_ring = 0
        self.arm_l = self.arm_r = 0
        self.dok_l = self.dok_r = 0  # trusted door samples on end (saturating at _door_full)
        self._door_full = lic.door_n + 1  # the window's samples, its oldest included
        self.hold_l = self.hold_r = 0
        self.phi = 0
        self.rest_run = 0
        self.roll_safe = 0
        self.max_phi = 0
        self.outputs: dict[str, int | None] = {o: None for o in LATERAL_OUTPUTS}
        self.fired_by: dict[str, str | None] = {o: None for o in LATERAL_OUTPUTS}
        self.side_index: dict[str, int | None] = {"left": None, "right": None}
        self.door_index: dict[str, int | None] = {"left": None, "right": None}
        self.rollover_index: int | None = None
        self.roll_direction: str | None = None
        self.trace: list[tuple[int, ...]] | None = [] if trace else None

    def _deploy(self, names: tuple[str, ...], by: str) -> None:
        for o in names:
            if self.outputs[o] is None:
                self.outputs[o] = self.k
                self.fired_by[o] = by

    def step(
        self,
        raw_y: int,
        y_ok: bool,
        raw_z: int,
        z_ok: bool,
        raw_sl: int,
        sl_ok: bool,
        raw_sr: int,
        sr_ok: bool,
        raw_p: int,
        p_ok: bool,
        raw_dl: int = 0,
        dl_ok: bool = True,
        raw_dr: int = 0,
        dr_ok: bool = True,
    ) -> None:
        """One sample; ``*_ok`` False: the sample is missing (a fitted channel's timeout)."""
        # the calibration's per-sample constants, one unpack (an attribute read each was a
        # sixth of the engine's time)
        (
            side_n,
            safe_au,
            safe_dwell_n,
            wake,
            awake_n,
            side_on,
            thr_s,
            door_n,
            rise_au,
            hold_n,
            door_dwell_n,
            door_on,
            thr_d,
            leak_below,
            leak_shift,
            rest_c,
            rest_p,
            rest_n,
            safe_y,
            safe_z,
            roll_dwell_n,
            roll_floor,
            roll_angle,
            roll_min,
            roll_on,
            slew_max,
        ) = self._consts
        k = self.k
        side_awake = self.side_awake > 0
        fe_p = self._fe_p
        # a roll rate cannot jump: a step beyond the slew limit is a short or an open
        if p_ok and fe_p.powered and abs(raw_p - fe_p.last_raw) > slew_max:
            fe_p.latch("implausible", k)
        # the stuck test runs while the side path is awake (tens of ms of crash), never on the
        # gyro: a steady turn reads a constant Y, a vehicle in the air a constant roll rate
        a_y, y_t = self._fe_y.measure(raw_y, y_ok, side_awake, k)
        a_z, z_t = self._fe_z.measure(raw_z, z_ok, side_awake, k)
        a_sl, sl_t = self._fe_l.measure(raw_sl, sl_ok, side_awake, k)
        a_sr, sr_t = self._fe_r.measure(raw_sr, sr_ok, side_awake, k)
        p, _ = fe_p.measure(raw_p, p_ok, False, k)
        d_l, dl_t = self._fe_dl.measure(raw_dl, dl_ok, side_awake, k)
        d_r, dr_t = self._fe_dr.measure(raw_dr, dr_ok, side_awake, k)
        # a gyro on its rail reads at least full scale: a lower bound of the rate, so it may
        # still meet the criterion (a roll beyond +/-300 deg/s is a rollover, not a fault)
        p_t = p_ok and fe_p.fault is None
        # a channel the module does not have reads 0 and is never trusted, whatever a caller
        # passes for it; the left satellite is read inboard-positive
        f_y, f_z, f_l, f_r, f_p, f_dl, f_dr = self._fit
        if not f_y:
            a_y, y_t = 0, False
        if not f_z:
            a_z, z_t = 0, False
        s_l = -a_sl
        if not f_l:
            s_l, sl_t = 0, False
        s_r = a_sr
        if not f_r:
            s_r, sr_t = 0, False
        if not f_p:
            p, p_t = 0, False
        if not f_dl:
            d_l, dl_t = 0, False
        if not f_dr:
            d_r, dr_t = 0, False
        # ---- side path ----
        j = self.ring
        buf_l, buf_r = self.buf_l, self.buf_r
        sum_l = self.sum_l = self.sum_l + s_l - buf_l[j]
        sum_r = self.sum_r = self.sum_r + s_r - buf_r[j]
        buf_l[j] = s_l
        buf_r[j] = s_r
        self.ring = 0 if j + 1 == side_n else j + 1
        if y_t and -a_y >= safe_au:
            safe_l = self.safe_l = safe_dwell_n
        else:
            safe_l = self.safe_l
            if safe_l > 0:
                safe_l = self.safe_l = safe_l - 1
        if y_t and a_y >= safe_au:
            safe_r = self.safe_r = safe_dwell_n
        else:
            safe_r = self.safe_r
            if safe_r > 0:
                safe_r = self.safe_r = safe_r - 1
        if (sl_t and (s_l >= wake or -s_l >= wake)) or (sr_t and (s_r >= wake or -s_r >= wake)):
            self.side_awake = awake_n
        elif side_awake:
            self.side_awake -= 1
        if side_on:
            index = self.side_index
            if sl_t and sum_l >= thr_s and safe_l > 0 and index["left"] is None:
                index["left"] = k
                self._deploy(("thorax_left", "curtain_left"), "side")
            if sr_t and sum_r >= thr_s and safe_r > 0 and index["right"] is None:
                index["right"] = k
                self._deploy(("thorax_right", "curtain_right"), "side")
        # ---- door path ----
        jd = self.door_ring
        dbuf_l, dbuf_r = self.dbuf_l, self.dbuf_r
        rise_l, rise_r = d_l - dbuf_l[jd], d_r - dbuf_r[jd]
        dbuf_l[jd] = d_l
        dbuf_r[jd] = d_r
        self.door_ring = 0 if jd + 1 == door_n else jd + 1
        full = self._door_full
        if dl_t:
            dok_l = self.dok_l
            if dok_l < full:
                dok_l = self.dok_l = dok_l + 1
        else:
            dok_l = self.dok_l = 0
        if dr_t:
            dok_r = self.dok_r
            if dok_r < full:
                dok_r = self.dok_r = dok_r + 1
        else:
            dok_r = self.dok_r = 0
        if dok_l == full and rise_l >= rise_au and d_l >= rise_au:
            hold_l = self.hold_l
            if hold_l < hold_n:
                hold_l = self.hold_l = hold_l + 1
        else:
            hold_l = self.hold_l = 0
        if dok_r == full and rise_r >= rise_au and d_r >= rise_au:
            hold_r = self.hold_r
            if hold_r < hold_n:
                hold_r = self.hold_r = hold_r + 1
        else:
            hold_r = self.hold_r = 0
        if hold_l >= hold_n:
            arm_l = self.arm_l = door_dwell_n
        else:
            arm_l = self.arm_l
            if arm_l > 0:
                arm_l = self.arm_l = arm_l - 1
        if hold_r >= hold_n:
            arm_r = self.arm_r = door_dwell_n
        else:
            arm_r = self.arm_r
            if arm_r > 0:
                arm_r = self.arm_r = arm_r - 1
        if door_on and (arm_l > 0 or arm_r > 0):
            dindex = self.door_index
            if (
                arm_l > 0
                and dindex["left"] is None
                and self._fe_dl.fault is None
                and sl_t
                and sum_l >= thr_d
            ):
                dindex["left"] = k
                self._deploy(("thorax_left", "curtain_left"), "door")
            if (
                arm_r > 0
                and dindex["right"] is None
                and self._fe_dr.fault is None
                and sr_t
                and sum_r >= thr_d
            ):
                dindex["right"] = k
                self._deploy(("thorax_right", "curtain_right"), "door")
        # ---- rollover path ----
        phi = self.phi + p  # 64-bit in C: both terms are 32-bit
        phi = PHI_MAX if phi > PHI_MAX else -PHI_MAX if phi < -PHI_MAX else phi
        abs_p = p if p >= 0 else -p
        if abs_p < leak_below:
            # round_shift(phi, leak_shift) written out (leak_shift >= 1: the schema); a 64-bit
            # add, then back in range
            phi -= (phi + (1 << (leak_shift - 1))) >> leak_shift
        self.phi = phi
        abs_phi = phi if phi >= 0 else -phi
        if abs_phi > self.max_phi:
            self.max_phi = abs_phi
        # at rest: every fitted channel trusted and quiet (an unfitted one does not count; a
        # fitted one that is missing, railed or faulted is not quiet)
        abs_y = a_y if a_y >= 0 else -a_y
        abs_z = a_z if a_z >= 0 else -a_z
        if (
            (not f_p or (p_t and abs_p < rest_p))
            and (not f_y or (y_t and abs_y < rest_c))
            and (not f_z or (z_t and abs_z < rest_c))
        ):
            rest_run = self.rest_run
            if rest_run < rest_n:  # saturates: a counter that cannot wrap
                rest_run = self.rest_run = rest_run + 1
        else:
            rest_run = self.rest_run = 0
        if (y_t and abs_y >= safe_y) or (z_t and abs_z >= safe_z):
            self.roll_safe = roll_dwell_n
        elif self.roll_safe > 0:
            self.roll_safe -= 1
        thr = 0
        if p != 0:
            d = 1 if p > 0 else -1
            dphi, pd = d * phi, d * p
            if dphi >= 0 and pd >= roll_floor:
                # every table point is at least the floor: below it there is nothing to look up
                thr = roll_threshold(self.lic, dphi)
                if (
                    (pd >= thr or dphi >= roll_angle)
                    and dphi >= roll_min
                    and roll_on
                    and self.rollover_index is None
                    and p_t
                    and self.roll_safe > 0
                ):
                    self.rollover_index = k
                    self.roll_direction = "right" if d > 0 else "left"
                    self._deploy(
                        ("curtain_left", "curtain_right", "roll_pretensioners"), "rollover"
                    )
        # ---- offsets: the satellites while the side path sleeps, the rest at rest ----
        if not side_awake:
            track_all(self._side_fes)
        if rest_run >= rest_n:
            track_all(self._rest_fes)
        if self.trace is not None:
            self._record(a_y, a_z, s_l, s_r, p, phi, thr, d_l, d_r)
        self.k = k + 1

    def _record(self, a_y, a_z, s_l, s_r, p, phi, thr, d_l, d_r) -> None:
        bits = 0
        for i, o in enumerate(LATERAL_OUTPUTS):
            if self.outputs[o] is not None:
                bits |= 1 << i
        self.trace.append(
            (
                self.k,
                a_y,
                a_z,
                s_l,
                s_r,
                self.sum_l,
                self.sum_r,
                self.safe_l,
                self.safe_r,
                p,
                phi,
                thr,
                self.roll_safe,
                self.rest_run,
                d_l,
                d_r,
                self.arm_l,
                self.arm_r,
                bits,
            )
        )

    def result(self, t0_index: int = 0) -> LateralResult:
        faults = [
            {"channel": c, "fault": f.fault, "index": f.fault_index}
            for c, f in self.fe.items()
            if self.fitted[c] and f.fault is not None
        ]
        return LateralResult(
            fs_hz=self.lic.fs_hz,
            t0_index=t0_index,
            n_samples=self.k,
            outputs=dict(self.outputs),
            fired_by=dict(self.fired_by),
            side_index=dict(self.side_index),
            door_index=dict(self.door_index),
            rollover_index=self.rollover_index,
            roll_direction=self.roll_direction,
            fitted=dict(self.fitted),
            faults=faults,
            max_roll_deg=self.max_phi * self.lic.phi_unit_deg,
        )

    def run(self, streams: dict, t0_index: int = 0, present: dict | None = None) -> LateralResult:
        """Run whole streams: ``streams`` maps fitted channels to count arrays (one length);
        ``present`` optionally maps a channel to a bool array (False: missing sample)."""
        check_names(streams, present)
        n = stream_length(streams)
        cols = {c: _col(streams.get(c), n, c) for c in CHANNELS}
        check_codes(cols, self.limits, "lateral channel")
        ok = {c: _ok(present, c, n) for c in CHANNELS}
        # the step's arguments: each channel's code, then whether it came, in CHANNELS' order
        args = [a for c in CHANNELS for a in (cols[c], ok[c])]
        step = self.step
        for sample in zip(*args, strict=True):
            step(*sample)
        return self.result(t0_index)


def fitted_channels(fitted: dict) -> dict[str, bool]:
    """Every lateral channel's fit from a partial mapping; an unknown name is an error."""
    unknown = set(fitted) - set(CHANNELS)
    if unknown:
        raise ValueError(f"unknown lateral channels {sorted(unknown)} (known: {CHANNELS})")
    return {c: bool(fitted.get(c, False)) for c in CHANNELS}


def check_names(streams: dict, present: dict | None) -> None:
    """Every stream and presence key a lateral channel: a misspelt one would be ignored, its
    channel reading 0 (or every sample counted as present), a silent wrong run."""
    for what, d in (("stream", streams), ("presence", present or {})):
        unknown = set(d) - set(CHANNELS)
        if unknown:
            raise ValueError(
                f"unknown lateral {what} channels {sorted(unknown)} (known: {CHANNELS})"
            )


def stream_length(streams: dict) -> int:
    """The streams' one length (each one-dimensional: a 0-d or 2-d array is refused as such)."""
    for c, v in streams.items():
        if v is not None:
            one_dimensional(np.asarray(v), f"lateral channel {c}")
    lengths = {len(v) for v in streams.values() if v is not None}
    if len(lengths) != 1:
        raise ValueError(f"the lateral streams must have one length, got {sorted(lengths)}")
    return lengths.pop()


def _col(v, n: int, c: str) -> list[int]:
    return [0] * n if v is None else as_ints(v, f"lateral channel {c}")


def _ok(present: dict | None, c: str, n: int) -> list[bool]:
    if present is None or present.get(c) is None:
        return [True] * n
    return as_flags(present[c], f"lateral channel {c}", n)
