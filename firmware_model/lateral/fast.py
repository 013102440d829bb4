"""The lateral module's fast engine: ``engine.LateralEngine.step`` compiled with numba, on
int64 scalars and arrays, in the same order, with the same saturation, C division and floor
shifts. A test compares the whole trace with the reference engine's, sample for sample, on the
library and on hypothesis-drawn streams and calibrations.

Written by hand as one function for the same reason as ``firmware_model.fast``: numba cannot
compile the reference's classes; the equality test keeps the two together.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..fast import _c_div, _round_shift  # the frontal kernel's C division and rounding shift
from ..frontend import MISS_LIMIT, MISS_UP
from ..streams import check_codes, codes, flags
from .engine import (
    CHANNELS,
    LATERAL_FAULT_CODES,
    TRACE_COLUMNS,
    check_names,
    fitted_channels,
    stream_length,
)
from .intcal import LateralIntCal
from .result import LATERAL_OUTPUTS, LateralResult

I32_MIN, I32_MAX = -(1 << 31), (1 << 31) - 1
F_SAT, F_STUCK, F_TIMEOUT, F_IMPLAUSIBLE = (
    LATERAL_FAULT_CODES[n] for n in ("saturation", "stuck", "timeout", "implausible")
)
FAULT_NAMES = {v: k for k, v in LATERAL_FAULT_CODES.items()}
N_TRACE = len(TRACE_COLUMNS)
N_CH = len(CHANNELS)
N_OUT = len(LATERAL_OUTPUTS)
BY_SIDE, BY_ROLL, BY_DOOR = 1, 2, 3

# the packed parameters' slots
(
    P_SHIFT,
    P_SATN,
    P_STUCKN,
    P_MISSN,
    P_SIDE_ON,
    P_SIDE_N,
    P_SIDE_THR,
    P_SIDE_SAFE,
    P_SIDE_DWELL,
    P_SIDE_WAKE,
    P_SIDE_AWAKE,
    P_ROLL_ON,
    P_STEP,
    P_FLOOR,
    P_ANGLE,
    P_LEAK,
    P_REST_P,
    P_REST_C,
    P_REST_N,
    P_SAFE_Y,
    P_SAFE_Z,
    P_ROLL_DWELL,
    P_MIN,
    P_LEAK_BELOW,
    P_PSATN,
    P_SLEW,
    P_DOOR_ON,
    P_DOOR_N,
    P_DOOR_RISE,
    P_DOOR_DWELL,
    P_DOOR_SAT,
    P_DSATN,
    P_DOOR_HOLD,
    P_COUNT,
) = range(34)
# result slots: outputs (N_OUT), fired_by (N_OUT), side left/right, rollover, direction,
# fault code and sample per channel, max |phi|
R_OUT = 0
R_BY = R_OUT + N_OUT
R_SIDE = R_BY + N_OUT
R_DOOR = R_SIDE + 2
R_ROLL = R_DOOR + 2
R_DIR = R_ROLL + 1
R_FAULT = R_DIR + 1
R_FAULTK = R_FAULT + N_CH
R_MAXPHI = R_FAULTK + N_CH
R_COUNT = R_MAXPHI + 1


def pack(lic: LateralIntCal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = np.zeros(P_COUNT, np.int64)
    p[P_SHIFT], p[P_SATN], p[P_STUCKN], p[P_MISSN] = (
        lic.off_shift,
        lic.sat_n,
        lic.stuck_n,
        lic.missing_n,
    )
    p[P_SIDE_ON], p[P_SIDE_N], p[P_SIDE_THR] = int(lic.side_on), lic.side_n, lic.side_thr
    p[P_SIDE_SAFE], p[P_SIDE_DWELL] = lic.side_safe_au, lic.side_safe_dwell_n
    p[P_SIDE_WAKE], p[P_SIDE_AWAKE] = lic.side_wake_au, lic.side_awake_n
    p[P_ROLL_ON], p[P_STEP], p[P_FLOOR] = int(lic.roll_on), lic.roll_step_u, lic.roll_floor_au
    p[P_ANGLE], p[P_LEAK] = lic.roll_angle_u, lic.roll_leak_shift
    p[P_REST_P], p[P_REST_C], p[P_REST_N] = lic.roll_rest_p_au, lic.roll_rest_c_au, lic.roll_rest_n
    p[P_SAFE_Y], p[P_SAFE_Z], p[P_ROLL_DWELL] = (
        lic.roll_safe_y_au,
        lic.roll_safe_z_au,
        lic.roll_safe_dwell_n,
    )
    p[P_MIN] = lic.roll_min_u
    p[P_LEAK_BELOW] = lic.roll_leak_below_au
    p[P_PSATN], p[P_SLEW] = lic.p_sat_n, lic.p_slew_max
    p[P_DOOR_ON], p[P_DOOR_N], p[P_DOOR_RISE] = int(lic.door_on), lic.door_n, lic.door_rise_au
    p[P_DOOR_DWELL], p[P_DOOR_SAT], p[P_DSATN] = lic.door_dwell_n, lic.door_sat_thr, lic.d_sat_n
    p[P_DOOR_HOLD] = lic.door_hold_n
    limits = np.array(
        [
            [lic.c_counts_min, lic.c_counts_max, lic.c_quiet_au],
            [lic.c_counts_min, lic.c_counts_max, lic.c_quiet_au],
            [lic.s_counts_min, lic.s_counts_max, lic.s_quiet_au],
            [lic.s_counts_min, lic.s_counts_max, lic.s_quiet_au],
            [lic.p_counts_min, lic.p_counts_max, lic.p_quiet_au],
            [lic.d_counts_min, lic.d_counts_max, lic.d_quiet_au],
            [lic.d_counts_min, lic.d_counts_max, lic.d_quiet_au],
        ],
        np.int64,
    )
    return p, limits, np.array(lic.roll_thr_au, np.int64)


@njit(cache=True)
def lateral_stream(raw, present, fitted, p, limits, table, trace, do_trace, res):
    n = raw.shape[1]
    shift = p[P_SHIFT]
    off = np.zeros(N_CH, np.int64)
    last = np.zeros(N_CH, np.int64)
    rail = np.zeros(N_CH, np.int64)
    stuck = np.zeros(N_CH, np.int64)
    miss = np.zeros(N_CH, np.int64)
    miss_score = np.zeros(N_CH, np.int64)
    fault = np.zeros(N_CH, np.int64)
    fault_k = np.full(N_CH, -1, np.int64)
    powered = np.zeros(N_CH, np.bool_)
    a_ch = np.zeros(N_CH, np.int64)
    ok_ch = np.zeros(N_CH, np.bool_)
    side_n = p[P_SIDE_N]
    buf_l = np.zeros(side_n, np.int64)
    buf_r = np.zeros(side_n, np.int64)
    sum_l = np.int64(0)
    sum_r = np.int64(0)
    safe_l = np.int64(0)
    safe_r = np.int64(0)
    side_awake_n = np.int64(0)
    ring = 0
    door_n = p[P_DOOR_N]
    dbuf_l = np.zeros(door_n, np.int64)
    dbuf_r = np.zeros(door_n, np.int64)
    door_ring = 0
    arm_l = np.int64(0)
    arm_r = np.int64(0)
    door_l_k = -1
    door_r_k = -1
    dok_l = np.int64(0)
    dok_r = np.int64(0)
    hold_l = np.int64(0)
    hold_r = np.int64(0)
    door_full = door_n + 1
    phi = np.int64(0)
    rest_run = np.int64(0)
    roll_safe = np.int64(0)
    max_phi = np.int64(0)
    outs = np.full(N_OUT, -1, np.int64)
    by = np.zeros(N_OUT, np.int64)
    side_l_k = -1
    side_r_k = -1
    roll_k = -1
    roll_dir = 0
    nt = table.shape[0]
    step = p[P_STEP]
    for k in range(n):
        side_awake = side_awake_n > 0
        if present[4, k] and powered[4] and abs(np.int64(raw[4, k]) - last[4]) > p[P_SLEW]:
            if fault[4] == 0:
                fault[4] = F_IMPLAUSIBLE
                fault_k[4] = k
        for ch in range(N_CH):
            raw_v = np.int64(raw[ch, k])
            pres = present[ch, k]
            awake = side_awake and ch != 4
            sat_n = p[P_PSATN] if ch == 4 else (p[P_DSATN] if ch >= 5 else p[P_SATN])
            cmin, cmax = limits[ch, 0], limits[ch, 1]
            clipped = False
            if not pres:
                miss[ch] += 1
                miss_score[ch] += MISS_UP
                if (miss[ch] >= p[P_MISSN] or miss_score[ch] >= MISS_LIMIT) and fault[ch] == 0:
                    fault[ch] = F_TIMEOUT
                    fault_k[ch] = k
                raw_v = last[ch]
            else:
                if not powered[ch]:
                    off[ch] = raw_v << 16
                    powered[ch] = True
                miss[ch] = 0
                if miss_score[ch] > 0:
                    miss_score[ch] -= 1
                clipped = raw_v <= cmin or raw_v >= cmax
                if clipped:
                    rail[ch] += 1
                else:
                    rail[ch] = 0
                if rail[ch] >= sat_n and fault[ch] == 0:
                    fault[ch] = F_SAT
                    fault_k[ch] = k
            a = (raw_v << 8) - _round_shift(off[ch], 8)
            if pres and awake and raw_v == last[ch] and abs(a) >= limits[ch, 2]:
                stuck[ch] += 1
                stuck_n = p[P_DSATN] if ch >= 5 else p[P_STUCKN]
                if stuck[ch] >= stuck_n and fault[ch] == 0:
                    fault[ch] = F_STUCK
                    fault_k[ch] = k
            else:
                stuck[ch] = 0
            last[ch] = raw_v
            a_ch[ch] = a if fitted[ch] else 0  # a channel the module does not have reads 0
            if ch == 4:  # the gyro's rail is a lower bound of the rate: trusted
                ok_ch[ch] = pres and fault[ch] == 0 and fitted[ch]
            else:
                ok_ch[ch] = pres and (not clipped) and fault[ch] == 0 and fitted[ch]
        a_y = a_ch[0]
        a_z = a_ch[1]
        s_l = -a_ch[2]
        s_r = a_ch[3]
        pr = a_ch[4]
        y_t, z_t, sl_t, sr_t, p_t = ok_ch[0], ok_ch[1], ok_ch[2], ok_ch[3], ok_ch[4]
        # ---- side path ----
        j = ring
        sum_l += s_l - buf_l[j]
        sum_r += s_r - buf_r[j]
        buf_l[j] = s_l
        buf_r[j] = s_r
        ring = 0 if j + 1 == side_n else j + 1
        if y_t and -a_y >= p[P_SIDE_SAFE]:
            safe_l = p[P_SIDE_DWELL]
        elif safe_l > 0:
            safe_l -= 1
        if y_t and a_y >= p[P_SIDE_SAFE]:
            safe_r = p[P_SIDE_DWELL]
        elif safe_r > 0:
            safe_r -= 1
        if (sl_t and abs(s_l) >= p[P_SIDE_WAKE]) or (sr_t and abs(s_r) >= p[P_SIDE_WAKE]):
            side_awake_n = p[P_SIDE_AWAKE]
        elif side_awake_n > 0:
            side_awake_n -= 1
        if p[P_SIDE_ON] != 0:
            if side_l_k < 0 and sl_t and sum_l >= p[P_SIDE_THR] and safe_l > 0:
                side_l_k = k
                for o in (0, 1):
                    if outs[o] < 0:
                        outs[o] = k
                        by[o] = BY_SIDE
            if side_r_k < 0 and sr_t and sum_r >= p[P_SIDE_THR] and safe_r > 0:
                side_r_k = k
                for o in (2, 3):
                    if outs[o] < 0:
                        outs[o] = k
                        by[o] = BY_SIDE
        # ---- door path ----
        d_l = a_ch[5]
        d_r = a_ch[6]
        jd = door_ring
        rise_l = d_l - dbuf_l[jd]
        rise_r = d_r - dbuf_r[jd]
        dbuf_l[jd] = d_l
        dbuf_r[jd] = d_r
        door_ring = 0 if jd + 1 == door_n else jd + 1
        if ok_ch[5]:
            dok_l = dok_l + 1 if dok_l < door_full else door_full
        else:
            dok_l = 0
        if ok_ch[6]:
            dok_r = dok_r + 1 if dok_r < door_full else door_full
        else:
            dok_r = 0
        d_rise, d_hold = p[P_DOOR_RISE], p[P_DOOR_HOLD]
        if dok_l == door_full and rise_l >= d_rise and d_l >= d_rise:
            hold_l = hold_l + 1 if hold_l < d_hold else d_hold
        else:
            hold_l = 0
        if dok_r == door_full and rise_r >= d_rise and d_r >= d_rise:
            hold_r = hold_r + 1 if hold_r < d_hold else d_hold
        else:
            hold_r = 0
        if hold_l >= d_hold:
            arm_l = p[P_DOOR_DWELL]
        elif arm_l > 0:
            arm_l -= 1
        if hold_r >= d_hold:
            arm_r = p[P_DOOR_DWELL]
        elif arm_r > 0:
            arm_r -= 1
        if p[P_DOOR_ON] != 0:
            if arm_l > 0 and door_l_k < 0 and fault[5] == 0 and sl_t and sum_l >= p[P_DOOR_SAT]:
                door_l_k = k
                for o in (0, 1):
                    if outs[o] < 0:
                        outs[o] = k
                        by[o] = BY_DOOR
            if arm_r > 0 and door_r_k < 0 and fault[6] == 0 and sr_t and sum_r >= p[P_DOOR_SAT]:
                door_r_k = k
                for o in (2, 3):
                    if outs[o] < 0:
                        outs[o] = k
                        by[o] = BY_DOOR
        # ---- rollover path ----
        phi = phi + pr
        if phi > I32_MAX:
            phi = np.int64(I32_MAX)
        elif phi < -I32_MAX:
            phi = np.int64(-I32_MAX)
        if abs(pr) < p[P_LEAK_BELOW]:
            phi -= _round_shift(phi, p[P_LEAK])
        if abs(phi) > max_phi:
            max_phi = abs(phi)
        quiet = (not fitted[4] or (p_t and abs(pr) < p[P_REST_P])) and (
            not fitted[0] or (y_t and abs(a_y) < p[P_REST_C])
        )
        if quiet and (not fitted[1] or (z_t and abs(a_z) < p[P_REST_C])):
            if rest_run < p[P_REST_N]:
                rest_run += 1
        else:
            rest_run = 0
        if (y_t and abs(a_y) >= p[P_SAFE_Y]) or (z_t and abs(a_z) >= p[P_SAFE_Z]):
            roll_safe = p[P_ROLL_DWELL]
        elif roll_safe > 0:
            roll_safe -= 1
        thr = np.int64(0)
        d = 1 if pr > 0 else (-1 if pr < 0 else 0)
        if d != 0 and d * phi >= 0 and d * pr >= p[P_FLOOR]:
            phid = d * phi
            i = phid // step
            if i >= nt - 1:
                thr = table[nt - 1]
            else:
                thr = table[i] + _c_div((table[i + 1] - table[i]) * (phid - i * step), step)
            pd = d * pr
            crit = pd >= thr or (phid >= p[P_ANGLE] and pd >= p[P_FLOOR])
            crit = crit and phid >= p[P_MIN]
            if p[P_ROLL_ON] != 0 and roll_k < 0 and p_t and roll_safe > 0 and crit:
                roll_k = k
                roll_dir = d
                for o in (1, 3, 4):
                    if outs[o] < 0:
                        outs[o] = k
                        by[o] = BY_ROLL
        # ---- offsets ----
        if not side_awake:
            for ch in (2, 3, 5, 6):
                off[ch] += _round_shift((last[ch] << 16) - off[ch], shift)
        if rest_run >= p[P_REST_N]:
            for ch in (4, 0, 1):
                off[ch] += _round_shift((last[ch] << 16) - off[ch], shift)
        if do_trace:
            bits = 0
            for o in range(N_OUT):
                if outs[o] >= 0:
                    bits |= 1 << o
            tr = trace[k]
            tr[0], tr[1], tr[2], tr[3], tr[4] = k, a_y, a_z, s_l, s_r
            tr[5], tr[6], tr[7], tr[8], tr[9] = sum_l, sum_r, safe_l, safe_r, pr
            tr[10], tr[11], tr[12], tr[13] = phi, thr, roll_safe, rest_run
            tr[14], tr[15], tr[16], tr[17], tr[18] = d_l, d_r, arm_l, arm_r, bits
    for o in range(N_OUT):
        res[R_OUT + o] = outs[o]
        res[R_BY + o] = by[o]
    res[R_SIDE], res[R_SIDE + 1], res[R_ROLL], res[R_DIR] = side_l_k, side_r_k, roll_k, roll_dir
    res[R_DOOR], res[R_DOOR + 1] = door_l_k, door_r_k
    for ch in range(N_CH):
        res[R_FAULT + ch] = fault[ch]
        res[R_FAULTK + ch] = fault_k[ch]
    res[R_MAXPHI] = max_phi


class FastLateralEngine:
    """``LateralEngine.run``'s interface and result, compiled."""

    def __init__(self, lic: LateralIntCal, fitted: dict[str, bool]) -> None:
        self.lic = lic
        self.fitted = fitted_channels(fitted)
        self.params, self.limits, self.table = pack(lic)

    def run(self, streams: dict, t0_index: int = 0, present: dict | None = None, trace=False):
        check_names(streams, present)
        m = stream_length(streams)
        raw = np.zeros((N_CH, m), np.int64)
        pres = np.ones((N_CH, m), np.bool_)
        for i, c in enumerate(CHANNELS):
            if streams.get(c) is not None:
                raw[i] = codes(streams[c], f"lateral channel {c}")
            if present is not None and present.get(c) is not None:
                pres[i] = flags(present[c], f"lateral channel {c}", m)
        check_codes(
            {c: raw[i] for i, c in enumerate(CHANNELS)},
            dict(zip(CHANNELS, self.limits, strict=True)),
            "lateral channel",
        )
        fitted = np.array([self.fitted[c] for c in CHANNELS], np.bool_)
        tr = np.zeros((m if trace else 1, N_TRACE), np.int64)
        res = np.zeros(R_COUNT, np.int64)
        lateral_stream(raw, pres, fitted, self.params, self.limits, self.table, tr, trace, res)
        out = self._result(res, m, t0_index)
        return (out, tr) if trace else out

    def _result(self, res: np.ndarray, n: int, t0_index: int) -> LateralResult:
        def opt(v):
            return None if v < 0 else int(v)

        names = {0: None, BY_SIDE: "side", BY_ROLL: "rollover", BY_DOOR: "door"}
        faults = [
            {
                "channel": c,
                "fault": FAULT_NAMES[int(res[R_FAULT + i])],
                "index": int(res[R_FAULTK + i]),
            }
            for i, c in enumerate(CHANNELS)
            if res[R_FAULT + i] and self.fitted[c]
        ]
        d = int(res[R_DIR])
        return LateralResult(
            fs_hz=self.lic.fs_hz,
            t0_index=t0_index,
            n_samples=n,
            outputs={o: opt(res[R_OUT + i]) for i, o in enumerate(LATERAL_OUTPUTS)},
            fired_by={o: names[int(res[R_BY + i])] for i, o in enumerate(LATERAL_OUTPUTS)},
            side_index={"left": opt(res[R_SIDE]), "right": opt(res[R_SIDE + 1])},
            door_index={"left": opt(res[R_DOOR]), "right": opt(res[R_DOOR + 1])},
            rollover_index=opt(res[R_ROLL]),
            roll_direction=None if d == 0 else ("right" if d > 0 else "left"),
            fitted=dict(self.fitted),
            faults=faults,
            max_roll_deg=int(res[R_MAXPHI]) * self.lic.phi_unit_deg,
        )
