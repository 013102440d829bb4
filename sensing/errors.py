"""Every exception the project raises on purpose, so callers can catch by meaning.

Lower layers define the bases; ``firmware_model`` and ``can_replay`` subclass them in their
own ``errors`` modules so that dependencies keep pointing one way.
"""

from __future__ import annotations


class AcuError(Exception):
    """Base of every error raised on purpose by this project."""


class PulseFormatError(AcuError, ValueError):
    """A crash-pulse file is malformed. Carries the file and, where known, the line."""

    def __init__(self, path: object, message: str, line: int | None = None) -> None:
        self.path = str(path)
        self.line = line
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


class PulseDataError(AcuError, ValueError):
    """Pulse samples that cannot be used (NaN, wrong shape, non-uniform time base)."""


class CalibrationError(AcuError, ValueError):
    """A calibration value is missing, of the wrong type or out of range. Names the key."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(f"calibration key '{key}': {message}")


class UnknownPulseError(AcuError, KeyError):
    """A name that is neither a library pulse nor a readable file."""

    def __str__(self) -> str:  # KeyError quotes its argument; keep the message readable
        return str(self.args[0]) if self.args else "unknown pulse"


class PulseAxisError(PulseFormatError):
    """A file's channels do not give the module the axis it needs (no X channel, two X channels,
    or a ``--channel``/``--as-axis`` mapping that does not fit the file). Lists the channels."""


class PulsePlausibilityError(PulseFormatError):
    """Samples that read cleanly but cannot be a vehicle crash pulse as stated: beyond the
    physical bound of a vehicle accelerometer, a crash-sized velocity gain (wrong polarity),
    or a severity no vehicle reaches (wrong units). Says which option fixes it."""


class InputOptionError(AcuError, ValueError):
    """An input option (``--channel``, ``--as-axis``, ``--units``, ``--polarity``) that cannot
    apply. Names the option."""


class FilterSpecError(AcuError, ValueError):
    """A filter that cannot be built: a CFC that is not positive and finite, or not realisable
    at the sample rate (J211 needs the sample rate well above the class)."""
