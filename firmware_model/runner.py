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

from .engine import ReferenceEngine
from .fast import FastEngine
from .intcal import IntCalibration, to_int_calibration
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

    def to_json(self, engine: str) -> dict:
        out = self.result.to_json(self.pulse.meta.name, self.rttf_ms, engine)
        out["expected"] = self.pulse.meta.expected
        out["source"] = self.pulse.meta.source
        return out


def sample_for_module(pulse: Pulse, cal: Calibration) -> SampledPulse:
    """What the module's ADC delivers for ``pulse``: library pulses and crash-test files alike go
    through the accelerometer model (a file's raw data, bias included: the firmware's offset
    tracker deals with it, as in the module)."""
    return sample(pulse, module_model(cal))


def stream_of(sp: SampledPulse) -> tuple[np.ndarray, np.ndarray | None]:
    cx = sp.counts[0]
    cy = sp.counts[sp.channel_names.index("y")] if "y" in sp.channel_names else None
    return cx, cy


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
    rttf = summarise(pulse)["rttf_ms"]
    return Run(pulse, sp, res, rttf, tr, ic)


TRACE_SUFFIXES = (".csv", ".mf4")


def write_trace(run: Run, path: str | Path, raw: bool = False) -> Path:
    """Every internal signal per sample, with time from the crash's time zero: CSV in physical
    units with a units row (``raw``: the integers), or MDF4 by the suffix (``trace``). Returns
    the path written (asammdf writes an ``.MF4`` name as ``.mf4``)."""
    from . import trace as tr

    suffix = Path(path).suffix.lower()
    if suffix == ".mf4":
        return tr.write_trace_mf4(
            run.trace,
            run.int_calibration,
            run.sampled.t0_index,
            path,
            comment=f"acu firmware trace of {run.pulse.meta.name}",
        )
    tr.write_trace_csv(run.trace, run.int_calibration, run.sampled.t0_index, path, raw=raw)
    return Path(path)


EDR_LEAD_MARGIN_S = 0.5  # beyond the recorder's own history need
EDR_TAIL_S = 0.4  # lets a capture started near the end of the data run its 300 ms


def vehicle_signals(pulse: Pulse, belted: bool) -> dict:
    """Pre-crash vehicle signals for a pulse that has none: cruising at the impact speed."""
    return {
        "VehicleSpeed": float(pulse.meta.impact_speed_kmh or 0.0),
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
):
    """Run ``pulse`` through the reference engine with the EDR recording into ``store``.

    The stream is preceded by idle samples (the first sample repeated, which leaves the decision
    unchanged): by default as many as the recorder's pre-crash buffer needs (``history_s``: 5 s
    plus the -1 s point for Part 563, 20 s for the 2024 amendment) and ``EDR_LEAD_MARGIN_S``. Pass ``recorder`` and
    ``engine`` to record several events in one power cycle. Returns (recorder, engine, t0_index).
    """
    from .edr import Recorder

    sp = sample_for_module(pulse, cal)
    cx, cy = stream_of(sp)
    cu = upfront_of(sp)
    ic = to_int_calibration(cal, belted)
    eng = engine or ReferenceEngine(ic, upfront=cu is not None)
    us = cu if cu is not None else np.zeros(len(cx), dtype=np.int64)
    rec = recorder or Recorder(store, cal, r160=r160, precrash=precrash)
    rec.vehicle_frame(eng.k, vehicle_signals(pulse, belted))
    if lead_in_s is None:
        lead_in_s = rec.history_s + EDR_LEAD_MARGIN_S
    lead = int(lead_in_s * ic.fs_hz)
    y0 = 0 if cy is None else int(cy[0])
    t0 = eng.k + lead + sp.t0_index
    for _ in range(lead):
        eng.step(int(cx[0]), y0, True, int(us[0]), True)
        rec.sample(eng)
    ys = cy if cy is not None else np.zeros(len(cx), dtype=np.int64)
    for x, y, u in zip(cx.tolist(), ys.tolist(), us.tolist(), strict=True):
        eng.step(x, y, True, u, True)
        rec.sample(eng)
    for _ in range(
        int(EDR_TAIL_S * ic.fs_hz)
    ):  # the module keeps sampling after the pulse data end
        eng.step(int(cx[-1]), int(ys[-1]), True, int(us[-1]), True)
        rec.sample(eng)
    return rec, eng, t0
