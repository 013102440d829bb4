"""Run a pulse through the sensor model and a firmware engine: the one call the CLI, the CAN
node's tests and the matrix share."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sensing.analysis import summarise
from sensing.calibration import Calibration
from sensing.discriminator import module_model
from sensing.pulse import Pulse
from sensing.sensor import SampledPulse, sample

from .edr.record import SPEED_NOT_AVAILABLE_KMH
from .engine import ReferenceEngine
from .fast import FastEngine
from .intcal import IntCalibration, to_int_calibration
from .lateral import (
    FastLateralEngine,
    LateralEngine,
    LateralIntCal,
    LateralResult,
    to_lateral_int_calibration,
)
from .lateral.engine import CHANNELS as LATERAL_CHANNELS
from .result import FirmwareResult

ENGINES = ("reference", "fast")


@dataclass
class Run:
    pulse: Pulse
    sampled: SampledPulse
    result: FirmwareResult
    rttf_ms: float | None
    trace: np.ndarray | None
    int_calibration: IntCalibration
    # the lateral module's decision (side and rollover), None when the input has no side
    # satellite and no gyro
    lateral: LateralResult | None = None
    lateral_trace: np.ndarray | None = None
    rttf_note: str | None = None  # why an X channel has no RTTF (``frontal_rttf``)
    lateral_int_calibration: LateralIntCal | None = None  # the lateral trace's units

    def to_json(self, engine: str) -> dict:
        out = self.result.to_json(self.pulse.meta.name, self.rttf_ms, engine)
        out["expected"] = self.pulse.meta.expected
        out["source"] = self.pulse.meta.source
        out["x_input"] = x_input_text(self.pulse)
        # why a frontal input has no RTTF (a side or rollover input is judged by its own time)
        out["rttf_note"] = self.rttf_note if self.lateral is None else None
        out["lateral"] = None if self.lateral is None else self.lateral.to_json()
        # "deployed" is the frontal first stage's; this, whether the module fired anything
        out["module_deployed"] = self.result.deployed or bool(
            self.lateral is not None and self.lateral.deployed
        )
        if self.lateral is not None:
            out["lateral"]["required_ms"] = lateral_required_ms(self.pulse)
            out["lateral"]["struck_side"] = self.pulse.extra.get("struck_side")
        return out


def x_input_text(pulse: Pulse) -> str:
    """Which of the input's channels the module's X input reads: a file's by its own name
    (``acu run`` said only "the pulse's x channel", and a dummy's head channel named in German
    was taken for the tunnel's without a word; helper 33)."""
    if "x" not in pulse.channel_names:
        return "no x channel in the pulse: X held at 0 g"
    labels = dict(zip(pulse.channel_names, pulse.meta.source_channels, strict=False))
    label = labels.get("x")
    if not label:
        return "the pulse's x channel"
    mapped = any(n.endswith("mapped to X by --as-axis") for n in pulse.meta.notes)
    how = "mapped by --as-axis" if mapped else "as the file gives it"
    axis = f", file axis {pulse.meta.axis}" if pulse.meta.axis else ""
    return f"channel {label} ({how}{axis})"


def frontal_rttf_ms(pulse: Pulse) -> float | None:
    """The 5 in - 30 ms RTTF of the pulse's X channel; None without one (a side or rollover
    pulse: its required time is its own, ``lateral_required_ms``)."""
    return frontal_rttf(pulse)[0]


def frontal_rttf(pulse: Pulse) -> tuple[float | None, str | None]:
    """``frontal_rttf_ms`` and, where an X channel has none, why (``summarise``'s
    ``rttf_note``: the record ends before the occupant travels 127 mm), or what qualifies it
    (an RTTF range, a record cut mid-crash: ``record_note``)."""
    if "x" not in pulse.channel_names:
        return None, None
    s = summarise(pulse)
    said = [n for n in (s.get("rttf_note"), s.get("record_note")) if n]
    return s["rttf_ms"], "; ".join(said) or None


def lateral_required_ms(pulse: Pulse) -> float | None:
    """A side or rollover pulse's required time from its model (``extra["required_time_ms"]``:
    the door closing the gap minus the bag's fill time; the roll angle reaching theta_c)."""
    v = pulse.extra.get("required_time_ms")
    return None if v is None else float(v)


def run_lateral(
    sp: SampledPulse,
    cal: Calibration | LateralIntCal,
    engine: str = "fast",
    trace: bool = False,
) -> tuple[LateralResult, np.ndarray | None] | None:
    """The lateral module on ``sp``; None when it has no side satellite and no gyro. ``cal``:
    the calibration, or its lateral part already converted (a matrix converts it once)."""
    got = lateral_streams(sp)
    if got is None:
        return None
    streams, fitted = got
    lic = cal if isinstance(cal, LateralIntCal) else to_lateral_int_calibration(cal)
    if engine == "reference":
        eng = LateralEngine(lic, fitted, trace=trace)
        res = eng.run(streams, sp.t0_index)
        return res, (np.array(eng.trace, dtype=np.int64) if trace else None)
    out = FastLateralEngine(lic, fitted).run(streams, sp.t0_index, trace=trace)
    return out if trace else (out, None)


def sample_for_module(pulse: Pulse, cal: Calibration) -> SampledPulse:
    """What the module's ADC delivers for ``pulse``: library pulses and crash-test files alike go
    through the accelerometer model (a file's raw data, bias included: the firmware's offset
    tracker deals with it, as in the module)."""
    return sample(pulse, module_model(cal))


def stream_of(sp: SampledPulse) -> tuple[np.ndarray, np.ndarray | None]:
    """The frontal engine's X and Y counts. A pulse without an X channel (a side or rollover
    pulse) holds X at its rest code, 0 g: never another axis on the X input."""
    names = sp.channel_names
    cx = sp.counts[names.index("x")] if "x" in names else np.zeros(sp.n_samples, np.int32)
    cy = sp.counts[names.index("y")] if "y" in names else None
    return cx, cy


def lateral_streams(sp: SampledPulse) -> tuple[dict, dict[str, bool]] | None:
    """The lateral module's streams and what is fitted, None when the input has no side
    satellite, no gyro and no door sensor (a frontal pulse: the lateral paths have nothing to
    decide on; a door without a satellite runs, so its channel is not dropped unsaid)."""
    if sp.side is None and sp.gyro is None and sp.door is None:
        return None
    names = sp.channel_names
    streams = {c: sp.counts[names.index(c)] for c in ("y", "z") if c in names}
    if sp.side is not None:
        for c in sp.side.channel_names:
            streams[c] = sp.side.counts[sp.side.channel_names.index(c)]
    if sp.gyro is not None:
        streams["gyro"] = sp.gyro.counts[0]
    if sp.door is not None:
        for c in sp.door.channel_names:
            streams[c] = sp.door.counts[sp.door.channel_names.index(c)]
    return streams, {c: True for c in streams}


def upfront_of(sp: SampledPulse) -> np.ndarray | None:
    """The upfront satellite's counts, None when the input has none (central-only)."""
    return None if sp.upfront is None else sp.upfront.counts[0]


def run_pulse(
    pulse: Pulse,
    cal: Calibration,
    belted: bool = False,
    engine: str = "fast",
    trace: bool = False,
    sampled: SampledPulse | None = None,
) -> Run:
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}")
    ic = to_int_calibration(cal, belted)
    sp = sampled or sample_for_module(pulse, cal)
    cx, cy = stream_of(sp)
    cu = upfront_of(sp)
    tr = None
    if engine == "reference":
        eng = ReferenceEngine(ic, trace=trace)
        res = eng.run(cx, cy, t0_index=sp.t0_index, counts_u=cu)
        if trace:
            tr = np.array(eng.trace, dtype=np.int64)
    else:
        out = FastEngine(ic).run(cx, cy, t0_index=sp.t0_index, trace=trace, counts_u=cu)
        res, tr = out if trace else (out, None)
    lat = run_lateral(sp, cal, engine, trace)
    rttf, rttf_note = frontal_rttf(pulse)
    return Run(
        pulse,
        sp,
        res,
        rttf,
        tr,
        ic,
        None if lat is None else lat[0],
        None if lat is None else lat[1],
        rttf_note,
        None if lat is None else to_lateral_int_calibration(cal),
    )


