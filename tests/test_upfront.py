"""The upfront satellite: its sensor model, the library's crush-zone pulses, the UFS path in the
float reference and both engines, its faults and the central-only fallback.

Limits restated here (sensing.sensor.UPFRONT_SENSOR, sensing.library):
* the satellite: +/-480 g, 10 bit (LSB 0.9375 g), 400 Hz anti-alias, the module's 2 kHz rate;
* the library's satellite is stopped by the obstacle when the crush reaches its depth
  (rigid frontal 0.10 m) and loses the body's velocity then, in a 6 ms half-sine;
* a satellite fault (saturation 4 samples on a rail, stuck 60 samples, 2 missing) latches and
  the module decides central-only; the UFS path never fires on a sample it does not trust.
"""

import json
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.engine import TRACE_FIELDS, ReferenceEngine
from firmware_model.fast import FastEngine
from firmware_model.intcal import to_int_calibration
from firmware_model.result import FirmwareResult
from firmware_model.runner import run_pulse, sample_for_module, stream_of, upfront_of
from sensing.analysis import summarise
from sensing.calibration import load_calibration
from sensing.discriminator import STAGES, discriminate_sampled
from sensing.kinematics import G0
from sensing.library import FRONT_RIGID, LIBRARY, library_pulse
from sensing.multimass_library import multimass_pulse
from sensing.sensor import UPFRONT_SENSOR, AccelerometerModel, central_only, sample

SAT_LSB_G = 0.9375  # 2 * 480 g / 1024
FS_HZ = 2000.0


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


def test_satellite_model_figures():
    assert UPFRONT_SENSOR.range_g == 480.0 and UPFRONT_SENSOR.bits == 10
    assert UPFRONT_SENSOR.lsb_g == SAT_LSB_G
    assert (UPFRONT_SENSOR.counts_min, UPFRONT_SENSOR.counts_max) == (-512, 511)


def test_sampling_splits_the_satellite_with_its_own_lsb_and_rails(cal):
    p = library_pulse("frontal-35mph")
    assert p.channel_names == ("x", "ufs")
    sp = sample_for_module(p, cal)
    assert sp.channel_names == ("x",) and sp.upfront is not None
    up = sp.upfront
    assert up.lsb_g == SAT_LSB_G and up.fs_hz == sp.fs_hz and up.t0_index == sp.t0_index
    assert up.n_samples == sp.n_samples
    # 1000 g into the satellite: clipped at its rail (511 counts), flagged
    big = p.with_accel(np.vstack([p.accel_g[0], np.full(p.n_samples, 1000.0)]))
    up = sample(big, AccelerometerModel(fs_hz=FS_HZ)).upfront
    assert up.counts.max() == 511 and up.clipped[0, -1]


def test_rigid_frontal_satellite_stops_at_its_depth():
    """Closed form: the satellite's velocity change is the body's velocity when the crush
    reaches 0.10 m; with little deceleration before, it is close to the impact speed, and
    the stop happens near depth / v0 after contact."""
    for mph in (16, 35):
        p = library_pulse(f"frontal-{mph}mph")
        u, x, t0, fs = p.channel("ufs"), p.x_g, p.t0_index, p.fs_hz
        v0 = p.meta.impact_speed_kmh / 3.6
        v_body = v0 - np.cumsum(x[t0:]) * G0 / fs
        crush = np.cumsum(v_body) / fs
        i = int(np.flatnonzero(crush >= FRONT_RIGID.ufs_depth_m)[0])
        # everything the satellite loses after the stop is the body's velocity there
        dv_stop = float(np.sum(u[t0 + i :]) * G0 / fs)
        assert dv_stop == pytest.approx(v_body[i], rel=0.05)
        # ringing during the crush is zero mean: depth / v0 to within 20 %
        assert i / fs == pytest.approx(FRONT_RIGID.ufs_depth_m / v0, rel=0.2)


def test_underride_never_reaches_the_satellite():
    """The trailer bed passes over the radiator support: the satellite only shakes with the
    body (1.5x its load), so its total velocity change is 1.5x the body's."""
    p = library_pulse("underride-35mph")
    u, x = p.channel("ufs"), p.x_g
    assert np.sum(u) == pytest.approx(1.5 * np.sum(x), rel=1e-9)


