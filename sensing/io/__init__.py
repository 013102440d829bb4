"""Pulse importers, dispatched on the file name like python-can's ``LogReader``."""

from __future__ import annotations

import os
import re
from pathlib import Path

from ..errors import PulseFormatError
from ..pulse import Pulse
from .csv import load_csv
from .ev5 import load_ev5, read_ev5_header
from .mme import load_mme
from .tdms import load_tdms

PULSE_READERS = {
    ".csv": load_csv,
    ".mme": load_mme,
    ".tdms": load_tdms,
}

_EV5_CHANNEL = re.compile(r"^v\d+\.\d{3}$", re.IGNORECASE)


def nhtsa_dir() -> Path:
    """The NHTSA crash-test folder: ``$ACU_NHTSA_DIR``, else ``../shared/data/nhtsa`` beside the
    checkout (the project reads the data from there and never copies it)."""
    env = os.environ.get("ACU_NHTSA_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2].parent / "shared" / "data" / "nhtsa"


def load_pulse(path: str | Path, **options) -> Pulse:
    """Load a crash pulse from a file, choosing the reader from its name.

    ``.csv``, ``.mme`` (ISO-MME test), ``.tdms``, an EV5 channel ``vNNNNN.CCC`` or an ISO-MME
    channel ``Channel/TEST.nnn``. Options go to the reader. Raises ``PulseFormatError``.
    """
    path = Path(path)
    if not path.is_file():
        raise PulseFormatError(path, "no such file")
    reader = PULSE_READERS.get(path.suffix.lower())
    if reader is not None:
        return reader(path, **options)
    if _EV5_CHANNEL.match(path.name):
        return load_ev5(path, **options)
    if path.suffix[1:].isdigit() and path.parent.name.lower() == "channel":
        return load_mme(path, **options)
    known = ", ".join(sorted(PULSE_READERS)) + ", vNNNNN.CCC (EV5), Channel/TEST.nnn (ISO-MME)"
    raise PulseFormatError(path, f"unknown pulse format (known: {known})")


__all__ = [
    "PULSE_READERS",
    "load_csv",
    "load_ev5",
    "load_mme",
    "load_pulse",
    "load_tdms",
    "read_ev5_header",
]
