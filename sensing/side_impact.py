"""Side impact on the lumped-mass solver (issue 16 groundwork; the book's ch. 5 side models, the
primer's "Side impact" section): a struck-vehicle side model, the test modes, the lateral pulses
of the central module and the struck side's B-pillar satellite, the required time from the door
closing the gap to the occupant, misuse shapes for the satellite, and a named library.

**The line.** Everything happens on one lateral line through the struck side's door and B-pillar
(``sensing.multimass.simulate``; no rotation of the body, no longitudinal motion). The struck
vehicle is the solver's vehicle ``"S."``; its own "ahead" is outwards, towards the struck side
(so it is built like a frontal vehicle whose front is the struck side, and ``WALL`` is the pole).
A barrier or striking car is vehicle ``"M."`` travelling along +x into a struck vehicle facing -x;
in the pole test the struck vehicle itself travels along +x into the fixed pole.

**Sign convention (the pulses).** Both channels, ``y`` (the central module's lateral sensor, on
the body) and ``sat_struck`` (the struck side's B-pillar satellite), read **positive in the
intrusion direction**: the acceleration of the struck side being pushed inboard, towards the far
side. For a vehicle struck on its left (the default ``struck_side``) that is vehicle -Y (the
primer's Y is positive to the left), for one struck on its right +Y; the pulse says which in
``meta.notes`` and ``extra["struck_side"]``. No pulse has an ``x`` channel, so ``Pulse.x_g``
raises and a side pulse can never reach the frontal X input by mistake.

**Required time** (the primer's convention): the time after first contact at which the door's
inner trim, moving with the intrusion, has closed the ``gap_m`` (120 mm) to the occupant
(relative displacement door - occupant along the intrusion direction), minus the bag's fill time
(10 ms). ``None`` when the gap never closes in the simulated time (misuse, low speeds).

**Classes** (primer): MDB or pole at <= 12.9 km/h must-not-fire, >= 24 km/h must-fire, between
may-fire; on the test's nominal speed (the MDB's along its crabbed path, the vehicle's in the pole
test). The IIHS barrier and the car-to-side crash take the same classes (a convention: the primer
states them for MDB and pole only). Misuse never fires.

**Door pressure** (``door_struck``, kPa above ambient): the struck front door's cavity, between
the outer skin and the inner panel, compressed adiabatically as the striker pushes the skin in
(``CavityLoad``: the skin area per test mode, the skin's travel from the solver), vented
through its drain holes and, past a burst level, a torn water shield (``DoorCavity``,
``door_pressure_kpa``); a slammed door's skin flexes on its first panel mode; a ball, a cart or
a bicycle dent it elastically; the curb and the hammer (on the pillar) leave it be.

Limits: one line, so no crab-angle shear, no body rotation (the
eccentric loading of 6.4 is in ``sensing.rollover``), no seat or belt on the occupant (free until
the door reaches it), and the parameters are conventions tuned to the primer's 5-10 ms, not a fit
to a test. Deterministic simulations; the misuse shapes draw their parameters from
``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import UnknownPulseError
from .multimass import (
    WALL,
    Crush,
    Kelvin,
    MultimassError,
    Simulation,
    Vehicle,
    plateau,
    power_curve,
    simulate,
    unibody,
)
from .multimass_library import Entry
from .pulse import Pulse, PulseMeta


class SideImpactError(MultimassError):
    """A side-impact model or test that cannot be run as given (a speed, mass, gap or seed out
    of range)."""


# ---- conventions of the primer ------------------------------------------------------------------

OCCUPANT_GAP_M = 0.120  # primer: the inner trim to the occupant's thorax
BAG_FILL_MS = 10.0  # primer: the thorax bag's fill time
SIDE_MUST_NOT_FIRE_KMH = 12.9  # primer: <= 12.9 km/h (8 mph)
SIDE_MUST_FIRE_KMH = 24.0  # primer: >= 24 km/h
FS_HZ = 10_000.0  # as the frontal multi-mass pulses
LEAD_IN_MS = 20.0  # pre-trigger zeros, as the frontal multi-mass pulses
DURATION_MS = 120.0  # the side structure is done by then (the body at the common velocity)

MDB_KG = 1368.0  # FMVSS 214 (49 CFR 587) moving deformable barrier
MDB_KMH = 54.0
MDB_CRAB_DEG = 27.0  # its wheels crabbed: it travels at 27 deg to its own axis
POLE_KMH = 32.0  # FMVSS 214 oblique pole
POLE_ANGLE_DEG = 75.0  # the velocity at 75 deg to the vehicle's longitudinal axis
POLE_DIAMETER_M = 0.254
IIHS_KG = 1900.0  # IIHS side test since 2021 (1,500 kg at 50 km/h before)
IIHS_KMH = 60.0
CAR_KG = 1500.0  # the striking car of the car-to-side crash (convention: a midsize car)
CAR_KMH = 50.0  # convention


def _finite_speed(what: str, v: float) -> float:
    if not (isinstance(v, int | float) and math.isfinite(v) and 0.0 <= v <= 200.0):
        raise SideImpactError(f"{what}: speed {v!r} km/h must be finite, from 0 to 200")
    return float(v)


def _positive(what: str, v: float) -> float:
    if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
        raise SideImpactError(f"{what} must be a positive finite number, got {v!r}")
    return float(v)


def side_class(speed_kmh: float) -> str:
    """The primer's side classes on the nominal test speed."""
    # library speeds are rounded to 0.01 km/h, so compare with that tolerance (as the frontal)
    if speed_kmh <= SIDE_MUST_NOT_FIRE_KMH + 0.01:
        return "must-not-fire"
    if speed_kmh >= SIDE_MUST_FIRE_KMH - 0.01:
        return "must-fire"
    return "may-fire"