def test_misuse_at_the_module_or_door_never_reaches_the_satellite():
    for name in ("hammer", "door-slam"):
        assert not np.any(library_pulse(name).channel("ufs"))


def test_every_library_pulse_and_multimass_pulse_has_the_satellite():
    for name in LIBRARY:
        assert "ufs" in library_pulse(name).channel_names, name
    assert multimass_pulse("mm-midsize-30mph").channel_names == ("x", "ufs")


# ---- the path: float reference and integer engines ------------------------------------------


def test_ufs_path_fires_a_rigid_frontal_early_and_float_and_integer_agree(cal):
    p = library_pulse("frontal-35mph")
    sp = sample_for_module(p, cal)
    d = discriminate_sampled(sp, cal)
    ref = run_pulse(p, cal, engine="reference", sampled=sp)
    fast = run_pulse(p, cal, engine="fast", sampled=sp)
    assert ref.result == fast.result
    assert d.paths["ufs"] is not None and abs(d.paths["ufs"] - ref.result.paths["ufs"]) <= 1
    # the satellite decides before any central path here
    central = [v for k, v in ref.result.paths.items() if k != "ufs" and v is not None]
    assert ref.result.paths["ufs"] < min(central)
    assert ref.result.upfront == "healthy" and ref.result.sensing == "central + upfront"


def test_ufs_window_trace_is_the_satellites_delta_v(cal):
    """A second computation: the trace's window sum in km/h equals the satellite's corrected
    samples summed over the window (ufs.window_ms at 2 kHz) times LSB g0 / fs."""
    p = library_pulse("frontal-35mph")
    r = run_pulse(p, cal, engine="reference", trace=True)
    col = {f: r.trace[:, i] for i, f in enumerate(TRACE_FIELDS)}
    n = cal.samples(cal.ufs.window_ms)
    assert n == round(cal.ufs.window_ms * 2)
    a_u = col["a_u"]
    k = int(np.argmax(col["ufs"]))
    assert col["ufs"][k] == int(np.sum(a_u[k - n + 1 : k + 1]))
    kmh = col["ufs"][k] * r.int_calibration.kmh_per_ufs_sum
    assert kmh == pytest.approx(
        float(np.sum(a_u[k - n + 1 : k + 1])) * SAT_LSB_G / 256 * G0 / FS_HZ * 3.6
    )


def test_central_gate_stops_a_deer_on_the_front_end(cal):
    """The deer's local pulse reaches the satellite (20 km/h in 8 ms) while the body barely
    slows: the UFS path must not fire (central delta-V gate)."""
    p = library_pulse("deer")
    r = run_pulse(p, cal, engine="reference", trace=True)
    col = {f: r.trace[:, i] for i, f in enumerate(TRACE_FIELDS)}
    # the satellite's own window delta-V (the a_u column is recorded asleep too: the deer's
    # blow at the front end is over before the tunnel wakes the algorithm)
    n = cal.samples(cal.ufs.window_ms)
    window = np.convolve(col["a_u"], np.ones(n, dtype=np.int64))[: col["a_u"].size]
    assert window.max() * r.int_calibration.kmh_per_ufs_sum > 8.0
    assert r.result.paths["ufs"] is None and not r.result.deployed


def test_a_file_without_the_satellite_runs_central_only_and_says_so(cal):
    p = central_only(library_pulse("frontal-35mph"))
    r = run_pulse(p, cal)
    assert r.result.upfront == "not fitted" and r.result.paths["ufs"] is None
    assert r.result.sensing == "central-only (upfront not fitted)"
    assert r.to_json("fast")["sensing"] == "central-only (upfront not fitted)"
    assert not r.result.faults  # not fitted is not a fault


# ---- faults and the central-only fallback ----------------------------------------------------


def _run_both(ic, cx, cy, cu, upr):
    ref = ReferenceEngine(ic, trace=True)
    r1 = ref.run(cx, cy, counts_u=cu, u_present=upr)
    r2, tr = FastEngine(ic).run(cx, cy, trace=True, counts_u=cu, u_present=upr)
    assert r1 == r2
    assert np.array_equal(np.array(ref.trace, dtype=np.int64), tr)
    return r1, tr


