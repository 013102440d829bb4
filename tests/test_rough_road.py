"""The soft-then-stiff path's rough-road gate.

The library's rough road (band-limited 5-150 Hz vibration, 4 g rms) is one 1 s draw; other
draws of the same model fired the default module by the STS path: ten 20 s draws all fired,
0.09-6.1 s in, and ``acu sweep`` (which now draws the vibration anew) fired it in 49 of 200. Its
swings met the plateau level (1.6 g over 11 ms) and the stiff level (7.6 g) with 0.5-1.8 km/h of
delta-V, where the crashes STS decides cross with 1.6-4 km/h; the guard read less than on them.
What differs is what came before: the library crashes come out of rest. STS now does not decide an event
that began with the corrected sample swinging about its own slow mean (``sensing.stiffening``,
``firmware_model.paths.sts``). Limits restated here: EMAs of 2**-6 (32 ms) and 2**-7 (64 ms) at
2 kHz, 1 g of activity at the wake-up.

A rough road that starts at full strength out of rest still fired in its first awake stretch,
before the activity had built up (seed 7 of the 20 s draws, 92 ms in; 7 of 200 sweep draws).
A test of the event itself holds most of it (sts 1.3): a delta-V since the wake-up short of
half its absolute integral (a crash decelerates one way: 0.86 of it or more on every library
crash STS decides). Of 1500 half-second draws 61 fired with the satellite before, 6 now (seeds
308, 446, 451, 852, 955, 1437), 11 central-only; README, Known limits. A second test (X at or
below -2 g in the 32 ms before the wake-up) held all but 2 central-only, and also real crashes
that a tap or a push from behind, or a first-contact ring that starts negative, precedes
(16-36 ms late: helper 42); it is not kept, and the last tests here hold that it is not.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

import sensing.library as lib
from firmware_model.engine import ReferenceEngine
from firmware_model.fast import FastEngine
from firmware_model.intcal import to_int_calibration
from firmware_model.runner import sample_for_module, stream_of, upfront_of
from sensing.discriminator import discriminate_sampled
from sensing.library import LIBRARY
from sensing.pulse import Pulse, PulseMeta
from sensing.stiffening import rough_activity

SLOW_SHIFT_2KHZ, ACTIVITY_SHIFT_2KHZ = 6, 7
LIMIT_G = 1.0
ROUGH_RMS_G = 4.0  # the library's rough road (sensing.library.abuse_pulse)
ONE_SIDED = 0.5  # delta-V since the wake-up / its absolute integral, at least


@pytest.fixture(scope="module")
def ic(cal):
    return to_int_calibration(cal)


def _rough(seed: int, seconds: float, rms_g: float = ROUGH_RMS_G, fs: float = 10_000.0) -> Pulse:
    """The library's rough-road model, longer: its vibration at the tunnel and the satellite."""
    rng = np.random.default_rng(seed)
    sos = signal.butter(2, [5.0, 150.0], btype="band", fs=fs, output="sos")
    a = signal.sosfilt(sos, rng.normal(size=int(seconds * fs)))
    a *= rms_g / np.std(a)
    accel, t0, names = lib._frame(a, fs, lib.LEAD_IN_MS, upfront=lib.UFS_RING_GAIN * a)
    return Pulse(accel, fs, PulseMeta(name=f"rough road {seed}"), t0_index=t0, channel_names=names)


def test_the_limits_as_stated(ic):
    assert (ic.sts_rough_slow_shift, ic.sts_rough_shift) == (SLOW_SHIFT_2KHZ, ACTIVITY_SHIFT_2KHZ)
    assert ic.sts_rough_limit_q8 == round(LIMIT_G / (ic.lsb_g / 256)) << 8


@pytest.mark.parametrize("satellite", [True, False])
def test_twenty_seconds_of_rough_road_never_fire(cal, ic, satellite):
    """Ten 20 s draws all fired (0.09-6.1 s in); with the activity gate one (seed 7, 92 ms in,
    inside the first awake stretch); now none."""
    fired = {}
    for seed in range(10):
        sp = sample_for_module(_rough(seed, 20.0), cal)
        cx, cy = stream_of(sp)
        r = FastEngine(ic).run(cx, cy, counts_u=upfront_of(sp) if satellite else None)
        if r.fire_index is not None:
            fired[seed] = (r.fire_index - sp.t0_index) / ic.fs_hz
    assert fired == {}