# ---- the struck vehicle ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SideModel:
    """The struck side of a midsize car as four masses on the lateral line: the door (what moves
    with the intrusion: outer skin, beam, inner panel and trim), the B-pillar/sill region (the
    side satellite), the body (the rest, the central module) and the occupant's thorax, free at
    ``gap_m`` inboard of the inner trim. Forces N, crush m, masses kg."""

    # convention: a midsize car at its FMVSS 214 test weight (the primer's ~1,500 kg class)
    vehicle_kg: float = 1500.0
    # a front door is 20-25 kg; the part that moves with a local intrusion at the occupant
    # (skin, beam, inner panel, trim near the thorax) is taken as a quarter of it (convention)
    door_kg: float = 6.0
    # the B-pillar (8-12 kg) with the share of the sill, roof rail and floor cross-member that
    # moves with it before the side structure crushes into the body (convention: tens of kg)
    pillar_kg: float = 30.0
    # the thorax: the brief's ~36 kg, about the effective lateral mass of a side dummy's upper
    # torso and arm (ES-2/SID-IIs class); not part of the vehicle mass
    occupant_kg: float = 36.0
    gap_m: float = OCCUPANT_GAP_M
    # door: the outer skin and the door's depth crush at a low force before the side-impact
    # beam and the inner panel carry the load (the book's ch. 5: a soft first zone); tuned with
    # the MDB to give the primer's 5-10 ms (the door's depth is ~ 0.1-0.15 m: 80 mm of it)
    skin_n: float = 8e3
    skin_m: float = 0.08
    # a narrow pole wraps the skin locally: less of the depth before the beam takes the load
    # (tuned with the pole to give the primer's 5-10 ms)
    pole_wrap_m: float = 0.03
    # door into its frame: beam bending then its membrane action at the hinges and latch, a
    # stiffening power curve (exponent 1.5: the book's stiffening door); convention
    door_k: float = 1.2e6
    door_exp: float = 1.5
    # B-pillar/sill into the body: the pillar's bending and the floor cross-members' crush, a
    # plateau (the book's ch. 5 side-structure crush) bottoming out at the seat cross-member
    side_n: float = 2.2e5  # tuned: ~ 190 mm of B-pillar crush in the 54 km/h MDB
    side_rise_m: float = 0.03
    side_m: float = 0.30
    # the elastic joints outside the crush (hinges and latch; spot welds of pillar to roof rail
    # and sill): they keep the parts together in rebound and carry the misuse shapes
    # (soft beside the crush elements: a spring in parallel with the plastic crush gives its
    # energy back, and a stiffer one throws the body off faster than the barrier)
    hinge_k: float = 5.0e4
    hinge_c: float = 300.0
    joint_k: float = 1.0e5
    joint_c: float = 3.0e3
    # the thorax against the trim: about 100 kN/m lateral (side-dummy thorax), stiffening
    thorax_k: float = 1.0e5
    damping: float = 1.0e3  # on the crush elements, while loading (as the frontal families)

    def __post_init__(self) -> None:
        for name in ("vehicle_kg", "door_kg", "pillar_kg", "occupant_kg", "gap_m"):
            _positive(f"SideModel.{name}", getattr(self, name))
        if not self.vehicle_kg - self.door_kg - self.pillar_kg > 0.5 * self.vehicle_kg:
            raise SideImpactError("door_kg + pillar_kg must leave the body half the vehicle mass")

    @property
    def body_kg(self) -> float:
        return self.vehicle_kg - self.door_kg - self.pillar_kg

    def vehicle(self) -> Vehicle:
        """The struck vehicle's internal elements (no contact: each test adds its own)."""
        return Vehicle(
            "struck",
            {
                "door": self.door_kg,
                "pillar": self.pillar_kg,
                "body": self.body_kg,
                "occupant": self.occupant_kg,
            },
            (
                Crush(
                    "door_intrusion",
                    "pillar",
                    "door",
                    power_curve(self.door_k, self.door_exp, 0.35),
                    5e7,
                    0.0,
                    self.damping,
                ),
                Kelvin("hinges_latch", "pillar", "door", self.hinge_k, self.hinge_c),
                Crush(
                    "side_structure",
                    "body",
                    "pillar",
                    plateau(self.side_n, self.side_rise_m, self.side_m),
                    5e7,
                    0.0,
                    self.damping,
                ),
                Kelvin("pillar_joints", "body", "pillar", self.joint_k, self.joint_c),
                # the trim reaches the thorax after the gap (compression occupant - door)
                Crush(
                    "thorax_contact",
                    "occupant",
                    "door",
                    power_curve(self.thorax_k, 1.3, 0.15),
                    5e6,
                    self.gap_m,
                ),
            ),
            {"y": "body", "sat_struck": "pillar"},
        )

    def skin_curve(
        self, scale: float = 1.0, depth_m: float | None = None
    ) -> tuple[tuple[float, float], ...]:
        """The door's outer skin and depth against a wide face (or ``depth_m`` of it), then
        solid (the beam, inner panel)."""
        return plateau(self.skin_n * scale, 0.005, depth_m or self.skin_m, 2e7)


