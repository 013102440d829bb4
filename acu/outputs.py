"""Output-file options checked before any work, so a typo is a one-line error at once rather
than a traceback (or a file under another name) after the run."""

from __future__ import annotations

from pathlib import Path

from firmware_model.trace import exact_decimals
from sensing.errors import AcuError

FIGURE_SUFFIXES = (".png", ".svg", ".pdf")


class OutputOptionError(AcuError):
    """An output file option that cannot be honoured (its suffix, a missing extra)."""


def check_suffix(flag: str, path: str | None, suffixes: tuple[str, ...]) -> None:
    """:raises OutputOptionError: when ``path`` is given and its suffix is not one of these."""
    if path and Path(path).suffix.lower() not in suffixes:
        raise OutputOptionError(f"{flag} {path}: the suffix must be one of {', '.join(suffixes)}")


def check_figure_path(flag: str, path: str | None) -> None:
    check_suffix(flag, path, FIGURE_SUFFIXES)


def sample_time(v: float | None) -> str:
    """A time on the module's sample grid (ms from time zero or wake-up) as text: one decimal
    where that is exact (1 and 2 kHz), up to three where it is not (a 4 kHz module's 8.25 ms
    printed 8.2 beside the JSON's 8.25; helper 40); "-" for none."""
    return "-" if v is None else f"{v:.{exact_decimals(v, 3)}f}"