@pytest.mark.parametrize("satellite", [True, False])
def test_a_rough_road_that_starts_at_full_strength_out_of_rest_does_not_fire(cal, ic, satellite):
    """The first 200 half-second draws, each starting out of rest at 4 g rms: none fires (before
    the one-sided test 11 of them fired with the satellite; of 1500 draws 61 then, 6 now, 11
    central-only, none of them among these 200)."""
    fired = []
    for seed in range(200):
        sp = sample_for_module(_rough(seed, 0.5), cal)
        cx, cy = stream_of(sp)
        r = FastEngine(ic).run(cx, cy, counts_u=upfront_of(sp) if satellite else None)
        if r.fire_index is not None:
            fired.append(seed)
    assert fired == []


def test_seed_7_is_held_by_its_velocity_swinging_back(cal, ic):
    """Seed 7 fired 65 ms after its wake-up, its delta-V since then 0.16 of its absolute
    integral: the one-sided test holds it, and says so in the trace."""
    from firmware_model.engine import TRACE_FIELDS
    from sensing.stiffening import HELD_SWUNG_BACK

    sp = sample_for_module(_rough(7, 20.0), cal)
    cx, cy = stream_of(sp)
    assert FastEngine(ic).run(cx, cy).fire_index is None
    eng = ReferenceEngine(ic, trace=True)
    assert eng.run(cx, cy).fire_index is None
    held = {row[TRACE_FIELDS.index("sts_held")] for row in eng.trace}
    assert HELD_SWUNG_BACK in held


def test_the_sts_path_is_what_the_gate_holds(cal, ic):
    """Seed 3 fired by STS 0.4 s in (central-only); the gate holds it: every other path alone
    never fired on these draws."""
    sp = sample_for_module(_rough(3, 2.0), cal)
    cx, cy = stream_of(sp)
    r = FastEngine(ic).run(cx, cy)
    assert r.fire_index is None and r.paths["sts"] is None


@settings(max_examples=6)
@given(seed=st.integers(0, 2**16), satellite=st.booleans())
def test_property_both_engines_and_the_float_reference_agree_on_rough_road(
    cal, ic, seed, satellite
):
    """The gate in the reference and fast engines bit for bit, and (with the satellite, the
    record as sampled) in the float reference to the sample, on 3 s of rough road."""
    sp = sample_for_module(_rough(seed, 3.0), cal)
    cx, cy = stream_of(sp)
    u = upfront_of(sp) if satellite else None
    ref = ReferenceEngine(ic).run(cx, cy, counts_u=u)
    assert ref == FastEngine(ic).run(cx, cy, counts_u=u)
    if satellite:  # the float reference decides the record as sampled (its satellite included)
        assert discriminate_sampled(sp, cal).fire_index == ref.fire_index


def test_the_crashes_it_decides_start_from_rest(cal, ic):
    """Every library must-fire crash that the STS path decides (the central-only module's), and
    with 0.3 g rms of sensor noise (the sweep's most): the activity at its wake-up is a quarter
    of the limit or less, and its delta-V at the decision is 0.85 of its absolute integral or
    more (ONE_SIDED asked): the gate holds none of them."""
    from sensing.discriminator import module_model
    from sensing.sensor import sample

    worst_act, least_one_sided, decided = 0.0, 1.0, 0
    g = ic.lsb_g / 256
    for e in LIBRARY.values():
        if e.expected != "must-fire":
            continue
        p = e.pulse()
        for sp in (
            sample_for_module(p, cal),
            sample(p, module_model(cal, noise_g_rms=0.3), rng=np.random.default_rng(1)),
        ):
            cx, cy = stream_of(sp)
            eng = ReferenceEngine(ic, trace=True)
            r = eng.run(cx, cy)
            if r.fire_index is None:
                continue
            worst_act = max(worst_act, eng.sts.activity_at_wake / 256 * g)
            k_sts, w = r.paths["sts"], r.wake_index
            if k_sts is None:
                continue
            decided += 1
            a = np.array([row[2] for row in eng.trace], dtype=float)
            since = a[w : k_sts + 1]
            least_one_sided = min(least_one_sided, since.sum() / np.abs(since).sum())
    assert decided >= 10
    assert 0.0 < worst_act <= LIMIT_G / 4
    assert least_one_sided >= 0.85 > ONE_SIDED


