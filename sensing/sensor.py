"""Accelerometer and ADC model: from test-rate data in g to module-rate counts.

The chain, in order (domain primer, "Resampling"):

1. anti-alias low-pass of the sensing element and its interface, modelled as a causal
   ``antialias_order``-pole Butterworth at ``antialias_hz`` (400 Hz, as crash satellites use),
   run at the input rate; causal because the real sensor cannot look ahead;
2. sampling at the module rate ``fs_hz`` on a grid that puts a sample exactly on time zero
   (linear interpolation between input samples, which are >= 5x faster than the 400 Hz band);
3. gain error, offset and white noise (for robustness studies; zero by default);
4. rounding to the nearest LSB (half away from zero) and clipping to the signed ``bits``-bit range;
   samples that hit the rails are flagged.

Counts are signed: ``counts * lsb_g`` is the acceleration in g, deceleration positive.

A pulse's ``ufs`` channel (the upfront satellite on the radiator support) goes through the
satellite's own model, ``UPFRONT_SENSOR`` (+/-480 g, 10 bit, 400 Hz: the primer's PSI5 satellite
figures; a crush-zone sensor sees several hundred g where the tunnel sees tens), at the module's
rate and with the central model's gain, offset and noise (a robustness corner varies both
alike). It is fixed hardware, not calibration: the firmware's integer thresholds are converted
with its LSB. The result is ``SampledPulse.upfront``; a pulse without it runs central-only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import signal

from .conditioning import PRETRIGGER_WINDOW_MS, pretrigger_mean, pretrigger_samples
from .errors import PulseDataError
from .pulse import Pulse


@dataclass(frozen=True)
class AccelerometerModel:
    range_g: float = 120.0
    bits: int = 12
    fs_hz: float = 2000.0
    antialias_hz: float = 400.0
    antialias_order: int = 2
    gain: float = 1.0
    offset_g: float = 0.0
    noise_g_rms: float = 0.0

    def __post_init__(self) -> None:
        if not 2 <= self.bits <= 16:
            raise ValueError("bits must be 2..16 (samples travel as 16-bit integers)")
        if self.range_g <= 0 or self.fs_hz <= 0 or self.antialias_hz <= 0:
            raise ValueError("range_g, fs_hz and antialias_hz must be positive")

    @property
    def lsb_g(self) -> float:
        """One count in g: full scale 2 * range over 2**bits codes."""
        return 2.0 * self.range_g / (1 << self.bits)

    @property
    def counts_min(self) -> int:
        return -(1 << (self.bits - 1))

    @property
    def counts_max(self) -> int:
        return (1 << (self.bits - 1)) - 1


# The upfront satellite's part: range, resolution and filter (the rate is the module's).
UPFRONT_SENSOR = AccelerometerModel(range_g=480.0, bits=10)
UPFRONT_CHANNEL = "ufs"  # the pulse channel the upfront satellite reads
# The side satellites (B-pillar, lateral): the primer's +/-120 to +/-250 g, 10 bit (LSB
# 0.46875 g), 400 Hz like the other satellites. Each reads vehicle Y (positive to the left).
SIDE_SENSOR = AccelerometerModel(range_g=240.0, bits=10)
SIDE_CHANNELS = ("sat_left", "sat_right")
# The roll-rate gyro: +/-300 deg/s (primer), 12 bit (LSB 0.146484375 deg/s), 100 Hz band (a
# gyro's bandwidth is far below an accelerometer's; a roll takes hundreds of ms). The model's
# ``range_g`` and ``lsb_g`` are deg/s for it: the same ADC chain, another physical unit.
GYRO_SENSOR = AccelerometerModel(range_g=300.0, bits=12, antialias_hz=100.0)
GYRO_CHANNEL = "roll_rate_dps"  # deg/s, positive rolling to the right (right side down)
# The door pressure sensors (front doors, in the cavity between the outer skin and the inner
# panel): gauge pressure, kPa above the ambient the module tracks out, +/-51.2 kPa, 10 bit
# (LSB 0.1 kPa), 400 Hz like the satellites (a cavity's pressure rises within a millisecond).
# The model's ``range_g`` and ``lsb_g`` are kPa for it, as they are deg/s for the gyro.
DOOR_SENSOR = AccelerometerModel(range_g=51.2, bits=10, antialias_hz=400.0)
DOOR_CHANNELS = ("door_left", "door_right")
# A robustness corner's noise on a door pressure sensor, kPa rms (convention: twice the 0.1 kPa
# LSB, a sensor's noise plus the cavity's acoustics on a rough road)
DOOR_CORNER_NOISE_KPA = 0.2
# The central module's accelerometers: X (deceleration positive), Y (positive to the left),
# Z (specific force, positive up: +1 g at rest, level)
CENTRAL_CHANNELS = ("x", "y", "z")
KNOWN_CHANNELS = (
    *CENTRAL_CHANNELS,
    UPFRONT_CHANNEL,
    *SIDE_CHANNELS,
    GYRO_CHANNEL,
    *DOOR_CHANNELS,
)


@dataclass(frozen=True)
class SampledPulse:
    """A pulse as the module sees it: integer counts at the module rate. ``upfront``: the
    upfront satellite's samples on the same time base (its own LSB), None when not fitted."""

    counts: np.ndarray  # (channels, n) int32
    clipped: np.ndarray  # (channels, n) bool
    fs_hz: float
    t0_index: int
    lsb_g: float
    channel_names: tuple[str, ...]
    name: str
    upfront: SampledPulse | None = None
    side: SampledPulse | None = None  # the side satellites fitted (sat_left / sat_right)
    gyro: SampledPulse | None = None  # the roll-rate sensor (counts of GYRO_SENSOR.lsb_g deg/s)
    door: SampledPulse | None = None  # the door pressure sensors (counts of 0.1 kPa)

    @property
    def accel_g(self) -> np.ndarray:
        """The quantised samples in g: exactly what the firmware's integers represent."""
        return self.counts * self.lsb_g

    @property
    def n_samples(self) -> int:
        return int(self.counts.shape[1])


