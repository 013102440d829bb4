"""The lateral module's calibration in the firmware's integers, converted once at load.

Units and formats of every signal in the lateral per-sample path (module rate fs)::

    signal            width  format / unit                                  range, saturation
    raw_y, raw_z      16     central ADC counts (the frontal module's LSB)   12-bit code
    a_y, a_z          32     AU = LSB / 256 (offset removed by the front end)
    raw_sl, raw_sr    16     side satellite counts, SIDE_SENSOR (0.46875 g)  10-bit code
    s_l, s_r          32     AU_s = satellite LSB / 256, read inboard-positive (left: -Y)
    side_sum          32     AU_s, sum over the window (no division: the threshold is a sum)
    raw_p             16     gyro counts, GYRO_SENSOR (0.146484375 deg/s)   12-bit code
    p                 32     AU_p = gyro LSB / 256 (deg/s), offset tracked at rest
    phi               32     U_phi = AU_p / fs (2.86e-7 deg at 2 kHz), saturates at
                             +/-INT32_MAX (+/-614 deg at 2 kHz, +/-61 deg at 20 kHz: the
                             calibration refuses a rate where theta_c would not fit);
                             phi + p and the leak's rounding add are 64-bit, then saturated; leak phi -= round_shift(phi, leak_shift) while
                             |p| < leak_below (a real roll is integrated without it)
    raw_dl, raw_dr    16     door pressure counts, DOOR_SENSOR (0.1 kPa)      10-bit code
    d_l, d_r          32     AU_d = door LSB / 256 (kPa above the tracked ambient)
    door rise         32     AU_d, d[k] - d[k - door_n] (no division: the threshold is AU_d)
    p_thr table       32     AU_p at every ``PHI_STEP_DEG`` of roll angle from 0 to theta_c,
                             linear between points: t[i] + c_div(dt * r, step) (C division)
    counters          32     samples

Thresholds are rounded to the nearest integer of their unit; ``rounding`` lists every one whose
realised value differs from the TOML value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sensing.calibration import Calibration
from sensing.kinematics import G0
from sensing.sensor import DOOR_SENSOR, GYRO_SENSOR, SIDE_SENSOR

from ..errors import FirmwareConfigError
from ..fixedpoint import INT32_MAX
from ..intcal import Rounding

PHI_STEP_DEG = 2.0  # the critical-rate table's spacing in roll angle (p_c is smooth)
# The gyro's plausibility (hardware, not calibration). A multi-turn rollover keeps the gyro
# on its rail for seconds (the library's 48 km/h dolly: 545 deg/s peak, 1 s on the rail and
# more), so only 5 s on a rail is a fault; a short is caught by the slew test when it jumps
# there. The 100 Hz band limits a full-scale step to about 90 deg/s per ms; the library's
# fastest trip changes 27 deg/s per ms: 120 deg/s per ms is a wire, not a roll.
GYRO_RAIL_MS = 5000.0
GYRO_SLEW_DPS_PER_MS = 120.0
# A door's pressure this far off its tracked ambient is not "quiet" (the stuck test's level:
# hardware, not calibration; a cavity at rest reads its ambient within a few hundred Pa)
DOOR_QUIET_KPA = 1.0
# A crash drives a door's pressure onto the rail for milliseconds (the burst membrane vents it
# within tens): a sensor shorted to a rail stays there, so 50 ms on it is a fault
DOOR_RAIL_MS = 50.0


@dataclass(frozen=True)
class LateralIntCal:
    fs_hz: float
    # central Y / Z (the module's ADC)
    c_lsb_g: float
    c_counts_min: int
    c_counts_max: int
    c_quiet_au: int
    # side satellites
    s_lsb_g: float
    s_counts_min: int
    s_counts_max: int
    s_quiet_au: int
    # gyro
    p_lsb_dps: float
    p_counts_min: int
    p_counts_max: int
    p_quiet_au: int
    p_sat_n: int  # the gyro on a rail this many samples: saturation fault
    p_slew_max: int  # gyro counts per sample beyond which a step is implausible
    # door pressure sensors
    d_lsb_kpa: float
    d_counts_min: int
    d_counts_max: int
    d_quiet_au: int
    d_sat_n: int  # a door sensor on a rail this many samples: saturation fault
    off_shift: int
    sat_n: int
    stuck_n: int
    missing_n: int
    # side path
    side_on: bool
    side_n: int
    side_thr: int  # AU_s summed over side_n
    side_safe_au: int  # central Y AU
    side_safe_dwell_n: int
    side_wake_au: int  # AU_s
    side_awake_n: int
    # door-pressure path
    door_on: bool
    door_n: int  # the rise's window, samples
    door_rise_au: int  # AU_d
    door_hold_n: int  # the rise and the level on end, samples
    door_dwell_n: int
    door_sat_thr: int  # AU_s summed over side_n (the side path's window sum)
    # rollover path
    roll_on: bool
    roll_step_u: int  # the table's spacing, U_phi
    roll_thr_au: tuple[int, ...]  # AU_p at 0, step, 2 step, ... (the last: theta_c or beyond)
    roll_theta_u: int  # theta_c, U_phi
    roll_floor_au: int
    roll_min_u: int  # min_angle_deg, U_phi
    roll_angle_u: int  # angle_fire_deg, U_phi
    roll_leak_shift: int
    roll_leak_below_au: int
    roll_rest_p_au: int
    roll_rest_c_au: int  # central AU (Y and Z)
    roll_rest_n: int
    roll_safe_y_au: int
    roll_safe_z_au: int
    roll_safe_dwell_n: int
    rounding: tuple[Rounding, ...] = ()

    @property
    def c_au_g(self) -> float:
        return self.c_lsb_g / 256.0

    @property
    def s_au_g(self) -> float:
        return self.s_lsb_g / 256.0

    @property
    def p_au_dps(self) -> float:
        return self.p_lsb_dps / 256.0

    @property
    def d_au_kpa(self) -> float:
        return self.d_lsb_kpa / 256.0

    @property
    def phi_unit_deg(self) -> float:
        return self.p_au_dps / self.fs_hz

    @property
    def side_dv_unit_kmh(self) -> float:
        """One count of the satellite's window sum as delta-V, km/h."""
        return self.s_au_g * G0 / self.fs_hz * 3.6


