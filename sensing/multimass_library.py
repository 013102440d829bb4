"""Named pulses from the multi-mass models (``sensing.multimass``): vehicle families into a rigid
barrier, front- and rear-loaded variants, vehicle-to-vehicle crashes of unequal masses (both
vehicles' pulses from one simulation), and the models fitted to the NHTSA tests.

Names: ``mm-<family>-<mph>mph`` (rigid barrier), ``mm-<family>-<front|rear>-loaded-<mph>mph``,
``mm-<striking>-into-<struck>-<mph>mph-<striking|struck>`` (the striking car at that speed into
the stationary one), ``mm-fit-10146``, ``mm-fit-7292-<striking|struck>``. Each has a tunnel
channel (x) and every sensor in ``extra["sensors_g"]`` (``upfront``: the radiator support).
The expected class follows the primer's matrix on the barrier-equivalent velocity: the impact
speed into a rigid barrier, and a vehicle's own share of the closing speed in a two-car crash
(``closing * m_other / (m_a + m_b)``: its delta-V by momentum); the NHTSA 7292 fits are
may-fire, as the default matrix has the test itself (no rail overlap, and the production module
of the striking car did not fire: not ground truth either way). The simulation is
deterministic: no seed is needed.

These pulses are not (yet) in the default matrix or the calibration search.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from .errors import UnknownPulseError
from .kinematics import MPH
from .library import expected_class
from .multimass import Vehicle, barrier_pulse, body_on_frame, unibody, vehicle_to_vehicle
from .multimass_fit import FITTED, TESTS, fitted_pulses
from .pulse import Pulse

BARRIER_MPH = (8, 12, 16, 20, 25, 30, 35)


def scaled_from_fit(mass_kg: float, force: float = 1.0, length: float = 1.0, **override) -> dict:
    """The 10146 fit (a 1719 kg midsize car) as another vehicle: forces scaled with the mass
    (the same pulse shape at the same speed) times ``force``, crush lengths times ``length``
    (a shorter front: a stiffer, earlier pulse), stiffnesses by force / length."""
    base = FITTED["10146"]["vehicle"]
    r = mass_kg / TESTS["10146"]["mass_kg"]
    out = {}
    for k, v in base.items():
        if k.endswith("_n_per_m"):
            out[k] = v * r * force / length
        elif k.endswith("_n"):
            out[k] = v * r * force
        elif k.endswith("_m"):
            out[k] = v * length
        else:
            out[k] = v
    out.update(override)
    return out


# The families, from the one real frontal fitted here (NHTSA 10146, a 2018 Camry): a small car
# with a shorter, relatively stiffer front; the midsize car as fitted; a large body-on-frame SUV
# with a longer front and its cab on body mounts.
FAMILIES: dict[str, Vehicle] = {
    "small-car": unibody("small-car", 1250.0, **scaled_from_fit(1250.0, 1.1, 0.85)),
    "midsize": unibody("midsize", 1719.0, **scaled_from_fit(1719.0)),
    "large-suv": body_on_frame("large-suv", 2600.0, **scaled_from_fit(2600.0, 1.0, 1.15)),
}
# the book's 2.3.6, from the midsize car: a front-loaded pulse (stiffer crash boxes and first
# rail fold: the deceleration early) and a rear-loaded one (a softer front, then the engine)
LOADING: dict[str, dict[str, float]] = {
    "front-loaded": dict(
        crash_box_n=1.5,
        crash_box_peak_n=1.5,
        rail_peak_n=1.5,
        rail_n=1.3,
        rail_stiffening_n_per_m=0.5,
    ),
    "rear-loaded": dict(
        crash_box_n=0.6,
        crash_box_peak_n=0.6,
        rail_peak_n=0.6,
        rail_n=0.7,
        rail_stiffening_n_per_m=1.8,
    ),
}


def _loaded(mass_kg: float, **factors: float) -> dict:
    """The midsize fit scaled to ``mass_kg`` with some of its forces times ``factors``."""
    p = scaled_from_fit(mass_kg)
    for k, f in factors.items():
        p[k] *= f
    return p


V2V_MPH = (20, 30, 40, 50)
V2V_PAIRS = (("small-car", "large-suv"), ("large-suv", "small-car"), ("midsize", "midsize"))


@dataclass(frozen=True)
class Entry:
    name: str
    kind: str
    speed_kmh: float
    expected: str
    make: Callable[[], Pulse]
    bev_kmh: float = 0.0  # barrier-equivalent velocity: its delta-V share of the closing speed


def _kmh(mph: float) -> float:
    return round(mph * MPH * 3.6, 2)


def _named(p: Pulse, name: str, expected: str) -> Pulse:
    return replace(p, meta=replace(p.meta, name=name, expected=expected))


def _build() -> dict[str, Entry]:
    lib: dict[str, Entry] = {}

    def add(name, kind, kmh, expected, make, bev=None):
        lib[name] = Entry(
            name, kind, kmh, expected, lambda: _named(make(), name, expected), bev or kmh
        )

    for fam, veh in FAMILIES.items():
        for mph in BARRIER_MPH:
            kmh = _kmh(mph)
            exp = expected_class("frontal", kmh)
            add(
                f"mm-{fam}-{mph}mph",
                f"multimass/{fam}",
                kmh,
                exp,
                lambda v=veh, s=kmh: barrier_pulse(v, s),
            )
        if veh.masses.keys() == {"front", "engine", "body"}:  # the unibody families
            for load, opts in LOADING.items():
                v2 = unibody(f"{fam}-{load}", veh.mass_kg, **_loaded(veh.mass_kg, **opts))
                for mph in (16, 30):
                    kmh = _kmh(mph)
                    exp = expected_class("frontal", kmh)
                    add(
                        f"mm-{fam}-{load}-{mph}mph",
                        f"multimass/{fam}/{load}",
                        kmh,
                        exp,
                        lambda v=v2, s=kmh: barrier_pulse(v, s),
                    )
    for a, b in V2V_PAIRS:
        va, vb = FAMILIES[a], FAMILIES[b]
        for mph in V2V_MPH:
            kmh = _kmh(mph)
            total = va.mass_kg + vb.mass_kg
            for role, share in (("striking", vb.mass_kg / total), ("struck", va.mass_kg / total)):
                exp = expected_class("frontal", kmh * share)

                def make(va=va, vb=vb, kmh=kmh, role=role):
                    pa, pb = vehicle_to_vehicle(va, vb, kmh)
                    return pa if role == "striking" else pb

                add(
                    f"mm-{a}-into-{b}-{mph}mph-{role}",
                    "multimass/vehicle-to-vehicle",
                    kmh,
                    exp,
                    make,
                    round(kmh * share, 2),
                )
    add(
        "mm-fit-10146",
        "multimass/fit",
        57.09,
        "must-fire",
        lambda: fitted_pulses("10146")["vehicle"],
    )
    for role in ("striking", "struck"):
        add(
            f"mm-fit-7292-{role}",
            "multimass/fit",
            113.4,
            "may-fire",
            lambda r=role: fitted_pulses("7292")[r],
        )
    return lib


MULTIMASS: dict[str, Entry] = _build()


def multimass_pulse(name: str) -> Pulse:
    """The multi-mass pulse ``name`` (see ``MULTIMASS``)."""
    try:
        return MULTIMASS[name].make()
    except KeyError:
        raise UnknownPulseError(
            f"no multi-mass pulse {name!r}; try one of: {', '.join(MULTIMASS)}"
        ) from None
