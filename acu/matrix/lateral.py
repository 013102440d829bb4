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

from firmware_model.lateral import LateralIntCal, LateralResult
from firmware_model.runner import lateral_required_ms, run_lateral
from sensing.pulse import Pulse
from sensing.sensor import SampledPulse

LATERAL_PREFIXES = ("side-", "roll-")


FAR_SIDE = {"left": "right", "right": "left"}


def event_time_ms(lat: dict, struck_side: str | None) -> float | None:
    """The event's own decision time in a lateral result's JSON: the struck side's thorax bag
    for a side crash (whichever path fired it first: the satellite's or the door pressure's),
    the rollover path's otherwise."""
    if struck_side is not None:
        return lat["outputs"][f"thorax_{struck_side}"]
    return lat["rollover_ms"]


def is_lateral(pulse_name: str | None) -> bool:
    return pulse_name is not None and pulse_name.startswith(LATERAL_PREFIXES)


def lateral_run(sp: SampledPulse, lic: LateralIntCal) -> LateralResult:
    """``firmware_model.runner.run_lateral`` on the fast engine; a lateral case without the
    lateral sensors is an error, not a case that never fires."""
    got = run_lateral(sp, lic)
    if got is None:
        raise ValueError(f"{sp.name}: a lateral case without side satellites or a gyro")
    return got[0]


def file_case_verdict(
    expected: str, deployed: bool, v: str, lateral_deployed: bool
) -> tuple[bool, str]:
    """A case judged on its frontal decision (a crash-test file) whose lateral module fired:
    a must-not-fire case is inadvertent whichever bags fired. A must-fire or may-fire one keeps
    its frontal verdict, the lateral outputs reported beside it (no struck side, no required
    time). ``(deployed, verdict)``."""
    if expected == "must-not-fire" and lateral_deployed:
        return True, "inadvertent"
    return deployed, v


def lateral_verdict(v: str, decision: dict) -> str:
    """A lateral case's verdict from the plain one: the far side's bags or the frontal bags
    firing is inadvertent whatever the class."""
    return "inadvertent" if decision["wrong_side"] or decision["frontal_deployed"] else v


def lateral_decision(pulse: Pulse, lat: LateralResult, frontal_deployed: bool) -> dict:
    """``deployed`` (anything fired, either module), ``ttf_ms`` (the case's path), ``required_ms``
    and ``wrong_side`` (a side case fired the far side's bags)."""
    return lateral_decision_of(pulse, lat.to_json(), frontal_deployed)


def lateral_decision_of(pulse: Pulse, lat: dict, frontal_deployed: bool) -> dict:
    """The same from a lateral result's JSON (``LateralResult.to_json``: what a replay over
    CAN returns, the node's decision)."""
    struck = pulse.extra.get("struck_side")
    ttf = event_time_ms(lat, struck)
    wrong = struck is not None and lat["outputs"][f"thorax_{FAR_SIDE[struck]}"] is not None
    return {
        "deployed": lat["deployed"] or frontal_deployed,
        "ttf_ms": ttf,
        "required_ms": lateral_required_ms(pulse),
        "wrong_side": wrong,
        "frontal_deployed": frontal_deployed,
    }