def to_lateral_int_calibration(cal: Calibration) -> LateralIntCal:
    """Convert ``cal``'s ``side`` and ``rollover`` sections (they do not depend on the belt)."""
    m = cal.module
    fs = m.fs_hz
    c_lsb = 2.0 * m.range_g / (1 << m.bits)
    c_au = c_lsb / 256.0
    s_au = SIDE_SENSOR.lsb_g / 256.0
    p_au = GYRO_SENSOR.lsb_g / 256.0
    u_phi = p_au / fs
    rounding: list[Rounding] = []

    def q(key: str, value: float, unit: float) -> int:
        n = int(round(value / unit))
        if abs(n) > INT32_MAX:
            raise FirmwareConfigError(key, f"{value} does not fit 32 bits at {unit:.3e}")
        if n * unit != value:
            rounding.append(Rounding(key, value, n * unit))
        return n

    sd, ro, dr = cal.side, cal.rollover, cal.door
    d_au = DOOR_SENSOR.lsb_g / 256.0
    side_n = cal.samples(sd.window_ms)
    theta_c = math.atan(ro.track_m / (2.0 * ro.cg_height_m))
    r_edge = math.hypot(ro.track_m / 2.0, ro.cg_height_m)
    # p_c(phi) = sqrt(2 g R (1 - cos(theta_c - phi)) / (K^2 + R^2)): the mass cancels
    i_edge_per_m = ro.roll_gyration_m**2 + r_edge**2
    n_pts = int(math.ceil(math.degrees(theta_c) / PHI_STEP_DEG)) + 1
    floor_au = q("rollover.rate_floor_dps", ro.rate_floor_dps, p_au)
    table = []
    for i in range(n_pts):
        phi = math.radians(i * PHI_STEP_DEG)
        gap = max(0.0, theta_c - phi)
        pc = math.degrees(math.sqrt(2.0 * G0 * r_edge * (1.0 - math.cos(gap)) / i_edge_per_m))
        table.append(max(floor_au, int(round(ro.rate_margin * pc / p_au))))
    leak_n = ro.angle_leak_s * fs
    leak_shift = max(1, int(round(math.log2(leak_n))))
    if (1 << leak_shift) != leak_n:
        rounding.append(Rounding("rollover.angle_leak_s", ro.angle_leak_s, (1 << leak_shift) / fs))
    if math.degrees(theta_c) / u_phi >= INT32_MAX // 2:
        raise FirmwareConfigError(
            "rollover",
            f"the stability angle {math.degrees(theta_c):.1f} deg does not fit the roll angle's "
            f"32 bits at {fs:g} Hz (the unit is {u_phi:.2e} deg)",
        )
    return LateralIntCal(
        fs_hz=fs,
        c_lsb_g=c_lsb,
        c_counts_min=-(1 << (m.bits - 1)),
        c_counts_max=(1 << (m.bits - 1)) - 1,
        c_quiet_au=q("wakeup.quiet_g", cal.wakeup.quiet_g, c_au),
        s_lsb_g=SIDE_SENSOR.lsb_g,
        s_counts_min=SIDE_SENSOR.counts_min,
        s_counts_max=SIDE_SENSOR.counts_max,
        s_quiet_au=q("wakeup.quiet_g (side satellite)", cal.wakeup.quiet_g, s_au),
        p_lsb_dps=GYRO_SENSOR.lsb_g,
        p_counts_min=GYRO_SENSOR.counts_min,
        p_counts_max=GYRO_SENSOR.counts_max,
        p_quiet_au=q("rollover.rest_dps (gyro quiet)", ro.rest_dps, p_au),
        p_sat_n=cal.samples(GYRO_RAIL_MS),
        p_slew_max=int(round(GYRO_SLEW_DPS_PER_MS * 1000.0 / fs / GYRO_SENSOR.lsb_g)),
        d_lsb_kpa=DOOR_SENSOR.lsb_g,
        d_counts_min=DOOR_SENSOR.counts_min,
        d_counts_max=DOOR_SENSOR.counts_max,
        d_quiet_au=q("(door quiet level)", DOOR_QUIET_KPA, d_au),
        d_sat_n=cal.samples(DOOR_RAIL_MS),
        off_shift=cal.offset.gain_shift,
        sat_n=4,
        stuck_n=60,
        missing_n=2,
        side_on=sd.enabled,
        side_n=side_n,
        side_thr=q("side.dv_kmh", sd.dv_kmh, s_au * G0 / fs * 3.6),
        side_safe_au=q("side.safing_g", sd.safing_g, c_au),
        side_safe_dwell_n=cal.samples(sd.safing_dwell_ms),
        side_wake_au=q("side.wake_g", sd.wake_g, s_au),
        side_awake_n=cal.samples(sd.awake_ms),
        door_on=dr.enabled,
        door_n=cal.samples(dr.window_ms),
        door_rise_au=q("door.rise_kpa", dr.rise_kpa, d_au),
        door_hold_n=cal.samples(dr.hold_ms),
        door_dwell_n=cal.samples(dr.dwell_ms),
        door_sat_thr=q("door.sat_dv_kmh", dr.sat_dv_kmh, s_au * G0 / fs * 3.6),
        roll_on=ro.enabled,
        roll_step_u=q("(rollover table step)", PHI_STEP_DEG, u_phi),
        roll_thr_au=tuple(table),
        roll_theta_u=int(round(math.degrees(theta_c) / u_phi)),
        roll_floor_au=floor_au,
        roll_min_u=q("rollover.min_angle_deg", ro.min_angle_deg, u_phi),
        roll_angle_u=q("rollover.angle_fire_deg", ro.angle_fire_deg, u_phi),
        roll_leak_shift=leak_shift,
        roll_leak_below_au=q("rollover.leak_below_dps", ro.leak_below_dps, p_au),
        roll_rest_p_au=q("rollover.rest_dps", ro.rest_dps, p_au),
        roll_rest_c_au=q("rollover.rest_g", ro.rest_g, c_au),
        roll_rest_n=cal.samples(ro.rest_ms),
        roll_safe_y_au=q("rollover.safing_y_g", ro.safing_y_g, c_au),
        roll_safe_z_au=q("rollover.safing_z_g", ro.safing_z_g, c_au),
        roll_safe_dwell_n=cal.samples(ro.safing_dwell_ms),
        rounding=tuple(rounding),
    )
