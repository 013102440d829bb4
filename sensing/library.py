"""A library of crash and abuse pulses generated from physics, seeded and reproducible.

Crash pulses come from a lumped model of the vehicle front: the vehicle (mass ``m``) runs into
the obstacle at ``v0`` and its front crushes with a piecewise-linear force-crush law (zones:
bumper/crash box, rails, engine against the firewall), plus viscous damping ``c x'``. At maximum
crush the front unloads elastically along a line chosen so that the rebound restitution is ``e``.
The vehicle's deceleration ``F/m`` is integrated at 200 kHz (semi-implicit Euler) and sampled at
``fs_hz``. Structural ringing (the 100-500 Hz resonances real pulses show) is added as a sum of
seeded sinusoids whose amplitude follows the load, and as damped bursts where the load path
stiffens; ringing is zero-mean, so it barely changes delta-V.

Abuse events are modelled directly as the short, high-g, low-delta-V shapes they are.

Every pulse also has an upfront-satellite channel (``ufs``: the radiator support, at the front of
the crush zone). The satellite rides on the body's structure (the body's load, ringing 1.5x
stronger at the front end) until the crush reaches its depth behind the bumper face
(``FrontModel.ufs_depth_m``); there the obstacle stops it: a 6 ms half-sine carrying
``ufs_coupling`` times the body's velocity at that moment (a struck partner: its share of the
closing velocity), and it moves with the obstacle after that (zero). In an underride the trailer
bed passes over the bumper and radiator support: the depth is never reached, and the satellite
sees what the body does (why underride is the upfront sensor's classic blind spot). Misuse: a
hammer or door slam at the tunnel or door never reaches the radiator support (zero); road and
curb loads shake it with the body; a deer hits it directly (a sharp local pulse while the body
barely slows).

Every pulse starts ``lead_in_ms`` before first contact (zeros: the module is at rest), has an
``expected`` class by the domain primer's matrix (see ``expected_class``) and is reproducible for
a given ``seed``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from .errors import UnknownPulseError
from .kinematics import G0, MPH
from .pulse import Pulse, PulseMeta

FS_LIBRARY_HZ = 10_000.0
LEAD_IN_MS = 20.0
DURATION_MS = 300.0
VEHICLE_MASS_KG = 1500.0

# Barrier-equivalent velocity thresholds of the primer's matrix (km/h).
MUST_NOT_FIRE_BEV_KMH = 8 * MPH * 3.6  # 12.9 km/h (8 mph)
MUST_FIRE_BEV_KMH = 14 * MPH * 3.6  # 22.5 km/h (14 mph)
POLE_MUST_FIRE_KMH = 20 * MPH * 3.6  # centre pole: must fire at >= 20 mph

# How much of the impact speed a kind turns into barrier-equivalent velocity (convention):
# a deformable barrier absorbs part of the energy itself; a struck car of equal mass takes half.
DEER_UFS_DV_KMH = 20.0  # the deer's local velocity change at the radiator support

BEV_FACTOR = {
    "frontal": 1.0,
    "angular30": 1.0,
    "odb40": 0.8,
    "pole": 1.0,
    "car-to-car": 0.5,
    "underride": 1.0,
}


# Speeds are shown to 0.1 km/h: a class boundary is met within half of that, so that a speed
# typed as shown gets the class of the one shown (22.5 km/h is the primer's 14 mph, 22.53;
# with 0.01 km/h a sled at 22.5 lost its must-fire requirement; helper 38)
CLASS_SPEED_TOL_KMH = 0.05


def expected_class(kind: str, speed_kmh: float) -> str:
    """The primer's matrix: <= 8 mph BEV must-not-fire, >= 14 mph must-fire (pole: 20 mph)."""
    if kind not in BEV_FACTOR:
        return "must-not-fire"  # abuse events: high g, low delta-V
    bev = speed_kmh * BEV_FACTOR[kind]
    fire_at = POLE_MUST_FIRE_KMH if kind == "pole" else MUST_FIRE_BEV_KMH
    if bev <= MUST_NOT_FIRE_BEV_KMH + CLASS_SPEED_TOL_KMH:
        return "must-not-fire"
    if bev >= fire_at - CLASS_SPEED_TOL_KMH:
        return "must-fire"
    return "may-fire"


