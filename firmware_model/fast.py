"""The fast engine: the reference engine's step compiled with numba, bit-identical by design.

Every operation of ``firmware_model.engine`` / ``paths`` / ``frontend`` is repeated here on int64
scalars and arrays in the same order, with the same saturation (``_sat32``), C division
(``_c_div``), floor shifts (numba's ``>>`` on signed ints is arithmetic, like Python's) and an
exact integer square root (``_isqrt_sum_sq``: Newton's on integers, no floating point). The
test suite checks the whole trace against the reference engine, sample for sample, on the library and on
hypothesis-generated pulses and calibrations.

Written by hand in one function because numba cannot compile the reference's classes; the
duplication is the price of ~100x speed, and the equality test is what keeps the two together.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sensing.stiffening import HELD_ACTIVITY, HELD_SWUNG_BACK, ONE_SIDED_SHIFT

# one number, one status rule and one input check for both engines
from .engine import MAX_EVENTS, check_streams, upfront_status
from .errors import FirmwareLayoutError
from .frontend import MISS_LIMIT, MISS_UP
from .intcal import SIN_HALF, IntCalibration
from .paths.registry import fault_name, faults, registered, trace_fields
from .result import FirmwareResult
from .streams import codes, flags

I32_MIN, I32_MAX = -(1 << 31), (1 << 31) - 1

# What the inlined kernel below is written for. Checked against the registry at import
# (``check_layout``): the kernel cannot read the registry (numba compiles scalars and arrays,
# and its on-disk cache would not see a change in another module), so it states its layout.
KERNEL_PATHS = ("mwa", "red", "few", "bit", "sts", "ufs")  # path_k[i], res[R_P0 + i], c0 .. c5
KERNEL_TRACE = (  # the kernel writes tr[i] for the i-th name
    "k",
    "raw_x",
    "a",
    "valid",
    "awake",
    "dv",
    "d",
    "guard_excess",
    "guard_limit",
    "safe_s",
    "armed",
    "blocked",
    "first",
    "second",
    "pretensioner",
    "off_q16",
    "fault_x",
    "fault_y",
    "a_y",
    "raw_u",
    "a_u",
    "u_valid",
    "fault_u",
    "u_judges",
    "mwa",
    "mwa_thr",
    "c_mwa",
    "red",
    "c_red",
    "prd",
    "c_few",
    "bit",
    "c_bit",
    "sts_plateau",
    "sts_short",
    "sts_rise",
    "sts_held",
    "c_sts",
    "ufs",
    "ufs_hold",
    "c_ufs",
)
KERNEL_FAULTS = {"saturation": 1, "stuck": 2, "timeout": 3, "offset": 4}  # fault[ch] = code
# globals of this module only: numba freezes them at compile time, and its cache is keyed on
# this file, so an edit here recompiles
F_SAT, F_STUCK, F_TIMEOUT, F_OFFSET = (
    KERNEL_FAULTS[n] for n in ("saturation", "stuck", "timeout", "offset")
)
N_PATHS = len(KERNEL_PATHS)
N_TRACE = len(KERNEL_TRACE)


def check_layout() -> None:
    """Raise ``FirmwareLayoutError`` naming what differs between the kernel and the registry."""
    paths = tuple(e.name for e in registered())
    if paths != KERNEL_PATHS:
        raise FirmwareLayoutError(
            f"fast kernel written for paths {KERNEL_PATHS}, registry has {paths}: "
            "add the path's lines to firmware_model/fast.py (run_stream) and KERNEL_PATHS"
        )
    fields = trace_fields()
    if fields != KERNEL_TRACE:
        diff = next(
            (i for i, (a, b) in enumerate(zip(fields, KERNEL_TRACE, strict=False)) if a != b),
            min(len(fields), len(KERNEL_TRACE)),
        )
        raise FirmwareLayoutError(
            f"fast kernel trace columns differ from the registry's at column {diff}: "
            f"registry {fields[diff : diff + 3]}, kernel {KERNEL_TRACE[diff : diff + 3]}"
        )
    table = {f.name: f.code for f in faults()}
    if table != KERNEL_FAULTS:
        raise FirmwareLayoutError(
            f"fast kernel fault codes {KERNEL_FAULTS} differ from the fault table {table}"
        )


check_layout()

# parameter vector layout
(
    P_WAKE,
    P_MAXAWAKE,
    P_QUIETN,
    P_QUIETAU,
    P_MWA_ON,
    P_MWA_N,
    P_RED_ON,
    P_RED_K,
    P_RED_E0,
    P_FEW_ON,
    P_FEW_N,
    P_FEW_K,
    P_FEW_DIV,
    P_FEW_THR,
    P_FEW_MINDV,
    P_FEW_STS,
    P_BIT_ON,
    P_BIT_BIAS,
    P_BIT_DV,
    P_GUARD_ON,
    P_GUARD_N,
    P_GUARD_D,
    P_GUARD_BASE,
    P_GUARD_SLOPE,
    P_SAFE_BIAS,
    P_SAFE_DV,
    P_SAFE_DWELL,
    P_S2_DV,
    P_S2_WIN,
    P_PT_DV,
    P_BELTED,
    P_CMIN,
    P_CMAX,
    P_OFFSHIFT,
    P_SATN,
    P_STUCKN,
    P_MISSN,
    P_STS_ON,
    P_STS_AVGN,
    P_STS_PLN,
    P_STS_GAPN,
    P_STS_SHN,
    P_STS_PLTHR,
    P_STS_STTHR,
    P_STS_MAXDV,
    P_MISS_UP,
    P_MISS_LIMIT,
    P_UFS_ON,
    P_UFS_N,
    P_UFS_THR,
    P_UFS_MINDV,
    P_UCMIN,
    P_UCMAX,
    P_UQUIET,
    P_STS_RISE,
    P_UFS_HOLD,
    P_MWA_SATQ8,
    P_XM_SHIFT,
    P_XM_LIMIT,
    P_STS_RSLOW,
    P_STS_RACT,
    P_STS_RLIM,
    P_COUNT,
) = range(63)

# result vector layout
(
    R_FIRED,
    R_SECOND,
    R_PRET,
    R_P0,
    R_P1,
    R_P2,
    R_P3,
    R_P4,
    R_P5,
    R_SAFE,
    R_FIRSTWAKE,
    R_WAKE,
    R_FX,
    R_FXK,
    R_FY,
    R_FYK,
    R_FU,
    R_FUK,
    R_NEV,
    R_COUNT,
) = range(20)


def pack(ic: IntCalibration):
    p = np.zeros(P_COUNT, dtype=np.int64)
    vals = {
        P_WAKE: ic.wake_au,
        P_MAXAWAKE: ic.max_awake_n,
        P_QUIETN: ic.quiet_n,
        P_QUIETAU: ic.quiet_au,
        P_MWA_ON: ic.mwa_on,
        P_MWA_N: ic.mwa_n,
        P_RED_ON: ic.red_on,
        P_RED_K: ic.red_k_q16,
        P_RED_E0: ic.red_e0,
        P_FEW_ON: ic.few_on,
        P_FEW_N: ic.few_n,
        P_FEW_K: ic.few_k,
        P_FEW_DIV: ic.few_div,
        P_FEW_THR: ic.few_prd_thr,
        P_FEW_MINDV: ic.few_min_dv_acc,
        P_FEW_STS: ic.few_soft_then_stiff,
        P_BIT_ON: ic.bit_on,
        P_BIT_BIAS: ic.bit_bias_au,
        P_BIT_DV: ic.bit_dv_acc,
        P_GUARD_ON: ic.guard_on,
        P_GUARD_N: ic.guard_n,
        P_GUARD_D: ic.guard_d_au,
        P_GUARD_BASE: ic.guard_base_au,
        P_GUARD_SLOPE: ic.guard_slope_q16,
        P_SAFE_BIAS: ic.safe_bias_au,
        P_SAFE_DV: ic.safe_dv_acc,
        P_SAFE_DWELL: ic.safe_dwell_n,
        P_S2_DV: ic.s2_dv_acc,
        P_S2_WIN: ic.s2_win_n,
        P_PT_DV: ic.pt_dv_acc,
        P_BELTED: ic.belted,
        P_CMIN: ic.counts_min,
        P_CMAX: ic.counts_max,
        P_OFFSHIFT: ic.off_shift,
        P_SATN: ic.sat_n,
        P_STUCKN: ic.stuck_n,
        P_MISSN: ic.missing_n,
        P_STS_ON: ic.sts_on,
        P_STS_AVGN: ic.sts_avg_n,
        P_STS_PLN: ic.sts_plateau_n,
        P_STS_GAPN: ic.sts_gap_n,
        P_STS_SHN: ic.sts_short_n,
        P_STS_PLTHR: ic.sts_plateau_au,
        P_STS_STTHR: ic.sts_stiff_au,
        P_STS_MAXDV: ic.sts_max_dv_acc,
        # passed as parameters, not read as globals: numba's on-disk cache freezes globals of
        # other modules at compile time and would not see a change in frontend.py
        P_MISS_UP: MISS_UP,
        P_MISS_LIMIT: MISS_LIMIT,
        P_UFS_ON: ic.ufs_on,
        P_UFS_N: ic.ufs_n,
        P_UFS_THR: ic.ufs_dv_thr,
        P_UFS_MINDV: ic.ufs_min_dv_acc,
        P_UCMIN: ic.u_counts_min,
        P_UCMAX: ic.u_counts_max,
        P_UQUIET: ic.u_quiet_au,
        P_STS_RISE: ic.sts_rise_au,
        P_UFS_HOLD: ic.ufs_hold_n,
        P_MWA_SATQ8: ic.mwa_sat_scale_q8,
        P_XM_SHIFT: ic.x_mean_shift,
        P_XM_LIMIT: ic.x_mean_limit_q8,
        P_STS_RSLOW: ic.sts_rough_slow_shift,
        P_STS_RACT: ic.sts_rough_shift,
        P_STS_RLIM: ic.sts_rough_limit_q8,
    }
    for i, v in vals.items():
        p[i] = int(v)
    tables = (
        np.array(ic.mwa_bp_acc, dtype=np.int64),
        np.array(ic.mwa_thr_au, dtype=np.int64),
        np.array(ic.mwa_slope_q16, dtype=np.int64),
        np.array(ic.few_table, dtype=np.int64),
        np.array([SIN_HALF(n) for n in range(1, ic.few_k + 1)], dtype=np.int64),
        np.array(ic.few_wj_q12, dtype=np.int64),
        np.array(ic.few_wv_q12, dtype=np.int64),
    )
    return p, tables


@njit(cache=True, inline="always")
def _sat32(x):
    if x < I32_MIN:
        return I32_MIN
    if x > I32_MAX:
        return I32_MAX
    return x


@njit(cache=True, inline="always")
def _c_div(a, b):
    q = abs(a) // abs(b)
    if (a < 0) != (b < 0):
        return -q
    return q


@njit(cache=True, inline="always")
def _round_shift(x, n):
    if n <= 0:
        return x
    return (x + (np.int64(1) << (n - 1))) >> n


@njit(cache=True, inline="always")
def _isqrt_sum_sq(a, b):
    """floor(sqrt(a*a + b*b)), exact, for |a|, |b| < 2**30 (the guard's segment: a = D, b = da).

    With A = max(|a|, |b|) >= B = min: sqrt(A^2 + B^2) <= A + B^2/(2A), over it by at most
    B^4/(8A^3), so never below it. Where A >= 16 B (most samples: da is several g a sample in
    a crash, a fraction of D at rest) the excess is below B/32768, under 1 for B < 32768 (the
    guard's D is 2185 AU): r = A + B*B // (2A) is the root or one above it, and integer
    compares settle it (down and up: exact for any B, only slower beyond). Otherwise Newton's
    integer iteration r <- (r + x//r)//2 from the bound A + B*B // (2A) + 1 (within 6 % of the
    root) stops at the first step that does not decrease: that r is the floor root. Unsigned: every operand is positive, and
    numba's signed // carries Python's floor fix-up. The bit-by-bit root cost some 22
    iterations at 2**44; this costs one division, or two to four."""
    if a < 0:
        a = -a
    if b < 0:
        b = -b
    if a < b:
        a, b = b, a
    if a == 0:
        return np.int64(0)
    ua, ub = np.uint64(a), np.uint64(b)
    x = ua * ua + ub * ub
    r = ua + (ub * ub) // (ua + ua)
    if ua >= np.uint64(16) * ub:
        while r * r > x:
            r -= np.uint64(1)
        while (r + np.uint64(1)) * (r + np.uint64(1)) <= x:
            r += np.uint64(1)
        return np.int64(r)
    r += np.uint64(1)
    while True:
        y = (r + x // r) >> np.uint64(1)
        if y >= r:
            return np.int64(r)
        r = y


@njit(cache=True)
def run_stream(
    cx,
    cy,
    present,
    cu,
    upresent,
    fitted,
    p,
    bp,
    thr,
    slope,
    table,
    sinh,
    wj,
    wv,
    trace,
    do_trace,
    res,
    events,
):
    n = cx.shape[0]
    shift = p[P_OFFSHIFT]
    quiet_au = p[P_QUIETAU]
    mwa_n, few_n, few_k, guard_n = p[P_MWA_N], p[P_FEW_N], p[P_FEW_K], p[P_GUARD_N]
    nbp = bp.shape[0]
    # front ends: x, y and (when fitted) the upfront satellite u, with its own rails and quiet
    nch = 3 if fitted else 2
    cmin_ch = np.array([p[P_CMIN], p[P_CMIN], p[P_UCMIN]], np.int64)
    cmax_ch = np.array([p[P_CMAX], p[P_CMAX], p[P_UCMAX]], np.int64)
    quiet_ch = np.array([quiet_au, quiet_au, p[P_UQUIET]], np.int64)
    off = np.zeros(3, np.int64)
    last = np.zeros(3, np.int64)
    rail = np.zeros(3, np.int64)
    stuck = np.zeros(3, np.int64)
    miss = np.zeros(3, np.int64)
    miss_score = np.zeros(3, np.int64)
    fault = np.zeros(3, np.int64)
    fault_k = np.full(3, -1, np.int64)
    powered = np.zeros(3, np.bool_)
    ufs_n = p[P_UFS_N]
    ufs_ring = np.zeros(ufs_n, np.int64)
    ufs_idx = 0
    ufs_sum = np.int64(0)
    ufs_hold = np.int64(0)
    ufs_trusted = np.int64(0)
    mwa_ring = np.zeros(mwa_n, np.int64)
    mwa_idx = 0
    mwa_sum = np.int64(0)
    # the window twice over (paths/few.py): the last few_n samples, oldest first, are always
    # the contiguous few_buf[few_idx : few_idx + few_n], a loop without a wrap-around branch
    few_buf = np.zeros(2 * few_n, np.int64)
    few_idx = 0  # index of the oldest sample
    coeff = np.zeros(few_k, np.int64)
    sts_avg_n, sts_pl_n, sts_gap_n, sts_sh_n = (
        p[P_STS_AVGN],
        p[P_STS_PLN],
        p[P_STS_GAPN],
        p[P_STS_SHN],
    )
    sts_hist_n = sts_gap_n + sts_pl_n
    sts_avg = np.zeros(sts_avg_n, np.int64)
    sts_avg_idx = 0
    sts_avg_sum = np.int64(0)
    # the ring twice over: with the newest mean at sts_hist_idx (and sts_hist_idx + n), the
    # plateau window (ages n_gap .. n_gap + n_plateau - 1) is sts_hist[i + 1 : i + 1 + n_plateau]
    sts_hist = np.zeros(2 * sts_hist_n, np.int64)
    sts_hist_idx = 0
    sts_sh = np.zeros(sts_sh_n, np.int64)
    sts_sh_idx = 0
    sts_sh_sum = np.int64(0)
    sts_plateau = np.int64(0)
    sts_stiff = np.int64(0)
    sts_rise = np.int64(0)
    sts_slow = np.int64(0)  # the rough-road gate (paths/sts.py)
    sts_act = np.int64(0)
    sts_held_wake = 0  # StsPath.held_at_wake (sensing.stiffening.HELD_*), 0 open
    sts_held = 0
    sts_abs = np.int64(0)
    g_ring = np.zeros(guard_n, np.int64)
    g_idx = 0
    g_sum = np.int64(0)
    g_prev = np.int64(0)
    g_has_prev = False
    g_d = p[P_GUARD_D]
    safe_s = np.int64(0)
    hold = np.int64(0)
    awake = False
    wake_k = -1
    dv = np.int64(0)
    d = np.int64(0)
    dv_y = np.int64(0)
    quiet_run = 0
    fired_k = -1
    second_k = -1
    pret_k = -1
    path_k = np.full(N_PATHS, -1, np.int64)
    safing_k = -1
    first_wake_k = -1
    nev = 0
    mwa_val = np.int64(0)
    mwa_thr = np.int64(0)
    red_val = np.int64(0)
    prd_val = np.int64(0)
    bit_val = np.int64(0)
    g_limit = np.int64(0)
    a_ch = np.zeros(3, np.int64)
    x_mean = np.int64(0)
    for k in range(n):
        valid = False
        u_ok = False
        for ch in range(nch):
            if ch == 0:
                raw = np.int64(cx[k])
                pres = present[k]
            elif ch == 1:
                raw = np.int64(cy[k])
                pres = present[k]
            else:
                raw = np.int64(cu[k])
                pres = upresent[k]
            cmin, cmax = cmin_ch[ch], cmax_ch[ch]
            clipped = False
            if not pres:
                miss[ch] += 1
                miss_score[ch] += p[P_MISS_UP]
                if (miss[ch] >= p[P_MISSN] or miss_score[ch] >= p[P_MISS_LIMIT]) and fault[ch] == 0:
                    fault[ch] = F_TIMEOUT
                    fault_k[ch] = k
                raw = last[ch]
            else:
                if not powered[ch]:
                    off[ch] = raw << 16
                    powered[ch] = True
                miss[ch] = 0
                if miss_score[ch] > 0:
                    miss_score[ch] -= 1
                clipped = raw <= cmin or raw >= cmax
                if clipped:
                    rail[ch] += 1
                else:
                    rail[ch] = 0
                if rail[ch] >= p[P_SATN] and fault[ch] == 0:
                    fault[ch] = F_SAT
                    fault_k[ch] = k
            a = (raw << 8) - _round_shift(off[ch], 8)
            if pres and awake and raw == last[ch] and abs(a) >= quiet_ch[ch]:
                stuck[ch] += 1
                if stuck[ch] >= p[P_STUCKN] and fault[ch] == 0:
                    fault[ch] = F_STUCK
                    fault_k[ch] = k
            else:
                stuck[ch] = 0
            last[ch] = raw
            a_ch[ch] = a
            if ch == 0:
                valid = pres and (not clipped) and fault[0] == 0
            elif ch == 2:
                u_ok = pres and (not clipped) and fault[2] == 0
        a = a_ch[0]
        a_y = a_ch[1]
        a_u = a_ch[2]
        # X's plausibility mean (engine.py), then its offset fault from the next sample on
        x_mean += _round_shift((a << 8) - x_mean, p[P_XM_SHIFT])
        if (x_mean >= p[P_XM_LIMIT] or x_mean <= -p[P_XM_LIMIT]) and fired_k < 0 and fault[0] == 0:
            fault[0] = F_OFFSET
            fault_k[0] = k
        # the satellite judges: fitted, no latched fault, its path on
        judges = fitted and fault[2] == 0 and p[P_UFS_ON] != 0
        if not awake:
            if a >= p[P_WAKE]:
                awake = True
                wake_k = k
                if first_wake_k < 0:
                    first_wake_k = k
                dv = 0
                d = 0
                dv_y = 0
                quiet_run = 0
                red_val = 0
                bit_val = 0
                # StsPath.reset: why the rough-road gate holds the event (0: open)
                sts_held_wake = HELD_ACTIVITY if sts_act >= p[P_STS_RLIM] else 0
                sts_abs = np.int64(0)
                if nev < events.shape[0]:
                    events[nev, 0] = k
                    events[nev, 1] = k
                nev += 1
            elif a > -p[P_WAKE]:  # held at or below -wake (a rear impact), as the reference
                for ch in range(nch):
                    off[ch] += _round_shift((last[ch] << 16) - off[ch], shift)
        if awake:
            dv = _sat32(dv + a)
            d = _sat32(d + dv)
            dv_y = _sat32(dv_y + a_y)
        # continuous windows
        ufs_sum = _sat32(ufs_sum + a_u - ufs_ring[ufs_idx])
        ufs_ring[ufs_idx] = a_u
        ufs_idx = ufs_idx + 1 if ufs_idx + 1 < ufs_n else 0
        # a hit needs the whole window trusted (paths/ufs.py)
        if u_ok:
            ufs_trusted = ufs_trusted + 1 if ufs_trusted < ufs_n else ufs_n
        else:
            ufs_trusted = 0
        if ufs_trusted == ufs_n and ufs_sum >= p[P_UFS_THR]:
            ufs_hold = p[P_UFS_HOLD]
        elif ufs_hold > 0:
            ufs_hold -= 1
        mwa_sum += a - mwa_ring[mwa_idx]
        mwa_ring[mwa_idx] = a
        mwa_idx = mwa_idx + 1 if mwa_idx + 1 < mwa_n else 0
        few_buf[few_idx] = a  # overwrite the oldest, which makes the next one the oldest
        few_buf[few_idx + few_n] = a
        few_idx = few_idx + 1 if few_idx + 1 < few_n else 0
        # soft-then-stiff windows (paths/sts.py)
        sts_avg_sum += a - sts_avg[sts_avg_idx]
        sts_avg[sts_avg_idx] = a
        sts_avg_idx = sts_avg_idx + 1 if sts_avg_idx + 1 < sts_avg_n else 0
        sts_hist_idx = sts_hist_idx + 1 if sts_hist_idx + 1 < sts_hist_n else 0
        m_avg = _c_div(sts_avg_sum, sts_avg_n)
        sts_hist[sts_hist_idx] = m_avg
        sts_hist[sts_hist_idx + sts_hist_n] = m_avg
        sts_sh_sum += a - sts_sh[sts_sh_idx]
        sts_sh[sts_sh_idx] = a
        sts_sh_idx = sts_sh_idx + 1 if sts_sh_idx + 1 < sts_sh_n else 0
        sts_stiff = _c_div(sts_sh_sum, sts_sh_n)
        a8 = a << 8
        sts_slow += _round_shift(a8 - sts_slow, p[P_STS_RSLOW])
        sts_act += _round_shift(
            (a8 - sts_slow if a8 >= sts_slow else sts_slow - a8) - sts_act, p[P_STS_RACT]
        )
        if g_has_prev:
            da = a - g_prev
        else:
            da = np.int64(0)
        g_prev = a
        g_has_prev = True
        seg = _isqrt_sum_sq(g_d, da) - g_d
        g_sum += seg - g_ring[g_idx]
        g_ring[g_idx] = seg
        g_idx = g_idx + 1 if g_idx + 1 < guard_n else 0
        s = _sat32(safe_s + a - p[P_SAFE_BIAS])
        safe_s = s if s > 0 else 0
        if safe_s >= p[P_SAFE_DV]:
            hold = p[P_SAFE_DWELL]
        armed = hold > 0
        if hold > 0:
            hold -= 1
        if armed and safing_k < 0:
            safing_k = k
        fired_now = False
        c0 = c1 = c2 = c3 = c4 = c5 = False
        blocked = False
        awake_here = awake
        if awake_here:
            # MWA
            mwa_val = _c_div(mwa_sum, mwa_n)
            if dv <= bp[0]:
                mwa_thr = thr[0]
            else:
                mwa_thr = thr[nbp - 1]
                for i in range(nbp - 1):
                    if dv < bp[i + 1]:
                        mwa_thr = thr[i] + (((dv - bp[i]) * slope[i]) >> 16)
                        break
            # where the satellite judges the table is scaled and the STS asks its rise
            if judges:
                mwa_thr = (mwa_thr * p[P_MWA_SATQ8]) >> 8
            c0 = p[P_MWA_ON] != 0 and mwa_val >= mwa_thr
            # RED
            dv_s = dv >> 10
            e = _sat32((dv_s * dv_s) >> 1)
            kd = _sat32((p[P_RED_K] * d) >> 16)
            red_val = _sat32(e - kd)
            c1 = p[P_RED_ON] != 0 and dv > 0 and red_val >= p[P_RED_E0]
            # FEW
            a_mid = np.int64(0)
            jerk = np.int64(0)
            dvh = np.int64(0)
            for t in range(few_k):
                acc = np.int64(0)
                for j in range(few_n):
                    acc += few_buf[few_idx + j] * table[t, j]
                ct = _c_div(acc, p[P_FEW_DIV])
                coeff[t] = ct
                a_mid += ct * sinh[t]
                jerk += ct * wj[t]
                dvh += ct * wv[t]
            dv_mid = dv - (dvh >> 12)
            prd_val = a_mid * a_mid + (((dv_mid >> 6) * jerk) >> 6)
            c2 = p[P_FEW_ON] != 0 and prd_val >= p[P_FEW_THR] and dv >= p[P_FEW_MINDV]
            if c2 and p[P_FEW_STS] != 0 and few_k >= 2:
                c2 = coeff[0] > 0 and coeff[1] < 0
            # eBIT
            sb = _sat32(bit_val + a - p[P_BIT_BIAS])
            bit_val = sb if sb > 0 else 0
            c3 = p[P_BIT_ON] != 0 and bit_val >= p[P_BIT_DV]
            # STS: the plateau is the minimum of the ring but its n_gap newest entries
            j0 = sts_hist_idx + 1
            low = sts_hist[j0]
            for j in range(j0 + 1, j0 + sts_pl_n):
                if sts_hist[j] < low:
                    low = sts_hist[j]
            sts_plateau = low
            # the plateau window's newest mean, n_gap samples old; the rise is asked only where
            # the satellite judges
            sts_rise = sts_stiff - sts_hist[j0 + sts_pl_n - 1]
            v = sts_abs + (a if a >= 0 else -a)
            sts_abs = v if v <= I32_MAX else np.int64(I32_MAX)
            sts_held = sts_held_wake
            if sts_held == 0 and dv < (sts_abs >> ONE_SIDED_SHIFT):
                sts_held = HELD_SWUNG_BACK
            c4 = (
                p[P_STS_ON] != 0
                and sts_plateau >= p[P_STS_PLTHR]
                and sts_stiff >= p[P_STS_STTHR]
                and dv < p[P_STS_MAXDV]
                and sts_held == 0
                and (not judges or sts_rise >= p[P_STS_RISE])
            )
            # UFS: a latched satellite hit, the central dv gate, the satellite's health
            c5 = p[P_UFS_ON] != 0 and ufs_hold > 0 and dv >= p[P_UFS_MINDV] and u_ok
            if c0 and path_k[0] < 0:
                path_k[0] = k
            if c1 and path_k[1] < 0:
                path_k[1] = k
            if c2 and path_k[2] < 0:
                path_k[2] = k
            if c3 and path_k[3] < 0:
                path_k[3] = k
            if c4 and path_k[4] < 0:
                path_k[4] = k
            if c5 and path_k[5] < 0:
                path_k[5] = k
            g_limit = _sat32(p[P_GUARD_BASE] + ((dv * p[P_GUARD_SLOPE]) >> 16))
            blocked = p[P_GUARD_ON] != 0 and g_sum > g_limit
            ok = armed and (not blocked) and valid
            if fired_k < 0 and ok and (c0 or c1 or c2 or c3 or c4 or c5):
                fired_k = k
                fired_now = True
            if fired_k >= 0 and second_k < 0 and k - fired_k <= p[P_S2_WIN] and dv >= p[P_S2_DV]:
                second_k = k
            if p[P_BELTED] != 0 and pret_k < 0 and (fired_now or (ok and dv >= p[P_PT_DV])):
                pret_k = k
            if nev - 1 < events.shape[0]:
                events[nev - 1, 1] = k
            if fired_k < 0:
                if abs(mwa_val) < quiet_au:
                    quiet_run += 1
                else:
                    quiet_run = 0
                if quiet_run >= p[P_QUIETN] or k - wake_k + 1 >= p[P_MAXAWAKE]:
                    awake = False
        if do_trace:
            aw = awake_here
            tr = trace[k]
            tr[0] = k
            tr[1] = cx[k]
            tr[2] = a
            tr[3] = 1 if valid else 0
            tr[4] = 1 if aw else 0
            tr[5] = dv if aw else 0
            tr[6] = d if aw else 0
            tr[7] = g_sum
            tr[8] = g_limit if aw else 0
            tr[9] = safe_s
            tr[10] = 1 if armed else 0
            tr[11] = 1 if blocked else 0
            tr[12] = 1 if fired_k >= 0 else 0
            tr[13] = 1 if second_k >= 0 else 0
            tr[14] = 1 if pret_k >= 0 else 0
            tr[15] = off[0]
            tr[16] = fault[0]
            tr[17] = fault[1]
            tr[18] = a_y
            tr[19] = cu[k] if fitted else 0
            tr[20] = a_u
            tr[21] = 1 if u_ok else 0
            tr[22] = fault[2]
            tr[23] = 1 if judges else 0
            tr[24] = mwa_val if aw else 0
            tr[25] = mwa_thr if aw else 0
            tr[26] = 1 if c0 else 0
            tr[27] = red_val if aw else 0
            tr[28] = 1 if c1 else 0
            tr[29] = prd_val if aw else 0
            tr[30] = 1 if c2 else 0
            tr[31] = bit_val if aw else 0
            tr[32] = 1 if c3 else 0
            tr[33] = sts_plateau if aw else 0
            tr[34] = sts_stiff
            tr[35] = sts_rise if aw else 0
            tr[36] = sts_held if aw else 0
            tr[37] = 1 if c4 else 0
            tr[38] = ufs_sum if aw else 0
            tr[39] = ufs_hold
            tr[40] = 1 if c5 else 0
    res[R_FIRED] = fired_k
    res[R_SECOND] = second_k
    res[R_PRET] = pret_k
    for i in range(N_PATHS):
        res[R_P0 + i] = path_k[i]
    res[R_SAFE] = safing_k
    res[R_FIRSTWAKE] = first_wake_k
    res[R_WAKE] = wake_k
    res[R_FX] = fault[0]
    res[R_FXK] = fault_k[0]
    res[R_FY] = fault[1]
    res[R_FYK] = fault_k[1]
    res[R_FU] = fault[2]
    res[R_FUK] = fault_k[2]
    res[R_NEV] = nev


@njit(cache=True)
def run_batch(
    cx_all,
    cy_all,
    pr_all,
    cu_all,
    upr_all,
    fitted_all,
    starts,
    p,
    bp,
    thr,
    slope,
    table,
    sinh,
    wj,
    wv,
    res_all,
    events_all,
):
    """Many streams, one after another (one core); ``starts`` has len(streams) + 1 offsets."""
    dummy = np.zeros((1, N_TRACE), np.int64)
    for s in range(starts.shape[0] - 1):
        a, b = starts[s], starts[s + 1]
        run_stream(
            cx_all[a:b],
            cy_all[a:b],
            pr_all[a:b],
            cu_all[a:b],
            upr_all[a:b],
            fitted_all[s],
            p,
            bp,
            thr,
            slope,
            table,
            sinh,
            wj,
            wv,
            dummy,
            False,
            res_all[s],
            events_all[s],
        )


def _result(
    ic: IntCalibration, res: np.ndarray, events: np.ndarray, n: int, t0_index: int, fitted: bool
) -> FirmwareResult:
    def opt(v):
        return None if v < 0 else int(v)

    fired = int(res[R_FIRED])
    wake = int(res[R_WAKE]) if fired >= 0 else int(res[R_FIRSTWAKE])
    nev = min(int(res[R_NEV]), events.shape[0])
    faults = []
    for ch, fi, ki in (("x", R_FX, R_FXK), ("y", R_FY, R_FYK), ("u", R_FU, R_FUK)):
        if res[fi]:
            faults.append({"channel": ch, "fault": fault_name(int(res[fi])), "index": int(res[ki])})
    return FirmwareResult(
        fs_hz=ic.fs_hz,
        t0_index=t0_index,
        belted=ic.belted,
        fire_index=opt(fired),
        wake_index=opt(wake),
        stages={
            "pretensioner": opt(res[R_PRET]),
            "first": opt(fired),
            "second": opt(res[R_SECOND]),
        },
        paths={name: opt(res[R_P0 + i]) for i, name in enumerate(KERNEL_PATHS)},
        safing_index=opt(res[R_SAFE]),
        events=[(int(events[i, 0]), int(events[i, 1])) for i in range(nev)],
        faults=faults,
        n_samples=n,
        upfront=upfront_status(fitted, fault_name(int(res[R_FU])) if res[R_FU] else None),
    )


class FastEngine:
    """Same interface as ``ReferenceEngine.run``; ``trace=True`` also returns the full trace."""

    def __init__(self, ic: IntCalibration) -> None:
        self.ic = ic
        self.params, self.tables = pack(ic)

    def run(
        self,
        counts_x,
        counts_y=None,
        present=None,
        t0_index: int = 0,
        trace: bool = False,
        counts_u=None,
        u_present=None,
    ):
        """``counts_u`` given: an upfront satellite is fitted (``u_present``: its samples)."""
        cx = codes(counts_x, "stream x")
        n = cx.size
        cy = _ints(counts_y, n, "stream y")
        pr = _flags(present, n, "stream present")
        cu = _ints(counts_u, n, "stream u")
        upr = _flags(u_present, n, "stream u_present")
        # the kernel reads every array at every sample index: a shorter one it would read past
        # its end (as garbage faults), a code beyond the ADC's range it would overflow on
        check_streams(self.ic, cx, cy, cu, (("present", pr), ("u_present", upr)))
        tr = np.zeros((n if trace else 1, N_TRACE), np.int64)
        res = np.zeros(R_COUNT, np.int64)
        events = np.zeros((MAX_EVENTS, 2), np.int64)
        fitted = counts_u is not None
        run_stream(cx, cy, pr, cu, upr, fitted, self.params, *self.tables, tr, trace, res, events)
        result = _result(self.ic, res, events, n, t0_index, fitted)
        return (result, tr) if trace else result

    def run_many(self, streams, t0_indices=None):
        """``streams``: list of (counts_x, counts_y or None[, counts_u or None]). Returns a list
        of FirmwareResult."""
        # each stream checked on its own: joined, a longer u beside a shorter x would pass as
        # one length and shift every later stream's samples
        xs, ys, us = [], [], []
        for i, s in enumerate(streams):
            what = f"stream {i}"
            x = codes(s[0], f"{what} x")
            y = _ints(s[1], x.size, f"{what} y")
            u = _ints(s[2] if len(s) > 2 else None, x.size, f"{what} u")
            try:
                check_streams(self.ic, x, y, u)
            except ValueError as e:
                raise ValueError(f"{what}: {e}") from None
            xs.append(x)
            ys.append(y)
            us.append(u)
        lengths = [x.size for x in xs]
        starts = np.zeros(len(streams) + 1, np.int64)
        starts[1:] = np.cumsum(lengths)
        cx, cy, cu = np.concatenate(xs), np.concatenate(ys), np.concatenate(us)
        ups = [s[2] if len(s) > 2 else None for s in streams]
        fitted = np.array([u is not None for u in ups], np.bool_)
        pr = np.ones(cx.size, np.bool_)
        res = np.zeros((len(streams), R_COUNT), np.int64)
        events = np.zeros((len(streams), MAX_EVENTS, 2), np.int64)
        run_batch(cx, cy, pr, cu, pr, fitted, starts, self.params, *self.tables, res, events)
        t0s = t0_indices or [0] * len(streams)
        return [
            _result(self.ic, res[i], events[i], lengths[i], t0s[i], bool(fitted[i]))
            for i in range(len(streams))
        ]


def _ints(v, n: int, what: str) -> np.ndarray:
    return np.zeros(n, np.int64) if v is None else codes(v, what)


def _flags(v, n: int, what: str) -> np.ndarray:
    return np.ones(n, np.bool_) if v is None else flags(v, what)
