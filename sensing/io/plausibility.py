"""Plausibility of an imported X channel as a vehicle crash pulse.

A file that parses cleanly can still be read wrongly: J211 signs taken as decel-positive make a
57 km/h barrier test a velocity *gain* (no deploy, exit 0); m/s^2 taken as g makes it ten times as
severe (a negative RTTF). These checks turn such silent wrong answers into an error that names
the option that fixes it, or, when the user has stated that option explicitly (they know the
file: a rear impact does speed the vehicle up), into a logged warning.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from ..conditioning import pretrigger_samples
from ..errors import PulsePlausibilityError
from ..kinematics import G0, delta_v
from ..pulse import Pulse

log = logging.getLogger(__name__)

# The part of the record the checks look at: a vehicle crash pulse is over within 300 ms, and
# a long record's bias drift must not integrate into a false delta-V.
WINDOW_S = 0.300
# Velocity change that makes a pulse "crash-sized": below it no module fires either way.
CRASH_DV_KMH = 8.0
# No vehicle changes speed by more than this within 300 ms (a car-to-car closing speed of 250
# km/h is beyond every test programme); m/s^2 read as g gives ~10x the true figure.
MAX_DV_KMH = 250.0
# The 5 in - 30 ms rule's figures (see ``kinematics.required_time_to_fire``).
TRAVEL_M = 0.127
INFLATION_S = 0.030


def _bias_free_window(pulse: Pulse, name: str = "x", window_s: float = WINDOW_S) -> np.ndarray:
    """Channel ``name`` from time zero over ``window_s``, less its pre-trigger mean (up to 20
    ms before time zero)."""
    a = np.asarray(pulse.channel(name), dtype=float)
    t0, fs = pulse.t0_index, pulse.fs_hz
    n_pre = pretrigger_samples(pulse)
    bias = float(a[t0 - n_pre : t0].mean()) if n_pre >= 1 else 0.0
    n = max(2, int(round(window_s * fs)) + 1)
    return a[t0 : t0 + n] - bias


# Before time zero the vehicle is at rest: an X channel averaging more than this there is not
# (time zero set after first contact), or carries an offset no crash sensor has.
REST_BIAS_G = 5.0


def check_at_rest_before_time_zero(pulse: Pulse, path: Path) -> None:
    """The X channel's mean over the pre-trigger data (up to 20 ms before time zero) within
    +/- ``REST_BIAS_G``. Beyond it, the bias removal would subtract the crash itself (a barrier
    test read as a vehicle speeding up, a "wrong polarity" that is not), and the module, whose
    first sample is its zero-g offset, would read the crash that much lower. Only X: the
    plausibility checks and the RTTF are X's, and a satellite on its rail before the crash is a
    sensor fault the module must meet (its fault latch and the central-only fallback), not a
    file to refuse."""
    t0, fs = pulse.t0_index, pulse.fs_hz
    n_pre = pretrigger_samples(pulse)
    if n_pre < 1 or "x" not in pulse.channel_names:
        return
    bias = float(np.mean(pulse.x_g[t0 - n_pre : t0]))
    if abs(bias) > REST_BIAS_G:
        raise PulsePlausibilityError(
            path,
            f"x averages {bias:+.1f} g over the {1000.0 * n_pre / fs:.1f} ms before time zero: "
            f"not a vehicle at rest (is time zero after first contact, or the channel's offset "
            f"that large?); the module's offset would take the crash in",
        )


def _finder(path: Path, warnings: list[str]):
    """A finding is an error, unless the user stated the option that decides it: then a logged
    warning, kept in ``warnings``."""

    def finding(message: str, explicit: bool) -> None:
        if not explicit:
            raise PulsePlausibilityError(path, message)
        log.warning("%s: %s", path, message)
        warnings.append(message)

    return finding


def check_plausibility(
    pulse: Pulse,
    path: Path,
    *,
    polarity: str,
    polarity_explicit: bool,
    units_explicit: bool,
) -> list[str]:
    """Raise ``PulsePlausibilityError`` (or, for a stated option, log a warning) when the X
    channel cannot be a vehicle crash pulse as read. Returns the warnings logged."""
    a = _bias_free_window(pulse)
    if a.size < 2:
        return []
    fs = pulse.fs_hz
    dv = delta_v(a, fs)  # m/s
    dv_kmh = dv * 3.6
    warnings: list[str] = []
    finding = _finder(path, warnings)
    k_hi, k_lo = int(np.argmax(dv_kmh)), int(np.argmin(dv_kmh))
    hi, lo = float(dv_kmh[k_hi]), float(dv_kmh[k_lo])
    units_hint = "are the values in m/s^2 read as g? state the units with --units"
    if max(hi, -lo) > MAX_DV_KMH:
        k = k_hi if hi >= -lo else k_lo
        finding(
            f"delta-V {dv_kmh[k]:.0f} km/h at {1000.0 * k / fs:.1f} ms is beyond any vehicle "
            f"crash ({MAX_DV_KMH:g} km/h): {units_hint}",
            units_explicit,
        )
        return warnings
    finding_speed = _speed_disagrees(pulse, max(hi, -lo))
    if finding_speed:  # stated units: a warning, and the other checks still run (helper 34)
        finding(finding_speed, units_explicit)
    # occupant free flight over the first 30 ms: 5 in before 30 ms means a negative RTTF
    n30 = min(dv.size, int(round(INFLATION_S * fs)) + 1)
    d = np.concatenate(([0.0], np.cumsum((dv[1:n30] + dv[: n30 - 1]) * (0.5 / fs))))
    reach = np.flatnonzero(d >= TRAVEL_M)
    if reach.size:
        rttf_ms = 1000.0 * (reach[0] / fs - INFLATION_S)
        finding(
            f"RTTF {rttf_ms:.1f} ms is negative (the occupant travels 5 in before "
            f"{1000.0 * reach[0] / fs:.1f} ms): no vehicle crash is that severe; {units_hint}",
            units_explicit,
        )
    if lo < -CRASH_DV_KMH and -lo > max(hi, 0.0):
        other = "decel-positive" if polarity == "j211" else "j211"
        read = (
            "J211 (deceleration negative, negated on import)"
            if polarity == "j211"
            else "decel-positive (deceleration positive, as read)"
        )
        finding(
            f"delta-V reaches {lo:.1f} km/h at {1000.0 * k_lo / fs:.1f} ms: the vehicle speeds "
            f"up, a crash pulse read with the wrong polarity (read as {read}); "
            f"pass --polarity {other} if the file records deceleration as "
            f"{'positive' if other == 'decel-positive' else 'negative (SAE J211: NHTSA, DIAdem, asammdf exports)'}"
            f", or --polarity {polarity} to accept it as it is (e.g. a rear impact)",
            polarity_explicit,
        )
    return warnings


def _speed_disagrees(pulse: Pulse, dv_max_kmh: float) -> str | None:
    """Why the X channel's largest delta-V (over ``WINDOW_S`` from time zero) cannot be the
    crash of a vehicle at the file's own impact speed, or None. A crash changes a vehicle's
    speed by (1 + e) times its share of the closing speed, e the restitution (0.1-0.3 in a
    barrier test, below 1 always): beyond ``DV_PER_SPEED_MAX`` times the impact speed the
    values are scaled too large, below ``DV_PER_SPEED_MIN`` too small. A factor of 9.81 either
    way is m/s^2 read as g or g read as m/s^2: a 12.9 km/h barrier pulse in m/s^2 under a g
    label fired (126.7 km/h of delta-V), and 10146 under an M/S**2 label did not (6.7 km/h for
    its 57.1 km/h; helper 33). A vehicle at rest, or one without a speed, is not checked."""
    v0 = pulse.meta.impact_speed_kmh
    if v0 is None or not v0 >= SPEED_CHECKED_KMH:
        return None
    m = pulse.meta
    if m.axis_source == "user" and not (m.axis or "").upper().startswith("X"):
        return None  # another axis mapped to X: the impact speed is not along it
    ratio = dv_max_kmh / v0
    span_s = (pulse.n_samples - 1 - pulse.t0_index) / pulse.fs_hz
    # the floor only where the vehicle must stop: a barrier test's whole record (an abuse run,
    # a deer or a curb at speed, and a heavy striker's share of a light partner's closing
    # speed change it far less: helper 34)
    floor = m.test_type == BARRIER_TEST and span_s >= CRASH_SPAN_S
    if ratio <= DV_PER_SPEED_MAX and (ratio >= DV_PER_SPEED_MIN or not floor):
        return None
    why = (
        "are the values in m/s^2 read as g (9.81 times too large)?"
        if ratio > DV_PER_SPEED_MAX
        else "are the values in g read as m/s^2 (0.102 times)?"
    )
    return (
        f"the largest delta-V, {dv_max_kmh:.1f} km/h within {1000.0 * WINDOW_S:.0f} ms of time "
        f"zero, is {ratio:.3g} times the impact speed the file gives ({v0:g} km/h), where a "
        f"crash changes a vehicle's speed by {DV_PER_SPEED_MIN:g} to {DV_PER_SPEED_MAX:g} times "
        f"it: {why} State the units with --units to take the data as they are, or correct the "
        "file's impact speed"
    )


# The speed check (``_speed_disagrees``): a vehicle this fast or faster, its delta-V between
# these multiples of its impact speed (the floor only in a barrier test, where the vehicle stops)
SPEED_CHECKED_KMH = 5.0
DV_PER_SPEED_MIN = 0.3
DV_PER_SPEED_MAX = 2.5
CRASH_SPAN_S = 0.150  # the floor holds for a record this long after time zero: the whole crash
BARRIER_TEST = "VTB"  # NHTSA's vehicle-into-barrier configuration: the vehicle stops


# A side crash's struck-side satellite: its delta-V over the window reaches this much (km/h)
# before its sign says anything (door slam, a ball on the door stay below it). The struck side is
# the satellite that moves first: its delta-V reaches SIDE_ONSET_KMH at least SIDE_LEAD_MS before
# the far one's (the library's crashes: 6-10 ms before; at low speed both end alike, so the
# magnitude cannot tell, and a gain error cannot move an onset by milliseconds).
SIDE_DV_KMH = 4.0
SIDE_ONSET_KMH = 2.0
SIDE_LEAD_MS = 2.0
SIDE_WINDOW_S = 0.030  # a side crash's satellite pulse is over within 30 ms
# The body between the central module and a B-pillar is rigid: over the side pulse each
# satellite moves at least with the module (the far one with it, the struck one more, by its
# intrusion: 1.0 to 2.9 times in the side library), never a tenth or ten times as much; m/s^2
# read as g on one of the two is 9.81 times (helper 35: a pole crash ran as no deploy)
SAT_TO_Y_DV = (1.0 / 3.0, 8.0)
# A door whose pressure rises by this within the side window (kPa), and 3 times the other
# door's, is the struck side's
DOOR_RISE_KPA = 2.0
DOOR_RISE_RATIO = 3.0
# A roll needs a moment from the contact forces, whose resultant per mass is the specific force
# f the module's Y and Z measure: I_xx alpha <= (1 + mu) m |f| r_max, so alpha / |f| <=
# (1 + mu) r_max / K^2 = 2 * 1.2 / 0.45^2 = 11.9 1/m with friction mu <= 1, a contact at most
# 1.2 m from the centre of gravity and a roll radius of gyration K >= 0.45 m. The rollover
# library (trips, ramps, dolly, misuse) reaches 3.4; a deg/s rate read as rad/s 20 to 200.
ROLL_ALPHA_PER_F_MAX = 11.9  # 1/m
ROLL_SMOOTH_S = 0.010  # the rate and the force are averaged over this before the derivative


def _window_dv_kmh(pulse: Pulse, name: str, window_s: float) -> np.ndarray:
    """The channel's delta-V (km/h) from time zero over ``window_s``, bias-free."""
    w = _bias_free_window(pulse, name, window_s)
    return delta_v(w, pulse.fs_hz) * 3.6 if w.size >= 2 else np.zeros(1)