def expected_class_belted(kind: str, speed_kmh: float) -> str:
    """The matrix for a belted occupant: <= 8 mph BEV must-not-fire (the belt changes nothing
    there), >= 16 mph must-fire (the primer's belted deployment threshold), may-fire in between.
    A kind whose unbelted must-fire speed is above 16 mph (pole: 20 mph) keeps it: a belted
    occupant never needs the bag at a lower speed than an unbelted one."""
    if kind not in BEV_FACTOR:
        return "must-not-fire"
    bev = speed_kmh * BEV_FACTOR[kind]
    fire_at = max(16 * MPH * 3.6, POLE_MUST_FIRE_KMH if kind == "pole" else MUST_FIRE_BEV_KMH)
    if bev <= MUST_NOT_FIRE_BEV_KMH + CLASS_SPEED_TOL_KMH:
        return "must-not-fire"
    if bev >= fire_at - CLASS_SPEED_TOL_KMH:
        return "must-fire"
    return "may-fire"


@dataclass(frozen=True)
class CrushZone:
    """A zone of the force-crush law: ``stiffness_n_per_m`` applies up to ``end_m`` of crush."""

    end_m: float
    stiffness_n_per_m: float


@dataclass(frozen=True)
class FrontModel:
    zones: tuple[CrushZone, ...]
    damping_n_s_per_m: float = 6000.0
    restitution: float = 0.12
    ring_hz: tuple[float, ...] = (140.0, 260.0, 420.0)
    ring_rel: float = 0.35  # ringing amplitude relative to the load
    burst_g_per_mps: float = 0.6  # burst amplitude at a stiffening, g per m/s of closing speed
    ufs_depth_m: float = 0.10  # crush at which the obstacle reaches the upfront satellite
    ufs_coupling: float = 1.0  # share of the body's velocity the satellite loses there

    def scaled(self, stiffness: float) -> FrontModel:
        return replace(
            self,
            zones=tuple(CrushZone(z.end_m, z.stiffness_n_per_m * stiffness) for z in self.zones),
            damping_n_s_per_m=self.damping_n_s_per_m * math.sqrt(stiffness),
        )


