"""The calibration converted to the firmware's integers, once, at load.

Units and formats of every signal in the per-sample path (module rate fs, LSB = 2 range / 2**bits;
``AU`` = LSB / 256, the acceleration unit; ``U_dv`` = AU g0 / fs, the velocity unit)::

    signal              width  format / unit                      range, saturation
    raw_x, raw_y        16     ADC counts, signed 12-bit code      -2048 .. 2047 (rails = clipped)
    off_q16             32     offset, counts * 2**16              tracks while asleep
    a (corrected)       32     AU = counts * 2**8 - off_q16 >> 8   +/- 2**20
    dv_acc              32     U_dv (1.12e-6 m/s at 2 kHz, 12 bit) saturates (~2400 m/s)
    d_acc               32     U_dv / fs (5.6e-10 m)               saturates at 1.2 m (modules whose
                                                                   ceiling is under 254 mm refused)
    mwa_sum, mwa        32     AU (sum over N, then C division by N)
    mwa_thr             32     AU, table interpolated in dv_acc with Q16 slopes; where the
                               satellite judges (thr * scale_q8) >> 8, scale Q8 (1 .. 4)
    red_e, red_kd       32     U_v**2, U_v = 1024 U_dv; e = (dv_acc >> 10)**2 >> 1; kd = k_q16 d >> 16
    few c_n             64     sum of a * sine table (Q14), then C division by W * 2**13 -> AU
    few jerk            32     Q12: AU per sample; dv second half: U_dv via Q12 weights
    prd                 64     (AU g0)**2 = 5.04e-6 m^2/s^4 at 12 bit; a**2 + ((dv >> 6) j >> 6)
    bit_s, safe_s       32     U_dv, floored at 0 (Lindley recursion)
    sts m, plateau, s   32     AU: C division of window sums; plateau = min of m over a window
    sts rise            32     AU: s - the plateau window's newest m
    guard seg, excess   32     AU: isqrt(D**2 + da**2) - D, D = kappa dt / AU
    raw_u               16     upfront satellite counts, signed 10-bit code   -512 .. 511
    a_u                 32     AU_u = counts_u * 2**8 - off_u_q16 >> 8 (its own LSB / 256)
    ufs_sum             32     AU_u, sum over the window (no division: the threshold is a sum)
    ufs_hold            32     samples left of a latched hit (hold_n on a hit, then down to 0)
    sts slow, act       32     AU * 2**8: EMAs of a (alpha 2**-sts_rough_slow_shift) and of
                               |a << 8 - slow| (2**-sts_rough_shift), every sample; act taken
                               at the wake-up gates the STS path (sensing.stiffening.ROUGH_LIMIT_G)
    sts abs_sum         32     U_dv: sum of |a| since the wake-up (saturates at 2**31 - 1); the STS
                               path asks dv_acc >= abs_sum >> 1 (ONE_SIDED_SHIFT 1; a shift of a value >= 0)
    x_mean_q8           32     AU * 2**8: the corrected X's mean over seconds (EMA, alpha
                               2**-x_mean_shift, rounding shift), every sample; |x_mean| >=
                               x_mean_limit_q8 before a fire latches the X offset fault
    counters            32     samples

Thresholds are rounded to the nearest integer of their unit; ``IntCalibration.rounding`` lists
every one whose realised value differs from the TOML value, with the relative change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sensing.calibration import Calibration
from sensing.kinematics import G0
from sensing.sensor import UPFRONT_SENSOR
from sensing.stiffening import (
    ROUGH_LIMIT_G,
    ROUGH_MS,
    ROUGH_SLOW_MS,
    ema_shift,
)

from .errors import FirmwareConfigError
from .fixedpoint import INT32_MAX, INT64_MAX

SINE_Q = 14
RED_SHIFT = 10
# What the 32-bit formats must hold for a module rate and ADC width (helper 30: a valid
# module.bits = 16 or fs_hz = 8000 clamped the occupant travel at 75 mm, under the 127 mm the
# 5 in - 30 ms rule is built on, and RED fired 5 ms early or never, unsaid):
# - d_acc (U_dv / fs): twice the 127 mm point, so every fire that can be in time (the occupant
#   still short of 127 mm) sees d exact, and a late one is never made early;
# - RED's e ((dv >> RED_SHIFT)**2 >> 1, U_v**2): a delta-V of 100 km/h, beyond any crash's (a
#   56 km/h barrier test's delta-V, rebound included, is about 65 km/h).
D_CEILING_MIN_M = 2 * 0.127
RED_DV_CEILING_MIN_KMH = 100.0
# X's offset plausibility (the module's, not the calibration's): the corrected X's mean over
# about 4 s against 1 g. The tracker keeps it near 0 while the algorithm sleeps; an offset it
# cannot follow (a step at or above the wake level keeps the algorithm awake; one at or below
# minus the wake level holds the tracker) moves it to the step. No crash reaches it: a delta-V
# of 39 m/s (140 km/h) in one short pulse gives 1 g at its peak (delta-V / 4 s); no braking
# or slope either (below the wake level the tracker follows them).
X_MEAN_S = 4.0
X_MEAN_LIMIT_G = 1.0
Q16 = 16
Q12 = 12


@dataclass(frozen=True)
class Rounding:
    key: str
    requested: float
    realised: float

    @property
    def relative_change(self) -> float:
        return 0.0 if self.requested == 0 else (self.realised - self.requested) / self.requested


@dataclass(frozen=True)
class IntCalibration:
    belted: bool
    fs_hz: float
    lsb_g: float
    counts_min: int
    counts_max: int
    off_shift: int
    wake_au: int
    max_awake_n: int
    quiet_n: int
    quiet_au: int
    mwa_on: bool
    mwa_n: int
    mwa_bp_acc: tuple[int, ...]
    mwa_thr_au: tuple[int, ...]
    mwa_slope_q16: tuple[int, ...]
    red_on: bool
    red_k_q16: int
    red_e0: int
    few_on: bool
    few_n: int
    few_k: int
    few_table: tuple[tuple[int, ...], ...]
    few_div: int
    few_wj_q12: tuple[int, ...]
    few_wv_q12: tuple[int, ...]
    few_prd_thr: int
    few_min_dv_acc: int
    few_soft_then_stiff: bool
    bit_on: bool
    bit_bias_au: int
    bit_dv_acc: int
    sts_on: bool
    sts_avg_n: int
    sts_plateau_n: int
    sts_gap_n: int
    sts_short_n: int
    sts_plateau_au: int
    sts_stiff_au: int
    sts_max_dv_acc: int
    mwa_sat_scale_q8: int  # the table's scale where the satellite judges, Q8
    sts_rise_au: int  # asked only with a healthy satellite (sensing.calibration.Sts)
    guard_on: bool
    guard_n: int
    guard_d_au: int
    guard_base_au: int
    guard_slope_q16: int
    safe_bias_au: int
    safe_dv_acc: int
    safe_dwell_n: int
    s2_dv_acc: int
    s2_win_n: int
    pt_dv_acc: int
    u_lsb_g: float  # the upfront satellite's LSB (sensing.sensor.UPFRONT_SENSOR)
    u_counts_min: int
    u_counts_max: int
    u_quiet_au: int  # the quiet level in the satellite's AU (its stuck test)
    ufs_on: bool
    ufs_n: int
    ufs_dv_thr: int  # the window sum that fires, AU_u samples
    ufs_min_dv_acc: int
    ufs_hold_n: int  # samples a satellite hit stays latched (its own included)
    x_mean_shift: int  # the X plausibility mean's alpha, 2**-shift (X_MEAN_S)
    x_mean_limit_q8: int  # X_MEAN_LIMIT_G in AU * 2**8
    sts_rough_slow_shift: int  # the rough-road gate's slow mean, alpha 2**-shift
    sts_rough_shift: int  # its activity EMA, alpha 2**-shift
    sts_rough_limit_q8: int  # sensing.stiffening.ROUGH_LIMIT_G in AU * 2**8
    sat_n: int = 4  # consecutive samples on a rail: saturation fault
    stuck_n: int = 60  # 30 ms unchanged while awake and decelerating: stuck fault
    missing_n: int = 2  # consecutive missing samples (two sample periods): timeout fault
    rounding: tuple[Rounding, ...] = field(default=(), compare=False)

    @property
    def au_g(self) -> float:
        return self.lsb_g / 256.0

    @property
    def u_au_g(self) -> float:
        """The upfront satellite's acceleration unit, g."""
        return self.u_lsb_g / 256.0

    @property
    def kmh_per_ufs_sum(self) -> float:
        """The UFS window sum (AU_u samples) in km/h."""
        return self.u_au_g * G0 / self.fs_hz * 3.6

    @property
    def u_dv_mps(self) -> float:
        return self.au_g * G0 / self.fs_hz

    def dv_kmh(self, dv_acc: int) -> float:
        return dv_acc * self.u_dv_mps * 3.6

    @property
    def kmh_per_u_dv(self) -> float:
        """A velocity integer (dv, safing, BIT) in km/h."""
        return self.u_dv_mps * 3.6

    @property
    def prd_unit(self) -> float:
        """The FEW power rate density's unit, (AU g0)**2, in m^2/s^4."""
        return (self.au_g * G0) ** 2

    @property
    def u_d_m(self) -> float:
        """The displacement unit: U_dv / fs, m."""
        return self.u_dv_mps / self.fs_hz

    @property
    def u_v_mps(self) -> float:
        """The residual-energy path's velocity unit: 2**RED_SHIFT U_dv, m/s."""
        return self.u_dv_mps * (1 << RED_SHIFT)