TRACE_SUFFIXES = (".csv", ".mf4")


def write_trace(run: Run, path: str | Path, raw: bool = False) -> Path:
    """Every internal signal per sample, with time from the crash's time zero: CSV in physical
    units with a units row (``raw``: the integers), or MDF4 by the suffix (``trace``). Returns
    the path written (asammdf writes an ``.MF4`` name as ``.mf4``)."""
    from . import trace as tr

    data, cols = run.trace, None
    if run.lateral_trace is not None:  # the lateral module's signals beside the frontal ones
        data, cols = tr.with_lateral(
            run.trace, run.int_calibration, run.lateral_trace, run.lateral_int_calibration
        )
    suffix = Path(path).suffix.lower()
    if suffix == ".mf4":
        return tr.write_trace_mf4(
            data,
            run.int_calibration,
            run.sampled.t0_index,
            path,
            comment=f"acu firmware trace of {run.pulse.meta.name}",
            columns=cols,
        )
    tr.write_trace_csv(data, run.int_calibration, run.sampled.t0_index, path, raw=raw, columns=cols)
    return Path(path)


EDR_LEAD_MARGIN_S = 0.5  # beyond the recorder's own history need
EDR_TAIL_S = 0.4  # lets a capture started near the end of the data run its 300 ms


def vehicle_signals(pulse: Pulse, belted: bool) -> dict:
    """Pre-crash vehicle signals for a pulse that has none: cruising at the impact speed, or
    the speed "not available" when the input does not give one (an EDR saying 0 km/h would be a
    plausible wrong value: a parked vehicle)."""
    # the vehicle's own indicated speed where the pulse gives one apart from its impact
    # speed: a side impact's struck vehicle stands (FMVSS 214, IIHS) or rides a carrier
    # sideways (the pole test), 0 on its speedometer; its impact speed is the barrier's (the
    # EDR recorded the MDB's 54 km/h as the struck car's; helper 32)
    v = pulse.extra.get("vehicle_speed_kmh", pulse.meta.impact_speed_kmh)
    return {
        "VehicleSpeed": SPEED_NOT_AVAILABLE_KMH if v is None else float(v),
        "Accelerator": 15.0,
        "ServiceBrake": 0,
        "BeltDriver": int(belted),
        "BeltPassenger": 0,
        "IgnitionCycle": 1234,
    }