def _door_struck_side(pulse: Pulse) -> str | None:
    """The side whose door pressure rises over the side window (``DOOR_RISE_KPA``, and
    ``DOOR_RISE_RATIO`` times the other door's), or None (no door, or no clear one)."""
    t0, n = pulse.t0_index, int(round(SIDE_WINDOW_S * pulse.fs_hz)) + 1
    rise = {}
    for side in ("left", "right"):
        name = f"door_{side}"
        if name in pulse.channel_names:
            d = pulse.channel(name)
            rest = float(np.median(d[:t0])) if t0 else float(d[0])
            rise[side] = float(np.max(d[t0 : t0 + n])) - rest
    for side, r in rise.items():
        other = rise.get("right" if side == "left" else "left", 0.0)
        if r >= DOOR_RISE_KPA and r >= DOOR_RISE_RATIO * max(other, 0.0):
            return side
    return None


def _door_disagrees(sat_side: str, door_side: str, polarity: str, by: str) -> str:
    advice = (
        "check each channel's side"
        if polarity == "j211"
        else "if the file is in SAE J211 axes (Y to the right), pass --polarity j211"
    )
    return (
        f"the {by} read a crash on the {sat_side} side, but the {door_side} door's pressure "
        f"rises (by at least {DOOR_RISE_KPA:g} kPa within {1000 * SIDE_WINDOW_S:g} ms, "
        f"{DOOR_RISE_RATIO:g} times the other door's): the lateral channels are mirrored or "
        f"the door channels swapped, and the {sat_side} side's bags would fire for a crash on "
        f"the {door_side}; {advice}, or pass --polarity {polarity} to accept the file as it is"
    )