DEFAULT = SideModel()


# ---- a run ------------------------------------------------------------------------------------------


@dataclass
class SideRun:
    """One side simulation: the solver's result with what the pulse needs to know."""

    sim: Simulation
    masses: dict[str, float]  # node (full name) -> kg, for momentum checks
    name: str
    kind: str
    speed_kmh: float  # nominal (the name's) speed
    lateral_kmh: float  # its component on the lateral line (the closing speed there)
    expected: str
    notes: tuple[str, ...] = ()
    struck_side: str = "left"
    door: str = "S.door"
    occupant: str = "S.occupant"
    sensors: dict[str, str] = field(
        default_factory=lambda: {"y": "S.body", "sat_struck": "S.pillar"}
    )
    # what compresses the struck door's cavity (``door_pressure_kpa``); None: nothing does
    cavity: CavityLoad | None = None

    def pulse(self, lead_in_ms: float = LEAD_IN_MS) -> Pulse:
        return side_pulse_from(self, lead_in_ms)


# ---- the door cavity: what the door pressure sensor reads ------------------------------------------

P_AMBIENT_KPA = 101.325
GAMMA_AIR = 1.4  # the compression is adiabatic: milliseconds, no time to exchange heat


@dataclass(frozen=True)
class DoorCavity:
    """The front door's air cavity between the outer skin and the inner panel, where the door
    pressure sensor sits (conventions: a front door's cavity below the beltline, less the
    glass and the regulator, is 20-30 L; its drain holes, the glass slot and the trim's
    openings vent it, taken as one leak with a time constant)."""

    volume_m3: float = 0.025
    leak_ms: float = 25.0
    # the water shield and the trim's clips give way at some tens of kPa: the cavity then
    # vents through the torn membrane in a few ms (convention: 30 kPa, 2 ms), which bounds the
    # pressure as a real door's does (a sealed box crushed to a tenth would reach 1 MPa)
    burst_kpa: float = 30.0
    burst_leak_ms: float = 2.0
    # the skin panel's first bending mode, what a door slam's deceleration excites (a large
    # outer panel: 50-80 Hz; convention), and the share of the panel's area x deflection
    # that is a volume change (a half-sine mode shape in both directions: 4 / pi^2)
    panel_hz: float = 60.0
    panel_damping: float = 0.1
    panel_area_m2: float = 0.5
    panel_share: float = 0.405


CAVITY = DoorCavity()


@dataclass(frozen=True)
class CavityLoad:
    """What reduces the cavity in one run: ``mode`` "plastic" (a striker crushes the outer
    skin into it: the dent stays), "elastic" (a ball or a cart dents it and it springs back;
    ``share`` of the contact's compression is the skin's, the rest the striker's own),
    "inertial" (the door itself is stopped: its skin panel flexes, a door slam). ``striker``
    moves along +x onto ``door`` (None: the fixed pole, which the door moves onto);
    ``area_m2``: the skin area pushed in (conventions per test mode)."""

    mode: str
    door: str
    striker: str | None
    area_m2: float
    depth_m: float = 1.0  # the skin's travel into the cavity before the beam stops it
    share: float = 1.0


def _displacement_m(sim: Simulation, node: str | None) -> np.ndarray:
    if node is None:
        return np.zeros(sim.velocity_mps.shape[1])
    v = sim.velocity_mps[sim.nodes.index(node)]
    out = np.zeros_like(v)
    out[1:] = np.cumsum(0.5 * (v[1:] + v[:-1])) / sim.fs_hz
    return out


def cavity_reduction_m3(run: SideRun, cavity: DoorCavity = CAVITY) -> np.ndarray:
    """The volume the run takes from the struck door's cavity, m^3, at every sample (0 at first
    contact; at most 90 % of the cavity: the beam and the inner panel stop the skin)."""
    n = run.sim.velocity_mps.shape[1]
    load = run.cavity
    if load is None:
        return np.zeros(n)
    sim = run.sim
    if load.mode == "inertial":
        # the skin panel on its mode, base-excited by the door's own acceleration (+x frame)
        a = np.gradient(sim.velocity_mps[sim.nodes.index(load.door)], 1.0 / sim.fs_hz)
        w = 2.0 * math.pi * cavity.panel_hz
        x = xd = 0.0
        dt = 1.0 / sim.fs_hz
        out = np.empty(n)
        for i in range(n):  # semi-implicit Euler: 10 kHz against a 60 Hz mode
            # x: the skin relative to the door's frame, +x the door's travel; the door stops
            # (a < 0) and its outer skin, behind the inner panel, carries on along +x into the
            # cavity (x > 0 compresses it), then rings on its mode
            xd += (-a[i] - 2.0 * cavity.panel_damping * w * xd - w * w * x) * dt
            x += xd * dt
            out[i] = x
        dv = cavity.panel_share * cavity.panel_area_m2 * out * load.share
    else:
        comp = _displacement_m(sim, load.striker) - _displacement_m(sim, load.door)
        if load.striker is None:
            comp = -comp  # the door moves onto the fixed pole
        comp = np.clip(comp, 0.0, load.depth_m)
        if load.mode == "plastic":
            comp = np.maximum.accumulate(comp)
        elif load.mode != "elastic":
            raise SideImpactError(f"cavity load mode {load.mode!r}")
        dv = load.area_m2 * comp * load.share
    return np.minimum(dv, 0.9 * cavity.volume_m3)