@pytest.mark.parametrize("fault", ["timeout", "stuck", "saturation"])
def test_satellite_fault_falls_back_tocentral_only(cal, fault):
    p = library_pulse("frontal-35mph")
    sp = sample_for_module(p, cal)
    cx, cy = stream_of(sp)
    cu = upfront_of(sp).copy()
    upr = np.ones(cu.size, bool)
    k = sp.t0_index + 2  # before the satellite sees the stop (about 6 ms)
    if fault == "timeout":
        upr[k:] = False
    elif fault == "stuck":
        cu[k - 70 : k] = cu[k - 70]
        cu[k:] = 40  # a frozen code at 37 g while awake
    else:
        cu[k:] = 511
    ic = to_int_calibration(cal)
    r, tr = _run_both(ic, cx, cy, cu, upr)
    assert r.upfront == "faulted" and r.faults[0]["channel"] == "u"
    assert r.faults[0]["fault"] == fault
    assert r.sensing == "central-only (upfront faulted)"
    central = ReferenceEngine(ic).run(cx, cy)
    # never fired on the satellite after its fault: the fire is a central path's
    assert r.paths["ufs"] is None or r.paths["ufs"] < r.faults[0]["index"]
    assert r.fire_index in {k for name, k in r.paths.items() if name != "ufs"}
    if r.faults[0]["index"] <= central.fire_index:  # faulted in time: the central-only decision
        assert r.fire_index == central.fire_index
    else:
        # a stuck code takes 30 ms to be known: until then the satellite counts as healthy and
        # the STS path asks its rise, which here costs one sample
        assert fault == "stuck" and central.fire_index <= r.fire_index <= central.fire_index + 1
    col = {f: tr[:, i] for i, f in enumerate(TRACE_FIELDS)}
    after = np.arange(tr.shape[0]) >= r.faults[0]["index"]
    assert not np.any(col["c_ufs"][after]) and not np.any(col["u_valid"][after])


@settings(max_examples=40, deadline=None)
@given(
    start=st.integers(0, 60),
    length=st.integers(1, 200),
    mode=st.sampled_from(["missing", "rail_hi", "rail_lo", "frozen", "every_other"]),
)
def test_property_an_untrusted_satellite_sample_never_fires_the_path(start, length, mode):
    """Over the class of satellite failures: at every sample where the satellite is missing,
    on a rail or faulted, the UFS condition is false, and both engines agree bit for bit."""
    cal = load_calibration()
    sp = sample_for_module(library_pulse("frontal-30mph"), cal)
    cx, cy = stream_of(sp)
    cu = upfront_of(sp).copy()
    upr = np.ones(cu.size, bool)
    sl = slice(sp.t0_index + start, sp.t0_index + start + length)
    if mode == "missing":
        upr[sl] = False
    elif mode == "rail_hi":
        cu[sl] = 511
    elif mode == "rail_lo":
        cu[sl] = -512
    elif mode == "frozen":
        cu[sl] = cu[sl.start]
    else:
        upr[sl.start : sl.stop : 2] = False
    _, tr = _run_both(to_int_calibration(cal), cx, cy, cu, upr)
    col = {f: tr[:, i] for i, f in enumerate(TRACE_FIELDS)}
    assert not np.any(col["c_ufs"][col["u_valid"] == 0])


def test_central_only_fallback_fires_every_library_must_fire_by_rttf(cal):
    """The issue's fallback requirement, on the default library: with the satellite ignored,
    every must-fire case still fires by its RTTF (the central-only calibration)."""
    late = []
    for name, e in LIBRARY.items():
        if e.expected != "must-fire":
            continue
        p = e.pulse()
        r = run_pulse(central_only(p), cal)
        rttf = summarise(p)["rttf_ms"]
        if r.result.ttf_ms is None or r.result.ttf_ms > rttf:
            late.append((name, r.result.ttf_ms, rttf))
    assert not late, late


def test_ufs_disabled_in_the_calibration_iscentral_only(cal):
    off = replace(cal, ufs=replace(cal.ufs, enabled=False))
    p = library_pulse("frontal-35mph")
    a = run_pulse(p, off).result
    b = run_pulse(central_only(p), cal).result
    assert a.paths["ufs"] is None and a.fire_index == b.fire_index