def _lone_satellite(pulse: Pulse) -> tuple[str, float] | None:
    """The only B-pillar satellite's side and its delta-V over the side window (km/h, Y
    positive to the left), where that is crash-sized (``SIDE_DV_KMH``); else None."""
    sats = [s for s in ("left", "right") if f"sat_{s}" in pulse.channel_names]
    if len(sats) != 1:
        return None
    dv_kmh = float(_window_dv_kmh(pulse, f"sat_{sats[0]}", SIDE_WINDOW_S)[-1])
    return (sats[0], dv_kmh) if abs(dv_kmh) >= SIDE_DV_KMH else None


def _moves_inboard(side: str, dv_kmh: float) -> bool:
    return dv_kmh * (-1.0 if side == "left" else 1.0) > 0


def single_satellite_side(pulse: Pulse) -> str | None:
    """The side a lone B-pillar satellite reads as struck (it moves inboard: its own; outboard:
    the far one), or None (two satellites, none, or no crash-sized motion)."""
    lone = _lone_satellite(pulse)
    if lone is None:
        return None
    side, dv_kmh = lone
    return side if _moves_inboard(side, dv_kmh) else ("right" if side == "left" else "left")


def check_roll_rate_plausibility(pulse: Pulse, path: Path, *, units_explicit: bool) -> list[str]:
    """A roll rate whose roll acceleration no contact force can give the vehicle
    (``ROLL_ALPHA_PER_F_MAX``): a rate in deg/s labelled rad/s (57.3 times: a lane change
    read as a rollover fired the curtains; helper 35). Needs the central Y or Z."""
    names = pulse.channel_names
    if "roll_rate_dps" not in names or not ({"y", "z"} & set(names)):
        return []
    fs = pulse.fs_hz
    n = max(1, int(round(ROLL_SMOOTH_S * fs)))
    if pulse.n_samples <= 2 * n + 2:
        return []
    box = np.ones(n) / n
    rate = np.convolve(np.radians(pulse.channel("roll_rate_dps")), box, "same")
    alpha = np.abs(np.gradient(rate, 1.0 / fs))
    zero = np.zeros(pulse.n_samples)
    y = np.convolve(pulse.channel("y") if "y" in names else zero, box, "same")
    z = pulse.channel("z") if "z" in names else zero
    # Z at rest may read 1 g or 0 (bias removed): its rest level out, 1 g in for every sample
    z = np.convolve(z - np.median(z[: max(1, int(round(0.1 * fs)))]), box, "same")
    f_g = np.hypot(y, z) + 1.0
    inner = slice(n, pulse.n_samples - n)  # clear of the averages' edges
    q = alpha[inner] / (f_g[inner] * G0)
    k = int(np.argmax(q))
    if q[k] <= ROLL_ALPHA_PER_F_MAX:
        return []
    warnings: list[str] = []
    t_ms = 1000.0 * (k + n - pulse.t0_index) / fs
    _finder(path, warnings)(
        f"roll_rate_dps: a roll acceleration of {alpha[inner][k]:.0f} rad/s^2 at {t_ms:.1f} ms "
        f"where the module's Y and Z read {f_g[inner][k]:.1f} g: no contact force rolls a "
        f"vehicle that fast ({q[k]:.0f} per m of that force, at most {ROLL_ALPHA_PER_F_MAX:g}); "
        "is a rate in deg/s labelled rad/s? check the channel's unit; --units accepts the file "
        "as it is",
        units_explicit,
    )
    return warnings


