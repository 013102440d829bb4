"""The lateral module: the side-impact path (one per side) and the rollover path, in integers,
sample by sample, beside the frontal engine (``firmware_model.engine``): their own sensors
(central Y and Z, the roll-rate gyro, the B-pillar satellites), front ends, safing and
deployments (thorax bags and curtains per side, rollover pretensioners)."""

from .engine import LateralEngine
from .fast import FastLateralEngine
from .intcal import LateralIntCal, to_lateral_int_calibration
from .result import LATERAL_OUTPUTS, LateralResult

__all__ = [
    "LATERAL_OUTPUTS",
    "FastLateralEngine",
    "LateralEngine",
    "LateralIntCal",
    "LateralResult",
    "to_lateral_int_calibration",
]