def door_pressure_kpa(run: SideRun, cavity: DoorCavity = CAVITY) -> np.ndarray:
    """The struck door's cavity pressure above ambient, kPa, at every sample: adiabatic
    compression of the vented cavity, dp/dt = gamma (p0 + p) (-dV/dt) / V - p / tau, tau the
    leak's time constant until the pressure first reaches the burst level, the burst one after
    (explicit Euler at the simulation's 10 kHz: 0.1 ms against the 2 ms burst leak)."""
    return cavity_pressure_kpa(cavity_reduction_m3(run, cavity), run.sim.fs_hz, cavity)


def cavity_pressure_kpa(dv_m3: np.ndarray, fs_hz: float, cavity: DoorCavity = CAVITY) -> np.ndarray:
    """The cavity's pressure above ambient, kPa, from the volume taken from it (m^3 at every
    sample, ``fs_hz``): ``door_pressure_kpa``'s integration."""
    dv = np.asarray(dv_m3, float)
    v = cavity.volume_m3 - dv
    dt = 1.0 / fs_hz
    tau_s = cavity.leak_ms / 1000.0
    burst_tau_s = cavity.burst_leak_ms / 1000.0
    rate = np.diff(dv, prepend=0.0) / dt  # m^3/s taken from the cavity
    p = 0.0
    burst = False
    out = np.empty(dv.size)
    for i in range(dv.size):
        burst = burst or p >= cavity.burst_kpa  # a torn membrane stays torn
        tau = burst_tau_s if burst else tau_s
        p += (GAMMA_AIR * (P_AMBIENT_KPA + p) * rate[i] / v[i] - p / tau) * dt
        out[i] = p
    return out


def intrusion_m(sim: Simulation, door: str = "S.door", occupant: str = "S.occupant") -> np.ndarray:
    """The door's displacement relative to the occupant along the intrusion direction, m, at
    every sample (trapezoidal integral of the sampled velocities; 0 at first contact)."""
    i, j = sim.nodes.index(door), sim.nodes.index(occupant)
    # the intrusion direction is against the struck vehicle's facing (see the module docstring)
    rel = (sim.velocity_mps[i] - sim.velocity_mps[j]) * -sim.facing[door]
    out = np.zeros_like(rel)
    out[1:] = np.cumsum(0.5 * (rel[1:] + rel[:-1])) / sim.fs_hz
    return out


def gap_closure_ms(
    sim: Simulation,
    gap_m: float = OCCUPANT_GAP_M,
    door: str = "S.door",
    occupant: str = "S.occupant",
) -> float | None:
    """When the relative displacement first reaches ``gap_m`` (linear interpolation between
    samples), ms after first contact; None if it never does."""
    d = intrusion_m(sim, door, occupant)
    hit = np.flatnonzero(d >= gap_m)
    if hit.size == 0:
        return None
    k = int(hit[0])
    if k == 0:
        return 0.0
    frac = (gap_m - d[k - 1]) / (d[k] - d[k - 1])
    return float((k - 1 + frac) / sim.fs_hz * 1000.0)


def required_time_ms(
    run: SideRun | Simulation | Pulse,
    gap_m: float = OCCUPANT_GAP_M,
    fill_ms: float = BAG_FILL_MS,
) -> float | None:
    """The primer's required time: the door closing the gap to the occupant, minus the bag's
    fill time, ms after first contact (may be negative: no side sensing is fast enough); None
    when the gap never closes. A pulse is read from its ``extra["intrusion_m"]`` trace."""
    if isinstance(run, Pulse):
        d = np.asarray(run.extra["intrusion_m"])
        hit = np.flatnonzero(d >= gap_m)
        if hit.size == 0:
            return None
        k = int(hit[0])
        t = 0.0 if k == 0 else (k - 1 + (gap_m - d[k - 1]) / (d[k] - d[k - 1])) / run.fs_hz
        return t * 1000.0 - fill_ms
    sim = run.sim if isinstance(run, SideRun) else run
    door = run.door if isinstance(run, SideRun) else "S.door"
    occ = run.occupant if isinstance(run, SideRun) else "S.occupant"
    t = gap_closure_ms(sim, gap_m, door, occ)
    return None if t is None else t - fill_ms


