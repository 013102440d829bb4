"""The crash-pulse model: a uniform time base, acceleration channels in g, metadata.

Sign convention (domain primer): **deceleration is positive**. NHTSA/IIHS files record a vehicle
slowing down as negative X; importers flip such channels and record it in
``PulseMeta.polarity_inverted`` so a report can say so.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .errors import PulseDataError

EXPECTED_CLASSES = ("must-fire", "must-not-fire", "may-fire")


@dataclass(frozen=True)
class PulseMeta:
    """What is known about where a pulse came from. Every field is optional but ``name``."""

    name: str
    source: str = ""
    kind: str = ""
    test_number: str | None = None
    vehicle: str | None = None
    sensor_location: str | None = None
    axis: str | None = None
    impact_speed_kmh: float | None = None
    expected: str | None = None
    polarity_inverted: bool = False
    units_in: str = "g"
    notes: tuple[str, ...] = ()
    # the file's own name for each channel of the pulse (CSV header, EV5 curve, MME code, TDMS
    # group/channel), parallel to ``Pulse.channel_names``; empty for generated pulses
    source_channels: tuple[str, ...] = ()
    # "file" when each axis comes from the file itself, "user" when --as-axis mapped one
    axis_source: str = "file"
    # the test's configuration where the file gives it (NHTSA's VTB: a vehicle into a barrier,
    # VTV: vehicle to vehicle); None otherwise
    test_type: str | None = None
    # each channel the file states a filter for (``sensing.io.filter_class``), by channel name:
    # (name, its CFC; None: a filter of unknown band); a channel not named here is unfiltered
    filtered: tuple[tuple[str, float | None], ...] = ()
    # the record had no sample before time zero: its pre-trigger is made up (0 g), so its
    # sensors' offsets are unknown (``sensing.io.common.with_rest_before_time_zero``)
    no_pretrigger: bool = False

    def __post_init__(self) -> None:
        if self.expected is not None and self.expected not in EXPECTED_CLASSES:
            raise PulseDataError(f"expected class {self.expected!r} not one of {EXPECTED_CLASSES}")


@dataclass(frozen=True)
class Pulse:
    """Acceleration channels on a uniform time base.

    ``accel_g`` has shape (n_channels, n_samples), g, deceleration positive.
    ``t0_index`` is the sample at time zero of the crash test (first contact); samples before it
    are pre-trigger data.
    """

    accel_g: np.ndarray
    fs_hz: float
    meta: PulseMeta
    t0_index: int = 0
    channel_names: tuple[str, ...] = ("x",)
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        a = np.asarray(self.accel_g, dtype=float)
        if a.ndim == 1:
            a = a[np.newaxis, :]
        if a.ndim != 2 or a.shape[1] < 2:
            raise PulseDataError(f"{self.meta.name}: accel_g must be (channels, samples >= 2)")
        if len(self.channel_names) != a.shape[0]:
            raise PulseDataError(
                f"{self.meta.name}: {a.shape[0]} channels but names {self.channel_names}"
            )
        if not np.all(np.isfinite(a)):
            bad = int(np.argwhere(~np.isfinite(a))[0][1])
            raise PulseDataError(f"{self.meta.name}: non-finite acceleration at sample {bad}")
        if not (np.isfinite(self.fs_hz) and self.fs_hz > 0):
            raise PulseDataError(f"{self.meta.name}: sample rate must be > 0, got {self.fs_hz}")
        if len(set(self.channel_names)) != len(self.channel_names):
            # the sensor model reads a channel by name: the second of two would be ignored
            raise PulseDataError(f"{self.meta.name}: duplicate channel names {self.channel_names}")
        if "x" in self.channel_names and self.channel_names[0] != "x":
            # the firmware feeds channel 0 to its X input: an X channel anywhere else would
            # silently put another axis on it
            raise PulseDataError(
                f"{self.meta.name}: channel 'x' must come first (names {self.channel_names})"
            )
        if not 0 <= self.t0_index < a.shape[1]:
            raise PulseDataError(f"{self.meta.name}: t0_index {self.t0_index} outside the data")
        a.setflags(write=False)
        object.__setattr__(self, "accel_g", a)

    @property
    def n_samples(self) -> int:
        return int(self.accel_g.shape[1])

    @property
    def dt_s(self) -> float:
        return 1.0 / self.fs_hz

    @property
    def time_s(self) -> np.ndarray:
        """Time of every sample, s, zero at first contact."""
        return (np.arange(self.n_samples) - self.t0_index) / self.fs_hz

    def channel(self, name: str = "x") -> np.ndarray:
        try:
            return self.accel_g[self.channel_names.index(name)]
        except ValueError:
            raise PulseDataError(
                f"{self.meta.name}: no channel {name!r} (has {self.channel_names})"
            ) from None

    @property
    def x_g(self) -> np.ndarray:
        """Longitudinal channel, g, deceleration positive. Only a channel named 'x' is
        longitudinal: a pulse without one raises rather than hand another axis to the X input."""
        return self.channel("x")

    @property
    def y_g(self) -> np.ndarray | None:
        return self.channel("y") if "y" in self.channel_names else None

    def from_time_zero(self) -> np.ndarray:
        """Longitudinal channel from first contact on, for the kinematics functions."""
        return self.x_g[self.t0_index :]

    def with_accel(self, accel_g: np.ndarray, **changes) -> Pulse:
        return replace(self, accel_g=accel_g, **changes)

    def without_channel(self, name: str) -> Pulse:
        """This pulse without channel ``name`` (itself when it has none)."""
        if name not in self.channel_names:
            return self
        keep = [i for i, n in enumerate(self.channel_names) if n != name]
        return self.with_accel(
            self.accel_g[keep], channel_names=tuple(self.channel_names[i] for i in keep)
        )