# The front: a stiff first centimetres (bumper beam) rising to a crash-box force plateau of about
# 2 g, which is what absorbs a low-speed impact, then the rails, the engine against the firewall.
# Fitted so that the 35.5 mph frontal matches NHTSA test 10146 (crossmember X, CFC60): delta-V
# 1.9 / 3.6 / 5.5 / 10.4 km/h at 10 / 15 / 20 / 30 ms (test: 1.3 / 4.6 / 7.2 / 13.0), RTTF 18.8 ms
# (17.3), peak 44 g at 65 ms (45 g at 63 ms), 65 km/h (66), crush 740 mm (752). A smooth force law
# does not reproduce the test's early crash-box spike (23 g at 15 ms).
FRONT_RIGID = FrontModel(
    (
        CrushZone(0.02, 1.4e6),
        CrushZone(0.10, 0.85e5),
        CrushZone(0.18, 0.85e6),
        CrushZone(0.45, 0.42e6),
        CrushZone(9.0, 1.34e6),
    ),
    damping_n_s_per_m=1500.0,
)
FRONT_ANGULAR = FrontModel(  # one side loads first: softer and longer
    (
        CrushZone(0.02, 1.2e6),
        CrushZone(0.12, 0.8e5),
        CrushZone(0.22, 0.65e6),
        CrushZone(0.50, 0.35e6),
        CrushZone(9.0, 1.1e6),
    ),
    damping_n_s_per_m=1500.0,
    ring_rel=0.3,
    ufs_depth_m=0.14,  # the corner loads first; the radiator support is reached obliquely
    ufs_coupling=0.85,
)
FRONT_ODB = FrontModel(  # one rail into honeycomb: soft, long
    (
        CrushZone(0.02, 1.0e6),
        CrushZone(0.14, 0.7e5),
        CrushZone(0.30, 0.4e6),
        CrushZone(0.70, 0.35e6),
        CrushZone(9.0, 1.2e6),
    ),
    damping_n_s_per_m=1500.0,
    ring_rel=0.3,
    ufs_depth_m=0.22,  # the barrier face covers 40 %: the centre meets it late, obliquely
    ufs_coupling=0.6,
)
FRONT_POLE = FrontModel(  # soft then stiff: fascia and bumper wrap the pole, then the engine
    (CrushZone(0.02, 1.0e6), CrushZone(0.30, 0.6e5), CrushZone(0.42, 0.5e6), CrushZone(9.0, 2.2e6)),
    damping_n_s_per_m=1500.0,
    burst_g_per_mps=0.9,
    ufs_depth_m=0.10,  # a centre pole meets the radiator support head-on
)
FRONT_UNDERRIDE = (
    FrontModel(  # bumper overrides the trailer's guard, then hood and engine engage it
        (CrushZone(0.02, 1.0e6), CrushZone(0.25, 0.8e5), CrushZone(9.0, 1.6e6)),
        damping_n_s_per_m=1500.0,
        ring_rel=0.25,
        burst_g_per_mps=1.0,
        ufs_depth_m=math.inf,  # the bed passes over the radiator support
    )
)


@njit(cache=True)
def _force_static(x, ends, ks):
    f = 0.0
    start = 0.0
    for i in range(ends.shape[0]):
        if x <= ends[i]:
            return f + ks[i] * (x - start)
        f += ks[i] * (ends[i] - start)
        start = ends[i]
    return f


@njit(cache=True)
def _crush_loop(v0, ends, ks, c, e, mass, n_out, fs_hz, sub):
    """Semi-implicit Euler at fs * sub: loading with damping, then elastic unloading."""
    h = 1.0 / (fs_hz * sub)
    x, v = 0.0, v0
    a_out = np.zeros(n_out)
    zone_times = np.full(ends.shape[0], -1.0)
    nb = ends.shape[0] - 1
    zi = 0
    loading = True
    x_max = f_max = k_unload = x_zero = 0.0
    for i in range(1, n_out):
        for _ in range(sub):
            f = 0.0
            if loading:
                f = _force_static(x, ends, ks) + c * v
                if v <= 0.0:
                    loading = False
                    x_max = x
                    f_max = _force_static(x, ends, ks)
                    k_unload = f_max * f_max / (e * e * mass * v0 * v0)
                    x_zero = x_max - f_max / k_unload
            if not loading:
                f = max(0.0, f_max - k_unload * (x_max - x)) if x > x_zero else 0.0
            f = max(f, 0.0)
            v -= f / mass * h
            x += v * h
            while zi < nb and x >= ends[zi]:
                zone_times[zi] = i / fs_hz
                zi += 1
        if not loading and x <= x_zero:
            break
        if loading:
            fs_ = _force_static(x, ends, ks) + c * max(v, 0.0)
        else:
            fs_ = max(0.0, f_max - k_unload * (x_max - x))
        a_out[i] = fs_ / mass / G0
    return a_out, zone_times