def test_the_float_activity_is_the_integer_one(cal, ic):
    """``sensing.stiffening.rough_activity`` against the firmware's Q8 recursion, sample by
    sample, on a rough road and a crash (within 1 %, the Q8 rounding)."""
    for p in (_rough(2, 1.0, fs=2000.0), LIBRARY["pole-20mph"].pulse()):
        sp = sample_for_module(p, cal)
        cx, _ = stream_of(sp)
        eng = ReferenceEngine(ic, trace=True)
        eng.run(cx)
        a_au = np.array([row[2] for row in eng.trace])
        acts = []
        float_act = rough_activity(a_au * ic.lsb_g / 256, ic.fs_hz)
        # the integer recursion, restated
        slow = act = 0
        for a in a_au:
            a8 = int(a) << 8
            slow += (a8 - slow + 32) >> SLOW_SHIFT_2KHZ
            act += (abs(a8 - slow) - act + 64) >> ACTIVITY_SHIFT_2KHZ
            acts.append(act / 256 * ic.lsb_g / 256)
        acts = np.array(acts)
        assert acts[-1] == pytest.approx(eng.sts.activity_q8 / 256 * ic.lsb_g / 256)
        big = acts > 0.05
        assert np.allclose(float_act[big], acts[big], rtol=0.01, atol=0.002)


def test_the_traces_say_why_the_gate_holds(cal, ic):
    """``sts_held`` (sensing.stiffening.HELD_*): the integer trace's code is the float
    reference's at every sample both are awake, on rough road and the frontal library; on the
    library's rough road both reasons show, on a crash STS decides none before its fire."""
    from firmware_model.engine import TRACE_FIELDS
    from sensing.stiffening import HELD_ACTIVITY, HELD_SWUNG_BACK

    col, awake = TRACE_FIELDS.index("sts_held"), TRACE_FIELDS.index("awake")
    pulses = [_rough(seed, 1.0) for seed in range(4)]
    pulses += [e.pulse() for e in LIBRARY.values() if not e.kind.startswith(("side", "roll"))]
    seen: dict[str, set[int]] = {}
    for p in pulses:
        sp = sample_for_module(p, cal)
        cx, cy = stream_of(sp)
        eng = ReferenceEngine(ic, trace=True)
        r = eng.run(cx, cy, counts_u=upfront_of(sp))
        tr = np.array(eng.trace)
        d = discriminate_sampled(sp, cal)
        both = (tr[:, awake] > 0) & (d.traces["awake"] > 0)
        assert np.array_equal(tr[both, col], d.traces["sts_held"][both]), p.meta.name
        seen[p.meta.name] = set(tr[both, col].astype(int).tolist())
        if r.paths["sts"] is not None:
            assert not tr[r.wake_index : r.paths["sts"] + 1, col].any(), p.meta.name
    assert {HELD_ACTIVITY, HELD_SWUNG_BACK} <= set().union(
        *(v for k, v in seen.items() if k.startswith("rough"))
    )


# the library's must-fire crashes the STS path decides (central-only, or first with the
# satellite): pole, underride, 40 % offset and car-to-car (test_the_crashes_it_decides_...)
STS_CRASHES = (
    "pole-20mph", "pole-25mph", "pole-30mph", "underride-20mph", "underride-25mph",
    "underride-30mph", "underride-35mph", "odb40-25mph", "odb40-35mph", "odb40-40mph",
    "car-to-car-30mph", "car-to-car-40mph", "car-to-car-50mph",
)  # fmt: skip


@settings(max_examples=40, deadline=None)
@given(
    name=st.sampled_from(STS_CRASHES),
    noise_g=st.floats(0.0, 0.3),
    gain=st.floats(0.95, 1.05),
    offset_g=st.floats(-0.5, 0.5),
    seed=st.integers(0, 2**16),
    satellite=st.booleans(),
)
def test_property_the_gate_never_holds_a_crash_it_decides_before_its_fire(
    cal, ic, name, noise_g, gain, offset_g, seed, satellite
):
    """Over the sweep's sensor class (noise to 0.3 g rms, gain +/-5 %, offset +/-0.5 g): on a
    library crash STS decides, the trace's ``sts_held`` is 0 from the wake-up to the fire."""
    from firmware_model.engine import TRACE_FIELDS
    from sensing.discriminator import module_model
    from sensing.sensor import sample

    model = module_model(cal, noise_g_rms=noise_g, gain=gain, offset_g=offset_g)
    sp = sample(LIBRARY[name].pulse(), model, rng=np.random.default_rng(seed))
    cx, cy = stream_of(sp)
    eng = ReferenceEngine(ic, trace=True)
    r = eng.run(cx, cy, counts_u=upfront_of(sp) if satellite else None)
    assert r.fire_index is not None, name
    held = np.array([row[TRACE_FIELDS.index("sts_held")] for row in eng.trace])
    assert not held[r.wake_index : r.fire_index + 1].any(), (name, r.wake_index, r.fire_index)


