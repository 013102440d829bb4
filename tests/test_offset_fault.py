"""X's offset plausibility: an offset the tracker cannot follow is a fault, not a crash.

A +2 g step on X (a sensor whose zero moved) kept the algorithm waking every 150 ms for as long
as it lasted: every wake-up an EDR event of +21 km/h, each overwriting the oldest unlocked
record, no fault and the warning lamp off; a -2 g step (the tracker holds at or below minus the
wake level: a rear impact) likewise from the EDR's 0.8 km/h rule. The engines now keep the
corrected X's mean over about 4 s and latch the ``offset`` fault on X when it reaches 1 g before
a fire (``firmware_model.intcal``); the EDR starts no event from an offset or stuck X.

Limits restated here (a changed rule must fail): the mean's time constant 2**13 samples at
2 kHz (4.1 s), the limit 1 g; no crash reaches it (its delta-V over the time constant).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.edr import EdrStore
from firmware_model.edr.recorder import decode_fault_bits
from firmware_model.engine import ReferenceEngine
from firmware_model.fast import FastEngine
from firmware_model.intcal import to_int_calibration
from firmware_model.runner import record_pulse, sample_for_module, stream_of, upfront_of
from sensing.analysis import get_pulse, lateral_library_names
from sensing.library import LIBRARY
from sensing.pulse import Pulse, PulseMeta

MEAN_SHIFT_2KHZ = 13  # 2**13 samples = 4.096 s at 2 kHz
LIMIT_G = 1.0
WAKE_G = 1.637  # the shipped calibration's wake-up level (the tracker holds at or below minus it)


@pytest.fixture(scope="module")
def ic(cal):
    return to_int_calibration(cal)


def _counts(ic, g: np.ndarray) -> np.ndarray:
    return np.clip(np.round(g / ic.lsb_g), ic.counts_min, ic.counts_max).astype(np.int64)


def _step(ic, step_g: float, start_s: float, noise_g: float, seed: int, total_s: float):
    fs = ic.fs_hz
    n = int(total_s * fs)
    g = np.zeros(n)
    g[int(start_s * fs) :] = step_g
    g += noise_g * np.random.default_rng(seed).standard_normal(n)
    return _counts(ic, g), int(start_s * fs)


def _x_faults(result) -> list[dict]:
    return [f for f in result.faults if f["channel"] == "x"]


def test_the_limits_as_stated(ic):
    assert ic.fs_hz == 2000.0 and ic.x_mean_shift == MEAN_SHIFT_2KHZ
    assert ic.x_mean_limit_q8 == round(LIMIT_G / (ic.lsb_g / 256)) << 8
    assert ic.wake_au * ic.lsb_g / 256 == pytest.approx(WAKE_G, abs=1e-3)


@settings(max_examples=12)
@given(
    step_g=st.one_of(st.floats(2.0, 6.0), st.floats(-6.0, -2.0)),
    start_s=st.floats(0.05, 1.0),
    seed=st.integers(0, 2**16),
)
def test_property_an_offset_step_the_tracker_cannot_follow_latches_the_fault(
    ic, step_g, start_s, seed
):
    """A step beyond the wake level, noise-free (the tracker never runs on it): the offset
    fault within the mean's closed-form time to 1 g (tau ln(s / (s - 1))), a sample or two
    after it; never a fire; the fast engine the same result."""
    cx, k0 = _step(ic, step_g, start_s, 0.0, seed, start_s + 8.0)
    ref = ReferenceEngine(ic).run(cx)
    assert ref == FastEngine(ic).run(cx)
    assert ref.fire_index is None
    (f,) = _x_faults(ref)
    if step_g > 0 and f["fault"] == "stuck":
        # awake on a constant sample beyond the quiet level: the stuck test is first (30 ms)
        assert f["index"] - k0 <= ic.stuck_n + 1
        return
    assert f["fault"] == "offset"
    tau_s = (1 << MEAN_SHIFT_2KHZ) / ic.fs_hz
    s = abs(round(step_g / ic.lsb_g) * ic.lsb_g)  # the step as the ADC codes it
    expected_s = tau_s * math.log(s / (s - LIMIT_G))
    assert (f["index"] - k0) / ic.fs_hz == pytest.approx(expected_s, abs=0.01)


@settings(max_examples=8)
@given(
    step_g=st.one_of(st.floats(2.5, 6.0), st.floats(-6.0, -3.0)),
    noise_g=st.floats(0.05, 0.5),
    seed=st.integers(0, 2**16),
)
def test_property_with_noise_the_fault_still_latches_and_nothing_fires(ic, step_g, noise_g, seed):
    """With noise (no stuck test): the offset fault within 1.5 times the closed form plus
    0.3 s (noise keeps the algorithm asleep for a sample now and then, and the tracker moves
    there), never a fire, the fast engine the same result."""
    cx, k0 = _step(ic, step_g, 0.5, noise_g, seed, 9.0)
    ref = ReferenceEngine(ic).run(cx)
    assert ref == FastEngine(ic).run(cx)
    assert ref.fire_index is None
    (f,) = _x_faults(ref)
    assert f["fault"] == "offset"
    tau_s = (1 << MEAN_SHIFT_2KHZ) / ic.fs_hz
    s = abs(step_g)
    assert (f["index"] - k0) / ic.fs_hz <= 1.5 * tau_s * math.log(s / (s - LIMIT_G)) + 0.3


def test_no_library_crash_or_abuse_pulse_latches_it(cal, ic):
    """Every pulse of the frontal, side and rollover libraries through the frontal engine:
    no offset fault (a crash's mean over 4 s is its delta-V over 4 s)."""
    names = [*LIBRARY, *lateral_library_names()]
    hit = []
    for name in names:
        sp = sample_for_module(get_pulse(name), cal)
        cx, cy = stream_of(sp)
        r = ReferenceEngine(ic).run(cx, cy, counts_u=upfront_of(sp))
        hit += [(name, f) for f in _x_faults(r) if f["fault"] == "offset"]
    assert len(names) > 90 and hit == []


@pytest.mark.parametrize("dv_kmh", [60.0, 100.0])
def test_a_severe_rear_impact_does_not_latch_it(ic, dv_kmh):
    """A rear impact never fires the frontal module and is held by the tracker: a 100 km/h
    one, 80 ms of half-sine, reaches -0.69 g of mean (its delta-V over 4.1 s), not -1 g."""
    fs, dur = ic.fs_hz, 0.08
    t = np.arange(int(6 * fs)) / fs - 0.5
    peak_g = -(dv_kmh / 3.6) * math.pi / (2 * dur) / 9.80665
    g = np.where((t >= 0) & (t < dur), peak_g * np.sin(np.pi * t / dur), 0.0)
    r = ReferenceEngine(ic).run(_counts(ic, g))
    assert r.fire_index is None and _x_faults(r) == []


def test_twenty_seconds_of_vibration_do_not_latch_it(ic):
    """Band-limited (5-150 Hz) vibration of 2 g rms for 20 s keeps the algorithm awake, timing
    out and waking again, for as long as it lasts: its mean is 0, so no offset fault (and, at
    2 g rms, no fire)."""
    from scipy import signal

    fs = ic.fs_hz
    sos = signal.butter(2, [5.0, 150.0], btype="band", fs=fs, output="sos")
    a = signal.sosfilt(sos, np.random.default_rng(7).normal(size=int(20 * fs)))
    r = ReferenceEngine(ic).run(_counts(ic, a * 2.0 / np.std(a)))
    assert len(r.events) > 10 and r.fire_index is None and _x_faults(r) == []


def test_the_status_and_the_edr_name_it(cal, ic, tmp_path):
    """FaultBits 0-2 hold the X fault as a code: 3 is the offset fault (saturation 1, stuck 2,
    timeout 4 as before); the EDR reads them back by name, and after the fault no event starts
    from X (a 2 g step with noise recorded one every 300 ms for as long as it lasted)."""
    assert decode_fault_bits(3) == ["x offset"]
    assert [decode_fault_bits(b) for b in (1, 2, 4)] == [
        ["x saturation"],
        ["x stuck"],
        ["x timeout"],
    ]
    assert decode_fault_bits(3 | 8) == ["x offset", "y fault"]
    fs = 10_000.0
    n = int(8 * fs)
    g = np.zeros(n)
    g[int(0.5 * fs) :] = 2.0
    g += 0.3 * np.random.default_rng(1).standard_normal(n)
    p = Pulse(accel_g=g[None, :], fs_hz=fs, meta=PulseMeta(name="x offset step"), t0_index=0)
    store = EdrStore(tmp_path / "edr.img", fsync=False)
    rec, eng, t0 = record_pulse(p, cal, store)
    (f,) = eng.result().faults
    assert f["fault"] == "offset" and eng.fired_k < 0
    assert rec.event_starts and max(rec.event_starts) < f["index"]  # none after the fault
    records = store.records()
    assert records and all(r.wake_sample < f["index"] for r in records)
    # its first 2.9 s: an event every 300 ms (the 5.6 s after the fault added ~19 more)
    assert store.header().events_seen <= 12


def test_the_node_says_it(cal):
    from can_replay.node import STATE_FAULT, FirmwareNode
    from can_replay.offline import CollectBus

    node = FirmwareNode(CollectBus(), cal)
    node.engine.fe_x.latch("offset", 0)
    state, bits = node.state()
    assert state == STATE_FAULT and bits & 7 == 3