def _simulate_crush(
    v0_mps: float, front: FrontModel, mass_kg: float, n_out: int, fs_hz: float
) -> tuple[np.ndarray, list[float]]:
    """Deceleration (g) of the vehicle from first contact, and the times zones were entered
    (compiled with numba: robustness sweeps regenerate thousands of pulses)."""
    sub = max(1, int(round(200_000.0 / fs_hz)))
    ends = np.array([z.end_m for z in front.zones])
    ks = np.array([z.stiffness_n_per_m for z in front.zones])
    a, zt = _crush_loop(
        v0_mps,
        ends,
        ks,
        front.damping_n_s_per_m,
        max(front.restitution, 1e-3),
        mass_kg,
        n_out,
        fs_hz,
        sub,
    )
    return a, [float(t) for t in zt if t >= 0]


def _ringing(
    a_g: np.ndarray,
    fs_hz: float,
    front: FrontModel,
    v0_mps: float,
    zone_times: list[float],
    rng: np.random.Generator,
) -> np.ndarray:
    t = np.arange(a_g.size) / fs_hz
    ring = np.zeros_like(a_g)
    for f in front.ring_hz:
        f_i = f * rng.uniform(0.85, 1.15)
        ring += rng.uniform(0.6, 1.0) * np.sin(2 * np.pi * f_i * t + rng.uniform(0, 2 * np.pi))
    ring *= front.ring_rel * a_g / math.sqrt(len(front.ring_hz))
    for t_i in zone_times:
        f_b = rng.uniform(180.0, 320.0)
        tau = rng.uniform(0.004, 0.008)
        after = t >= t_i
        dtb = t[after] - t_i
        ring[after] += (
            front.burst_g_per_mps * v0_mps * np.exp(-dtb / tau) * np.sin(2 * np.pi * f_b * dtb)
        )
    return ring


UFS_PULSE_S = 0.006  # the satellite's stop against the obstacle
UFS_RING_GAIN = 1.5  # the front end shakes more than the tunnel


def upfront_crash(
    body_g: np.ndarray,
    load_g: np.ndarray,
    fs_hz: float,
    v0_mps: float,
    front: FrontModel,
    share: float = 1.0,
) -> np.ndarray:
    """The upfront satellite's pulse (g) of a crash: ``body_g`` the body's deceleration with its
    ringing, ``load_g`` the smooth crush load in the crush coordinate (the relative one of a
    two-car crash, whose ``share`` of the closing velocity is this car's)."""
    v_rel = v0_mps - np.cumsum(load_g) * G0 / fs_hz
    crush = np.cumsum(v_rel) / fs_hz
    u = UFS_RING_GAIN * body_g
    hit = np.flatnonzero(crush >= front.ufs_depth_m)
    if hit.size == 0:
        return u
    i = int(hit[0])
    dv = front.ufs_coupling * share * max(float(v_rel[i]), 0.0)
    t = (np.arange(u.size) - i) / fs_hz
    u[i:] = 0.0
    u += _half_sine(t, 0.0, UFS_PULSE_S, math.pi * dv / (2 * UFS_PULSE_S) / G0)
    return u


def _frame(
    core_g: np.ndarray,
    fs_hz: float,
    lead_in_ms: float,
    lateral: np.ndarray | None = None,
    upfront: np.ndarray | None = None,
):
    n_lead = int(round(lead_in_ms * fs_hz / 1000.0))
    chans, names = [core_g], ["x"]
    if lateral is not None:
        chans.append(lateral)
        names.append("y")
    if upfront is not None:
        chans.append(upfront)
        names.append("ufs")
    accel = np.vstack([np.concatenate([np.zeros(n_lead), c]) for c in chans])
    return accel, n_lead, tuple(names)


