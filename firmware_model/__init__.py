"""The emulated ACU firmware: integer-only, one sample at a time (see ``intcal`` for the
Q-format table and ``fixedpoint`` for the C semantics it emulates)."""

from .engine import TRACE_FIELDS, ReferenceEngine
from .fast import FastEngine
from .intcal import IntCalibration, to_int_calibration
from .result import FirmwareResult
from .runner import run_pulse, sample_for_module

__all__ = [
    "TRACE_FIELDS",
    "FastEngine",
    "FirmwareResult",
    "IntCalibration",
    "ReferenceEngine",
    "run_pulse",
    "sample_for_module",
    "to_int_calibration",
]
