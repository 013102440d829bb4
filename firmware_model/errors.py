"""Errors of the firmware model (bases in ``sensing.errors``)."""

from __future__ import annotations

from sensing.errors import AcuError, CalibrationError


class FirmwareConfigError(CalibrationError):
    """A calibration that cannot be represented in the firmware's integer formats."""


class EdrStorageError(AcuError):
    """The EDR memory image is unreadable, corrupt or full."""