def crash_pulse(
    kind: str,
    speed_kmh: float,
    front: FrontModel,
    seed: int = 0,
    stiffness: float = 1.0,
    fs_hz: float = FS_LIBRARY_HZ,
    duration_ms: float = DURATION_MS,
    lead_in_ms: float = LEAD_IN_MS,
    mass_kg: float = VEHICLE_MASS_KG,
    closing_share: float = 1.0,
    lateral_ratio: float = 0.0,
    name: str | None = None,
) -> Pulse:
    """A crash pulse of ``kind`` at ``speed_kmh`` from the lumped front model ``front``.

    ``closing_share`` < 1 models a collision with a moving partner (car-to-car): the closing speed
    is shared so that this vehicle's delta-V is ``closing_share`` of it (momentum of equal masses:
    0.5). ``lateral_ratio`` adds a lateral channel proportional to the longitudinal load (angular
    impacts). ``stiffness`` scales every zone (for robustness sweeps).
    """
    rng = np.random.default_rng(seed)
    v0 = speed_kmh / 3.6
    model = front.scaled(stiffness)
    n = int(round(duration_ms * fs_hz / 1000.0))
    if closing_share < 1.0:
        # relative coordinate of two bodies: reduced mass m*share, the same force on both, and
        # two fronts in series (each zone twice as long, half as stiff)
        model = FrontModel(
            tuple(CrushZone(2 * z.end_m, 0.5 * z.stiffness_n_per_m) for z in model.zones),
            model.damping_n_s_per_m * 0.5,
            model.restitution,
            model.ring_hz,
            model.ring_rel,
            model.burst_g_per_mps,
        )
        a_rel, zt = _simulate_crush(v0, model, mass_kg * closing_share, n, fs_hz)
        a_g = a_rel * closing_share
        load, share = a_rel, closing_share
    else:
        a_g, zt = _simulate_crush(v0, model, mass_kg, n, fs_hz)
        load, share = a_g, 1.0
    a_g = a_g + _ringing(a_g, fs_hz, model, v0 * closing_share, zt, rng)
    lateral = None
    if lateral_ratio:
        lateral = lateral_ratio * a_g + _ringing(a_g, fs_hz, model, 0.3 * v0, [], rng) * 0.5
    # two fronts in series: the relative crush reaches the satellites at twice the depth
    ufs_front = replace(model, ufs_depth_m=model.ufs_depth_m * (2 if closing_share < 1 else 1))
    upfront = upfront_crash(a_g, load, fs_hz, v0, ufs_front, share)
    accel, t0, names = _frame(a_g, fs_hz, lead_in_ms, lateral, upfront)
    meta = PulseMeta(
        name=name or f"{kind}-{speed_kmh:g}kmh",
        source=f"library:{kind}",
        kind=kind,
        impact_speed_kmh=speed_kmh,
        expected=expected_class(kind, speed_kmh),
        sensor_location="tunnel (central module)",
        axis="X",
        notes=(f"seed={seed}", f"stiffness={stiffness:g}"),
    )
    return Pulse(accel, fs_hz, meta, t0_index=t0, channel_names=names)


# ---- abuse events -------------------------------------------------------------------------


def _half_sine(t: np.ndarray, start: float, width: float, peak: float) -> np.ndarray:
    u = (t - start) / width
    return np.where((u >= 0) & (u <= 1), peak * np.sin(np.pi * np.clip(u, 0, 1)), 0.0)


def _damped(t: np.ndarray, start: float, f_hz: float, tau_s: float, peak: float) -> np.ndarray:
    dt = t - start
    return np.where(
        dt >= 0,
        peak * np.exp(-np.maximum(dt, 0) / tau_s) * np.sin(2 * np.pi * f_hz * np.maximum(dt, 0)),
        0.0,
    )