def side_pulse_from(run: SideRun, lead_in_ms: float = LEAD_IN_MS) -> Pulse:
    """The run's pulse: channels ``y`` (central module) and ``sat_struck`` (B-pillar
    satellite), g, positive in the intrusion direction, and ``door_struck`` (the struck door's
    pressure, kPa above ambient), ``lead_in_ms`` of zeros before first contact."""
    sim = run.sim
    n_lead = int(round(lead_in_ms * sim.fs_hz / 1000.0))
    # decel_g of a node facing against the intrusion direction is its acceleration along it
    sensors = {
        ch: np.concatenate([np.zeros(n_lead), sim.decel_g(node)])
        for ch, node in run.sensors.items()
    }
    rt = required_time_ms(run)
    axis_sign = "-Y" if run.struck_side == "left" else "+Y"
    meta = PulseMeta(
        name=run.name,
        source="side_impact",
        kind=run.kind,
        sensor_location="central module (y) and struck-side B-pillar satellite (sat_struck)",
        axis="Y",
        impact_speed_kmh=run.speed_kmh,
        expected=run.expected,
        notes=(
            f"struck on the {run.struck_side}: positive = intrusion direction = vehicle {axis_sign}",
            f"lateral closing speed {run.lateral_kmh:.2f} km/h",
            *run.notes,
        ),
    )
    sensors["door"] = np.concatenate([np.zeros(n_lead), sim.decel_g(run.door)])
    extra = {
        "sensors_g": sensors,
        # the struck vehicle's own (indicated) speed: at rest, or on a carrier sideways (pole)
        "vehicle_speed_kmh": 0.0,
        "struck_side": run.struck_side,
        "sign": "intrusion-positive",
        "required_time_ms": rt,
        "gap_closure_ms": None if rt is None else rt + BAG_FILL_MS,
        "lateral_kmh": run.lateral_kmh,
        "max_crush_m": sim.max_crush_m,
        # from first contact, without the lead-in (the required time's trace)
        "intrusion_m": intrusion_m(sim, run.door, run.occupant),
        "delta_v_kmh": {ch: float(sim.delta_v_kmh(n)[-1]) for ch, n in run.sensors.items()},
    }
    # the struck door's pressure sensor, kPa above ambient (a pressure channel in the pulse's
    # array, as a roll rate is deg/s: ``sensing.sensor.DOOR_SENSOR`` reads it)
    door_kpa = np.concatenate([np.zeros(n_lead), door_pressure_kpa(run)])
    accel = np.vstack([sensors["y"], sensors["sat_struck"], door_kpa])
    return Pulse(
        accel,
        sim.fs_hz,
        meta,
        t0_index=n_lead,
        channel_names=("y", "sat_struck", "door_struck"),
        extra=extra,
    )


# ---- test modes -------------------------------------------------------------------------------------


def _flip(v: Vehicle) -> Vehicle:
    """The struck vehicle facing -x (struck by a striker along +x): behind and ahead swapped."""
    return Vehicle(
        v.name, dict(v.masses), tuple(replace(e, p=e.q, q=e.p) for e in v.elements), v.sensors
    )


def _masses(pairs: list[tuple[Vehicle, str]]) -> dict[str, float]:
    return {prefix + n: m for v, prefix in pairs for n, m in v.masses.items()}


def _pillar_curve(scale: float = 1.0) -> tuple[tuple[float, float], ...]:
    """The B-pillar's outer panel and the sill's section against a wide face: stiff, nearly
    linear (convention: 3 MN/m, the pillar's local crush before it bends as a whole)."""
    return power_curve(3e6 * scale, 1.0, 0.3)


def _into_side(
    striker: Vehicle,
    striker_kmh: float,
    contacts: tuple[tuple[str, str, str, tuple[tuple[float, float], ...]], ...],
    model: SideModel,
    duration_ms: float,
    unload_n_per_m: float = 5e7,
) -> tuple[Simulation, dict[str, float]]:
    """``striker`` (prefix M.) along +x at ``striker_kmh`` into the stationary struck vehicle
    (prefix S., facing -x); ``contacts`` (name, striker node, struck node, curve) join them."""
    struck = _flip(model.vehicle())
    interface = tuple(
        Crush(name, "M." + a, "S." + b, curve, unload_n_per_m, 0.0, model.damping)
        for name, a, b, curve in contacts
    )
    sim = simulate(
        [(striker, striker_kmh, 1, "M."), (struck, 0.0, -1, "S.")],
        interface=interface,
        duration_ms=duration_ms,
        fs_hz=FS_HZ,
    )
    return sim, _masses([(striker, "M."), (struck, "S.")])


def _barrier(
    mass_kg: float, face_n: float, face_kg: float = 15.0, depth_m: float = 0.45
) -> Vehicle:
    """A moving deformable barrier: the carriage (rigid) behind its honeycomb face; the face's
    front plate (``face_kg``) meets the struck side. The honeycomb is a plateau (the book's
    ch. 5 barrier face) of ``face_n`` over ``depth_m``, then the carriage's frame."""
    _positive("barrier mass [kg]", mass_kg)
    if not mass_kg > 2 * face_kg:
        raise SideImpactError(f"barrier mass {mass_kg!r} kg must exceed twice its face's")
    return Vehicle(
        "mdb",
        {"carriage": mass_kg - face_kg, "face": face_kg},
        (Crush("honeycomb", "carriage", "face", plateau(face_n, 0.02, depth_m), 5e7, 0.0, 2e3),),
        {},
    )