def _central_csv(path, pulse, ufs_railed_from_ms: float | None = None) -> str:
    """The pulse's X channel as a CSV crash-test file, deceleration positive (the CSV reader's
    default polarity); ``ufs_railed_from_ms`` given: with its satellite channel, held at
    1,000 g (beyond its rail) from that time on."""
    x = pulse.accel_g[pulse.channel_names.index("x")]
    t = (np.arange(x.size) - pulse.t0_index) / pulse.fs_hz
    cols, head = [t, x], "time_s,accel_x_g"
    if ufs_railed_from_ms is not None:
        u = pulse.accel_g[pulse.channel_names.index("ufs")].copy()
        u[t * 1000.0 >= ufs_railed_from_ms] = 1000.0
        cols, head = [*cols, u], head + ",ufs"
    rows = [",".join(repr(float(v)) for v in row) for row in zip(*cols, strict=True)]
    path.write_text(head + "\n" + "\n".join(rows) + "\n")
    return str(path)


def test_a_central_only_fire_is_qualified_in_acu_run(tmp_path, capsys):
    """A file with only a central channel is decided by the fallback calibration, which fires
    the 8 mph multi-mass small car (a must-not-fire crash the module with its satellite keeps
    quiet): its DEPLOY carries a caution line. A fire with the satellite carries none, nor does
    a central-only no-fire."""
    from acu.cli import main

    mm8 = multimass_pulse("mm-small-car-8mph")
    assert main(["run", _central_csv(tmp_path / "mm8.csv", mm8)]) == 0
    out = capsys.readouterr().out
    assert ": DEPLOY (" in out and "sensing: central-only (upfront not fitted)" in out
    assert "caution: decided by the central-only fallback calibration" in out
    for args in (
        ["frontal-35mph"],
        ["mm-small-car-8mph"],
        [_central_csv(tmp_path / "f8.csv", library_pulse("frontal-8mph"))],
    ):
        assert main(["run", *args]) == 0
        assert "caution:" not in capsys.readouterr().out, args


def test_the_caution_follows_who_decided(tmp_path, capsys):
    """A satellite crushed after the fire (railed from 15 ms; the first stage at 8.5 ms) had
    judged: no caution, though the run ends "central-only (upfront faulted)". A satellite
    railed before contact: the fallback decided, the caution is printed."""
    from acu.cli import main
    from acu.commands.run import fallback_caveat

    f35 = library_pulse("frontal-35mph")
    for railed_ms, caution in ((15.0, False), (-50.0, True)):
        assert main(["run", _central_csv(tmp_path / "f.csv", f35, railed_ms)]) == 0
        out = capsys.readouterr().out
        assert "sensing: central-only (upfront faulted)" in out and ": DEPLOY (" in out
        assert ("caution:" in out) is caution, railed_ms
    # --json says it as a field: a script reads who decided without parsing the caution
    for railed_ms, decided in ((15.0, False), (-50.0, True)):
        assert main(["run", _central_csv(tmp_path / "f.csv", f35, railed_ms), "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert (out["deployed"], out["fallback_decided"]) == (True, decided), railed_ms
        assert bool(fallback_caveat(out)) is decided

    def result(fire, upfront, faults):
        return FirmwareResult(
            fs_hz=2000.0, t0_index=0, belted=False, fire_index=fire, wake_index=0,
            stages=dict.fromkeys(STAGES),
            paths={}, safing_index=None, events=[], faults=faults, upfront=upfront,
        )  # fmt: skip

    u_at = [{"channel": "u", "fault": "saturation", "index": 17}]
    assert result(17, "faulted", u_at).fallback_decided  # at the fire sample: the fallback's
    assert not result(16, "faulted", u_at).fallback_decided  # after the fire: it had judged
    assert not result(17, "faulted", [{**u_at[0], "channel": "x"}]).fallback_decided
    assert not result(None, "faulted", u_at).fallback_decided  # no fire, nothing decided
    assert not result(17, "healthy", []).fallback_decided
    assert result(17, "not fitted", []).fallback_decided
    assert result(17, "not fitted", []).to_json("p", None, "fast")["fallback_decided"] is True
    assert not fallback_caveat({"deployed": True})  # a remote node reports no sensing