def antialias(x_g: np.ndarray, fs_in_hz: float, model: AccelerometerModel) -> np.ndarray:
    """Causal Butterworth low-pass of the sensor element, at the input rate."""
    if model.antialias_hz >= fs_in_hz / 2:
        return np.asarray(x_g, dtype=float)
    sos = signal.butter(model.antialias_order, model.antialias_hz, fs=fs_in_hz, output="sos")
    x = np.atleast_2d(np.asarray(x_g, dtype=float))
    zi0 = signal.sosfilt_zi(sos)
    # steady state at the first sample, so a constant offset does not produce a start-up step
    out = np.vstack([signal.sosfilt(sos, ch, zi=zi0 * ch[0])[0] for ch in x])
    return out if np.ndim(x_g) > 1 else out[0]


def central_only(pulse: Pulse) -> Pulse:
    """``pulse`` as a module without an upfront satellite sees it (its other channels kept)."""
    return pulse.without_channel(UPFRONT_CHANNEL)


def upfront_model(central: AccelerometerModel) -> AccelerometerModel:
    """The satellite's model at the central model's rate, gain, offset and noise."""
    return satellite_model(UPFRONT_SENSOR, central)


def satellite_model(part: AccelerometerModel, central: AccelerometerModel) -> AccelerometerModel:
    """A satellite ``part`` at the central model's rate, gain, offset and noise (a robustness
    corner varies every accelerometer alike)."""
    return replace(
        part,
        fs_hz=central.fs_hz,
        gain=central.gain,
        offset_g=central.offset_g,
        noise_g_rms=central.noise_g_rms,
    )


def sample(
    pulse: Pulse,
    model: AccelerometerModel | None = None,
    rng: np.random.Generator | None = None,
) -> SampledPulse:
    """Run ``pulse`` through the accelerometer model; return module-rate counts (the ``ufs``
    channel, if any, through the upfront satellite's model, in ``upfront``)."""
    model = model or AccelerometerModel()
    # the rate a file's time column gives is its span over its samples: a 2 kHz record written
    # with 4 decimals comes to 1999.9999999999998 Hz, the module's rate all the same
    if pulse.fs_hz < model.fs_hz * (1.0 - 1e-9):
        # a crash record sampled below 1 kHz is rare; a time base in ms read as s is not
        hint = (
            f" (a time base in ms read as s? {pulse.fs_hz * 1000.0:g} Hz if so: name the CSV "
            "column time_ms)"
            if pulse.fs_hz * 1000.0 >= model.fs_hz and pulse.fs_hz < 1000.0
            else ""
        )
        raise PulseDataError(
            f"{pulse.meta.name}: input rate {pulse.fs_hz:g} Hz is below the module rate "
            f"{model.fs_hz:g} Hz{hint}"
        )
    names = pulse.channel_names
    unknown = [n for n in names if n not in KNOWN_CHANNELS]
    if unknown:
        # a channel the module has no sensor for must not reach one it has
        raise PulseDataError(
            f"{pulse.meta.name}: no sensor reads channel(s) {unknown} "
            f"(the module's channels: {', '.join(KNOWN_CHANNELS)})"
        )
    central = [i for i, n in enumerate(names) if n in CENTRAL_CHANNELS]
    if not central:
        raise PulseDataError(f"{pulse.meta.name}: no central channel (x, y or z)")
    rng = rng or np.random.default_rng(0)
    pulse = powered_at_rest(pulse)
    out = _sample(pulse, pulse.accel_g[central], tuple(names[i] for i in central), model, rng)
    if UPFRONT_CHANNEL in names:
        u = pulse.accel_g[[names.index(UPFRONT_CHANNEL)]]
        up = _sample(pulse, u, (UPFRONT_CHANNEL,), upfront_model(model), rng)
        out = replace(out, upfront=up)
    sats = tuple(n for n in SIDE_CHANNELS if n in names)
    if sats:
        a = pulse.accel_g[[names.index(n) for n in sats]]
        out = replace(out, side=_sample(pulse, a, sats, satellite_model(SIDE_SENSOR, model), rng))
    if GYRO_CHANNEL in names:
        a = pulse.accel_g[[names.index(GYRO_CHANNEL)]]
        gm = replace(GYRO_SENSOR, fs_hz=model.fs_hz)  # a gyro's offset is its own: not the g one
        out = replace(out, gyro=_sample(pulse, a, (GYRO_CHANNEL,), gm, rng))
    doors = tuple(n for n in DOOR_CHANNELS if n in names)
    if doors:
        a = pulse.accel_g[[names.index(n) for n in doors]]
        # a robustness corner's gain error applies to every sensor; its offset and noise are
        # in g and do not (the pressure sensor's own offset is the ambient, tracked out): a
        # corner with noise gives the doors their own (``DOOR_CORNER_NOISE_KPA``)
        noise = DOOR_CORNER_NOISE_KPA if model.noise_g_rms > 0 else 0.0
        dm = replace(DOOR_SENSOR, fs_hz=model.fs_hz, gain=model.gain, noise_g_rms=noise)
        out = replace(out, door=_sample(pulse, a, doors, dm, rng))
    return out