# The outer skin area each striker pushes into the door's cavity (conventions): the MDB's face
# (0.56 m tall) over the door below the beltline, the IIHS face taller, a car's bumper and
# grille, the pole's 254 mm over the door's height with the skin it drags in as it wraps
MDB_CAVITY_M2 = 0.30
IIHS_CAVITY_M2 = 0.35
CAR_CAVITY_M2 = 0.20
POLE_CAVITY_M2 = 0.15

# The FMVSS 214 face (49 CFR 587): the main honeycomb block about 0.31 MPa over 1.68 m x 0.56 m
# (~290 kN) with a stiffer bumper element; taken as one ~300 kN plateau (convention). The IIHS
# face is taller and stiffer (an SUV's front): 1.3 times (convention).
MDB_FACE_N = 3.0e5
IIHS_FACE_N = 3.9e5


def mdb(
    speed_kmh: float = MDB_KMH,
    *,
    mass_kg: float = MDB_KG,
    crab_deg: float = MDB_CRAB_DEG,
    model: SideModel = DEFAULT,
    duration_ms: float = DURATION_MS,
) -> SideRun:
    """FMVSS 214 moving deformable barrier into the stationary vehicle's side. The barrier's
    face is square to the struck side and it travels at ``crab_deg`` to its axis (the struck
    car's own forward motion, relative): on the lateral line only the component
    ``speed * cos(crab)`` closes (54 km/h -> 48.1 km/h); the longitudinal one (24.5 km/h) only
    shears the face along the side and is left out, as is the friction it brings."""
    speed = _finite_speed("MDB", speed_kmh)
    if not (math.isfinite(crab_deg) and 0.0 <= crab_deg < 90.0):
        raise SideImpactError(f"crab angle {crab_deg!r} deg must be from 0 to 90")
    lateral = speed * math.cos(math.radians(crab_deg))
    barrier = _barrier(mass_kg, MDB_FACE_N)
    contacts = (
        ("face_door", "face", "door", model.skin_curve()),
        ("face_pillar", "face", "pillar", _pillar_curve()),
    )
    sim, masses = _into_side(barrier, lateral, contacts, model, duration_ms)
    return SideRun(
        sim,
        masses,
        f"side-mdb-{speed:g}kmh",
        "side/mdb",
        speed,
        lateral,
        side_class(speed),
        (f"FMVSS 214 MDB {mass_kg:g} kg crabbed {crab_deg:g} deg",),
        cavity=CavityLoad("plastic", "S.door", "M.face", MDB_CAVITY_M2, model.skin_m),
    )


def iihs(
    speed_kmh: float = IIHS_KMH,
    *,
    mass_kg: float = IIHS_KG,
    model: SideModel = DEFAULT,
    duration_ms: float = DURATION_MS,
) -> SideRun:
    """IIHS side barrier (since 2021: 1,900 kg at 60 km/h, square to the side, no crab)."""
    speed = _finite_speed("IIHS barrier", speed_kmh)
    barrier = _barrier(mass_kg, IIHS_FACE_N)
    contacts = (
        ("face_door", "face", "door", model.skin_curve(1.3)),
        ("face_pillar", "face", "pillar", _pillar_curve(1.3)),
    )
    sim, masses = _into_side(barrier, speed, contacts, model, duration_ms)
    return SideRun(
        sim,
        masses,
        f"side-iihs-{speed:g}kmh",
        "side/iihs",
        speed,
        speed,
        side_class(speed),
        (f"IIHS side barrier {mass_kg:g} kg",),
        cavity=CavityLoad("plastic", "S.door", "M.face", IIHS_CAVITY_M2, model.skin_m),
    )


def car_into_side(
    speed_kmh: float = CAR_KMH,
    *,
    mass_kg: float = CAR_KG,
    model: SideModel = DEFAULT,
    duration_ms: float = DURATION_MS,
) -> SideRun:
    """A car's front square into the stationary vehicle's side: ``sensing.multimass.unibody``
    with its barrier elements (crash boxes, engine) joined to its bumper face (2 kg, as
    ``vehicle_to_vehicle`` does), which meets the door and the B-pillar."""
    speed = _finite_speed("striking car", speed_kmh)
    car = unibody("striking-car", _positive("striking car mass [kg]", mass_kg))
    car = Vehicle(
        car.name,
        dict(car.masses, bumper=2.0),
        tuple(replace(e, q="bumper") if e.q == WALL else e for e in car.elements),
        {},
    )
    contacts = (
        ("bumper_door", "bumper", "door", model.skin_curve()),
        ("bumper_pillar", "bumper", "pillar", _pillar_curve()),
    )
    sim, masses = _into_side(car, speed, contacts, model, duration_ms)
    return SideRun(
        sim,
        masses,
        f"side-car-{speed:g}kmh",
        "side/car",
        speed,
        speed,
        side_class(speed),
        (f"unibody car {mass_kg:g} kg front into the side",),
        cavity=CavityLoad("plastic", "S.door", "M.bumper", CAR_CAVITY_M2, model.skin_m),
    )


