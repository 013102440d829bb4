"""What ``acu --version`` says, and every report's header: the tool's version, each algorithm
path's version and the hash of the calibration in use."""

from __future__ import annotations

from importlib import metadata


def tool_version() -> str:
    try:
        return metadata.version("acu-emulator")
    except metadata.PackageNotFoundError:  # running from a checkout without install
        return "0.1.0+checkout"


def version_text() -> str:
    """Several lines: ``acu X.Y.Z``, the algorithm versions, the shipped calibration's hash."""
    from firmware_model.lateral.result import LATERAL_VERSION
    from firmware_model.result import algorithm_versions
    from sensing.calibration import load_calibration

    cal = load_calibration()
    algos = ", ".join(f"{k} {v}" for k, v in algorithm_versions().items())
    algos += f", lateral (side, door, rollover) {LATERAL_VERSION}"
    return (
        f"acu {tool_version()}\n"
        f"algorithms: {algos}\n"
        f"shipped calibration {cal.name}: sha256 {cal.sha256()}"
    )
