"""The reliability campaign's short form (the long form: ``make reliability``)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_campaign_short_form(tmp_path):
    out = tmp_path / "reliability.md"
    r = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "reliability.py"), "--short", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    table = out.read_text()
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    rows = [
        line
        for line in table.splitlines()
        if line.startswith("| ") and not line.startswith(("| category", "| area"))
    ]
    assert len(rows) >= 20 and all(line.rstrip().endswith("| ok |") for line in rows)
    for category in ("fuzz", "bus", "sensor", "soak", "power loss"):
        assert any(line.startswith(f"| {category} |") for line in rows), category
    assert "## Hostile inputs" in table  # issue 12: every probe ran, and its outcome is ok
    for area in ("uds", "options", "files", "specs", "edr"):
        assert any(line.startswith(f"| {area} |") for line in rows), area
