"""Calibration files the tests write: the shipped one at another module rate."""

from __future__ import annotations

from pathlib import Path

import sensing


def calibration_at(tmp_path: Path, fs_hz: float) -> Path:
    """The shipped calibration TOML with ``module.fs_hz`` set to ``fs_hz``, written in
    ``tmp_path``."""
    text = (Path(sensing.__file__).parent / "data" / "default_calibration.toml").read_text()
    assert "\nfs_hz = 2000.0\n" in text
    out = tmp_path / f"cal{fs_hz:g}.toml"
    out.write_text(text.replace("\nfs_hz = 2000.0\n", f"\nfs_hz = {fs_hz}\n"))
    return out
