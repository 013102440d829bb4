"""Where the upfront satellite judges (fitted, no latched fault, the UFS path on): its hit is
latched for ``ufs.hold_ms``, the MWA table is scaled by ``mwa_sat_scale`` and the
soft-then-stiff path asks its rise ``sts_rise_g``; without it the central-only calibration
decides (issue 15). Limits restated from the shipped calibration."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.engine import TRACE_FIELDS, ReferenceEngine
from firmware_model.fast import FastEngine
from firmware_model.intcal import to_int_calibration
from firmware_model.runner import run_pulse, stream_of, upfront_of
from sensing.calibration import load_calibration
from sensing.discriminator import discriminate_pulse, module_model
from sensing.filters import trailing_sum
from sensing.kinematics import G0
from sensing.library import library_pulse
from sensing.multimass_library import multimass_pulse
from sensing.sensor import central_only, sample

_CAL = load_calibration()
HOLD_MS = 15.0
WINDOW_MS = 2.5


def test_the_shipped_limits(cal):
    th = cal.unbelted
    assert cal.ufs.hold_ms == HOLD_MS and cal.ufs.window_ms == WINDOW_MS
    assert 1.0 < th.mwa_sat_scale <= 2.0  # SEARCH_BOUNDS: at most twice the fallback's table
    assert th.sts_rise_g > 0.0


def _first_hit_ms(p, cal) -> float:
    sp = sample(p, module_model(cal))
    u = sp.upfront.accel_g[0]
    w = trailing_sum(u, cal.samples(cal.ufs.window_ms)) * G0 / sp.fs_hz * 3.6
    k = int(np.flatnonzero(w >= cal.unbelted.ufs_dv_kmh)[0])
    return 1000.0 * (k - sp.t0_index) / sp.fs_hz


def test_a_hit_before_the_wake_up_is_held_until_the_body_confirms(cal):
    """The 16 mph large SUV: the crush zone stops before the body behind its mounts wakes the
    module; the latched hit fires the UFS path once the central delta-V confirms, where a hit
    held for one sample would wait for the satellite's second stop."""
    p = multimass_pulse("mm-large-suv-16mph")
    r = run_pulse(p, cal).result
    hit_ms = _first_hit_ms(p, cal)
    wake_ms = r.ms_from_t0(r.wake_index)
    assert hit_ms < wake_ms < hit_ms + HOLD_MS
    ufs_ms = r.ms_from_t0(r.paths["ufs"])
    assert wake_ms < ufs_ms < hit_ms + HOLD_MS
    one = replace(cal, ufs=replace(cal.ufs, hold_ms=0.5))
    r1 = run_pulse(p, one).result
    assert r1.paths["ufs"] is None or r1.paths["ufs"] > r.paths["ufs"]
    # the float reference agrees to a sample
    d = discriminate_pulse(p, cal)
    assert abs(d.paths["ufs"] - r.paths["ufs"]) <= 1


@pytest.mark.parametrize("name", ["mm-small-car-8mph", "mm-midsize-8mph", "mm-large-suv-8mph"])
def test_an_8_mph_barrier_ramp_is_the_satellites_to_judge(cal, name):
    """With the satellite judging, no path fires the 8 mph multi-mass barriers (the crush zone's
    window stays below the UFS threshold, the MWA table is doubled, the STS ramp is no step)."""
    p = multimass_pulse(name)
    r = run_pulse(p, cal).result
    assert not r.deployed, (name, r.paths)
    # judged by the satellite: no fault before the event was over (a crushed front end may read
    # a frozen code afterwards)
    assert r.upfront == "healthy" or r.faults[0]["index"] > r.events[0][0] + 100


def test_the_fallback_still_fires_a_ramp_the_satellite_would_judge(cal):
    """The central-only fallback, which must fire every must-fire case by RTTF, fires the 8 mph
    small car, a must-not-fire case: a known failure of the shipped fallback calibration, in
    ``docs/calibration.md`` (``tests/test_calibrate.py::KNOWN_FALLBACK_FIRES``)."""
    p = multimass_pulse("mm-small-car-8mph")
    r = run_pulse(central_only(p), cal).result
    assert r.deployed and r.sensing == "central-only (upfront not fitted)"