def pole(
    speed_kmh: float = POLE_KMH,
    *,
    angle_deg: float = POLE_ANGLE_DEG,
    model: SideModel = DEFAULT,
    duration_ms: float = DURATION_MS,
) -> SideRun:
    """FMVSS 214 oblique pole: the vehicle sideways into a 254 mm rigid pole on the door /
    B-pillar line. The velocity is at ``angle_deg`` to the vehicle's axis: its lateral
    component ``speed * sin(angle)`` (32 km/h -> 30.9 km/h) closes; the longitudinal one slides
    along the pole and is left out. The pole is narrow: the door wraps it at a lower force than
    a wide face (half the skin force, convention) and the pillar and sill reach it only after
    the door has wrapped (50 mm, convention), then stiffly (the pole is rigid)."""
    speed = _finite_speed("pole", speed_kmh)
    if not (math.isfinite(angle_deg) and 0.0 < angle_deg <= 90.0):
        raise SideImpactError(f"pole angle {angle_deg!r} deg must be from 0 (excl.) to 90")
    lateral = speed * math.sin(math.radians(angle_deg))
    veh = model.vehicle()
    veh = replace(
        veh,
        elements=veh.elements
        + (
            Crush(
                "pole_door",
                "door",
                WALL,
                model.skin_curve(0.5, model.pole_wrap_m),
                5e7,
                0.0,
                model.damping,
            ),
            Crush("pole_pillar", "pillar", WALL, _pillar_curve(), 5e7, 0.05, model.damping),
        ),
    )
    sim = simulate([(veh, lateral, 1, "S.")], duration_ms=duration_ms, fs_hz=FS_HZ)
    return SideRun(
        sim,
        _masses([(veh, "S.")]),
        f"side-pole-{speed:g}kmh",
        "side/pole",
        speed,
        lateral,
        side_class(speed),
        (f"FMVSS 214 pole {POLE_DIAMETER_M * 1000:g} mm at {angle_deg:g} deg",),
        cavity=CavityLoad("plastic", "S.door", None, POLE_CAVITY_M2, model.pole_wrap_m),
    )


# ---- misuse (never fires) ----------------------------------------------------------------------------

MISUSE = ("door-slam", "ball", "hammer", "curb-slide", "shopping-cart", "bicycle")


def _elastic(k: float, reach_m: float = 0.2) -> tuple[tuple[float, float], ...]:
    return power_curve(k, 1.0, reach_m, n=2)


def misuse(kind: str, seed: int = 0, *, model: SideModel = DEFAULT) -> SideRun:
    """A misuse shape for the side satellite: short, at most tens of g at the B-pillar (the
    door itself, in ``extra["sensors_g"]["door"]``, sees more), little at the central module,
    delta-V well below 2 km/h there. Its parameters
    are drawn from ``numpy.random.default_rng(seed)`` within the ranges below (conventions:
    everyday masses and speeds):

    * ``door-slam``: the swinging door's effective mass at the latch (7-10 kg: a third of a
      20-30 kg door) closing at 1.5-2.5 m/s onto the B-pillar's striker through the seal
      (3 mm, soft) then the latch (5-10 MN/m);
    * ``ball``: a 0.40-0.45 kg football at 15-25 m/s on the door, an elastic ball (20-40 kN/m);
    * ``hammer``: a 0.8-1.2 kg hammer at 4-8 m/s on the door's edge at the B-pillar, steel on
      steel (5-20 MN/m, a dent): the short, high-g one at the satellite;
    * ``curb-slide``: the car sliding sideways at 4-8 km/h, its sill striking a curb's edge
      (25-40 kN) before the tyre climbs it (the force gone after 25 mm: a bounded impulse);
    * ``shopping-cart``: 15-30 kg at 1-2.5 m/s, its frame's corner on the door (0.1-0.3 MN/m);
    * ``bicycle``: 10-16 kg falling against the door, the handlebar at 2-3.5 m/s (50-150 kN/m).
    """
    if kind not in MISUSE:
        raise SideImpactError(f"no misuse shape {kind!r}; try one of: {', '.join(MISUSE)}")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise SideImpactError(f"seed {seed!r} must be an integer >= 0")
    rng = np.random.default_rng(seed)
    notes: tuple[str, ...]
    cavity: CavityLoad | None = None  # the curb and the hammer (on the pillar) leave the door be
    if kind == "curb-slide":
        kmh, force = rng.uniform(4.0, 8.0), rng.uniform(25e3, 40e3)
        veh = model.vehicle()
        curb = ((0.0, 0.0), (0.005, force), (0.02, force), (0.025, 0.0), (1.0, 0.0))
        veh = replace(veh, elements=veh.elements + (Crush("curb", "pillar", WALL, curb, 5e7),))
        sim = simulate([(veh, kmh, 1, "S.")], duration_ms=DURATION_MS, fs_hz=FS_HZ)
        masses = _masses([(veh, "S.")])
        speed, notes = kmh, (f"sliding {kmh:.2f} km/h, curb {force / 1e3:.1f} kN",)
    else:
        if kind == "door-slam":
            m, v, k = rng.uniform(7.0, 10.0), rng.uniform(1.5, 2.5), rng.uniform(5e6, 1e7)
            curve = ((0.0, 0.0), (0.003, 500.0), (0.006, 500.0 + k * 0.003))
            target, unload = "pillar", 2 * k
            # the slammed door is the one with the sensor: its skin panel flexes as it stops
            cavity = CavityLoad("inertial", "M.mass", None, 0.0)
        elif kind == "ball":
            m, v, k = rng.uniform(0.40, 0.45), rng.uniform(15.0, 25.0), rng.uniform(2e4, 4e4)
            curve, target, unload = _elastic(k), "door", k
            # half of the contact's compression is the ball's own, a 0.03 m^2 dent (conventions)
            cavity = CavityLoad("elastic", "S.door", "M.mass", 0.03, 0.05, share=0.5)
        elif kind == "hammer":
            m, v, k = rng.uniform(0.8, 1.2), rng.uniform(4.0, 8.0), rng.uniform(5e6, 2e7)
            curve, target, unload = _elastic(k), "pillar", 3 * k
        elif kind == "shopping-cart":
            m, v, k = rng.uniform(15.0, 30.0), rng.uniform(1.0, 2.5), rng.uniform(1e5, 3e5)
            curve, target, unload = _elastic(k), "door", 2 * k
            cavity = CavityLoad("elastic", "S.door", "M.mass", 0.01, 0.05, share=0.8)
        else:  # bicycle
            m, v, k = rng.uniform(10.0, 16.0), rng.uniform(2.0, 3.5), rng.uniform(5e4, 1.5e5)
            curve, target, unload = _elastic(k), "door", 2 * k
            cavity = CavityLoad("elastic", "S.door", "M.mass", 0.005, 0.05, share=0.8)
        hit = Vehicle(kind, {"mass": m}, (), {})
        sim, masses = _into_side(
            hit,
            v * 3.6,
            (("contact", "mass", target, curve),),
            model,
            DURATION_MS,
            unload,
        )
        speed, notes = v * 3.6, (f"{m:.2f} kg at {v:.2f} m/s onto the {target}",)
    return SideRun(
        sim,
        masses,
        f"side-misuse-{kind}" + (f"-s{seed}" if seed else ""),
        f"side/misuse/{kind}",
        speed,
        speed,
        "must-not-fire",
        (*notes, f"seed {seed}"),
        cavity=cavity,
    )


