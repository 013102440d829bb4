"""What the lateral module decided, in sample indices, and its JSON form."""

from __future__ import annotations

from dataclasses import dataclass, field

# The lateral module's deployments, in the order of the fire-index arrays and the trace's bits
LATERAL_OUTPUTS = (
    "thorax_left",
    "curtain_left",
    "thorax_right",
    "curtain_right",
    "roll_pretensioners",
)
SIDES = ("left", "right")
LATERAL_VERSION = "1.1"  # bump when the lateral arithmetic or logic changes (reports quote it)


@dataclass
class LateralResult:
    """Fire sample per output (None: not fired), which path fired it, the rollover's
    direction, each channel's fit and fault, on the module's sample counter."""

    fs_hz: float
    t0_index: int
    n_samples: int
    outputs: dict[str, int | None]
    fired_by: dict[str, str | None]  # output -> "side" / "door" / "rollover"
    side_index: dict[str, int | None]  # side -> the side (satellite) path's fire sample
    rollover_index: int | None
    roll_direction: str | None  # "right" (right side down) / "left"
    fitted: dict[str, bool]  # channel -> fitted (y, z, sat_left, sat_right, gyro, doors)
    faults: list[dict] = field(default_factory=list)  # {"channel", "fault", "index"}
    # side -> the door-pressure path's fire sample (None: not fired or no door sensor)
    door_index: dict[str, int | None] = field(default_factory=lambda: dict.fromkeys(SIDES))
    max_roll_deg: float = 0.0  # the integrated roll angle's largest magnitude (diagnostic)

    def ms_from_t0(self, index: int | None) -> float | None:
        return None if index is None else (index - self.t0_index) * 1000.0 / self.fs_hz

    @property
    def deployed(self) -> bool:
        return any(v is not None for v in self.outputs.values())

    def to_json(self) -> dict:
        return {
            "deployed": self.deployed,
            "outputs": {k: self.ms_from_t0(v) for k, v in self.outputs.items()},
            "fired_by": dict(self.fired_by),
            "side": {s: self.ms_from_t0(self.side_index[s]) for s in SIDES},
            "door": {s: self.ms_from_t0(self.door_index[s]) for s in SIDES},
            "rollover_ms": self.ms_from_t0(self.rollover_index),
            "roll_direction": self.roll_direction,
            "max_roll_deg": round(self.max_roll_deg, 3),
            "fitted": dict(self.fitted),
            "faults": [dict(f, t_ms=self.ms_from_t0(f["index"])) for f in self.faults],
            "version": LATERAL_VERSION,
        }