def record_pulse(
    pulse: Pulse,
    cal: Calibration,
    store,
    belted: bool = False,
    r160: bool = False,
    precrash: str = "part563",
    recorder=None,
    engine: ReferenceEngine | None = None,
    lead_in_s: float | None = None,
    lateral: LateralEngine | None = None,
):
    """Run ``pulse`` through the reference engine with the EDR recording into ``store``.

    The stream is preceded by idle samples (the first sample repeated, which leaves the decision
    unchanged): by default as many as the recorder's pre-crash buffer needs (``history_s``: 5 s
    plus the -1 s point for Part 563, 20 s for the 2024 amendment) and ``EDR_LEAD_MARGIN_S``. Pass ``recorder`` and
    ``engine`` to record several events in one power cycle (the caller then flushes the
    recorder at its end); without them the end of the data powers the module down
    (``Recorder.flush``). Returns (recorder, engine, t0_index).
    """
    from .edr import Recorder

    sp = sample_for_module(pulse, cal)
    cx, cy = stream_of(sp)
    cu = upfront_of(sp)
    ic = to_int_calibration(cal, belted)
    eng = engine or ReferenceEngine(ic, upfront=cu is not None)
    us = cu if cu is not None else np.zeros(len(cx), dtype=np.int64)
    # the lateral module, stepped on the same samples, when the input has its sensors (a
    # power cycle that already runs one keeps it: the caller passes it back as ``lateral``)
    got = lateral_streams(sp)
    lat = lateral
    if lat is None and got is not None:
        lat = LateralEngine(to_lateral_int_calibration(cal), got[1])
    streams = got[0] if got is not None else {}
    # z, sat_left, sat_right, gyro, door_left, door_right (the lateral module's Y is the
    # central Y, below)
    lat_cols = [
        np.asarray(streams.get(c, np.zeros(len(cx))), np.int64).tolist()
        for c in LATERAL_CHANNELS[1:]
    ]
    rec = recorder or Recorder(store, cal, r160=r160, precrash=precrash)
    rec.vehicle_frame(eng.k, vehicle_signals(pulse, belted))
    if lead_in_s is None:
        lead_in_s = rec.history_s + EDR_LEAD_MARGIN_S
    lead = int(lead_in_s * ic.fs_hz)
    t0 = eng.k + lead + sp.t0_index
    ys = cy if cy is not None else np.zeros(len(cx), dtype=np.int64)
    ys_l, xs_l, us_l = ys.tolist(), cx.tolist(), us.tolist()

    def step(i: int, j: int | None = None) -> None:
        """Sample ``i`` to the frontal engine, ``j`` (default ``i``) to the lateral module."""
        eng.step(xs_l[i], ys_l[i], True, us_l[i], True)
        if lat is not None:
            j = i if j is None else j
            lz, ll, lr, lp, ldl, ldr = (col[j] for col in lat_cols)
            lat.step(ys_l[j], True, lz, True, ll, True, lr, True, lp, True, ldl, True, ldr, True)
        rec.sample(eng, lat)

    rec.roll_data(True)
    for _ in range(lead):
        step(0)
    for i in range(len(xs_l)):
        step(i)
    rec.roll_data(False)  # what follows is the module at rest, not the input's vehicle
    # the module keeps sampling after the data end, on the first sample: the vehicle at rest
    # again. Never the last one held: a record ending on 3 g of ringing (NHTSA 10146 cut at
    # 100 ms, helper 29) held for 0.4 s added 12 km/h the test does not have, latched an x
    # stuck fault and started a second event; a side pulse's satellite still at a few g did
    # the same. A record that ends mid-crash is refused before (``acu run --edr-out``).
    for _ in range(int(EDR_TAIL_S * ic.fs_hz)):
        step(0)
    if recorder is None:
        # the end of the data is the module's power-down (its own recorder: no later event can
        # follow): a record still taking roll points keeps what it has, as the node's does
        rec.flush()
    return rec, eng, t0
