"""Energy measures per unit mass (J/kg = m^2/s^2) and the power rate density.

Deceleration ``a_g`` in g (positive = slowing), sample rate ``fs_hz``, first sample at time zero.
"""

from __future__ import annotations

import numpy as np

from .filters import cfc_filter
from .kinematics import G0, delta_v, occupant_displacement


def vehicle_velocity(a_g: np.ndarray, fs_hz: float, v0_mps: float) -> np.ndarray:
    """Vehicle velocity, m/s: ``v = v0 - dv``."""
    return v0_mps - delta_v(a_g, fs_hz)


def energy_density_absorbed(a_g: np.ndarray, fs_hz: float, v0_mps: float) -> np.ndarray:
    """Energy absorbed per unit mass up to time t, J/kg: ``ED = integral a dx``.

    Integrated as ``integral a v dt`` (trapezoidal); for a rigid body it equals
    ``(v0^2 - v^2) / 2``, which the tests use as the independent check.
    """
    a = np.asarray(a_g, dtype=float) * G0
    v = vehicle_velocity(a_g, fs_hz, v0_mps)
    p = a * v
    out = np.zeros_like(p)
    np.cumsum((p[1:] + p[:-1]) * (0.5 / fs_hz), out=out[1:])
    return out


def residual_energy_density(a_g: np.ndarray, fs_hz: float, v0_mps: float) -> np.ndarray:
    """Residual energy density, J/kg: ``RED = v^2 / 2``, the kinetic energy per unit mass still
    to be dissipated (convention); ``dRED/dx = -a``."""
    v = vehicle_velocity(a_g, fs_hz, v0_mps)
    return 0.5 * v * v


def relative_energy_density(a_g: np.ndarray, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """The sensing form of RED: occupant-relative energy ``e_rel = dv^2 / 2`` (J/kg) and the
    occupant displacement ``d`` (m) it is plotted against. The firmware does not know v0."""
    dv = delta_v(a_g, fs_hz)
    return 0.5 * dv * dv, occupant_displacement(a_g, fs_hz)


def power_density(a_g: np.ndarray, fs_hz: float) -> np.ndarray:
    """Power density ``p = a dv``, W/kg (m^2/s^3)."""
    return np.asarray(a_g, dtype=float) * G0 * delta_v(a_g, fs_hz)


def power_rate_density(
    a_g: np.ndarray, fs_hz: float, prefilter_cfc: float | None = 60
) -> np.ndarray:
    """Power rate density ``PRD = dp/dt = a^2 + dv da/dt``, W/(kg s) = m^2/s^4.

    The derivative needs a pre-filter or jerk noise dominates: CFC ``prefilter_cfc`` (None for
    none) is applied to ``a`` first; ``da/dt`` is the central difference.
    """
    a_g = np.asarray(a_g, dtype=float)
    if prefilter_cfc is not None:
        a_g = cfc_filter(a_g, fs_hz, prefilter_cfc)
    a = a_g * G0
    jerk = np.gradient(a, 1.0 / fs_hz)
    return a * a + delta_v(a_g, fs_hz) * jerk