def mdb_pulse(speed_kmh: float = MDB_KMH) -> Pulse:
    return mdb(speed_kmh).pulse()


def pole_pulse(speed_kmh: float = POLE_KMH) -> Pulse:
    return pole(speed_kmh).pulse()


def iihs_pulse(speed_kmh: float = IIHS_KMH) -> Pulse:
    return iihs(speed_kmh).pulse()


def car_pulse(speed_kmh: float = CAR_KMH) -> Pulse:
    return car_into_side(speed_kmh).pulse()


def misuse_pulse(kind: str, seed: int = 0) -> Pulse:
    return misuse(kind, seed).pulse()


# ---- the named library -------------------------------------------------------------------------------

MDB_SPEEDS = (10, 12.9, 16, 20, 24, 32, 40, 54)
# 12.9 km/h: the primer's must-not-fire boundary, where the satellite comes nearest the side
# path's threshold (over 8 ms: the pole's 6.5 km/h, 88 % of the 7.4 km/h that fires; the
# heavier IIHS barrier's 6.8 km/h, 92 %)
POLE_SPEEDS = (12, 12.9, 20, 24, 32)
# the IIHS barrier and the striking car take the MDB's classes (module docstring); 12.9 km/h is
# their must-not-fire boundary too, and the heavier IIHS barrier's 16 km/h a may-fire
IIHS_SPEEDS = (12.9, 16, 24, 40, 50, 60)
CAR_SPEEDS = (12.9, 16, 24, 32, 50)


def _build() -> dict[str, Entry]:
    lib: dict[str, Entry] = {}
    modes: tuple[tuple[str, Callable[[float], SideRun], tuple[float, ...]], ...] = (
        ("mdb", mdb, MDB_SPEEDS),
        ("pole", pole, POLE_SPEEDS),
        ("iihs", iihs, IIHS_SPEEDS),
        ("car", car_into_side, CAR_SPEEDS),
    )
    for mode, run, speeds in modes:
        for kmh in speeds:
            name = f"side-{mode}-{kmh:g}kmh"
            lib[name] = Entry(
                name, f"side/{mode}", float(kmh), side_class(kmh), lambda r=run, s=kmh: r(s).pulse()
            )
    for kind in MISUSE:
        name = f"side-misuse-{kind}"
        lib[name] = Entry(
            name, f"side/misuse/{kind}", 0.0, "must-not-fire", lambda k=kind: misuse(k).pulse()
        )
    return lib


SIDE_LIBRARY: dict[str, Entry] = _build()


def side_pulse(name: str) -> Pulse:
    """The side pulse ``name`` (see ``SIDE_LIBRARY``)."""
    try:
        return SIDE_LIBRARY[name].make()
    except KeyError:
        raise UnknownPulseError(
            f"no side pulse {name!r}; try one of: {', '.join(SIDE_LIBRARY)}"
        ) from None
