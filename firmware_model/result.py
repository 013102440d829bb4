"""What one firmware run decided, in sample indices, and its JSON form."""

from __future__ import annotations

from dataclasses import dataclass, field

from sensing.discriminator import STAGES, DecisionIndices
from sensing.paths import registered

# Bump an entry when that part's arithmetic or logic changes: reports quote these. The crash
# paths' versions are in their registry entries (sensing.paths).
_PART_VERSIONS = {
    "frontend": "1.4",  # 1.4: the X offset fault (its mean over 4 s beyond 1 g); 1.3: the tracker holds at -wake
    "guard": "1.0",
    "safing": "1.0",
    "fire_logic": "1.1",  # 1.1: the STS path joins the OR
    "edr": "1.2",  # 1.2: no event from an offset or stuck X; 1.1: the longitudinal rules in magnitude
}


def algorithm_versions() -> dict[str, str]:
    """Every part's version, the registered paths after the front end (the reports' order)."""
    paths = {p.name: p.version for p in registered()}
    return {"frontend": _PART_VERSIONS["frontend"], **paths, **_PART_VERSIONS}


def sensing_mode(upfront: str) -> str:
    """What decided, from the satellite's status ("not fitted", "healthy", "faulted"):
    "central + upfront" or "central-only (upfront <status>)"."""
    if upfront == "healthy":
        return "central + upfront"
    return f"central-only (upfront {upfront})"


@dataclass
class FirmwareResult(DecisionIndices):
    faults: list[dict] = field(default_factory=list)
    n_samples: int = 0
    # the upfront satellite: "not fitted" (the input had none), "healthy", or "faulted" (its
    # fault is in ``faults``, channel "u"); anything but healthy decides central-only
    upfront: str = "not fitted"

    @property
    def sensing(self) -> str:
        return sensing_mode(self.upfront)

    @property
    def fallback_decided(self) -> bool:
        """The first stage fired on the central-only fallback calibration: no satellite fitted,
        or its fault latched at or before the fire. A satellite that faults after the fire
        (crushed in the crash) had judged; no fire, nothing decided."""
        if self.fire_index is None or self.upfront == "healthy":
            return False
        if self.upfront == "not fitted":
            return True
        return any(f["channel"] == "u" and f["index"] <= self.fire_index for f in self.faults)

    def to_json(self, pulse: str, rttf_ms: float | None, engine: str) -> dict:
        """The object ``acu run --json`` prints (same for both engines)."""
        ttf = self.ttf_ms
        return {
            "pulse": pulse,
            "deployed": self.deployed,
            "ttf_ms": ttf,
            "ttf_wakeup_ms": self.ms_from_wake(self.fire_index),
            "rttf_ms": rttf_ms,
            "margin_ms": None if ttf is None or rttf_ms is None else rttf_ms - ttf,
            "belt": "belted" if self.belted else "unbelted",
            "stages": {s: self.ms_from_t0(self.stages[s]) for s in STAGES},
            "paths": {
                p: {"fired": self.paths[p] is not None, "t_ms": self.ms_from_t0(self.paths[p])}
                for p in self.paths  # the registry's order (the engines build it so)
            },
            "safing": {
                "armed": self.safing_index is not None,
                "t_ms": self.ms_from_t0(self.safing_index),
            },
            "wakeup_ms": self.ms_from_t0(self.wake_index),
            "events": [[self.ms_from_t0(a), self.ms_from_t0(b)] for a, b in self.events],
            "faults": [dict(f, t_ms=self.ms_from_t0(f["index"])) for f in self.faults],
            "samples": self.n_samples,
            "upfront": self.upfront,
            "sensing": self.sensing,
            "fallback_decided": self.fallback_decided,
        }