def abuse_pulse(
    kind: str,
    seed: int = 0,
    fs_hz: float = FS_LIBRARY_HZ,
    duration_ms: float = DURATION_MS,
    lead_in_ms: float = LEAD_IN_MS,
    speed_kmh: float = 0.0,
    severity: float = 1.0,
    name: str | None = None,
) -> Pulse:
    """An abuse (misuse) event: high g, low delta-V; always must-not-fire.

    * ``hammer``: three blows on the module, 100 g half-sines of 0.8 ms, each followed by the
      module's rebound of equal impulse and ringing at 900 Hz (the vehicle does not move);
    * ``rough-road``: 1 s of band-limited (5-150 Hz) random vibration, 4 g rms;
    * ``pothole``: the wheel drops and hits the far edge: 10 g for 15 ms, then -5 g for 20 ms;
    * ``curb-strike``: 15 g half-sine of 10 ms with wheel/suspension ringing;
    * ``door-slam``: a 300 Hz decaying oscillation of 40 g (time constant 6 ms);
    * ``undercarriage``: bottoming on a rock or ramp: 15 g half-sine of 10 ms, then ringing;
    * ``deer``: a 100 kg animal at ``speed_kmh`` (default 90): 5 g for 60 ms, delta-V about 6 km/h.
    ``severity`` scales the amplitude (sweeps).
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration_ms * fs_hz / 1000.0))
    t = np.arange(n) / fs_hz
    u_gain = 0.0  # the upfront satellite's share of the body's load (module and door blows: 0)
    u_local = None  # a load on the front end alone
    if kind == "hammer":
        a = np.zeros(n)
        for k in range(3):
            t_k = 0.010 + 0.080 * k + rng.uniform(0, 0.004)
            peak = 100.0 * rng.uniform(0.9, 1.1)
            # the blow, then the module's rebound on its bracket with the same impulse: the
            # vehicle itself does not change speed
            a += _half_sine(t, t_k, 0.0008, peak)
            a += _half_sine(t, t_k + 0.0008, 0.0016, -peak / 2)
            a += _damped(t, t_k + 0.0024, 900.0, 0.0015, 20.0)
    elif kind == "rough-road":
        n = int(round(1000.0 * fs_hz / 1000.0))
        t = np.arange(n) / fs_hz
        from scipy import signal

        sos = signal.butter(2, [5.0, 150.0], btype="band", fs=fs_hz, output="sos")
        a = signal.sosfilt(sos, rng.normal(size=n))
        a *= 4.0 / np.std(a)
        u_gain = UFS_RING_GAIN
    elif kind == "pothole":
        a = _half_sine(t, 0.005, 0.015, 10.0) + _half_sine(t, 0.022, 0.020, -5.0)
        a += _damped(t, 0.005, 180.0, 0.01, 4.0)
        u_gain = 1.2
    elif kind == "curb-strike":
        a = _half_sine(t, 0.005, 0.010, 15.0) + _damped(t, 0.005, 220.0, 0.008, 6.0)
        u_gain = 1.2
    elif kind == "door-slam":
        a = _damped(t, 0.005, 300.0, 0.006, 40.0) + _damped(t, 0.005, 520.0, 0.004, 10.0)
    elif kind == "undercarriage":
        a = _half_sine(t, 0.005, 0.010, 15.0) + _damped(t, 0.005, 160.0, 0.012, 8.0)
        u_gain = 1.2
    elif kind == "deer":
        v = (speed_kmh or 90.0) / 3.6
        dv = v * 100.0 / (100.0 + VEHICLE_MASS_KG)
        width = 0.060
        peak = math.pi * dv / (2 * width) / G0
        a = _half_sine(t, 0.002, width, peak) + _damped(t, 0.002, 250.0, 0.01, 3.0)
        speed_kmh = speed_kmh or 90.0
        # the animal loads the fascia and radiator support locally: DEER_UFS_DV_KMH in 8 ms
        u_local = _half_sine(t, 0.002, 0.008, math.pi * DEER_UFS_DV_KMH / 3.6 / 0.016 / G0)
    else:
        raise UnknownPulseError(f"unknown abuse kind {kind!r}")
    a = a * severity
    u = u_gain * a if u_local is None else u_local * severity
    accel, t0, names = _frame(a, fs_hz, lead_in_ms, upfront=u)
    meta = PulseMeta(
        name=name or kind,
        source=f"library:abuse/{kind}",
        kind=f"abuse/{kind}",
        impact_speed_kmh=speed_kmh,
        expected="must-not-fire",
        sensor_location="tunnel (central module)",
        axis="X",
        notes=(f"seed={seed}", f"severity={severity:g}"),
    )
    return Pulse(accel, fs_hz, meta, t0_index=t0, channel_names=names)


# ---- the named library ---------------------------------------------------------------------


@dataclass(frozen=True)
class LibraryEntry:
    name: str
    kind: str
    speed_kmh: float
    make: Callable[..., Pulse] = field(repr=False, compare=False)

    def pulse(self, **overrides) -> Pulse:
        return self.make(**overrides)

    @property
    def expected(self) -> str:
        return (
            expected_class(self.kind, self.speed_kmh)
            if not self.kind.startswith("abuse")
            else "must-not-fire"
        )


CRASH_KINDS: dict[str, dict] = {
    "frontal": dict(front=FRONT_RIGID, mph=(8, 10, 12, 14, 16, 20, 25, 30, 35)),
    "angular30": dict(front=FRONT_ANGULAR, mph=(8, 12, 20, 30), lateral_ratio=0.45),
    "odb40": dict(front=FRONT_ODB, mph=(15, 25, 35, 40)),
    "pole": dict(front=FRONT_POLE, mph=(8, 15, 20, 25, 30)),
    "car-to-car": dict(front=FRONT_RIGID, mph=(20, 30, 40, 50), closing_share=0.5),
    "underride": dict(front=FRONT_UNDERRIDE, mph=(20, 25, 30, 35)),
}
ABUSE_KINDS = (
    "hammer",
    "rough-road",
    "pothole",
    "curb-strike",
    "door-slam",
    "undercarriage",
    "deer",
)


def _crash_maker(kind: str, speed_kmh: float, name: str, opts: dict):
    def make(**overrides) -> Pulse:
        kw = dict(
            front=opts["front"],
            closing_share=opts.get("closing_share", 1.0),
            lateral_ratio=opts.get("lateral_ratio", 0.0),
            name=name,
            seed=(hash_name(name) & 0xFFFF),
        )
        kw.update(overrides)
        return crash_pulse(
            kind,
            overrides.pop("speed_kmh", speed_kmh),
            **{k: v for k, v in kw.items() if k != "speed_kmh"},
        )

    return make


def _abuse_maker(kind: str, name: str):
    def make(**overrides) -> Pulse:
        kw = dict(name=name, seed=hash_name(name) & 0xFFFF)
        kw.update(overrides)
        return abuse_pulse(kind, **kw)

    return make


def hash_name(name: str) -> int:
    """A stable (not per-process salted) seed from a name: FNV-1a, 32 bit."""
    h = 0x811C9DC5
    for b in name.encode():
        h = ((h ^ b) * 0x01000193) & 0xFFFFFFFF
    return h


def _build() -> dict[str, LibraryEntry]:
    lib: dict[str, LibraryEntry] = {}
    for kind, opts in CRASH_KINDS.items():
        for mph in opts["mph"]:
            name = f"{kind}-{mph}mph"
            kmh = round(mph * MPH * 3.6, 2)
            lib[name] = LibraryEntry(name, kind, kmh, _crash_maker(kind, kmh, name, opts))
    for kind in ABUSE_KINDS:
        lib[kind] = LibraryEntry(
            kind, f"abuse/{kind}", 90.0 if kind == "deer" else 0.0, _abuse_maker(kind, kind)
        )
    return lib


LIBRARY: dict[str, LibraryEntry] = _build()


def library_names() -> list[str]:
    return list(LIBRARY)


def library_pulse(name: str, **overrides) -> Pulse:
    """The library pulse ``name`` (see ``library_names()``); overrides go to its generator."""
    try:
        entry = LIBRARY[name]
    except KeyError:
        raise UnknownPulseError(
            f"no library pulse {name!r}; try one of: {', '.join(LIBRARY)}"
        ) from None
    return entry.pulse(**overrides)
