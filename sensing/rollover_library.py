"""Rollover library (issue 16; the book's 6.7 rigid-vehicle dynamics, the primer's "Side impact
and rollover" section): a planar rigid-body simulation of a vehicle rolling, tripping and
landing in its cross-section plane, the pulses the central module sees, the test modes and
misuse, and a named library ``ROLLOVER_LIBRARY``. Float layer only.

**The model.** ``sensing.rollover.RigidVehicle`` (track T, CG height H, mass m, roll gyration
K: I_xx = m K^2) with three degrees of freedom: the CG's lateral and vertical position (y, z)
and the roll angle phi, in the road frame (world Y left, Z up). Forces come from contact
points on the body (``RollModel.points``): the two wheel tracks at the ground line (Y =
+/-T/2, H below the CG), each a pair of tyres with **no suspension**: one stiff spring-damper
(3 MN/m, so that the rigid closed forms hold: the roll on that compliance at the tipping load
is under 0.2 deg); and the body's outline (sill, shoulder, roof corners: softer, well damped,
less friction) that it lands on once over. The ground is a set of straight ``Surface``
pieces (level road, slopes, a curb's face and top, soil, a ramp that rises, a dolly's
platform that moves, a road that tilts or shakes); each pushes a point behind it with k d +
c d' (never pulling; plastic surfaces keep their set and unload stiffly) and resists its
sliding with Coulomb friction mu N, regularised over ``FRICTION_EPS_MPS`` (so a held vehicle
creeps at a few cm/s: no effect on the sensors), optionally bounded. Gravity, and the road
frame's lateral acceleration (a turn: the road's path accelerates, an inertial force on the
CG) or a driver's steering (``Controller``). Integration: RK4 at a fixed ``SIM_HZ`` (10 kHz)
step, compiled with numba; output at ``FS_HZ`` = 2 kHz (rollovers are slow; the firmware
resamples), 10 kHz on request.

**Agreement with the closed forms** (tests/test_rollover_library.py): the steady turn tips
(the inner wheels' load reaches 0) at a_y / g = T / 2H less 0.7 % (the tyres' compliance);
started on the edge at (phi, p) it goes over within 0.2 % of p_c(phi); a frictionless slide
into a curb at the ground line rolls over within 1 % of the CSV (a 0.9 MN/m plastic curb).

**The pulses.** The module is the central ACU on the floor pan (``RollModel.module_height_m``
0.30 m above the ground: 0.25 m below the primer vehicle's CG, on the centre line), so its
accelerations include the rotation terms of 6.4: a_Q = a_G + alpha x r_Q - omega^2 r_Q, plus
the road frame's acceleration; an accelerometer reads the specific force a_Q - g (at rest
level: z = +1 g), turned into body axes. Channels, in this order:

* ``y``: specific force along body Y, g, **Y positive to the left** (the primer's);
* ``z``: specific force along body Z, g, positive up (+1 g at rest on level ground);
* ``roll_rate_dps``: roll rate about body X, **deg/s, not g** (``Pulse.accel_g`` holds all
  three channels despite its name), **positive rolling to the right** (right side down), the
  primer's sign.

Tilted at rest by phi (right side down) the module reads y = +sin(phi), z = cos(phi). No
``x`` channel: ``Pulse.x_g`` raises, so a rollover pulse never reaches the frontal input.
Each output sample is the mean of the simulation's samples over one output period centred on
it. ``t0_index`` is time zero (the trip's first contact, the dolly's stop, the ramp), after a
50 ms lead-in of the same simulation. ``Pulse.extra``: ``roll_angle_deg`` (the true roll, at
every pulse sample, lead-in included: full length), ``stability_angle_deg`` (theta_c),
``rolls_over``, ``required_time_ms``, ``max_roll_deg``, ``roll_direction`` ("right" /
"left"), ``vehicle`` (T, H, m, K), ``module_offset_m``, ``family``, ``sim_hz``.

**Timing and classes** (the primer's convention): a must-fire rollover must fire before the
roll angle reaches theta_c: ``required_time_ms`` is the time after time zero at which |roll|
first reaches theta_c (None if it never does). Reaching theta_c is rolling over (must-fire);
an event whose |roll| stays below 30 deg is must-not-fire; in between may-fire. Misuse is
must-not-fire by construction (its runs stay below 30 deg: tested).

**Limits.** Planar: no yaw, pitch or longitudinal motion (the turn's and the ramp's 3-D
kinematics enter as the road frame's acceleration and the surfaces' motion); no suspension,
so body roll in a turn or a lane change is the tyres' only (a fraction of a degree, where a
real car rolls 4-6 deg/g) and landings on the wheels are harsher than a real car's; point
contacts (a wheel track is a point at the ground line: no tyre width or radius, so a curb
catches it at the ground line, the closed form's trip, and it climbs only once lifted to the
curb's height); the trip's spike at the module is tens of g (a point against a plastic face that
stiffens after 8 cm: sharper than a real wheel and suspension give); the body a rigid outline
(no roof crush). Parameters are conventions (stated where defined), chosen for the
closed forms and plausible magnitudes, not fitted to a test. Deterministic: the test modes
have no random parameters; the misuse shapes draw theirs from
``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np
from numba import njit

from .errors import AcuError, UnknownPulseError
from .kinematics import G0
from .multimass_library import Entry
from .pulse import Pulse, PulseMeta
from .rollover import PRIMER_VEHICLE, RigidVehicle


class RolloverError(AcuError, ValueError):
    """A rollover model, surface or test that cannot be simulated as given (a speed, angle,
    stiffness, time step or seed out of range): refused rather than run."""


def _finite(what: str, v: float, lo: float = -math.inf, hi: float = math.inf) -> float:
    if not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)):
        raise RolloverError(f"{what} must be a finite number, got {v!r}")
    if not lo <= v <= hi:
        raise RolloverError(f"{what} {v!r} must be from {lo:g} to {hi:g}")
    return float(v)


def _positive(what: str, v: float) -> float:
    if not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
        raise RolloverError(f"{what} must be a positive finite number, got {v!r}")
    return float(v)


# ---- the solver ---------------------------------------------------------------------------------

MAX_KEYS = 64  # key frames of one surface's prescribed motion
MAX_VIB = 4  # sinusoids of one surface's vibration
FRICTION_EPS_MPS = 0.02  # regularised Coulomb friction: mu N v / sqrt(v^2 + eps^2)


@njit(cache=True)
def _lerp_table(t, ts, vs, n):
    if n == 1 or t <= ts[0]:
        return vs[0]
    if t >= ts[n - 1]:
        return vs[n - 1]
    k = 0
    while ts[k + 1] <= t:
        k += 1
    w = (t - ts[k]) / (ts[k + 1] - ts[k])
    return vs[k] + w * (vs[k + 1] - vs[k])


@njit(cache=True)
def _surface_at(j, t, key_t, key_p, nkey, vib, nvib, t_vib, out):
    """Surface j at time t: out = (ay, az, by, bz, vay, vaz, vby, vbz)."""
    n = nkey[j]
    if n == 1 or t <= key_t[j, 0]:
        for i in range(4):
            out[i] = key_p[j, 0, i]
            out[4 + i] = 0.0
    elif t >= key_t[j, n - 1]:
        for i in range(4):
            out[i] = key_p[j, n - 1, i]
            out[4 + i] = 0.0
    else:
        k = 0
        while key_t[j, k + 1] <= t:
            k += 1
        h = key_t[j, k + 1] - key_t[j, k]
        w = (t - key_t[j, k]) / h
        for i in range(4):
            out[i] = key_p[j, k, i] + w * (key_p[j, k + 1, i] - key_p[j, k, i])
            out[4 + i] = (key_p[j, k + 1, i] - key_p[j, k, i]) / h
    if nvib[j] > 0 and t > t_vib:
        tt = t - t_vib
        for v in range(nvib[j]):
            w = 2.0 * math.pi * vib[j, v, 2]
            sn = math.sin(w * tt + vib[j, v, 3]) - math.sin(vib[j, v, 3])
            cs = math.cos(w * tt + vib[j, v, 3])
            out[0] += vib[j, v, 0] * sn
            out[2] += vib[j, v, 0] * sn
            out[1] += vib[j, v, 1] * sn
            out[3] += vib[j, v, 1] * sn
            out[4] += vib[j, v, 0] * w * cs
            out[6] += vib[j, v, 0] * w * cs
            out[5] += vib[j, v, 1] * w * cs
            out[7] += vib[j, v, 1] * w * cs


@njit(cache=True)
def _stiffened(k, x, x1, factor):
    """The loading force at penetration x: k x, and ``factor`` times stiffer beyond x1."""
    if x <= x1:
        return k * x
    return k * x1 + factor * k * (x - x1)


@njit(cache=True)
def _deriv(t, s, prm, pts, surf, drive, acc, loads, seg, dmax, upd):
    """Accelerations (y'', z'', p') of the state s = (y, z, phi, vy, vz, p) into acc; the
    normal load on the two wheels (points 0 and 1) into loads; returns the frame acceleration.
    dmax: each contact's deepest penetration (the plastic surfaces' set), updated when upd."""
    sprm, key_t, key_p, nkey, vib, nvib = surf
    af_t, af_v, ctl, ref_t, ref_v = drive
    m, inertia, g, eps = prm[0], prm[1], prm[2], prm[3]
    phi, p = s[2], s[5]
    c, sn = math.cos(phi), math.sin(phi)
    fy, fz, mx = 0.0, -m * g, 0.0
    loads[0] = 0.0
    loads[1] = 0.0
    for j in range(sprm.shape[0]):
        if t < sprm[j, 0] or t >= sprm[j, 1]:
            continue
        _surface_at(j, t, key_t, key_p, nkey, vib, nvib, sprm[j, 7], seg)
        dy, dz = seg[2] - seg[0], seg[3] - seg[1]
        length = math.sqrt(dy * dy + dz * dz)
        ey, ez = dy / length, dz / length
        ny, nz = -ez, ey  # the outward normal: the solid is on the right of a -> b
        for i in range(pts.shape[0]):
            ry = c * pts[i, 0] - sn * pts[i, 1]
            rz = sn * pts[i, 0] + c * pts[i, 1]
            py, pz = s[0] + ry - seg[0], s[1] + rz - seg[1]
            u = py * ey + pz * ez
            d = py * ny + pz * nz
            if u < 0.0 or u >= length or d >= 0.0 or d < -sprm[j, 2]:
                if upd:
                    dmax[j, i] = 0.0
                continue
            if upd and -d > dmax[j, i]:
                dmax[j, i] = -d
            lam = u / length
            vsy = (1.0 - lam) * seg[4] + lam * seg[6]
            vsz = (1.0 - lam) * seg[5] + lam * seg[7]
            vy = s[3] - p * rz  # the point's velocity: v_G + omega x r
            vz = s[4] + p * ry
            vn = (vy - vsy) * ny + (vz - vsz) * nz
            if sprm[j, 8] > 0.0:  # friction against the surface's own motion (a platform)
                vt = (vy - vsy) * ey + (vz - vsz) * ez
            else:  # a profile drifting under rolling tyres: the ground itself is still
                vt = vy * ey + vz * ez
            k = pts[i, 2] * sprm[j, 3]
            if sprm[j, 10] > 0.0 and -d < dmax[j, i]:  # unloading a plastic surface
                top = _stiffened(k, dmax[j, i], sprm[j, 11], sprm[j, 12])
                ku = k * sprm[j, 10] * (sprm[j, 12] if dmax[j, i] > sprm[j, 11] else 1.0)
                fe = max(top - ku * (dmax[j, i] + d), 0.0)
            else:
                fe = _stiffened(k, -d, sprm[j, 11], sprm[j, 12])
            fn = fe - pts[i, 3] * sprm[j, 4] * vn
            if fn <= 0.0:
                continue
            mu = (sprm[j, 5] + (sprm[j, 6] - sprm[j, 5]) * lam) * pts[i, 4]
            ft = -min(mu * fn, sprm[j, 9]) * vt / math.sqrt(vt * vt + eps * eps)
            gy = fn * ny + ft * ey
            gz = fn * nz + ft * ez
            fy += gy
            fz += gz
            mx += ry * gz - rz * gy
            if i < 2:
                loads[i] += fn
    af = _lerp_table(t, af_t, af_v, af_t.shape[0])
    if ctl[0] > 0.0 and ctl[7] <= t < ctl[8]:
        sg = ctl[6]
        ref = _lerp_table(t, ref_t, ref_v, ref_t.shape[0])
        a = g * math.tan(ctl[1] - ref) + ctl[2] * (ref - sg * phi) - ctl[3] * sg * p
        a = min(max(a, ctl[4]), ctl[5])
        af += sg * a
    acc[0] = fy / m - af  # in the road frame: its acceleration is an inertial force
    acc[1] = fz / m
    acc[2] = mx / inertia
    return af


@njit(cache=True)
def _run(s0, t0, dt, n, prm, pts, surf, drive):
    """RK4 at the fixed step dt from s0 at t0: states, accelerations (at each step's start),
    frame accelerations and wheel loads at the n + 1 grid times."""
    hist = np.empty((n + 1, 6))
    acc_h = np.empty((n + 1, 3))
    af_h = np.empty(n + 1)
    wl_h = np.empty((n + 1, 2))
    s = s0.copy()
    k = np.zeros((4, 6))
    x = np.empty(6)
    acc = np.empty(3)
    loads = np.empty(2)
    seg = np.empty(8)
    dmax = np.zeros((surf[0].shape[0], pts.shape[0]))
    for i in range(n + 1):
        t = t0 + i * dt
        for st in range(4):
            h = 0.0 if st == 0 else (0.5 * dt if st < 3 else dt)
            for q in range(6):
                x[q] = s[q] + h * k[st - 1, q] if st > 0 else s[q]
            # the plastic sets are updated at the start of each step only
            af = _deriv(t + h, x, prm, pts, surf, drive, acc, loads, seg, dmax, st == 0)
            if st == 0:
                hist[i] = s
                acc_h[i] = acc
                af_h[i] = af
                wl_h[i] = loads
                if i == n:
                    break
            for q in range(3):
                k[st, q] = x[3 + q]
                k[st, 3 + q] = acc[q]
        if i == n:
            break
        for q in range(6):
            s[q] += dt / 6.0 * (k[0, q] + 2.0 * k[1, q] + 2.0 * k[2, q] + k[3, q])
    return hist, acc_h, af_h, wl_h


# ---- the model ----------------------------------------------------------------------------------

INF = math.inf


@dataclass(frozen=True)
class Surface:
    """A straight piece of ground, curb face, ramp or dolly platform in the vehicle's
    cross-section plane, from ``a`` to ``b`` (world (y, z), m). The solid lies on the right of
    a -> b: ground is listed with y increasing (solid below); a face that stops a vehicle
    sliding to the right (-Y) runs downwards. A body point behind it (less than ``depth_m``
    deep, its projection between a and b) gets a normal force k d + c d' (never pulling) and
    a friction force mu N against its sliding, regularised (``FRICTION_EPS_MPS``). ``mu`` at a
    changes linearly to ``mu_b`` at b; the point's stiffness and damping are scaled by
    ``stiffness`` and ``damping``. It exists from ``t_on`` to ``t_off`` (s); ``keys`` move it
    ((t, ay, az, by, bz): its end points, linear between key frames, held outside them);
    ``vibration`` adds (amp_y m, amp_z m, f Hz, phase rad) sinusoids from ``t_vibration``.
    ``drags``: friction acts against sliding relative to the surface's motion (a dolly's
    platform, a shaking road); False for a profile that only drifts under rolling tyres (the
    edge of a road met at a heading angle, a bank's transition): friction against sliding
    relative to the still ground, the motion only moving the contact. ``friction_cap_n``
    bounds the friction force of one point (N): soil that shears at a bounded force.
    ``plastic`` > 0: the surface keeps its set: below a contact's deepest penetration it
    unloads along ``plastic`` times the loading stiffness there (a curb's crushed rim and tyre, a
    rut in the soil), so a trip stops the point without rebound and without the step of force
    a damper gives at first contact; 0: elastic. Beyond ``stiffening_m`` of penetration the
    loading stiffness is ``stiffening`` times higher (a tyre bottoming on its rim)."""

    a: tuple[float, float]
    b: tuple[float, float]
    mu: float = 0.8
    mu_b: float | None = None
    depth_m: float = 0.3
    stiffness: float = 1.0
    damping: float = 1.0
    t_on: float = -INF
    t_off: float = INF
    keys: tuple[tuple[float, float, float, float, float], ...] = ()
    vibration: tuple[tuple[float, float, float, float], ...] = ()
    t_vibration: float = 0.0
    drags: bool = True
    friction_cap_n: float = INF
    plastic: float = 0.0
    stiffening_m: float = INF
    stiffening: float = 1.0

    def __post_init__(self) -> None:
        for what, v in (("a", self.a), ("b", self.b)):
            if len(v) != 2:
                raise RolloverError(f"surface end {what} must be (y, z), got {v!r}")
            for x in v:
                _finite(f"surface end {what}", x)
        if math.hypot(self.b[0] - self.a[0], self.b[1] - self.a[1]) < 1e-6:
            raise RolloverError("a surface needs two distinct end points")
        _finite("surface friction", self.mu, 0.0, 10.0)
        if self.mu_b is not None:
            _finite("surface friction at b", self.mu_b, 0.0, 10.0)
        _positive("surface depth [m]", self.depth_m)
        _positive("surface stiffness factor", self.stiffness)
        _finite("surface damping factor", self.damping, 0.0, 1e3)
        if math.isnan(self.t_on) or math.isnan(self.t_off) or not self.t_on < self.t_off:
            raise RolloverError(f"surface t_on {self.t_on!r} must be before t_off {self.t_off!r}")
        if len(self.keys) > MAX_KEYS:
            raise RolloverError(f"a surface has at most {MAX_KEYS} key frames")
        last = -INF
        for k in self.keys:
            if len(k) != 5:
                raise RolloverError(f"a key frame is (t, ay, az, by, bz), got {k!r}")
            for x in k:
                _finite("key frame", x)
            if not k[0] > last:
                raise RolloverError("key frame times must increase")
            last = k[0]
        if len(self.vibration) > MAX_VIB:
            raise RolloverError(f"a surface has at most {MAX_VIB} vibration sinusoids")
        for v in self.vibration:
            if len(v) != 4:
                raise RolloverError(f"a vibration is (amp_y, amp_z, f_hz, phase), got {v!r}")
            _finite("vibration amplitude [m]", v[0], -0.2, 0.2)
            _finite("vibration amplitude [m]", v[1], -0.2, 0.2)
            _finite("vibration frequency [Hz]", v[2], 0.0, 200.0)
            _finite("vibration phase", v[3])
        _finite("vibration start [s]", self.t_vibration)
        _finite("plastic unloading factor", self.plastic, 0.0, 1e3)
        _finite("stiffening factor", self.stiffening, 1.0, 1e3)
        if math.isnan(self.stiffening_m) or not self.stiffening_m > 0:
            raise RolloverError(f"stiffening depth {self.stiffening_m!r} m must be > 0")
        if math.isnan(self.friction_cap_n) or not self.friction_cap_n > 0:
            raise RolloverError(f"friction cap {self.friction_cap_n!r} N must be > 0")

    def mirrored(self) -> Surface:
        """The same surface mirrored left to right (y -> -y; a and b swapped so that the solid
        stays on the same side)."""
        return replace(
            self,
            a=(-self.b[0], self.b[1]),
            b=(-self.a[0], self.a[1]),
            mu=self.mu if self.mu_b is None else self.mu_b,
            mu_b=None if self.mu_b is None else self.mu,
            keys=tuple((t, -by, bz, -ay, az) for t, ay, az, by, bz in self.keys),
            vibration=tuple((-ay, az, f, ph) for ay, az, f, ph in self.vibration),
        )


def ground(y0: float = -30.0, y1: float = 30.0, z: float = 0.0, mu: float = 0.8, **kw) -> Surface:
    """Level ground at height z from y0 to y1."""
    return Surface((y0, z), (y1, z), mu, **kw)


def right_face(y: float, top: float, bottom: float = -0.1, mu: float = 0.0, **kw) -> Surface:
    """A vertical face at y whose solid lies to its right (-Y): what stops a vehicle sliding
    to the right (a curb's face, a dolly's flange)."""
    return Surface((y, top), (y, bottom), mu, **kw)


def left_face(y: float, top: float, bottom: float = -0.1, mu: float = 0.0, **kw) -> Surface:
    """A vertical face at y whose solid lies to its left (+Y)."""
    return Surface((y, bottom), (y, top), mu, **kw)


@dataclass(frozen=True)
class RollModel:
    """The rigid vehicle of ``sensing.rollover.RigidVehicle`` (track T, CG height H, mass m,
    roll gyration K) in its cross-section plane, with contact points: the two wheel tracks at
    the ground line (Y = +/-T/2, H below the CG: each stands for a pair of tyres, **no
    suspension**: one stiff spring-damper per track) and the body's outline (sill, shoulder,
    roof corners: a softer, well damped crush and less friction) that it lands on once over.
    Heights are above level ground with the vehicle upright; the module (the central ACU)
    sits at ``module_y_m`` (left of the centre line) and ``module_height_m`` (the floor)."""

    vehicle: RigidVehicle = PRIMER_VEHICLE
    # one wheel track (a pair of tyres) without suspension: stiff, so that the rigid closed
    # forms hold (a tyre pair alone is ~0.5 MN/m; 3 MN/m keeps the roll on the tyres' own
    # compliance below 0.2 deg at the tipping load); damping ratio ~0.3 of the bounce mode
    wheel_k_n_per_m: float = 3.0e6
    wheel_c_ns_per_m: float = 2.0e4
    body_k_n_per_m: float = 4.0e5  # sheet metal and glass crushing on the ground
    body_c_ns_per_m: float = 2.5e4  # about critically damped: the body lands, not bounces
    body_mu_factor: float = 0.6  # body on the ground against a tyre's friction
    half_width_m: float = 0.90
    sill_height_m: float = 0.20
    shoulder_height_m: float = 1.00
    roof_height_m: float = 1.45
    roof_half_width_m: float = 0.65
    module_y_m: float = 0.0
    module_height_m: float = 0.30  # the floor pan: 0.25 m below the primer vehicle's CG

    def __post_init__(self) -> None:
        for name in (
            "wheel_k_n_per_m",
            "body_k_n_per_m",
            "half_width_m",
            "sill_height_m",
            "shoulder_height_m",
            "roof_height_m",
            "roof_half_width_m",
            "module_height_m",
        ):
            _positive(f"RollModel.{name}", getattr(self, name))
        for name in ("wheel_c_ns_per_m", "body_c_ns_per_m"):
            _finite(f"RollModel.{name}", getattr(self, name), 0.0, 1e7)
        _finite("RollModel.body_mu_factor", self.body_mu_factor, 0.0, 2.0)
        _finite("RollModel.module_y_m", self.module_y_m, -self.half_width_m, self.half_width_m)
        v = self.vehicle
        if not (
            self.sill_height_m < self.shoulder_height_m < self.roof_height_m
            and v.cg_height_m < self.roof_height_m
            and self.module_height_m < self.roof_height_m
        ):
            raise RolloverError("heights must be sill < shoulder < roof, CG and module below roof")
        if not self.half_width_m > v.track_m / 2.0:
            raise RolloverError("the body's half width must exceed half the track")
        if not self.roof_half_width_m <= self.half_width_m:
            raise RolloverError("the roof's half width must not exceed the body's")

    @property
    def module_offset_m(self) -> tuple[float, float]:
        """The module from the CG in body axes (Y left, Z up), m."""
        return (self.module_y_m, self.module_height_m - self.vehicle.cg_height_m)

    def points(self) -> np.ndarray:
        """Contact points: (Y, Z from the CG, k, c, friction factor); 0 the right wheel track,
        1 the left; then the body outline, right and left."""
        v = self.vehicle
        h, half = v.cg_height_m, v.track_m / 2.0
        wk, wc = self.wheel_k_n_per_m, self.wheel_c_ns_per_m
        bk, bc, bm = self.body_k_n_per_m, self.body_c_ns_per_m, self.body_mu_factor
        rows = [(-half, -h, wk, wc, 1.0), (half, -h, wk, wc, 1.0)]
        for y, z in (
            (self.half_width_m, self.sill_height_m - h),
            (self.half_width_m, self.shoulder_height_m - h),
            (self.roof_half_width_m, self.roof_height_m - h),
        ):
            rows += [(-y, z, bk, bc, bm), (y, z, bk, bc, bm)]
        return np.array(rows, dtype=float)

    def as_dict(self) -> dict:
        v = self.vehicle
        return {
            "T": v.track_m,
            "H": v.cg_height_m,
            "m": v.mass_kg,
            "K": v.roll_gyration_m,
        }


DEFAULT_MODEL = RollModel()


@dataclass(frozen=True)
class Controller:
    """A driver balancing the vehicle on two wheels by steering: the lateral acceleration of
    the road frame, ``side * clip(g tan(theta_c - ref) + kp (ref - phi) - kd p, a_min,
    a_max)`` (m/s^2, rad, rad/s; ``phi``, ``p`` as seen from the side it leans to), from
    ``t_on`` to ``t_off``, added to the scenario's frame acceleration; ``ref`` (rad) from
    ``ref_keys`` ((t, rad), linear)."""

    ref_keys: tuple[tuple[float, float], ...]
    kp: float = 40.0
    kd: float = 6.0
    a_min: float = 0.0
    a_max: float = 0.9 * G0
    side: int = 1
    t_on: float = 0.0
    t_off: float = INF

    def __post_init__(self) -> None:
        if not self.ref_keys:
            raise RolloverError("a controller needs at least one reference key (t, rad)")
        last = -INF
        for t, r in self.ref_keys:
            _finite("controller reference [rad]", r, 0.0, math.pi / 2)
            if not _finite("controller reference time", t) > last:
                raise RolloverError("controller reference times must increase")
            last = t
        _finite("controller kp", self.kp, 0.0, 1e4)
        _finite("controller kd", self.kd, 0.0, 1e4)
        _finite("controller a_min", self.a_min, -10 * G0, 10 * G0)
        _finite("controller a_max", self.a_max, self.a_min, 10 * G0)
        if self.side not in (1, -1):
            raise RolloverError(f"controller side {self.side!r} must be 1 or -1")
        if math.isnan(self.t_on) or math.isnan(self.t_off) or not self.t_on < self.t_off:
            raise RolloverError("controller t_on must be before t_off")


@dataclass(frozen=True)
class Scenario:
    """One event to simulate: the surfaces, the state at ``-lead_s`` (y, z, phi, vy, vz, p:
    world CG position m, roll rad, their rates), the road frame's lateral acceleration
    ((t, m/s^2) key frames, world +Y), an optional two-wheel driver, and the pulse's naming.
    Time zero is the event (first contact with the trip, the dolly's stop, the ramp)."""

    name: str
    kind: str
    surfaces: tuple[Surface, ...]
    state0: tuple[float, float, float, float, float, float]
    duration_s: float
    lead_s: float = 0.05
    frame_accel: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    controller: Controller | None = None
    speed_kmh: float = 0.0
    misuse: bool = False
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if len(self.state0) != 6:
            raise RolloverError("state0 is (y, z, phi, vy, vz, p)")
        for x in self.state0:
            _finite("initial state", x)
        _finite("duration [s]", self.duration_s, 0.01, 30.0)
        _finite("lead-in [s]", self.lead_s, 0.0, 1.0)
        if not self.surfaces or not all(isinstance(s, Surface) for s in self.surfaces):
            raise RolloverError("a scenario needs one or more Surface")
        last = -INF
        for t, a in self.frame_accel:
            _finite("frame acceleration", a, -10 * G0, 10 * G0)
            if not _finite("frame acceleration time", t) > last:
                raise RolloverError("frame acceleration times must increase")
            last = t

    def mirrored(self) -> Scenario:
        """The same event to the other side (the vehicle rolls left instead of right)."""
        y, z, phi, vy, vz, p = self.state0
        ctl = self.controller
        return replace(
            self,
            surfaces=tuple(s.mirrored() for s in self.surfaces),
            state0=(-y, z, -phi, -vy, vz, -p),
            frame_accel=tuple((t, -a) for t, a in self.frame_accel),
            controller=None if ctl is None else replace(ctl, side=-ctl.side),
        )


# ---- a run ----------------------------------------------------------------------------------------

SIM_HZ = 10_000.0  # the RK4 step
FS_HZ = 2_000.0  # the pulses' sample rate (rollovers are slow; the firmware resamples)
MUST_NOT_FIRE_DEG = 30.0  # primer: an event whose roll stays below 30 deg is must-not-fire


def roll_class(max_roll_deg: float, rolls_over: bool) -> str:
    """The primer's classes: reaches theta_c -> must-fire; stays below 30 deg -> must-not-fire;
    in between may-fire."""
    if rolls_over:
        return "must-fire"
    return "must-not-fire" if max_roll_deg < MUST_NOT_FIRE_DEG else "may-fire"


def _pack(scn: Scenario, model: RollModel):
    ns = len(scn.surfaces)
    key_t = np.zeros((ns, MAX_KEYS))
    key_p = np.zeros((ns, MAX_KEYS, 4))
    nkey = np.ones(ns, dtype=np.int64)
    vib = np.zeros((ns, MAX_VIB, 4))
    nvib = np.zeros(ns, dtype=np.int64)
    sprm = np.zeros((ns, 13))
    for j, s in enumerate(scn.surfaces):
        keys = s.keys or ((0.0, *s.a, *s.b),)
        nkey[j] = len(keys)
        for k, row in enumerate(keys):
            key_t[j, k] = row[0]
            key_p[j, k] = row[1:]
        nvib[j] = len(s.vibration)
        for k, row in enumerate(s.vibration):
            vib[j, k] = row
        mu_b = s.mu if s.mu_b is None else s.mu_b
        sprm[j] = (
            s.t_on,
            s.t_off,
            s.depth_m,
            s.stiffness,
            s.damping,
            s.mu,
            mu_b,
            s.t_vibration,
            float(s.drags),
            s.friction_cap_n,
            s.plastic,
            s.stiffening_m,
            s.stiffening,
        )
    af = scn.frame_accel
    af_t = np.array([t for t, _ in af], dtype=float)
    af_v = np.array([a for _, a in af], dtype=float)
    ctl = np.zeros(9)
    ref_t, ref_v = np.zeros(1), np.zeros(1)
    c = scn.controller
    if c is not None:
        th = model.vehicle.stability_angle_rad
        ctl[:] = (1.0, th, c.kp, c.kd, c.a_min, c.a_max, float(c.side), c.t_on, c.t_off)
        ref_t = np.array([t for t, _ in c.ref_keys], dtype=float)
        ref_v = np.array([r for _, r in c.ref_keys], dtype=float)
    v = model.vehicle
    prm = np.array([v.mass_kg, v.inertia_cg, G0, FRICTION_EPS_MPS])
    surf = (sprm, key_t, key_p, nkey, vib, nvib)
    return prm, model.points(), surf, (af_t, af_v, ctl, ref_t, ref_v)


@dataclass
class RollRun:
    """One simulation on the ``SIM_HZ`` grid from ``-lead_s``: ``state`` (n, 6) = (y, z, phi,
    vy, vz, p) of the CG in the road frame (m, rad, m/s, rad/s), ``accel`` (n, 3) = (y'', z'',
    p') from the forces at each grid point, ``frame_accel`` (n,) the road frame's lateral
    acceleration (m/s^2, world +Y), ``wheel_loads_n`` (n, 2) the normal loads on the right and
    left wheel tracks."""

    scenario: Scenario
    model: RollModel
    t_s: np.ndarray
    state: np.ndarray
    accel: np.ndarray
    frame_accel: np.ndarray
    wheel_loads_n: np.ndarray
    dt_s: float = 1.0 / SIM_HZ

    @property
    def roll_deg(self) -> np.ndarray:
        return np.degrees(self.state[:, 2])

    @property
    def max_roll_deg(self) -> float:
        return float(np.max(np.abs(self.roll_deg)))

    @property
    def roll_direction(self) -> str:
        k = int(np.argmax(np.abs(self.state[:, 2])))
        return "right" if self.state[k, 2] >= 0.0 else "left"

    @property
    def stability_angle_deg(self) -> float:
        return math.degrees(self.model.vehicle.stability_angle_rad)

    @property
    def rolls_over(self) -> bool:
        return self.max_roll_deg >= self.stability_angle_deg

    def time_to_roll_deg(self, angle_deg: float) -> float | None:
        """When |roll| first reaches ``angle_deg`` after time zero (linear between grid
        points), ms; None if it never does."""
        r = np.abs(self.roll_deg)
        after = self.t_s >= 0.0
        hit = np.flatnonzero(after & (r >= angle_deg))
        if hit.size == 0:
            return None
        k = int(hit[0])
        if k == 0 or not after[k - 1]:
            return float(self.t_s[k] * 1000.0)
        w = (angle_deg - r[k - 1]) / (r[k] - r[k - 1])
        return float((self.t_s[k - 1] + w * (self.t_s[k] - self.t_s[k - 1])) * 1000.0)

    @property
    def required_time_ms(self) -> float | None:
        """The primer's required time: a must-fire rollover must fire before |roll| reaches
        theta_c; ms after time zero, None when it never does."""
        return self.time_to_roll_deg(self.stability_angle_deg)

    @property
    def expected(self) -> str:
        if self.scenario.misuse:
            return "must-not-fire"
        return roll_class(self.max_roll_deg, self.rolls_over)

    def specific_force_g(self, offset_m: tuple[float, float] | None = None) -> np.ndarray:
        """What an accelerometer at ``offset_m`` (body Y, Z from the CG, m; default the
        module's) reads along body Y and Z, g, on the simulation grid: (2, n). The point's
        acceleration is a_G + alpha x r - p^2 r (6.4), the road frame's acceleration added
        (the road is not an inertial frame in a turn), minus gravity, turned into body axes."""
        by, bz = self.model.module_offset_m if offset_m is None else offset_m
        phi, p = self.state[:, 2], self.state[:, 5]
        c, s = np.cos(phi), np.sin(phi)
        ry, rz = c * by - s * bz, s * by + c * bz
        alpha = self.accel[:, 2]
        fy = self.accel[:, 0] - alpha * rz - p * p * ry + self.frame_accel
        fz = self.accel[:, 1] + alpha * ry - p * p * rz + G0
        return np.vstack([c * fy + s * fz, -s * fy + c * fz]) / G0

    def pulse(self, fs_hz: float = FS_HZ) -> Pulse:
        return rollover_pulse_from(self, fs_hz)


def simulate(
    scn: Scenario, model: RollModel = DEFAULT_MODEL, dt_s: float = 1.0 / SIM_HZ
) -> RollRun:
    """Integrate ``scn`` (RK4 at ``dt_s``, at most 1e-4 s) from ``-scn.lead_s`` to
    ``scn.duration_s``."""
    if not (isinstance(dt_s, float | int) and math.isfinite(dt_s) and 0.0 < dt_s <= 1e-4):
        raise RolloverError(f"time step {dt_s!r} s must be in (0, 1e-4]")
    n = int(round((scn.duration_s + scn.lead_s) / dt_s))
    t0 = -scn.lead_s
    args = _pack(scn, model)
    hist, acc, af, wl = _run(np.array(scn.state0, dtype=float), t0, float(dt_s), n, *args)
    t = t0 + np.arange(n + 1) * dt_s
    if not (np.all(np.isfinite(hist)) and np.all(np.isfinite(acc))):
        raise RolloverError(f"{scn.name}: the simulation diverged")
    return RollRun(scn, model, t, hist, acc, af, wl, float(dt_s))


# ---- initial states -------------------------------------------------------------------------------


def resting_state(
    model: RollModel = DEFAULT_MODEL,
    y: float = 0.0,
    z_ground: float = 0.0,
    vy: float = 0.0,
    vz: float = 0.0,
    ground_force_g: float = 0.0,
) -> tuple[float, float, float, float, float, float]:
    """Upright on level ground at z_ground, the CG at lateral position y, each wheel track
    sunk by its load. ``ground_force_g``: a steady lateral force at the wheels' ground line,
    times the weight, along +Y (the friction of a slide to the right: +mu), and the roll on
    the tyres that its moment gives (so a sliding start does not rock)."""
    v = model.vehicle
    w, k = v.mass_kg * G0, model.wheel_k_n_per_m
    shift = ground_force_g * w * v.cg_height_m / v.track_m  # load from the left to the right
    right, left = (0.5 * w + shift) / k, (0.5 * w - shift) / k
    phi = (right - left) / v.track_m
    return (y, z_ground + v.cg_height_m - 0.5 * (right + left), phi, vy, vz, 0.0)


def on_plane_state(
    model: RollModel, edge: tuple[float, float], slope_rad: float, v: tuple[float, float] = (0, 0)
) -> tuple[float, float, float, float, float, float]:
    """Resting on a plane that rises to the left at ``slope_rad`` (roll = slope, right side
    down), the right wheel track at ``edge`` on it, moving with velocity v."""
    veh = model.vehicle
    c, s = math.cos(slope_rad), math.sin(slope_rad)
    sink = veh.mass_kg * G0 * c / (2.0 * model.wheel_k_n_per_m)
    half, h = veh.track_m / 2.0, veh.cg_height_m
    y = edge[0] + c * half - s * h + s * sink
    z = edge[1] + s * half + c * h - c * sink
    return (y, z, slope_rad, v[0], v[1], 0.0)


def edge_state(
    model: RollModel, phi_rad: float, p_rad_s: float, edge: tuple[float, float] = (0.0, 0.0)
) -> tuple[float, float, float, float, float, float]:
    """Rolling about the right wheel track at ``edge`` (on level ground) at roll phi and rate
    p, the left track off the ground: the CG moves on the circle about the edge, the edge sunk
    by the load of that rotation."""
    veh = model.vehicle
    c, s = math.cos(phi_rad), math.sin(phi_rad)
    half, h = veh.track_m / 2.0, veh.cg_height_m
    ry, rz = c * half - s * h, s * half + c * h
    load = veh.mass_kg * (G0 - G0 * ry * ry * veh.mass_kg / veh.inertia_edge - p_rad_s**2 * rz)
    sink = max(load, 0.0) / model.wheel_k_n_per_m
    return (edge[0] + ry, edge[1] - sink + rz, phi_rad, -p_rad_s * rz, p_rad_s * ry, p_rad_s)


# ---- the closed forms' own set-ups (sensing.rollover's checks, by this simulation) -----------------


def steady_turn(
    top_g: float = 1.6,
    rate_g_s: float = 0.2,
    *,
    mu: float = 2.5,
    model: RollModel = DEFAULT_MODEL,
) -> Scenario:
    """A quasi-static steady turn to the left: the road frame's lateral acceleration ramped
    from 0 at ``rate_g_s`` (g/s) to ``top_g`` on level ground that grips (``mu`` above the
    SSF, or the vehicle slides before it tips): the inner (left) wheels' load reaches zero
    at a_y / g = T / 2H, less the roll on the tyres' compliance."""
    top = _finite("top lateral acceleration [g]", top_g, 0.01, 5.0)
    rate = _finite("ramp rate [g/s]", rate_g_s, 0.01, 10.0)
    dur = top / rate
    return Scenario(
        f"steady-turn-{rate:g}g-s",
        "rollover/steady-turn",
        (ground(mu=_finite("friction", mu, 0.0, 10.0)),),
        resting_state(model),
        dur,
        0.0,
        frame_accel=((0.0, 0.0), (dur, top * G0)),
        notes=(f"lateral acceleration ramped at {rate:g} g/s to {top:g} g",),
    )


def edge_roll(
    phi_deg: float, p_deg_s: float, *, duration_s: float = 3.0, model: RollModel = DEFAULT_MODEL
) -> Scenario:
    """Rolling to the right about the right wheel track, started on the edge at roll
    ``phi_deg`` with rate ``p_deg_s``, the left track off the ground: the energy criterion's
    set-up. The edge sits in a notch (two faces at the ground line, 5 cm high), the closed
    form's pin: the rigid vehicle goes over above p_c(phi) and falls back below it."""
    th = math.degrees(model.vehicle.stability_angle_rad)
    phi = _finite("roll angle [deg]", phi_deg, 0.0, th)
    p = _finite("roll rate [deg/s]", p_deg_s, 0.0, 2000.0)
    pin = dict(depth_m=0.05, stiffness=3.0)
    return Scenario(
        f"edge-roll-{phi:g}deg-{p:g}dps",
        "rollover/edge",
        (ground(), right_face(0.0, 0.05, **pin), left_face(0.0, 0.05, **pin)),
        edge_state(model, math.radians(phi), math.radians(p)),
        _finite("duration [s]", duration_s, 0.1, 30.0),
        0.0,
        notes=(f"on the right edge at {phi:g} deg, {p:g} deg/s",),
    )


# ---- test modes ---------------------------------------------------------------------------------

ROAD_MU = 0.7  # a tyre sliding sideways on dry asphalt
GRIP_MU = 0.9  # a rolling tyre's lateral grip (turns, slopes)
CURB_HEIGHT_M = 0.15
# the curb: its face is the tyre's sidewall and the rim against the curb (0.9 MN/m, plastic:
# it unloads 20 times stiffer, so the trip does not rebound; 5 times stiffer beyond 8 cm,
# where the rim and the suspension's arms bottom); the 6 cm of road at its foot is
# where the tyre is pinched on the corner: plastic too, and gripping, so that the trip stops
# the edge both ways, as the closed form's plastic impact at the edge (tests: the CSV)
CURB_FACE = MappingProxyType(
    dict(stiffness=0.3, damping=0.5, plastic=20.0, stiffening_m=0.08, stiffening=5.0)
)
CURB_FOOT_M = 0.06
CURB_FOOT = MappingProxyType(dict(mu=1.0, plastic=20.0))
SOIL_MU = 1.8
SOIL_CAP_G = 2.0
SOIL_DIG_M = 0.4  # the wheels dig in over this distance (friction from the road's to the soil's)
# the wheels sink into it (half the road's stiffness) and leave a rut: no rebound
SOIL = MappingProxyType(dict(stiffness=0.5, plastic=20.0))
DOLLY_TILT_DEG = 23.0  # FMVSS 208 (49 CFR 571.208) dolly rollover: the platform's tilt
DOLLY_EDGE_M = 0.229  # 9 in: the platform's lower edge above the ground
DOLLY_FLANGE_M = 0.102  # 4 in: the flange that holds the lower wheels
DOLLY_KMH = 48.0
DOLLY_DECEL_G = 20.0  # at least 20 g for 0.04 s, stopped within 3 ft (48 km/h: 68 ms)
RAMP_DEG = 12.0  # a corkscrew-type ramp under one track: its slope along the road
RAMP_HEIGHT_M = 0.55
DURATION_S = 2.0
LEAD_S = 0.05


def _side(side: str) -> str:
    if side not in ("right", "left"):
        raise RolloverError(f"side {side!r} must be 'right' or 'left'")
    return side


def _kmh(what: str, v: float, lo: float = 0.0, hi: float = 150.0) -> float:
    return _finite(f"{what} speed [km/h]", v, lo, hi)


def _curb_surfaces(y_face: float, height: float, top: bool = True) -> tuple[Surface, ...]:
    """The curb's foot, face and (``top``) the pavement behind it at its height. With the
    pavement, the face stops 5 cm below the top and the top reaches 5 cm down: a point inside
    the curb is pushed out by one of them, not both (the sill resting on the pavement must not
    feel the face); alone (a trip rail), the face is 15 cm thick so the sill, further out,
    never reaches it."""
    foot = y_face + CURB_FOOT_M
    out = (Surface((y_face - 0.3, 0.0), (foot, 0.0), **CURB_FOOT),)
    if top:
        out += (
            right_face(y_face, height - 0.05, **CURB_FACE),
            Surface((-30.0, height), (y_face, height), GRIP_MU, depth_m=0.05),
        )
    else:
        out += (right_face(y_face, height, depth_m=0.15, **CURB_FACE),)
    return out


def _slide_start(v: float, mu: float, lead: float) -> tuple[float, float]:
    """Sliding at v at time zero after ``lead`` s of sliding friction mu: (start speed, the
    distance slid)."""
    v0 = v + mu * G0 * lead
    return v0, 0.5 * (v0 + v) * lead


def curb_trip(
    speed_kmh: float,
    *,
    curb_height_m: float = CURB_HEIGHT_M,
    road_mu: float = ROAD_MU,
    pavement: bool = True,
    side: str = "right",
    model: RollModel = DEFAULT_MODEL,
    duration_s: float = DURATION_S,
    lead_s: float = LEAD_S,
) -> Scenario:
    """A lateral slide into a curb: the vehicle slides sideways (to the right, or the left)
    on a road of ``road_mu`` and its leading wheels strike the curb's face at ``speed_kmh``
    at time zero (the closed form's tripping speed: compare the CSV), at the wheels' ground
    line. The pavement behind the curb, at its height, catches the sill (from about 30 deg of
    roll for a 150 mm curb) and stops a slow roll; ``pavement=False`` leaves the curb's face
    alone (a trip rail at the ground line: the closed form's curb)."""
    v = _kmh("curb trip", speed_kmh) / 3.6
    h = _finite("curb height [m]", curb_height_m, 0.08, 0.4)
    mu = _finite("road friction", road_mu, 0.0, 2.0)
    v0, gap = _slide_start(v, mu, lead_s)
    half = model.vehicle.track_m / 2.0
    state = resting_state(model, y=half + gap, vy=-v0, ground_force_g=mu)
    surfaces = (Surface((CURB_FOOT_M, 0.0), (30.0, 0.0), mu), *_curb_surfaces(0.0, h, pavement))
    scn = Scenario(
        f"roll-curb-{speed_kmh:g}kmh",
        "rollover/curb",
        surfaces,
        state,
        duration_s,
        lead_s,
        speed_kmh=float(speed_kmh),
        notes=(f"sliding at {speed_kmh:g} km/h into a {h * 1000:g} mm curb, road mu {mu:g}",),
    )
    return scn.mirrored() if _side(side) == "left" else scn


def soil_trip(
    speed_kmh: float,
    *,
    soil_mu: float = SOIL_MU,
    road_mu: float = ROAD_MU,
    side: str = "right",
    model: RollModel = DEFAULT_MODEL,
    duration_s: float = DURATION_S,
    lead_s: float = LEAD_S,
) -> Scenario:
    """A soil trip: the vehicle slides sideways off the road onto soft soil at ``speed_kmh``
    (time zero: the leading wheels reach the soil); they sink (a softer ground) and dig in
    over ``SOIL_DIG_M``, the lateral resistance rising from the road's friction to
    ``soil_mu`` times the load, at most ``SOIL_CAP_G`` times the weight on one track: a
    softer, longer trip than a curb's (about 2 g at the CG while the wheels plough)."""
    v = _kmh("soil trip", speed_kmh) / 3.6
    mu_s = _finite("soil friction", soil_mu, 0.0, 5.0)
    mu = _finite("road friction", road_mu, 0.0, 2.0)
    v0, gap = _slide_start(v, mu, lead_s)
    half = model.vehicle.track_m / 2.0
    state = resting_state(model, y=half + gap, vy=-v0, ground_force_g=mu)
    cap = SOIL_CAP_G * model.vehicle.mass_kg * G0
    surfaces = (
        Surface((0.0, 0.0), (30.0, 0.0), mu),
        Surface((-SOIL_DIG_M, 0.0), (0.0, 0.0), mu_s, mu_b=mu, friction_cap_n=cap, **SOIL),
        Surface((-30.0, 0.0), (-SOIL_DIG_M, 0.0), mu_s, friction_cap_n=cap, **SOIL),
    )
    scn = Scenario(
        f"roll-soil-{speed_kmh:g}kmh",
        "rollover/soil",
        surfaces,
        state,
        duration_s,
        lead_s,
        speed_kmh=float(speed_kmh),
        notes=(f"sliding at {speed_kmh:g} km/h onto soil (mu {mu_s:g} once dug in)",),
    )
    return scn.mirrored() if _side(side) == "left" else scn


def dolly(
    speed_kmh: float = DOLLY_KMH,
    *,
    decel_g: float = DOLLY_DECEL_G,
    side: str = "right",
    model: RollModel = DEFAULT_MODEL,
    duration_s: float = DURATION_S,
    lead_s: float = LEAD_S,
) -> Scenario:
    """The FMVSS 208 dolly rollover: the vehicle stands sideways on the dolly's platform,
    tilted ``DOLLY_TILT_DEG`` (its lower, leading wheels against the 4 in flange at the
    platform's lower edge, 9 in above the ground); the dolly travels at ``speed_kmh`` towards
    the lower side and at time zero is stopped at ``decel_g``: the flange trips the lower
    wheels, the vehicle is thrown off, lands on its near side and rolls."""
    v = _kmh("dolly", speed_kmh, 0.5)
    v /= 3.6
    dec = _finite("dolly deceleration [g]", decel_g, 1.0, 100.0) * G0
    tilt = math.radians(DOLLY_TILT_DEG)
    span = 2.2  # the platform along its slope, m
    a0 = (0.0, DOLLY_EDGE_M)
    b0 = (span * math.cos(tilt), DOLLY_EDGE_M + span * math.sin(tilt))
    t_stop = v / dec

    def shift(t: float) -> float:  # the dolly's lateral position (it travels to -Y)
        if t <= 0.0:
            return -v * t
        t = min(t, t_stop)
        return -(v * t - 0.5 * dec * t * t)

    times = [-lead_s, 0.0] + [t_stop * k / 40.0 for k in range(1, 41)]
    keys = tuple((t, shift(t), a0[1], b0[0] + shift(t), b0[1]) for t in times)
    top, bottom = DOLLY_EDGE_M + DOLLY_FLANGE_M, DOLLY_EDGE_M - 0.05
    flange = tuple((t, shift(t), top, shift(t), bottom) for t in times)
    state = on_plane_state(model, (shift(-lead_s) + 0.002, DOLLY_EDGE_M), tilt, (-v, 0.0))
    surfaces = (
        ground(mu=ROAD_MU),
        Surface(keys[0][1:3], keys[0][3:5], 0.6, depth_m=0.1, keys=keys),
        Surface(flange[0][1:3], flange[0][3:5], 0.0, keys=flange, **CURB_FACE),
    )
    scn = Scenario(
        f"roll-dolly-{speed_kmh:g}kmh",
        "rollover/dolly",
        surfaces,
        state,
        duration_s,
        lead_s,
        speed_kmh=float(speed_kmh),
        notes=(
            f"FMVSS 208 dolly: {DOLLY_TILT_DEG:g} deg platform at {speed_kmh:g} km/h, "
            f"stopped at {decel_g:g} g",
        ),
    )
    return scn.mirrored() if _side(side) == "left" else scn


def ramp(
    speed_kmh: float,
    *,
    ramp_deg: float = RAMP_DEG,
    height_m: float = RAMP_HEIGHT_M,
    side: str = "left",
    model: RollModel = DEFAULT_MODEL,
    duration_s: float = DURATION_S,
    lead_s: float = LEAD_S,
) -> Scenario:
    """A ramp (corkscrew) under one wheel track: driving at ``speed_kmh`` the ``side``
    (default left) wheels run up a ramp of ``ramp_deg`` along the road from time zero, lifted
    at ``speed * tan(ramp_deg)`` to ``height_m``, where the ramp ends: that track is thrown
    up and the vehicle rolls towards the other side (a left ramp rolls it right)."""
    vx = _kmh("ramp", speed_kmh, 1.0) / 3.6
    ang = math.radians(_finite("ramp angle [deg]", ramp_deg, 1.0, 45.0))
    h = _finite("ramp height [m]", height_m, 0.05, 2.0)
    vz = vx * math.tan(ang)
    t_end = (h + 0.005) / vz
    half = model.vehicle.track_m / 2.0
    y0, y1 = half - 0.5, half + 0.5
    keys = ((0.0, y0, -0.005, y1, -0.005), (t_end, y0, h, y1, h))
    surfaces = (
        ground(mu=GRIP_MU),
        Surface((y0, -0.005), (y1, -0.005), GRIP_MU, depth_m=0.1, t_off=t_end, keys=keys),
    )
    scn = Scenario(
        f"roll-ramp-{speed_kmh:g}kmh",
        "rollover/ramp",
        surfaces,
        resting_state(model),
        duration_s,
        lead_s,
        speed_kmh=float(speed_kmh),
        notes=(
            f"{ramp_deg:g} deg ramp, {h:g} m high, under one track at {speed_kmh:g} km/h "
            f"(lifted at {vz:.2f} m/s)",
        ),
    )
    # built with the left track on the ramp (rolls right): mirror for a right-side ramp
    return scn.mirrored() if _side(side) == "right" else scn


def embankment(
    slope_deg: float,
    *,
    drift_mps: float = 2.5,
    side: str = "right",
    model: RollModel = DEFAULT_MODEL,
    duration_s: float = DURATION_S,
    lead_s: float = LEAD_S,
) -> Scenario:
    """Down an embankment: driving off the road's edge at a heading angle, so that in the
    vehicle's cross-section the edge drifts under it at ``drift_mps`` (the forward speed times
    the sine of the heading angle; the tyres roll, they do not slide); time zero: the leading
    wheels reach the edge. The grass slope beyond steepens from a third of ``slope_deg`` to two
    thirds over the first 1.2 m, then ``slope_deg``: the leading wheels drop away and the
    vehicle rolls with the ground, over if the slope and the roll it gains are enough."""
    beta = _finite("embankment slope [deg]", slope_deg, 1.0, 80.0)
    vd = _finite("drift speed [m/s]", drift_mps, 0.1, 20.0)
    half = model.vehicle.track_m / 2.0
    pts = [(30.0, 0.0), (0.0, 0.0)]
    y, z = 0.0, 0.0
    for frac, width in ((1 / 3, 0.6), (2 / 3, 0.6), (1.0, 12.0)):
        ang = math.radians(beta * frac)
        y, z = y - width * math.cos(ang), z - width * math.sin(ang)
        pts.append((y, z))
    pts.reverse()
    t_end = duration_s + 0.01

    def at(t: float, q: tuple[float, float]) -> tuple[float, float]:
        return (q[0] - half + vd * t, q[1])

    surfaces = tuple(
        Surface(
            at(-lead_s, pts[i]),
            at(-lead_s, pts[i + 1]),
            GRIP_MU,
            drags=False,
            keys=tuple((t, *at(t, pts[i]), *at(t, pts[i + 1])) for t in (-lead_s, t_end)),
        )
        for i in range(len(pts) - 1)
    )
    scn = Scenario(
        f"roll-embankment-{slope_deg:g}deg",
        "rollover/embankment",
        surfaces,
        resting_state(model),
        duration_s,
        lead_s,
        speed_kmh=0.0,
        notes=(
            f"the road's edge drifting under at {vd:g} m/s onto a slope steepening to {beta:g} deg",
        ),
    )
    return scn.mirrored() if _side(side) == "left" else scn


# ---- misuse (never fires) ---------------------------------------------------------------------------

MISUSE = (
    "banked-turn",
    "slope",
    "two-wheel",
    "washboard",
    "jump",
    "lane-change",
    "curb-slide",
)


def _tilting_ground(
    angle_rad: float, t_ramp: float, lead_s: float, mu: float, half_length: float = 3.0
) -> Surface:
    """A road that tilts from level to ``angle_rad`` (rising to the left) about the point
    below the CG from time zero over ``t_ramp`` (a cosine ramp), then stays: driving into a
    bank or onto a side slope. A profile: the ground does not drag the tyres."""
    keys = [(-lead_s, -half_length, 0.0, half_length, 0.0)]
    n = 24
    for k in range(n + 1):
        t = t_ramp * k / n
        th = angle_rad * 0.5 * (1.0 - math.cos(math.pi * k / n))
        c, s = half_length * math.cos(th), half_length * math.sin(th)
        keys.append((t if k else 1e-9, -c, -s, c, s))
    return Surface(keys[0][1:3], keys[0][3:5], mu, depth_m=0.3, drags=False, keys=tuple(keys))


def _check_seed(seed: int) -> int:
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise RolloverError(f"seed {seed!r} must be an integer >= 0")
    return seed


def misuse(
    kind: str, seed: int = 0, *, model: RollModel = DEFAULT_MODEL, lead_s: float = LEAD_S
) -> Scenario:
    """A misuse event that must never fire a rollover restraint, its parameters drawn from
    ``numpy.random.default_rng(seed)`` within the ranges below (conventions):

    * ``banked-turn``: into a turn banked 20-26 deg (the road tilts over 0.6-1.2 s, the right
      side low, the inside of the turn) at 0.85-1.15 times the bank's design speed: roll the
      bank angle, y about 0, z about 1 / cos(bank);
    * ``slope``: driving onto a side slope of 25-28 deg (over 0.8-1.5 s) and along it: a
      static roll of 25-28 deg, kept below the primer's 30 deg on purpose (at 30 deg the
      class would not be must-not-fire), y = sin(slope);
    * ``two-wheel``: a stunt driver's ramp (0.6 m/s up) lifts the left track to 15-22 deg,
      then the driver balances on the right wheels by steering (a feedback on roll and roll
      rate, ``Controller``) for 0.8-1.2 s and lets it down;
    * ``washboard``: corrugated gravel: each wheel track's ground shakes with two sinusoids of
      8-22 Hz, 1-2.5 mm vertically and 0.1-0.3 mm laterally (what reaches a
      suspension-free body): high-frequency z and y, roll of a
      degree or two;
    * ``jump``: both tracks up a 5-8 deg take-off ramp at 30-45 km/h to 0.15-0.3 m (its left
      end 0-4 cm higher), a free flight (z about 0 g), a landing on loose earth (a quarter of
      the road's stiffness) of several g;
    * ``lane-change``: a fast single lane change, a full sine of the road frame's lateral
      acceleration, 0.7-0.85 g over 1.2-2.0 s (no suspension: the roll is the tyres' only);
    * ``curb-slide``: a slow slide into the 150 mm curb at 10-15 km/h, well below the CSV: the
      vehicle trips and falls back.
    """
    if kind not in MISUSE:
        raise RolloverError(f"no misuse shape {kind!r}; try one of: {', '.join(MISUSE)}")
    rng = np.random.default_rng(_check_seed(seed))
    name = f"roll-misuse-{kind}" + (f"-s{seed}" if seed else "")
    veh = model.vehicle
    half = veh.track_m / 2.0
    notes: tuple[str, ...]
    frame: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    ctl = None
    duration = DURATION_S
    speed = 0.0
    if kind == "banked-turn":
        bank, t_ramp, f = rng.uniform(20.0, 26.0), rng.uniform(0.6, 1.2), rng.uniform(0.85, 1.15)
        surfaces: tuple[Surface, ...] = (_tilting_ground(math.radians(bank), t_ramp, lead_s, 1.0),)
        n = 24
        frame = ((0.0, 0.0),) + tuple(
            (
                t_ramp * k / n,
                -f * G0 * math.tan(math.radians(bank) * 0.5 * (1.0 - math.cos(math.pi * k / n))),
            )
            for k in range(1, n + 1)
        )
        state = resting_state(model)
        notes = (f"bank {bank:.1f} deg over {t_ramp:.2f} s, {f:.2f} x the design speed",)
    elif kind == "slope":
        slope, t_ramp = rng.uniform(25.0, 28.0), rng.uniform(0.8, 1.5)
        surfaces = (_tilting_ground(math.radians(slope), t_ramp, lead_s, GRIP_MU),)
        state = resting_state(model)
        notes = (f"side slope {slope:.1f} deg (below 30 on purpose), reached in {t_ramp:.2f} s",)
    elif kind == "two-wheel":
        target, hold = math.radians(rng.uniform(15.0, 22.0)), rng.uniform(0.8, 1.2)
        vz = 0.6
        lift = veh.track_m * math.sin(target) - 0.03
        t_up = (lift + 0.005) / vz
        y0, y1 = half - 0.5, half + 0.5
        keys = ((0.0, y0, -0.005, y1, -0.005), (t_up, y0, lift, y1, lift))
        surfaces = (
            ground(mu=1.0),
            Surface((y0, -0.005), (y1, -0.005), 1.0, depth_m=0.1, t_off=t_up, keys=keys),
        )
        t_down = t_up + hold
        ctl = Controller(
            ref_keys=((t_up, target), (t_down, target), (t_down + 0.6, math.radians(2.0))),
            a_max=0.85 * G0,
            t_on=t_up - 0.05,
            t_off=t_down + 0.7,
        )
        state = resting_state(model)
        duration = max(DURATION_S, t_down + 1.2)
        notes = (
            f"on two wheels at {math.degrees(target):.1f} deg for {hold:.2f} s "
            f"(lifted {lift:.2f} m by a ramp, held by steering)",
        )
    elif kind == "washboard":
        vib = []
        for _ in range(2):
            sines = tuple(
                (
                    rng.uniform(0.1e-3, 0.3e-3) * rng.choice((-1.0, 1.0)),
                    rng.uniform(1.0e-3, 2.5e-3),
                    rng.uniform(8.0, 22.0),
                    rng.uniform(0.0, 2 * math.pi),
                )
                for _ in range(2)
            )
            vib.append(sines)
        surfaces = (
            Surface((-30.0, 0.0), (0.0, 0.0), GRIP_MU, vibration=vib[0]),
            Surface((0.0, 0.0), (30.0, 0.0), GRIP_MU, vibration=vib[1]),
        )
        state = resting_state(model)
        duration = 1.5
        notes = (
            "corrugations: "
            + "; ".join(
                f"{a_z * 1e3:.1f} mm at {f:.1f} Hz" for sines in vib for _, a_z, f, _ in sines
            ),
        )
    elif kind == "jump":
        kmh, ang = rng.uniform(30.0, 45.0), math.radians(rng.uniform(5.0, 8.0))
        h, tilt = rng.uniform(0.15, 0.3), rng.uniform(0.0, 0.04)
        vz = kmh / 3.6 * math.tan(ang)
        t_up = (h + 0.005) / vz
        y0, y1 = -half - 0.5, half + 0.5
        keys = ((0.0, y0, -0.005, y1, -0.005), (t_up, y0, h, y1, h + tilt))
        surfaces = (
            ground(mu=GRIP_MU, t_off=t_up),
            ground(mu=GRIP_MU, stiffness=0.25, damping=0.5, t_on=t_up),
            Surface((y0, -0.005), (y1, -0.005), GRIP_MU, depth_m=0.1, t_off=t_up, keys=keys),
        )
        state = resting_state(model)
        speed = kmh
        notes = (
            f"take-off at {kmh:.1f} km/h up {math.degrees(ang):.1f} deg to {h:.2f} m "
            f"(left end {tilt * 100:.1f} cm higher), landing on loose earth",
        )
    elif kind == "lane-change":
        amp, period = rng.uniform(0.7, 0.85) * G0, rng.uniform(1.2, 2.0)
        n = 40
        frame = tuple((period * k / n, amp * math.sin(2 * math.pi * k / n)) for k in range(n + 1))
        surfaces = (ground(mu=1.0),)
        state = resting_state(model)
        notes = (f"lane change {amp / G0:.2f} g over {period:.2f} s",)
    else:  # curb-slide
        kmh = rng.uniform(10.0, 15.0)
        scn = curb_trip(kmh, model=model, lead_s=lead_s)
        return replace(
            scn,
            name=name,
            kind=f"rollover-misuse/{kind}",
            misuse=True,
            notes=(*scn.notes, f"seed {seed}"),
        )
    return Scenario(
        name,
        f"rollover-misuse/{kind}",
        surfaces,
        state,
        duration,
        lead_s,
        frame_accel=frame,
        controller=ctl,
        speed_kmh=speed,
        misuse=True,
        notes=(*notes, f"seed {seed}"),
    )


# ---- the pulse ------------------------------------------------------------------------------------

CHANNELS = ("y", "z", "roll_rate_dps")
SIGN_NOTES = (
    "y: specific force along body Y at the module, g, Y positive to the left",
    "z: specific force along body Z at the module, g, positive up (+1 g at rest, level)",
    "roll_rate_dps: roll rate about body X, deg/s (not g), positive rolling to the right "
    "(right side down)",
    "roll_angle_deg (extra): true roll angle, positive to the right, at every pulse sample",
)


def rollover_pulse_from(run: RollRun, fs_hz: float = FS_HZ) -> Pulse:
    """The run's pulse at ``fs_hz`` (the simulation rate divided by an odd integer: 2 kHz or
    10 kHz at the default step): channels ``y``, ``z`` (g) and ``roll_rate_dps`` (deg/s), each
    the mean of the simulation's samples over one output period centred on the output sample
    (a 2.5 ms box at 2 kHz against aliasing; none at 10 kHz); ``t0_index`` at time zero."""
    sim_hz = 1.0 / run.dt_s
    ratio = sim_hz / _positive("sample rate [Hz]", fs_hz)
    step = int(round(ratio))
    if abs(ratio - step) > 1e-6 * ratio or step % 2 == 0:
        raise RolloverError(
            f"sample rate {fs_hz!r} Hz must divide the simulation's {sim_hz:g} Hz by an odd "
            "integer (2000 or 10000 Hz at the default step)"
        )
    sf = run.specific_force_g()
    rate = np.degrees(run.state[:, 5])
    raw = np.vstack([sf[0], sf[1], rate])
    half = step // 2
    padded = np.pad(raw, ((0, 0), (half, half)), mode="edge")
    kernel = np.ones(step) / step
    smooth = np.vstack([np.convolve(row, kernel, mode="valid") for row in padded])
    idx = np.arange(0, raw.shape[1], step)
    accel = smooth[:, idx]
    t0_index = int(round(run.scenario.lead_s * fs_hz))
    scn = run.scenario
    rt = run.required_time_ms
    by, bz = run.model.module_offset_m
    meta = PulseMeta(
        name=scn.name,
        source="rollover_library",
        kind="rollover-misuse" if scn.misuse else "rollover",
        vehicle="rigid vehicle T {T:g} m, H {H:g} m, m {m:g} kg, K {K:g} m".format(
            **run.model.as_dict()
        ),
        sensor_location=(
            f"central module {bz:+.2f} m from the CG along body Z, {by:+.2f} m along Y"
        ),
        axis="Y,Z,roll",
        impact_speed_kmh=scn.speed_kmh,
        expected=run.expected,
        notes=(*SIGN_NOTES, f"family {scn.kind}", *scn.notes),
    )
    extra = {
        "roll_angle_deg": run.roll_deg[idx],
        "stability_angle_deg": run.stability_angle_deg,
        "rolls_over": run.rolls_over,
        "required_time_ms": rt,
        "max_roll_deg": run.max_roll_deg,
        "roll_direction": run.roll_direction,
        "vehicle": run.model.as_dict(),
        "module_offset_m": (by, bz),
        "family": scn.kind,
        "sim_hz": sim_hz,
    }
    return Pulse(accel, float(fs_hz), meta, t0_index=t0_index, channel_names=CHANNELS, extra=extra)


def scenario_pulse(scn: Scenario, fs_hz: float = FS_HZ, model: RollModel = DEFAULT_MODEL) -> Pulse:
    """Simulate ``scn`` and give its pulse."""
    return simulate(scn, model).pulse(fs_hz)


# ---- the named library ------------------------------------------------------------------------------

# (mode, severity, expected class): the class is the simulation's (tests: each entry's run gives
# it, with a margin of 2 deg to the 30 deg and theta_c bounds); severities in km/h but the
# embankment's (its slope, deg)
MODES: tuple[tuple[str, float, str], ...] = (
    ("dolly", 48.0, "must-fire"),
    ("dolly", 24.0, "must-fire"),
    ("dolly", 4.0, "may-fire"),
    ("curb", 14.0, "must-not-fire"),
    ("curb", 22.0, "may-fire"),
    ("curb", 28.0, "must-fire"),
    ("curb", 40.0, "must-fire"),
    ("soil", 20.0, "must-not-fire"),
    ("soil", 27.5, "may-fire"),
    ("soil", 32.0, "must-fire"),
    ("soil", 40.0, "must-fire"),
    ("ramp", 20.0, "must-not-fire"),
    ("ramp", 40.0, "may-fire"),
    ("ramp", 50.0, "must-fire"),
    ("ramp", 70.0, "must-fire"),
    ("embankment", 20.0, "must-not-fire"),
    ("embankment", 40.0, "may-fire"),
    ("embankment", 60.0, "must-fire"),
)
# the same events to the other side (the vehicle rolls left)
LEFT = (("curb", 28.0), ("embankment", 60.0))
BUILDERS = MappingProxyType(
    {
        "dolly": dolly,
        "curb": curb_trip,
        "soil": soil_trip,
        "ramp": ramp,
        "embankment": embankment,
    }
)


def mode_name(mode: str, severity: float, side: str | None = None) -> str:
    unit = "deg" if mode == "embankment" else "kmh"
    return f"roll-{mode}-{severity:g}{unit}" + (f"-{side}" if side else "")


def _mode_scenario(mode: str, severity: float, side: str | None = None) -> Scenario:
    build = BUILDERS[mode]
    if side is None:
        return build(severity)
    # the ramp's own side is the lifted track: a roll to the left needs the right track lifted
    lifted = {"left": "right", "right": "left"}[side] if mode == "ramp" else side
    scn = build(severity, side=lifted)
    return replace(scn, name=mode_name(mode, severity, side))


def _build() -> dict[str, Entry]:
    lib: dict[str, Entry] = {}
    expected = {(m, s): e for m, s, e in MODES}
    rows = [(m, s, None) for m, s, _ in MODES] + [(m, s, "left") for m, s in LEFT]
    for mode, sev, side in rows:
        name = mode_name(mode, sev, side)
        speed = 0.0 if mode == "embankment" else sev
        lib[name] = Entry(
            name,
            f"rollover/{mode}",
            speed,
            expected[(mode, sev)],
            lambda m=mode, s=sev, d=side: simulate(_mode_scenario(m, s, d)).pulse(),
        )
    for kind in MISUSE:
        name = f"roll-misuse-{kind}"
        lib[name] = Entry(
            name,
            f"rollover-misuse/{kind}",
            0.0,
            "must-not-fire",
            lambda k=kind: simulate(misuse(k)).pulse(),
        )
    return lib


ROLLOVER_LIBRARY: dict[str, Entry] = _build()


def rollover_pulse(name: str) -> Pulse:
    """The rollover pulse ``name`` (see ``ROLLOVER_LIBRARY``), simulated afresh."""
    try:
        entry = ROLLOVER_LIBRARY[name]
    except KeyError:
        raise UnknownPulseError(
            f"no rollover pulse {name!r}; try one of: {', '.join(ROLLOVER_LIBRARY)}"
        ) from None
    return entry.make()