@pytest.mark.parametrize("name", ["underride-25mph", "underride-30mph", "underride-35mph"])
def test_an_underride_steps_and_the_sts_path_still_fires_it(cal, name):
    """The trailer bed passes over the satellite: the soft-then-stiff path decides, and its
    stiffening is a step well above the rise it is asked for."""
    p = library_pulse(name)
    r = run_pulse(p, cal, trace=True)
    res = r.result
    assert res.sensing == "central + upfront"
    assert res.paths["sts"] is not None and res.fire_index == res.paths["sts"]
    rise_g = r.trace[res.paths["sts"], TRACE_FIELDS.index("sts_rise")] * r.int_calibration.au_g
    assert rise_g >= cal.unbelted.sts_rise_g


def test_a_faulted_satellite_hands_the_ramp_back_to_the_central_paths(cal):
    """The same 8 mph small car with its satellite timing out before contact decides as the
    central-only module does (the fault is latched before the ramp)."""
    p = multimass_pulse("mm-small-car-8mph")
    sp = sample(p, module_model(cal))
    cx, cy = stream_of(sp)
    cu = upfront_of(sp)
    upr = np.ones(cu.size, bool)
    upr[: sp.t0_index] = False  # the satellite never answers: timeout fault in 1 ms
    ic = to_int_calibration(cal)
    r = ReferenceEngine(ic).run(cx, cy, counts_u=cu, u_present=upr)
    f = FastEngine(ic).run(cx, cy, counts_u=cu, u_present=upr)
    central = ReferenceEngine(ic).run(cx, cy)
    assert r == f
    assert r.upfront == "faulted" and central.deployed
    assert r.fire_index == central.fire_index


MISUSE = ("hammer", "curb-strike", "rough-road", "pothole", "undercarriage", "deer")


@settings(max_examples=40, deadline=None)
@given(
    name=st.sampled_from((*MISUSE, "frontal-8mph", "pole-8mph", "angular30-8mph")),
    lead=st.integers(0, 40),
    length=st.integers(1, 3),
    code=st.sampled_from([511, -512]),
)
def test_property_a_rail_glitch_on_the_satellite_is_never_a_hit(name, lead, length, code):
    """One to three satellite samples on a rail (clipped, too few for a saturation fault) at any
    time before the central gate opens: a window holding them is no hit, so no must-not-fire
    case deploys (review finding: two clipped samples at +511 are 16.9 km/h in the window, and
    a hit held for 15 ms fired the hammer). Both engines agree bit for bit."""
    cal = _CAL
    ic = to_int_calibration(cal)
    sp = sample(library_pulse(name), module_model(cal))
    cx, cy = stream_of(sp)
    cu = upfront_of(sp).copy()
    k0 = sp.t0_index + lead
    cu[k0 : k0 + length] = code
    ref = ReferenceEngine(ic, trace=True)
    r = ref.run(cx, cy, counts_u=cu)
    f, tr = FastEngine(ic).run(cx, cy, counts_u=cu, trace=True)
    assert r == f and np.array_equal(np.array(ref.trace, dtype=np.int64), tr)
    assert not r.deployed, (name, lead, length, code, r.paths)
    col = {n: tr[:, i] for i, n in enumerate(TRACE_FIELDS)}
    # the hold is never set from a window with an untrusted sample in it
    n = ic.ufs_n
    untrusted = np.convolve(col["u_valid"] == 0, np.ones(n, dtype=int))[: tr.shape[0]] > 0
    assert not np.any((col["ufs_hold"] == ic.ufs_hold_n) & untrusted)


def test_a_scale_that_overflows_the_mwa_product_is_refused():
    from firmware_model.errors import FirmwareConfigError
    from sensing.calibration import Module

    cal = _CAL
    small = replace(
        cal,
        module=Module(fs_hz=2000.0, range_g=10.0, bits=12),
        unbelted=replace(cal.unbelted, mwa_sat_scale=4.0),
    )
    with pytest.raises(FirmwareConfigError, match="mwa_sat_scale"):
        to_int_calibration(small)