def to_int_calibration(cal: Calibration, belted: bool = False) -> IntCalibration:
    """Convert ``cal`` for one belt status. Raises FirmwareConfigError for what does not fit."""
    m = cal.module
    lsb = 2.0 * m.range_g / (1 << m.bits)
    au = lsb / 256.0
    fs = m.fs_hz
    u_dv = au * G0 / fs
    u_d = u_dv / fs
    u_v = u_dv * (1 << RED_SHIFT)
    th = cal.thresholds(belted)
    rounding: list[Rounding] = []

    def q(key: str, value: float, unit: float, limit: int = INT32_MAX) -> int:
        n = int(round(value / unit))
        if abs(n) > limit:
            raise FirmwareConfigError(
                key, f"{value} does not fit its width at {unit:.3e} per count"
            )
        if n * unit != value:
            rounding.append(Rounding(key, value, n * unit))
        return n

    def g(key: str, v: float) -> int:
        return q(key, v, au)

    def kmh(key: str, v: float) -> int:
        return q(key, v, u_dv * 3.6)

    belt = "belted" if belted else "unbelted"
    bp = tuple(
        kmh(f"mwa.dv_breakpoints_kmh[{i}]", v) for i, v in enumerate(cal.mwa.dv_breakpoints_kmh)
    )
    thr = tuple(g(f"thresholds.{belt}.mwa_table_g[{i}]", v) for i, v in enumerate(th.mwa_table_g))
    slopes = tuple(
        int(round((thr[i + 1] - thr[i]) * (1 << Q16) / (bp[i + 1] - bp[i])))
        for i in range(len(bp) - 1)
    )
    few_n = cal.samples(cal.few.window_ms)
    k = cal.few.n_terms
    table = tuple(
        tuple(
            int(round((1 << SINE_Q) * math.sin(n * math.pi * (j + 0.5) / few_n)))
            for j in range(few_n)
        )
        for n in range(1, k + 1)
    )
    wj = tuple(int(round((1 << Q12) * n * math.pi / few_n * _cos_half(n))) for n in range(1, k + 1))
    wv = tuple(
        int(round((1 << Q12) * few_n / (n * math.pi) * (_cos_half(n) - (-1) ** n)))
        for n in range(1, k + 1)
    )
    prd_unit = (au * G0) ** 2  # m^2/s^4 per PRD count
    red_k = th.red_slope_g * G0 * u_d / (u_v * u_v)  # kd in U_v^2 per d_acc count
    red_k_q16 = int(round(red_k * (1 << Q16)))
    if red_k_q16 * 1.0 / (1 << Q16) != red_k:
        rounding.append(
            Rounding(
                f"thresholds.{belt}.red_slope_g",
                th.red_slope_g,
                red_k_q16 / (1 << Q16) * u_v * u_v / (G0 * u_d),
            )
        )
    guard_slope = th.guard_slope_g_per_kmh * 3.6 * G0 / fs  # AU per dv_acc count (AU cancels)
    guard_slope_q16 = int(round(guard_slope * (1 << Q16)))
    guard_d_g = cal.guard.kappa_g_per_ms * 1000.0 / fs
    u_lsb = UPFRONT_SENSOR.lsb_g
    u_au = u_lsb / 256.0
    ic = IntCalibration(
        belted=belted,
        fs_hz=fs,
        lsb_g=lsb,
        counts_min=-(1 << (m.bits - 1)),
        counts_max=(1 << (m.bits - 1)) - 1,
        off_shift=cal.offset.gain_shift,
        wake_au=g("wakeup.threshold_g", cal.wakeup.threshold_g),
        max_awake_n=cal.samples(cal.wakeup.max_awake_ms),
        quiet_n=cal.samples(cal.wakeup.quiet_ms),
        quiet_au=g("wakeup.quiet_g", cal.wakeup.quiet_g),
        mwa_on=cal.mwa.enabled,
        mwa_n=cal.samples(cal.mwa.window_ms),
        mwa_bp_acc=bp,
        mwa_thr_au=thr,
        mwa_slope_q16=slopes,
        red_on=cal.red.enabled,
        red_k_q16=red_k_q16,
        red_e0=q(f"thresholds.{belt}.red_e0_j_per_kg", th.red_e0_j_per_kg, u_v * u_v),
        few_on=cal.few.enabled,
        few_n=few_n,
        few_k=k,
        few_table=table,
        few_div=few_n << (SINE_Q - 1),
        few_wj_q12=wj,
        few_wv_q12=wv,
        few_prd_thr=q(
            f"thresholds.{belt}.few_prd_kw_per_kg_s",
            th.few_prd_kw_per_kg_s * 1000.0,
            prd_unit,
            INT64_MAX >> 2,
        ),
        few_min_dv_acc=kmh(f"thresholds.{belt}.few_min_dv_kmh", th.few_min_dv_kmh),
        few_soft_then_stiff=cal.few.require_soft_then_stiff,
        bit_on=cal.bit.enabled,
        bit_bias_au=g(f"thresholds.{belt}.bit_bias_g", th.bit_bias_g),
        bit_dv_acc=kmh(f"thresholds.{belt}.bit_dv_kmh", th.bit_dv_kmh),
        sts_on=cal.sts.enabled,
        sts_avg_n=cal.samples(cal.sts.window_ms),
        sts_plateau_n=cal.samples(cal.sts.plateau_ms),
        sts_gap_n=cal.delay_samples(cal.sts.gap_ms),
        sts_short_n=cal.samples(cal.sts.short_ms),
        sts_plateau_au=g(f"thresholds.{belt}.sts_plateau_g", th.sts_plateau_g),
        sts_stiff_au=g(f"thresholds.{belt}.sts_stiff_g", th.sts_stiff_g),
        sts_max_dv_acc=kmh(f"thresholds.{belt}.sts_max_dv_kmh", th.sts_max_dv_kmh),
        mwa_sat_scale_q8=q(f"thresholds.{belt}.mwa_sat_scale", th.mwa_sat_scale, 1.0 / 256),
        sts_rise_au=g(f"thresholds.{belt}.sts_rise_g", th.sts_rise_g),
        guard_on=cal.guard.enabled,
        guard_n=cal.samples(cal.guard.window_ms),
        guard_d_au=g("guard.kappa_g_per_ms (as g per sample)", guard_d_g),
        guard_base_au=g(f"thresholds.{belt}.guard_base_g", th.guard_base_g),
        guard_slope_q16=guard_slope_q16,
        safe_bias_au=g("safing.bias_g", cal.safing.bias_g),
        safe_dv_acc=kmh("safing.dv_kmh", cal.safing.dv_kmh),
        safe_dwell_n=cal.samples(cal.safing.dwell_ms),
        s2_dv_acc=kmh("stages.stage2_dv_kmh", cal.stages.stage2_dv_kmh),
        s2_win_n=cal.samples(cal.stages.stage2_window_ms),
        pt_dv_acc=kmh("stages.pretensioner_dv_kmh", cal.stages.pretensioner_dv_kmh),
        u_lsb_g=u_lsb,
        u_counts_min=UPFRONT_SENSOR.counts_min,
        u_counts_max=UPFRONT_SENSOR.counts_max,
        u_quiet_au=q("wakeup.quiet_g (satellite)", cal.wakeup.quiet_g, u_au),
        ufs_on=cal.ufs.enabled,
        ufs_n=cal.samples(cal.ufs.window_ms),
        ufs_dv_thr=q(f"thresholds.{belt}.ufs_dv_kmh", th.ufs_dv_kmh, u_au * G0 / fs * 3.6),
        ufs_min_dv_acc=kmh(f"thresholds.{belt}.ufs_min_dv_kmh", th.ufs_min_dv_kmh),
        ufs_hold_n=cal.samples(cal.ufs.hold_ms),
        x_mean_shift=ema_shift(X_MEAN_S, fs),
        x_mean_limit_q8=int(round(X_MEAN_LIMIT_G / au)) << 8,
        sts_rough_slow_shift=ema_shift(ROUGH_SLOW_MS / 1000.0, fs),
        sts_rough_shift=ema_shift(ROUGH_MS / 1000.0, fs),
        sts_rough_limit_q8=int(round(ROUGH_LIMIT_G / au)) << 8,
        rounding=tuple(rounding),
    )
    if max(ic.mwa_thr_au) * ic.mwa_sat_scale_q8 > INT32_MAX:  # the MWA path's product, 32 bits
        raise FirmwareConfigError(
            f"thresholds.{belt}.mwa_sat_scale",
            f"{th.mwa_sat_scale} times the table's {max(th.mwa_table_g)} g does not fit 32 bits "
            f"at {au:.3e} g per AU",
        )
    # the module's formats as a whole, once every key has been checked on its own
    what = f"module.fs_hz {fs:g} Hz, module.bits {m.bits}, module.range_g {m.range_g:g} g"
    d_ceiling_m = INT32_MAX * u_d
    if d_ceiling_m < D_CEILING_MIN_M:
        raise FirmwareConfigError(
            "module.fs_hz, module.bits",
            f"{what}: the occupant-travel integer saturates at {1000 * d_ceiling_m:.0f} mm, "
            f"under {1000 * D_CEILING_MIN_M:.0f} mm (twice the 5 in point of the RTTF); a "
            "lower rate or fewer bits hold it",
        )
    red_ceiling_kmh = math.sqrt(2.0 * INT32_MAX) * u_v * 3.6
    if cal.red.enabled and red_ceiling_kmh < RED_DV_CEILING_MIN_KMH:
        raise FirmwareConfigError(
            "module.fs_hz, module.bits",
            f"{what}: the residual-energy integer saturates at a delta-V of "
            f"{red_ceiling_kmh:.0f} km/h, under {RED_DV_CEILING_MIN_KMH:g} km/h; a lower rate or "
            "fewer bits hold it (or red.enabled = false)",
        )
    return ic


def _cos_half(n: int) -> int:
    """cos(n pi / 2) exactly: 1, 0, -1, 0 for n = 0, 1, 2, 3 (mod 4)."""
    return (1, 0, -1, 0)[n % 4]


def _sin_half(n: int) -> int:
    return (0, 1, 0, -1)[n % 4]


SIN_HALF = _sin_half
