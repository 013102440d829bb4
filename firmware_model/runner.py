"""Run a pulse through the sensor model and a firmware engine: the one call the CLI, the CAN
node's tests and the matrix share."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sensing.analysis import summarise
from sensing.calibration import Calibration
from sensing.discriminator import module_model
from sensing.pulse import Pulse
from sensing.sensor import SampledPulse, sample

from .engine import TRACE_FIELDS, ReferenceEngine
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
    tr = None
    if engine == "reference":
        eng = ReferenceEngine(ic, trace=trace)
        res = eng.run(cx, cy, t0_index=sp.t0_index)
        if trace:
            tr = np.array(eng.trace, dtype=np.int64)
    else:
        out = FastEngine(ic).run(cx, cy, t0_index=sp.t0_index, trace=trace)
        res, tr = out if trace else (out, None)
    rttf = summarise(pulse)["rttf_ms"]
    return Run(pulse, sp, res, rttf, tr, ic)


def write_trace_csv(run: Run, path: str | Path) -> None:
    """Every internal signal per sample, plus time from the crash's time zero and from wake-up."""
    tr = run.trace
    fs = run.result.fs_hz
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_ms", *TRACE_FIELDS])
        for row in tr:
            w.writerow(
                [f"{1000.0 * (row[0] - run.sampled.t0_index) / fs:.1f}", *(int(v) for v in row)]
            )
