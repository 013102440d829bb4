"""Errors of the firmware model (bases in ``sensing.errors``)."""

from __future__ import annotations

from sensing.errors import AcuError, CalibrationError


class FirmwareConfigError(CalibrationError):
    """A calibration that cannot be represented in the firmware's integer formats."""


class EdrStorageError(AcuError):
    """The EDR memory image is unreadable, corrupt or full."""


class FirmwareLayoutError(AcuError):
    """The path registries disagree with each other, or the fast engine's inlined kernel with
    the registry (number or order of paths, trace columns, fault codes): a programming error,
    raised at import with what differs, never an ``assert`` (which ``python -O`` removes)."""
