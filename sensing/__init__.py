"""Floating-point reference layer: pulses, importers, J211 filtering, kinematics, algorithms.

Units: acceleration in g (deceleration positive), time in s, velocity in m/s unless a name says
otherwise (``_kmh``, ``_ms``). Functions take arrays and a sample rate ``fs_hz``.

Names are imported lazily (PEP 562): ``import sensing`` costs nothing until a name is used, so
light tools (the EDR reader, a child process) do not pay for scipy.
"""

from importlib import import_module

_NAMES = {
    "BallInTubeSensor": "bit",
    "damage_boundary_curve": "bit",
    "dbc_closed_form": "bit",
    "Calibration": "calibration",
    "load_calibration": "calibration",
    "curve_length_ms": "curve_length",
    "sliding_excess_g": "curve_length",
    "discriminate": "discriminator",
    "discriminate_pulse": "discriminator",
    "energy_density_absorbed": "energy",
    "power_density": "energy",
    "power_rate_density": "energy",
    "relative_energy_density": "energy",
    "residual_energy_density": "energy",
    "few_coefficients": "few",
    "few_delta_v_total": "few",
    "few_prd": "few",
    "few_wave": "few",
    "sliding_few": "few",
    "sliding_prd": "few",
    "estimate_kinematics": "kalman",
    "plateau_level": "stiffening",
    "stiff_level": "stiffening",
    "AcuError": "errors",
    "CalibrationError": "errors",
    "PulseDataError": "errors",
    "PulseFormatError": "errors",
    "UnknownPulseError": "errors",
    "cfc_coefficients": "filters",
    "cfc_filter": "filters",
    "cfc_magnitude_db": "filters",
    "moving_average": "filters",
    "mwa_equivalent_cutoff_hz": "filters",
    "mwa_gain": "filters",
    "load_pulse": "io",
    "G0": "kinematics",
    "KMH": "kinematics",
    "MPH": "kinematics",
    "delta_v": "kinematics",
    "dynamic_crush": "kinematics",
    "occupant_displacement": "kinematics",
    "required_time_to_fire": "kinematics",
    "time_to_displacement": "kinematics",
    "LIBRARY": "library",
    "expected_class": "library",
    "library_names": "library",
    "library_pulse": "library",
    "Pulse": "pulse",
    "PulseMeta": "pulse",
    "AccelerometerModel": "sensor",
    "SampledPulse": "sensor",
    "sample": "sensor",
}
__all__ = sorted(_NAMES)


def __getattr__(name: str):
    if name in _NAMES:
        return getattr(import_module(f".{_NAMES[name]}", __name__), name)
    raise AttributeError(f"module 'sensing' has no attribute {name!r}")
