"""Floating-point reference layer: pulses, importers, J211 filtering, kinematics, algorithms.

Units: acceleration in g (deceleration positive), time in s, velocity in m/s unless a name says
otherwise (``_kmh``, ``_ms``). Functions take arrays and a sample rate ``fs_hz``.
"""

from .errors import AcuError, CalibrationError, PulseDataError, PulseFormatError, UnknownPulseError
from .filters import (
    cfc_coefficients,
    cfc_filter,
    cfc_magnitude_db,
    moving_average,
    mwa_equivalent_cutoff_hz,
    mwa_gain,
)
from .io import load_pulse
from .kinematics import (
    G0,
    KMH,
    MPH,
    delta_v,
    dynamic_crush,
    occupant_displacement,
    required_time_to_fire,
    time_to_displacement,
)
from .library import LIBRARY, expected_class, library_names, library_pulse
from .pulse import Pulse, PulseMeta
from .sensor import AccelerometerModel, SampledPulse, sample

__all__ = [
    "G0",
    "KMH",
    "LIBRARY",
    "MPH",
    "AccelerometerModel",
    "AcuError",
    "CalibrationError",
    "Pulse",
    "PulseDataError",
    "PulseFormatError",
    "PulseMeta",
    "SampledPulse",
    "UnknownPulseError",
    "cfc_coefficients",
    "cfc_filter",
    "cfc_magnitude_db",
    "delta_v",
    "dynamic_crush",
    "expected_class",
    "library_names",
    "library_pulse",
    "load_pulse",
    "moving_average",
    "mwa_equivalent_cutoff_hz",
    "mwa_gain",
    "occupant_displacement",
    "required_time_to_fire",
    "sample",
    "time_to_displacement",
]