def single_satellite_note(pulse: Pulse) -> str | None:
    """What a lone B-pillar satellite moving outboard means: a crash on the far side, as
    read; with the other satellite absent nothing tells it from a struck side read in mirrored
    lateral axes (its bag would then stay quiet), so the reading is said, not judged (a door
    pressure that rises tells: ``check_lateral_plausibility``)."""
    lone = _lone_satellite(pulse)
    if lone is None or _moves_inboard(*lone):
        return None
    side, dv_kmh = lone
    far = "right" if side == "left" else "left"
    return (
        f"the only B-pillar satellite, the {side}, moves outboard ({dv_kmh:+.1f} km/h over "
        f"{1000 * SIDE_WINDOW_S:g} ms, Y positive to the left): read as a crash on the {far} "
        f"side; if the {side} side was struck, the lateral axes are mirrored (--polarity)"
    )


def check_lateral_plausibility(
    pulse: Pulse, path: Path, *, polarity: str, polarity_explicit: bool, units_explicit: bool
) -> list[str]:
    """The B-pillar satellites as read. A delta-V beyond ``MAX_DV_KMH`` within 300 ms is m/s^2
    read as g. With both satellites: the one that moves first (module constants) is the struck
    side's, and a struck side's satellite is pushed inboard (the left one towards -Y, the right
    one towards +Y). Outboard means the lateral axes were read the wrong way round (J211 Y is
    positive to the right, the module's to the left): a left-side crash would fire the right
    side's bags. With one satellite, or no clear lead, nothing is judged. Errors name the
    option; with the option stated they are warnings (a test rig may push a door outwards)."""
    fs = pulse.fs_hz
    warnings: list[str] = []
    finding = _finder(path, warnings)
    seen = {}
    for side in ("left", "right"):
        name = f"sat_{side}"
        if name not in pulse.channel_names:
            continue
        long = _window_dv_kmh(pulse, name, WINDOW_S)
        k = int(np.argmax(np.abs(long)))
        if abs(float(long[k])) > MAX_DV_KMH:
            finding(
                f"{name}: delta-V {float(long[k]):.0f} km/h at {1000.0 * k / fs:.1f} ms is beyond "
                f"any vehicle crash ({MAX_DV_KMH:g} km/h): are the values in m/s^2 read as g? "
                f"state the units with --units",
                units_explicit,
            )
            return warnings
        dv = _window_dv_kmh(pulse, name, SIDE_WINDOW_S)
        on = np.flatnonzero(np.abs(dv) >= SIDE_ONSET_KMH)
        seen[side] = (dv, int(on[0]) if on.size else None)
    if "y" in pulse.channel_names:
        # the body is rigid between the central module and a B-pillar: over the side pulse
        # both move the same way (near side and far side alike), so opposite delta-Vs mean
        # one channel's sign is wrong, which no --polarity fixes (it turns every lateral one)
        y_kmh = float(_window_dv_kmh(pulse, "y", SIDE_WINDOW_S)[-1])
        for side, (dv, _) in seen.items():
            s_kmh = float(dv[-1])
            if min(abs(y_kmh), abs(s_kmh)) >= SIDE_DV_KMH and y_kmh * s_kmh < 0:
                finding(
                    f"the {side} B-pillar satellite and the central Y move opposite ways over "
                    f"the first {1000 * SIDE_WINDOW_S:g} ms ({s_kmh:+.1f} and {y_kmh:+.1f} "
                    f"km/h, Y positive to the left): the body between them is rigid, so one of "
                    f"the two channels is read with the wrong sign (check each channel's "
                    f"orientation; --polarity {polarity} accepts the file as it is)",
                    polarity_explicit,
                )
        for side, (dv, _) in seen.items():
            s_kmh = float(dv[-1])
            if max(abs(y_kmh), abs(s_kmh)) < SIDE_DV_KMH or y_kmh * s_kmh < 0:
                continue  # too small to judge, or the opposite-ways finding above
            ratio = s_kmh / y_kmh if y_kmh else math.inf
            lo, hi = SAT_TO_Y_DV
            if not lo <= ratio <= hi:
                finding(
                    f"the {side} B-pillar satellite's delta-V over the first "
                    f"{1000 * SIDE_WINDOW_S:g} ms is {ratio:.2g} times the central Y's "
                    f"({s_kmh:+.1f} and {y_kmh:+.1f} km/h): the body between them is rigid (the "
                    f"struck side's moves with the module and by its intrusion, 1 to 3 times), "
                    f"so one of the two is read in another unit (m/s^2 read as g is 9.81 times): "
                    f"check each channel's unit; --units accepts the file as it is",
                    units_explicit,
                )
    door_side = _door_struck_side(pulse)
    if len(seen) < 2:
        lone = single_satellite_side(pulse)
        if lone is not None and door_side is not None and lone != door_side:
            finding(_door_disagrees(lone, door_side, polarity, "lone satellite"), polarity_explicit)
        return warnings
    onsets = {s: k for s, (_, k) in seen.items() if k is not None}
    if not onsets:
        return warnings
    side = min(onsets, key=onsets.get)
    far_k = seen["right" if side == "left" else "left"][1]
    lead_n = SIDE_LEAD_MS * fs / 1000.0
    dv = seen[side][0]
    if (far_k is not None and far_k - onsets[side] < lead_n) or np.abs(dv).max() < SIDE_DV_KMH:
        return warnings
    if door_side is not None and door_side != side:
        # mirrored lateral channels are a consistent crash on the other side: only the doors
        # tell (helper 35: every left crash fired the right side's bags)
        finding(_door_disagrees(side, door_side, polarity, "satellites"), polarity_explicit)
        return warnings
    inboard = -1.0 if side == "left" else 1.0
    dv_kmh, t_ms = float(dv[onsets[side]]), 1000.0 * onsets[side] / fs
    if dv_kmh * inboard > 0:
        return warnings
    if polarity == "j211":
        read = "read as SAE J211, Y to the right, negated on import"
        advice = (
            "the file's lateral channels are mirrored against SAE J211: check their orientation"
        )
    else:
        read = "read in the project's axes, Y to the left, as recorded"
        advice = "if the file is in SAE J211 axes (Y to the right), pass --polarity j211"
    far = "never" if far_k is None else f"at {1000.0 * far_k / fs:.1f} ms"
    finding(
        f"the {side} B-pillar satellite, the struck side's (it moves first: {SIDE_ONSET_KMH:g} "
        f"km/h at {t_ms:.1f} ms, the other {far}), moves outboard ({dv_kmh:+.1f} km/h, Y positive "
        f"to the left): a side crash read in the wrong lateral axes ({read}); {advice}, or pass "
        f"--polarity {polarity} to accept it as it is",
        polarity_explicit,
    )
    return warnings
