"""Errors of the CAN layer (bases in ``sensing.errors``)."""

from __future__ import annotations

from sensing.errors import AcuError


class FrameError(AcuError, ValueError):
    """A frame the node cannot use. ``kind`` is one of: id, dlc, crc, range."""

    def __init__(self, kind: str, message: str) -> None:
        self.kind = kind
        super().__init__(f"{kind}: {message}")


class BusConfigError(AcuError):
    """A bus could not be opened with the given interface/channel/options."""


class InjectSpecError(AcuError, ValueError):
    """A malformed ``--inject`` specification."""


class SecOCKeyError(AcuError, ValueError):
    """A SecOC key file that is missing, unreadable or not an AES-128 key."""


class LayoutError(AcuError, RuntimeError):
    """A hand-written frame layout disagrees with the DBC (the source of truth)."""


class ReplayOptionError(AcuError, ValueError):
    """A replay option out of its range (speed, loops, lead-in, an injection window)."""
