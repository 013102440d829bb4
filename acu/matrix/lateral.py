"""The matrix's side and rollover cases: the lateral module's decision and its verdict.

A lateral case (a ``side-...`` or ``roll-...`` pulse) runs both modules: the lateral one
decides the case, the frontal one must stay quiet (its X input is held at 0 g: the pulse has no
X channel). The decision time of a side case is the struck side's side path; a bag on the far
side is an inadvertent deployment whatever the class. A rollover case's is the rollover path's.
The required time is the pulse model's (``extra["required_time_ms"]``): the door closing the
gap to the occupant minus the bag's fill time, or the roll angle reaching the static
stability angle.
"""

from __future__ import annotations

from firmware_model.lateral import FastLateralEngine, LateralIntCal, LateralResult
from firmware_model.runner import lateral_required_ms, lateral_streams
from sensing.pulse import Pulse
from sensing.sensor import SampledPulse

LATERAL_PREFIXES = ("side-", "roll-")


def is_lateral(pulse_name: str | None) -> bool:
    return pulse_name is not None and pulse_name.startswith(LATERAL_PREFIXES)


def lateral_run(sp: SampledPulse, lic: LateralIntCal) -> LateralResult:
    got = lateral_streams(sp)
    if got is None:
        raise ValueError(f"{sp.name}: a lateral case without side satellites or a gyro")
    streams, fitted = got
    return FastLateralEngine(lic, fitted).run(streams, sp.t0_index)


def lateral_decision(pulse: Pulse, lat: LateralResult, frontal_deployed: bool) -> dict:
    """``deployed`` (anything fired, either module), ``ttf_ms`` (the case's path), ``required_ms``
    and ``wrong_side`` (a side case fired the far side's bags)."""
    return lateral_decision_of(pulse, lat.to_json(), frontal_deployed)


def lateral_decision_of(pulse: Pulse, lat: dict, frontal_deployed: bool) -> dict:
    """The same from a lateral result's JSON (``LateralResult.to_json``: what a replay over
    CAN returns, the node's decision)."""
    if "struck_side" in pulse.extra:
        struck = pulse.extra["struck_side"]
        far = "right" if struck == "left" else "left"
        ttf = lat["side"][struck]
        wrong = lat["outputs"][f"thorax_{far}"] is not None
    else:
        ttf = lat["rollover_ms"]
        wrong = False
    return {
        "deployed": lat["deployed"] or frontal_deployed,
        "ttf_ms": ttf,
        "required_ms": lateral_required_ms(pulse),
        "wrong_side": wrong,
        "frontal_deployed": frontal_deployed,
    }