# The module is powered long before a crash: its sensors' filters and its offsets have settled
# on the vehicle at rest. A record that starts on a sample off its rest level (sensor noise) is
# fed this much of that level before it
POWERED_REST_MS = PRETRIGGER_WINDOW_MS
REST_WINDOW_MS = PRETRIGGER_WINDOW_MS  # the rest level: the float reference's bias window
REST_MATCH_G = 1e-6  # a first sample this close to it is at rest (a mean's rounding)
RECORDED_KINDS = ("file", "crash-test")  # the importers' pulses: a recording, not a model


def powered_at_rest(pulse: Pulse) -> Pulse:
    """``pulse`` as a module powered long before sees it: where the record's first sample is
    not its rest level (each channel's mean over ``REST_WINDOW_MS`` before time zero, as the
    float reference's bias), ``POWERED_REST_MS`` of that level before it. The module takes its
    first sample as its zero-g offset (the firmware's start-up) and the sensor's anti-alias
    filter starts on it: one noisy sample had been the offset, +1.66 g on 7292's Y where the
    rest is 0.0 g, and the EDR's lateral delta-V drifted to -35 km/h for -23 (helper 32). A
    record at rest from its first sample (a file given a rest lead, a library pulse written to
    a file) and every generated pulse are as they are."""
    n_pre = pulse.t0_index
    if n_pre == 0 or pulse.meta.kind not in RECORDED_KINDS:
        return pulse  # a generated pulse starts where its model does (a rollover's slide)
    rest = pretrigger_mean(pulse, max(1, pretrigger_samples(pulse, REST_WINDOW_MS)))
    if np.allclose(pulse.accel_g[:, 0], rest, rtol=0.0, atol=REST_MATCH_G):
        return pulse
    n = int(round(POWERED_REST_MS * pulse.fs_hz / 1000.0))
    lead = np.repeat(rest[:, None], n, axis=1)
    return replace(pulse, accel_g=np.hstack([lead, pulse.accel_g]), t0_index=n_pre + n)


def _sample(
    pulse: Pulse,
    accel_g: np.ndarray,
    names: tuple[str, ...],
    model: AccelerometerModel,
    rng: np.random.Generator,
) -> SampledPulse:
    filtered = np.atleast_2d(antialias(accel_g, pulse.fs_hz, model))
    t_in = pulse.time_s
    t_first, t_last = t_in[0], t_in[-1]
    k_first = math.ceil(t_first * model.fs_hz - 1e-9)
    k_last = math.floor(t_last * model.fs_hz + 1e-9)
    t_out = np.arange(k_first, k_last + 1) / model.fs_hz
    resampled = np.vstack([np.interp(t_out, t_in, ch) for ch in filtered])
    v = resampled * model.gain + model.offset_g
    if model.noise_g_rms > 0:
        v = v + rng.normal(0.0, model.noise_g_rms, size=v.shape)
    raw = v / model.lsb_g
    q = np.sign(raw) * np.floor(np.abs(raw) + 0.5)
    clipped = (q <= model.counts_min) | (q >= model.counts_max)
    counts = np.clip(q, model.counts_min, model.counts_max).astype(np.int32)
    return SampledPulse(
        counts=counts,
        clipped=clipped,
        fs_hz=model.fs_hz,
        t0_index=int(-k_first),
        lsb_g=model.lsb_g,
        channel_names=names,
        name=pulse.meta.name,
    )