def _padded(name: str, lead_ms: float = 300.0) -> Pulse:
    p = LIBRARY[name].pulse()
    n = int(lead_ms * p.fs_hz / 1000)
    acc = np.hstack([np.zeros((p.accel_g.shape[0], n)), p.accel_g])
    return p.with_accel(acc, t0_index=p.t0_index + n)


def _half_sine(p: Pulse, start_s: float, width_s: float, peak_g: float) -> np.ndarray:
    t = (np.arange(p.accel_g.shape[1]) - p.t0_index) / p.fs_hz
    on = (t >= start_s) & (t < start_s + width_s)
    return np.where(on, peak_g * np.sin(np.pi * (t - start_s) / width_s), 0.0)


TAPPED = [
    ("underride-25mph", True), ("underride-30mph", True), ("underride-35mph", True),
    ("odb40-25mph", False), ("pole-20mph", False), ("pole-25mph", False),
]  # fmt: skip
# a push still on as the crash begins: its own tail since the wake-up delays the one-sided
# test (ms, measured): underride-35mph then fires 4.7 ms after its RTTF (README, Known limits)
PUSH_DELAY_MS = {"underride-35mph": 5.5, "odb40-25mph": 8.0}


def _sts_ms(cal, ic, p: Pulse, satellite: bool) -> float | None:
    sp = sample_for_module(p, cal)
    cx, cy = stream_of(sp)
    r = FastEngine(ic).run(cx, cy, counts_u=upfront_of(sp) if satellite else None)
    k = r.paths["sts"]
    return None if k is None else (k - sp.t0_index) * 1000 / ic.fs_hz


def _preceded(base: Pulse, x_g: np.ndarray) -> Pulse:
    acc = base.accel_g.copy()
    for ch in ("x", "ufs"):  # the satellite is pushed with the body
        if ch in base.channel_names:
            acc[list(base.channel_names).index(ch)] += x_g
    return base.with_accel(acc)


@pytest.mark.parametrize("name, satellite", TAPPED)
@pytest.mark.parametrize("before", ["tap", "push"])
def test_a_tap_or_a_push_from_behind_before_a_crash_does_not_hold_it(
    cal, ic, name, satellite, before
):
    """A crash preceded by a tap from behind (-3 g, 15 ms, ending 15 ms before first contact)
    or a push (-4 g over 80 ms, still on at contact: a chain collision), on X and the
    satellite: STS decides it when it does alone, but for the push's stated delays (helper 42:
    a test of a swing to -2 g before the wake-up made these 16-36 ms late; it is not kept)."""
    base = _padded(name)
    if before == "tap":
        x = _half_sine(base, -0.030, 0.015, -3.0)
    else:
        x = _half_sine(base, -0.060, 0.080, -4.0)
    alone = _sts_ms(cal, ic, base, satellite)
    preceded = _sts_ms(cal, ic, _preceded(base, x), satellite)
    assert alone is not None and preceded is not None
    delay = PUSH_DELAY_MS.get(name, 0.0) if before == "push" else 0.0
    assert preceded - alone == pytest.approx(delay), (alone, preceded)


@pytest.mark.parametrize("name, satellite", [("underride-35mph", True), ("odb40-25mph", False)])
def test_a_crash_on_a_moderately_rough_road_is_decided(cal, ic, name, satellite):
    """0.8 g rms of the rough road's vibration under the crash (an activity under the limit):
    STS decides it in every draw (10 seeds), by its RTTF."""
    from firmware_model.runner import frontal_rttf_ms

    base = _padded(name, 1000.0)
    rttf_ms = frontal_rttf_ms(LIBRARY[name].pulse())
    sos = signal.butter(2, [5.0, 150.0], btype="band", fs=base.fs_hz, output="sos")
    for seed in range(10):
        v = signal.sosfilt(sos, np.random.default_rng(seed).normal(size=base.accel_g.shape[1]))
        v *= 0.8 / np.std(v)
        acc = base.accel_g.copy()
        acc[list(base.channel_names).index("x")] += v
        if "ufs" in base.channel_names:
            acc[list(base.channel_names).index("ufs")] += lib.UFS_RING_GAIN * v
        sp = sample_for_module(base.with_accel(acc), cal)
        cx, cy = stream_of(sp)
        r = FastEngine(ic).run(cx, cy, counts_u=upfront_of(sp) if satellite else None)
        assert r.paths["sts"] is not None, seed
        assert (r.fire_index - sp.t0_index) * 1000 / ic.fs_hz <= rttf_ms, seed
