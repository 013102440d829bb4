"""Multi-mass lumped crash models (the book's ch. 4-5): masses on a line joined by crush
elements with power-curve or piecewise-linear loading, hysteretic unloading to a permanent set,
optional gaps and damping, and Kelvin elements (spring and damper, both ways) for engine and body
mounts. One solver serves a vehicle into a rigid barrier and two vehicles into each other.

Coordinates: displacements ``u`` along +x, the direction vehicle A travels. An element joins a
node ``p`` behind and a node ``q`` ahead (``q`` may be the ``WALL``, fixed at u = 0); its
compression is ``u_p - u_q`` (minus its gap). A compressive force ``F >= 0`` pushes ``p`` back
and ``q`` forward. A vehicle facing -x (vehicle B of a vehicle-to-vehicle crash) lists its
elements the other way round, so that "behind" is always the smaller x.

Loading follows the element's curve (force against crush); below the largest crush reached the
element unloads and reloads along a line of slope ``unload_n_per_m`` (hysteresis), reaching zero
force at the permanent set ``x_max - F(x_max) / unload``; a damping term ``c * rate`` adds only
while the element is loading. Kelvin elements act in tension and compression.

Integration: semi-implicit Euler at ``SUBSTEP_HZ`` (compiled with numba). The deceleration a
sensor reports over a sample is the velocity lost in it divided by the period, so the sampled
pulse integrates exactly to the simulated delta-V. Deceleration positive, in each vehicle's own
frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from .errors import AcuError
from .kinematics import G0
from .pulse import Pulse, PulseMeta


class MultimassError(AcuError, ValueError):
    """A model that cannot be simulated as given (a mass, speed, duration or curve out of range):
    refused rather than run into a plausible-looking wrong pulse."""


def _positive(what: str, v: float) -> float:
    if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
        raise MultimassError(f"{what} must be a positive finite number, got {v!r}")
    return float(v)


WALL = "wall"
SUBSTEP_HZ = 200_000.0
MAX_POINTS = 12  # points of one loading curve (the solver's table width)


@dataclass(frozen=True)
class Crush:
    """A compression-only element between ``p`` (behind) and ``q`` (ahead, or ``WALL``)."""

    name: str
    p: str
    q: str
    curve: tuple[tuple[float, float], ...]  # (crush m, force N), from (0, F0) increasing in crush
    unload_n_per_m: float = 5e7
    gap_m: float = 0.0
    damping_n_s_per_m: float = 0.0


@dataclass(frozen=True)
class Kelvin:
    """A spring and a damper in parallel (mounts), in tension and compression."""

    name: str
    p: str
    q: str
    k_n_per_m: float
    c_n_s_per_m: float = 0.0


@dataclass(frozen=True)
class Vehicle:
    """Masses (kg) by node name, elements, and which node carries which sensor."""

    name: str
    masses: dict[str, float]
    elements: tuple[Crush | Kelvin, ...]
    sensors: dict[str, str] = field(default_factory=lambda: {"tunnel": "body"})

    @property
    def mass_kg(self) -> float:
        return float(sum(self.masses.values()))


def power_curve(k: float, exponent: float, max_crush_m: float, n: int = 8, f0: float = 0.0):
    """``F = f0 + k * x**exponent`` as a loading curve of ``n`` points up to ``max_crush_m``
    (the book's power-curve force-deflection: exponent 1 linear, < 1 softening, > 1 stiffening)."""
    xs = np.linspace(0.0, max_crush_m, n)
    return tuple((float(x), float(f0 + k * x**exponent)) for x in xs)


def plateau(force_n: float, rise_m: float, length_m: float, stiff_n_per_m: float = 2e7):
    """A crush-box or rail: rises to ``force_n`` over ``rise_m``, holds it to ``length_m``, then
    bottoms out (the next structure, modelled by a steep ``stiff_n_per_m``)."""
    return (
        (0.0, 0.0),
        (rise_m, force_n),
        (length_m, force_n),
        (length_m + 0.05, force_n + stiff_n_per_m * 0.05),
    )


def _crash_box(force_n: float, rise_m: float, length_m: float, peak_n: float | None):
    """A crash box's curve: a plateau, or first a fold force ``peak_n`` at ``rise_m`` (bumper
    beam and the boxes' first fold: above the plateau, a peak; below it, a soft start) that goes
    to the plateau over 20 mm. The length is at least the rise + 30 mm."""
    if peak_n is None:
        return plateau(force_n, rise_m, length_m)
    length_m = max(length_m, rise_m + 0.03)
    return (
        (0.0, 0.0),
        (rise_m, peak_n),
        (rise_m + 0.02, force_n),
        (length_m, force_n),
        (length_m + 0.05, force_n + 2e7 * 0.05),
    )


# ---- the solver -------------------------------------------------------------------------------


@njit(cache=True)
def _curve_force(x, xs, fs, n):
    if x <= xs[0]:
        return fs[0] if x >= 0.0 else 0.0
    for i in range(1, n):
        if x <= xs[i]:
            return fs[i - 1] + (fs[i] - fs[i - 1]) * (x - xs[i - 1]) / (xs[i] - xs[i - 1])
    # beyond the last point: the last segment's slope continues
    s = (fs[n - 1] - fs[n - 2]) / (xs[n - 1] - xs[n - 2])
    return fs[n - 1] + s * (x - xs[n - 1])


@njit(cache=True)
def _run(m, v0, kind, ep, eq, xs, fs, npts, ku, gap, c, kk, n_out, fs_hz, sub):
    """Returns the velocity of every node at each output sample (n_nodes x n_out), and each
    crush element's largest crush."""
    nn = m.shape[0]
    ne = kind.shape[0]
    h = 1.0 / (fs_hz * sub)
    u = np.zeros(nn)
    v = v0.copy()
    xmax = np.zeros(ne)
    vel = np.zeros((nn, n_out))
    vel[:, 0] = v
    f_node = np.zeros(nn)
    for i in range(1, n_out):
        for _ in range(sub):
            f_node[:] = 0.0
            for e in range(ne):
                p, q = ep[e], eq[e]
                up = u[p]
                vp = v[p]
                uq = 0.0 if q < 0 else u[q]
                vq = 0.0 if q < 0 else v[q]
                if kind[e] == 1:  # Kelvin, both ways
                    f = kk[e] * (up - uq) + c[e] * (vp - vq)
                else:
                    x = up - uq - gap[e]
                    if x <= 0.0:
                        continue
                    rate = vp - vq
                    if x >= xmax[e]:
                        xmax[e] = x
                        f = _curve_force(x, xs[e], fs[e], npts[e])
                        if rate > 0.0:
                            f += c[e] * rate
                    else:
                        fmax = _curve_force(xmax[e], xs[e], fs[e], npts[e])
                        f = fmax - ku[e] * (xmax[e] - x)
                        if f < 0.0:
                            f = 0.0
                f_node[p] -= f
                if q >= 0:
                    f_node[q] += f
            for j in range(nn):
                v[j] += f_node[j] / m[j] * h
                u[j] += v[j] * h
        vel[:, i] = v
    return vel, xmax


@dataclass
class Simulation:
    """What one run gives: node velocities (m/s, +x) at ``fs_hz``, and each crush element's
    largest crush (m)."""

    nodes: tuple[str, ...]
    facing: dict[str, int]  # node -> +1 (faces +x, vehicle A) or -1 (vehicle B)
    velocity_mps: np.ndarray
    fs_hz: float
    max_crush_m: dict[str, float]

    def decel_g(self, node: str) -> np.ndarray:
        """The node's deceleration in its own vehicle's frame, g, deceleration positive: the
        velocity lost over each sample divided by the period (sample 0 is first contact)."""
        v = self.velocity_mps[self.nodes.index(node)] * self.facing[node]
        a = np.zeros_like(v)
        a[1:] = -(np.diff(v)) * self.fs_hz / G0
        return a

    def delta_v_kmh(self, node: str) -> np.ndarray:
        v = self.velocity_mps[self.nodes.index(node)] * self.facing[node]
        return (v[0] - v) * 3.6


def simulate(
    vehicles: list[tuple[Vehicle, float, int, str]],
    interface: tuple[Crush | Kelvin, ...] = (),
    duration_ms: float = 300.0,
    fs_hz: float = 10_000.0,
) -> Simulation:
    """Run ``vehicles`` — each (vehicle, speed km/h along its own heading, facing +1/-1, prefix
    for its node names) — with ``interface`` elements joining them (node names prefixed)."""
    _positive("fs_hz", fs_hz)
    if not (math.isfinite(duration_ms) and duration_ms * fs_hz / 1000.0 >= 2):
        raise MultimassError(f"duration_ms {duration_ms!r}: at least two samples at {fs_hz:g} Hz")
    names: list[str] = []
    masses: list[float] = []
    v0: list[float] = []
    facing: dict[str, int] = {}
    elements: list[Crush | Kelvin] = []
    for veh, speed_kmh, face, prefix in vehicles:
        if not (math.isfinite(speed_kmh) and 0.0 <= speed_kmh <= 400.0):
            raise MultimassError(f"{veh.name}: speed {speed_kmh!r} km/h must be from 0 to 400")
        for node, mass in veh.masses.items():
            _positive(f"{veh.name}: mass of {node!r} [kg]", mass)
            full = prefix + node
            names.append(full)
            masses.append(mass)
            v0.append(face * speed_kmh / 3.6)
            facing[full] = face
        for el in veh.elements:
            ren = {n: (n if n == WALL else prefix + n) for n in (el.p, el.q)}
            elements.append(replace(el, p=ren[el.p], q=ren[el.q]))
    elements.extend(interface)
    idx = {n: i for i, n in enumerate(names)}
    ne = len(elements)
    kind = np.zeros(ne, np.int64)
    ep = np.zeros(ne, np.int64)
    eq = np.zeros(ne, np.int64)
    xs = np.zeros((ne, MAX_POINTS))
    fs = np.zeros((ne, MAX_POINTS))
    npts = np.zeros(ne, np.int64)
    ku = np.zeros(ne)
    gap = np.zeros(ne)
    c = np.zeros(ne)
    kk = np.zeros(ne)
    for e, el in enumerate(elements):
        for node in (el.p, el.q):
            if node != WALL and node not in idx:
                raise MultimassError(f"element {el.name}: no node {node!r} (nodes: {names})")
        if el.p == WALL:
            raise MultimassError(f"element {el.name}: the wall can only be the node ahead (q)")
        ep[e] = idx[el.p]
        eq[e] = -1 if el.q == WALL else idx[el.q]
        if isinstance(el, Kelvin):
            kind[e] = 1
            kk[e], c[e] = el.k_n_per_m, el.c_n_s_per_m
            npts[e] = 2
            xs[e, 1] = 1.0
            continue
        pts = el.curve
        if any(not (math.isfinite(x) and math.isfinite(f) and f >= 0) for x, f in pts):
            raise MultimassError(f"element {el.name}: curve forces must be finite and >= 0")
        _positive(f"element {el.name}: unload_n_per_m", el.unload_n_per_m)
        if not 2 <= len(pts) <= MAX_POINTS:
            raise MultimassError(f"element {el.name}: 2 to {MAX_POINTS} curve points")
        if any(b[0] <= a[0] for a, b in zip(pts, pts[1:], strict=False)):
            raise MultimassError(f"element {el.name}: crush values must increase")
        npts[e] = len(pts)
        xs[e, : len(pts)] = [p[0] for p in pts]
        fs[e, : len(pts)] = [p[1] for p in pts]
        ku[e], gap[e], c[e] = el.unload_n_per_m, el.gap_m, el.damping_n_s_per_m
    n_out = int(round(duration_ms * fs_hz / 1000.0))
    sub = max(1, int(round(SUBSTEP_HZ / fs_hz)))
    vel, xmax = _run(
        np.array(masses),
        np.array(v0),
        kind,
        ep,
        eq,
        xs,
        fs,
        npts,
        ku,
        gap,
        c,
        kk,
        n_out,
        fs_hz,
        sub,
    )
    crush = {el.name: float(xmax[e]) for e, el in enumerate(elements) if isinstance(el, Crush)}
    return Simulation(tuple(names), facing, vel, fs_hz, crush)


# ---- vehicle families ---------------------------------------------------------------------------


def unibody(
    name: str,
    mass_kg: float,
    *,
    front_share: float = 0.06,
    engine_share: float = 0.14,
    crash_box_n: float = 1.6e5,
    crash_box_rise_m: float = 0.01,
    crash_box_m: float = 0.12,
    crash_box_peak_n: float | None = None,
    rail_peak_n: float | None = None,
    rail_n: float = 2.4e5,
    rail_rise_m: float = 0.05,
    rail_m: float = 0.45,
    rail_stiffening_n_per_m: float = 1.2e6,
    engine_gap_m: float = 0.30,
    engine_k_n_per_m: float = 2.5e6,
    mount_k_n_per_m: float = 4e5,
    mount_c_n_s_per_m: float = 3e3,
    damping_n_s_per_m: float = 2e3,
) -> Vehicle:
    """A unibody car (the book's four-mass frontal model): the front structure (bumper, crash
    boxes, radiator support: the upfront sensor) on the crash boxes against the obstacle, the
    rails from it back to the body (the tunnel sensor), the engine on its mounts in the body,
    hitting the obstacle through the radiator after ``engine_gap_m``."""
    m_front = mass_kg * front_share
    m_engine = mass_kg * engine_share
    m_body = mass_kg - m_front - m_engine
    if not m_body > 0.2 * mass_kg:
        raise MultimassError(
            f"{name}: front_share + engine_share must leave the body at least 20 % of the mass"
        )
    rail_m = max(rail_m, rail_rise_m + 0.01)  # the rails crush on after their first fold
    # the rails: up to a first fold (``rail_peak_n``, default none), then their crush force
    first = rail_n if rail_peak_n is None else rail_peak_n
    rail = (
        (0.0, 0.0),
        (rail_rise_m, first),
        (rail_m, rail_n + 0.25 * rail_stiffening_n_per_m * (rail_m - rail_rise_m)),
        (
            rail_m + 0.4,
            rail_n
            + rail_stiffening_n_per_m * 0.4
            + 0.25 * rail_stiffening_n_per_m * (rail_m - rail_rise_m),
        ),
    )
    return Vehicle(
        name,
        {"front": m_front, "engine": m_engine, "body": m_body},
        (
            Crush(
                "crash_box",
                "front",
                WALL,
                _crash_box(crash_box_n, crash_box_rise_m, crash_box_m, crash_box_peak_n),
                5e7,
                0.0,
                damping_n_s_per_m,
            ),
            Crush("rails", "body", "front", rail, 5e7, 0.0, damping_n_s_per_m),
            Crush(
                "engine_contact",
                "engine",
                WALL,
                power_curve(engine_k_n_per_m, 1.0, 0.6),
                5e7,
                engine_gap_m,
                damping_n_s_per_m,
            ),
            Kelvin("engine_mounts", "engine", "body", mount_k_n_per_m, mount_c_n_s_per_m),
        ),
        {"tunnel": "body", "upfront": "front"},
    )


def body_on_frame(
    name: str,
    mass_kg: float,
    *,
    cab_share: float = 0.55,
    body_mount_k_n_per_m: float = 3e6,
    body_mount_c_n_s_per_m: float = 1.5e4,
    **front,
) -> Vehicle:
    """A body-on-frame SUV or pickup: the front and engine on the frame, the cab (with the
    tunnel sensor) on body mounts on the frame: the mounts attenuate and delay the pulse the
    sensor sees (the book's 2.4.6)."""
    base = unibody(name, mass_kg, **front)
    body_mass = base.masses["body"]
    cab = body_mass * cab_share
    masses = dict(base.masses, body=body_mass - cab, cab=cab)
    els = base.elements + (
        Kelvin("body_mounts", "cab", "body", body_mount_k_n_per_m, body_mount_c_n_s_per_m),
    )
    return Vehicle(name, masses, els, {"tunnel": "cab", "upfront": "front", "frame": "body"})


def barrier_pulse(
    vehicle: Vehicle,
    speed_kmh: float,
    *,
    fs_hz: float = 10_000.0,
    duration_ms: float = 300.0,
    lead_in_ms: float = 20.0,
    name: str | None = None,
) -> Pulse:
    """``vehicle`` into a rigid barrier at ``speed_kmh``: the tunnel sensor's pulse (channel x)
    and the upfront satellite's (channel ufs, when the vehicle has one), with every sensor's
    pulse in ``extra["sensors_g"]``."""
    sim = simulate([(vehicle, speed_kmh, 1, "")], duration_ms=duration_ms, fs_hz=fs_hz)
    return _as_pulse(
        sim,
        vehicle,
        "",
        speed_kmh,
        fs_hz,
        lead_in_ms,
        name or f"{vehicle.name}-barrier-{speed_kmh:g}kmh",
        "rigid barrier",
    )


def vehicle_to_vehicle(
    striking: Vehicle,
    struck: Vehicle,
    striking_kmh: float,
    struck_kmh: float = 0.0,
    *,
    interface_n_per_m: float = 2e7,
    fs_hz: float = 10_000.0,
    duration_ms: float = 300.0,
    lead_in_ms: float = 20.0,
) -> tuple[Pulse, Pulse]:
    """Two vehicles front to front from one simulation (momentum conserved): the striking one at
    ``striking_kmh`` along +x, the struck one at ``struck_kmh`` along its own heading (facing -x).
    Their fronts meet through a stiff contact element; each crash box crushes against it."""
    a = _retarget(striking, "iface")
    b = _flip(_retarget(struck, "iface"))
    sim = simulate(
        [(a, striking_kmh, 1, "A."), (b, struck_kmh, -1, "B.")],
        interface=(Crush("contact", "A.iface", "B.iface", ((0.0, 0.0), (1.0, interface_n_per_m))),),
        duration_ms=duration_ms,
        fs_hz=fs_hz,
    )
    closing = striking_kmh + struck_kmh
    pa = _as_pulse(
        sim,
        a,
        "A.",
        striking_kmh,
        fs_hz,
        lead_in_ms,
        f"{striking.name}-into-{struck.name}-{closing:g}kmh-striking",
        f"vehicle to vehicle, {closing:g} km/h closing",
    )
    pb = _as_pulse(
        sim,
        b,
        "B.",
        struck_kmh,
        fs_hz,
        lead_in_ms,
        f"{striking.name}-into-{struck.name}-{closing:g}kmh-struck",
        f"vehicle to vehicle, {closing:g} km/h closing",
    )
    return pa, pb


def _retarget(v: Vehicle, node: str, mass_kg: float = 2.0) -> Vehicle:
    """The vehicle with its barrier elements joined to a light interface ``node`` (its bumper
    face) instead of the wall."""
    els = tuple(replace(e, q=node) if e.q == WALL else e for e in v.elements)
    return Vehicle(v.name, dict(v.masses, **{node: mass_kg}), els, v.sensors)


def _flip(v: Vehicle) -> Vehicle:
    """The vehicle facing -x (vehicle B): every element's behind and ahead swapped."""
    return Vehicle(
        v.name, dict(v.masses), tuple(replace(e, p=e.q, q=e.p) for e in v.elements), v.sensors
    )


def _as_pulse(sim, vehicle, prefix, speed_kmh, fs_hz, lead_in_ms, name, test) -> Pulse:
    n_lead = int(round(lead_in_ms * fs_hz / 1000.0))
    sensors = {
        s: np.concatenate([np.zeros(n_lead), sim.decel_g(prefix + node)])
        for s, node in vehicle.sensors.items()
    }
    meta = PulseMeta(
        name=name,
        source=f"multimass:{vehicle.name}",
        kind=f"multimass/{vehicle.name}",
        impact_speed_kmh=speed_kmh,
        sensor_location="tunnel (central module)",
        axis="X",
        notes=(f"{test}", f"mass {vehicle.mass_kg:.0f} kg"),
    )
    extra = {"sensors_g": sensors, "max_crush_m": sim.max_crush_m}
    if "upfront" in sensors:  # the radiator support's satellite: the pulse's ufs channel
        accel, names = np.vstack([sensors["tunnel"], sensors["upfront"]]), ("x", "ufs")
    else:
        accel, names = sensors["tunnel"], ("x",)
    return Pulse(accel, fs_hz, meta, t0_index=n_lead, channel_names=names, extra=extra)


def momentum_ratio(sim: Simulation, masses: dict[str, float]) -> float:
    """Total momentum at the end over that at the start (1.0: conserved), for the tests."""
    m = np.array([masses[n] for n in sim.nodes])
    p0 = float(np.sum(m * sim.velocity_mps[:, 0]))
    p1 = float(np.sum(m * sim.velocity_mps[:, -1]))
    return p1 / p0 if p0 else math.nan
