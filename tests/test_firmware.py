"""The firmware model: integer-only, equivalent to the float reference, bit-identical engines."""

import ast
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from acu.cli import main
from firmware_model.engine import TRACE_FIELDS, ReferenceEngine
from firmware_model.fast import FastEngine
from firmware_model.intcal import to_int_calibration
from firmware_model.runner import run_pulse, sample_for_module, upfront_of
from sensing import library_pulse, load_pulse
from sensing.calibration import load_calibration
from sensing.discriminator import discriminate_sampled
from sensing.library import LIBRARY

ROOT = Path(__file__).resolve().parents[1]
PER_SAMPLE_MODULES = [
    "engine.py",
    "frontend.py",
    "fixedpoint.py",
    *(f"paths/{p.name}" for p in (ROOT / "firmware_model/paths").glob("*.py")),
    "lateral/engine.py",
]


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


@pytest.fixture(scope="module")
def sampled(cal):
    return {name: sample_for_module(e.pulse(), cal) for name, e in LIBRARY.items()}


def _streams(sp):
    cy = sp.counts[1] if sp.counts.shape[0] > 1 else None
    return sp.counts[0], cy


# ---- no floating point in the per-sample path -------------------------------------------------


@pytest.mark.parametrize("rel", PER_SAMPLE_MODULES)
def test_static_scan_no_float_in_per_sample_modules(rel):
    tree = ast.parse((ROOT / "firmware_model" / rel).read_text())
    for node in ast.walk(tree):
        assert not (isinstance(node, ast.Constant) and isinstance(node.value, float)), (
            f"{rel}:{node.lineno} float literal"
        )
        assert not (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div)), (
            f"{rel}:{node.lineno} true division"
        )
        assert not isinstance(node, ast.AugAssign) or not isinstance(node.op, ast.Div), (
            f"{rel}:{node.lineno}"
        )
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            assert node.func.id not in ("float", "round"), f"{rel}:{node.lineno} {node.func.id}()"
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id == "math"
        ):
            assert node.attr == "isqrt", f"{rel}:{node.lineno} math.{node.attr}"


def test_static_scan_fast_engine_step_has_no_float():
    tree = ast.parse((ROOT / "firmware_model/fast.py").read_text())
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "run_stream")
    for node in ast.walk(fn):
        assert not (isinstance(node, ast.Constant) and isinstance(node.value, float)), node.lineno
        assert not (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div)), node.lineno


def _assert_all_int(obj, where):
    for name, v in vars(obj).items():
        if isinstance(v, bool | int | str) or v is None:
            continue
        if isinstance(v, np.ndarray):  # a buffer or table of the 64-bit MAC
            assert v.dtype == np.int64, f"{where}.{name} is {v.dtype}"
            continue
        if isinstance(v, list | tuple) or hasattr(v, "maxlen"):
            for item in v:
                if hasattr(item, "__dict__"):
                    continue  # a path object: checked on its own
                if isinstance(item, list | tuple):
                    assert all(isinstance(x, int) for x in item), f"{where}.{name}"
                else:
                    assert isinstance(item, int), f"{where}.{name} holds {type(item).__name__}"
            continue
        if hasattr(v, "__dict__") and not callable(v):
            continue
        raise AssertionError(f"{where}.{name} is {type(v).__name__}")


def test_every_state_field_is_an_integer_after_every_step(cal, sampled):
    eng = ReferenceEngine(cal)
    cx, cy = _streams(sampled["angular30-30mph"])
    for k in range(len(cx)):
        eng.step(int(cx[k]), int(cy[k]) if cy is not None else 0, True)
        if k % 7 == 0 or k < 120:
            for obj in (
                eng,
                eng.fe_x,
                eng.fe_y,
                eng.mwa,
                eng.red,
                eng.few,
                eng.bit,
                eng.sts,
                eng.guard,
                eng.safing,
            ):
                _assert_all_int(obj, type(obj).__name__)
            assert all(isinstance(v, int) for v in eng.few.coeffs)


# ---- equivalence to the float reference ------------------------------------------------------

# quantisation bounds of the integer metrics against the float ones (awake, occupant travel < 1 m)
BOUNDS = {
    "dv_kmh": 0.01,
    "mwa_g": 0.002,
    "bit_kmh": 0.01,
    "guard_excess_g": 0.02,
    "prd_kw_per_kg_s": 1.2,  # depends on the window (sine-table rounding): 0.56 at 35, 1.07 at 29
    "red_j_per_kg": 0.05,
    "sts_plateau_g": 0.001,
    "sts_short_g": 0.001,
    "sts_rise_g": 0.002,
    "ufs_dv_kmh": 0.01,
}


def _metric_errors(d, trace, ic):
    col = {f: trace[:, i] for i, f in enumerate(TRACE_FIELDS)}
    aw = (col["awake"] > 0) & (d.traces["awake"] > 0) & (d.traces["d_mm"] < 1000)
    scale = {
        "dv_kmh": ("dv", ic.u_dv_mps * 3.6),
        "mwa_g": ("mwa", ic.au_g),
        "bit_kmh": ("bit", ic.u_dv_mps * 3.6),
        "guard_excess_g": ("guard_excess", ic.au_g),
        "prd_kw_per_kg_s": ("prd", (ic.au_g * 9.80665) ** 2 / 1000),
        "red_j_per_kg": ("red", (ic.u_dv_mps * 1024) ** 2),
        "sts_plateau_g": ("sts_plateau", ic.au_g),
        "sts_short_g": ("sts_short", ic.au_g),
        "sts_rise_g": ("sts_rise", ic.au_g),
        "ufs_dv_kmh": ("ufs", ic.kmh_per_ufs_sum),
    }
    out = {}
    for k, (c, s) in scale.items():
        m = aw & np.isfinite(d.traces[k])  # no upfront channel: its trace is NaN, not compared
        out[k] = float(np.max(np.abs(col[c][m] * s - d.traces[k][m]), initial=0.0))
    return out


def _equivalent(cal, sp, name):
    d = discriminate_sampled(sp, cal)
    eng = ReferenceEngine(cal, trace=True)
    r = eng.run(*_streams(sp), t0_index=sp.t0_index, counts_u=upfront_of(sp))
    assert d.deployed == r.deployed, name
    for st_name in d.stages:
        a, b = d.stages[st_name], r.stages[st_name]
        assert (a is None) == (b is None), (name, st_name)
        assert a is None or abs(a - b) <= 1, (name, st_name, a, b)
    errs = _metric_errors(d, np.array(eng.trace), eng.ic)
    for k, bound in BOUNDS.items():
        assert errs[k] <= bound, (name, k, errs[k])


def test_equivalence_on_the_whole_library(cal, sampled):
    for name, sp in sampled.items():
        _equivalent(cal, sp, name)


def test_equivalence_on_nhtsa_channels(cal, nhtsa_dir):
    for f in ("v10146.093", "v10146.094", "v07292.145", "v07292.271"):
        p = load_pulse(nhtsa_dir / f)
        _equivalent(cal, sample_for_module(p, cal), f)


# ---- bit-identical fast engine ---------------------------------------------------------------


def _same(ic, cx, cy=None, present=None, cu=None, u_present=None):
    ref = ReferenceEngine(ic, trace=True)
    r1 = ref.run(cx, cy, present, counts_u=cu, u_present=u_present)
    r2, tr = FastEngine(ic).run(cx, cy, present, trace=True, counts_u=cu, u_present=u_present)
    t1 = np.array(ref.trace, dtype=np.int64).reshape(-1, len(TRACE_FIELDS))
    # untraced, the reference skips what cannot decide (the FEW fit below its gate): the same
    # result
    r0 = ReferenceEngine(ic).run(cx, cy, present, counts_u=cu, u_present=u_present)
    return r0 == r1 == r2 and np.array_equal(t1, tr), t1, tr


def test_the_reference_engine_takes_lists_and_any_integer_array_alike(cal, sampled):
    sp = sampled["frontal-30mph"]
    cx, cy = _streams(sp)
    cu = upfront_of(sp)
    ic = to_int_calibration(cal)
    present = np.ones(cx.size, bool)
    present[40] = False  # one sample lost: no timeout fault
    want = ReferenceEngine(ic).run(cx, cy, present, counts_u=cu)
    assert want.deployed
    convs = (
        list,
        lambda v: np.asarray(v, np.int16),
        lambda v: np.asarray(v, np.int32),
        lambda v: np.asarray(v, np.float64),  # whole counts in floats
    )
    flags = ([int(v) for v in present], present.astype(np.int8), present)
    for conv, pr in zip(convs, (*flags, present), strict=True):
        got = ReferenceEngine(ic).run(
            conv(cx),
            None if cy is None else conv(cy),
            pr,
            counts_u=conv(cu),
        )
        assert got == want


def test_an_empty_stream_is_no_event_in_both_engines(cal):
    ic = to_int_calibration(cal)
    empty = np.zeros(0, np.int64)
    for run in (ReferenceEngine(ic).run, FastEngine(ic).run):
        r = run(empty, counts_u=empty)
        assert r.n_samples == 0 and not r.deployed and r.wake_index is None


def test_fast_engine_bit_identical_on_the_library(cal, sampled):
    for belted in (False, True):
        ic = to_int_calibration(cal, belted)
        for name, sp in sampled.items():
            ok, _, _ = _same(ic, *_streams(sp), cu=upfront_of(sp))
            assert ok, (name, belted)
            ok, _, _ = _same(ic, *_streams(sp))  # the central-only fallback
            assert ok, (name, belted, "central-only")


def test_one_lsb_of_one_threshold_is_detected(cal, sampled):
    """The comparison would fail if a single LSB differed: shift one table threshold by one AU
    in the fast engine only, and the traces differ."""
    ic = to_int_calibration(cal)
    from dataclasses import replace

    thr = list(ic.mwa_thr_au)
    thr[2] += 1
    ic2 = replace(ic, mwa_thr_au=tuple(thr))
    sp = sampled["frontal-30mph"]
    ref = ReferenceEngine(ic, trace=True)
    ref.run(*_streams(sp))
    _, tr = FastEngine(ic2).run(*_streams(sp), trace=True)
    assert not np.array_equal(np.array(ref.trace, dtype=np.int64), tr)
    # and the same perturbation in both engines agrees again
    assert _same(ic2, *_streams(sp))[0]


@st.composite
def pulses(draw):
    n = draw(st.integers(50, 900))
    fs = 2000.0
    t = np.arange(n) / fs
    x = np.zeros(n)
    for _ in range(draw(st.integers(0, 4))):
        t0 = draw(st.floats(0, n / fs))
        w = draw(st.floats(0.001, 0.1))
        amp = draw(st.floats(-60, 130))
        u = (t - t0) / w
        x += np.where((u >= 0) & (u <= 1), amp * np.sin(np.pi * np.clip(u, 0, 1)), 0)
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    x += draw(st.floats(-3, 3)) + rng.normal(0, draw(st.floats(0, 5)), n)
    counts = np.clip(np.round(x / (240 / 4096)), -2048, 2047).astype(np.int64)
    y = np.clip(np.round(rng.normal(0, 20, n)), -2048, 2047).astype(np.int64)
    present = rng.random(n) > draw(st.sampled_from([0.0, 0.0, 0.01, 0.2]))
    if draw(st.booleans()):
        k = draw(st.integers(0, n - 1))
        counts[k : k + draw(st.integers(1, 100))] = counts[k]  # stuck
    # the upfront satellite (10 bit, 0.9375 g LSB) or none: scaled central plus its own blow,
    # stuck, on a rail, or with its own gaps
    u = u_present = None
    if draw(st.booleans()):
        u = x * draw(st.floats(0.5, 3.0))
        k0 = draw(st.integers(0, n - 1))
        u[k0 : k0 + 12] += draw(st.floats(-100, 600))
        u = np.clip(np.round(u / 0.9375), -512, 511).astype(np.int64)
        if draw(st.booleans()):
            k = draw(st.integers(0, n - 1))
            u[k : k + draw(st.integers(1, 100))] = draw(st.sampled_from([u[k], 511, -512]))
        u_present = rng.random(n) > draw(st.sampled_from([0.0, 0.0, 0.05, 0.3]))
    return counts, y, present, u, u_present


@st.composite
def calibrations(draw, base):
    from dataclasses import replace

    th = base.unbelted
    f = lambda: draw(st.floats(0.5, 2.0))  # noqa: E731
    th = replace(
        th,
        mwa_table_g=tuple(min(40.0, max(0.5, v * f())) for v in th.mwa_table_g),
        red_e0_j_per_kg=min(50.0, th.red_e0_j_per_kg * f()),
        red_slope_g=min(40.0, th.red_slope_g * f()),
        few_prd_kw_per_kg_s=th.few_prd_kw_per_kg_s * f(),
        bit_bias_g=min(40.0, th.bit_bias_g * f()),
        bit_dv_kmh=min(40.0, th.bit_dv_kmh * f()),
        guard_base_g=th.guard_base_g * f(),
        sts_plateau_g=min(40.0, th.sts_plateau_g * f()),
        sts_stiff_g=min(40.0, max(0.5, th.sts_stiff_g * f())),
        sts_max_dv_kmh=th.sts_max_dv_kmh * f(),
        ufs_dv_kmh=min(200.0, th.ufs_dv_kmh * f()),
        ufs_min_dv_kmh=th.ufs_min_dv_kmh * f(),
        sts_rise_g=draw(st.sampled_from([0.0, 2.0, 4.0, 9.0])),
        mwa_sat_scale=draw(st.sampled_from([1.0, 1.3, 1.5, 2.0, 3.99])),
    )
    cal = replace(
        base,
        unbelted=th,
        belted=th,
        mwa=replace(base.mwa, window_ms=draw(st.sampled_from([1.0, 4.0, 10.0]))),
        few=replace(
            base.few,
            window_ms=draw(st.sampled_from([8.0, 17.0, 24.0])),
            n_terms=draw(st.integers(2, 5)),
            require_soft_then_stiff=draw(st.booleans()),
        ),
        wakeup=replace(base.wakeup, threshold_g=draw(st.floats(1.0, 6.0))),
        sts=replace(
            base.sts,
            window_ms=draw(st.sampled_from([0.5, 2.0, 4.0])),
            plateau_ms=draw(st.sampled_from([0.5, 4.0, 8.0, 12.0])),
            gap_ms=draw(st.sampled_from([0.0, 1.0, 3.0])),
            short_ms=draw(st.sampled_from([0.5, 1.5])),
        ),
        ufs=replace(
            base.ufs,
            enabled=draw(st.sampled_from([True, True, True, False])),
            window_ms=draw(st.sampled_from([0.5, 3.0, 5.0, 12.0])),
            hold_ms=draw(st.sampled_from([0.5, 2.0, 15.0, 40.0])),
        ),
    )
    return to_int_calibration(cal, draw(st.booleans()))


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data())
def test_property_fast_equals_reference(data):
    base = load_calibration()
    ic = data.draw(calibrations(base))
    cx, cy, present, cu, u_present = data.draw(pulses())
    ok, t1, t2 = _same(ic, cx, cy, present, cu, u_present)
    if not ok:
        diff = np.argwhere(t1 != t2)
        raise AssertionError(
            f"first difference at sample {diff[0][0]}, field {TRACE_FIELDS[diff[0][1]]}"
        )


# ---- faults: never fire on invalid data ------------------------------------------------------


def test_saturated_channel_is_flagged_and_never_fired_on(cal, sampled):
    cx, cy = _streams(sampled["frontal-35mph"])
    cx = cx.copy()
    cx[sampled["frontal-35mph"].t0_index + 4 :] = 2047  # open circuit to the positive rail
    r = FastEngine(to_int_calibration(cal)).run(cx, cy)
    assert not r.deployed and r.faults[0]["fault"] == "saturation"


def test_stuck_and_missing_samples(cal, sampled):
    sp = sampled["frontal-35mph"]
    cx, cy = _streams(sp)
    ic = to_int_calibration(cal)
    # a channel frozen at 2.3 g while awake: flagged after stuck_n samples (30 ms)
    stuck = np.concatenate([np.zeros(40, np.int64), np.full(200, 40, np.int64)])
    r = ReferenceEngine(ic).run(stuck)
    assert not r.deployed and r.faults[0]["fault"] == "stuck"
    assert r.faults[0]["index"] == 40 + ic.stuck_n
    present = np.ones(cx.size, bool)
    present[sp.t0_index + 5 : sp.t0_index + 8] = False
    r = ReferenceEngine(ic).run(cx, cy, present)
    assert not r.deployed and r.faults[0]["fault"] == "timeout"
    present = np.ones(cx.size, bool)
    present[sp.t0_index + 80] = False  # one lost sample after the decision: no fault
    assert ReferenceEngine(ic).run(cx, cy, present).deployed


def test_rounding_report_names_keys(cal):
    ic = to_int_calibration(cal)
    keys = {r.key for r in ic.rounding}
    assert "wakeup.threshold_g" in keys
    assert all(abs(r.relative_change) < 1e-3 for r in ic.rounding)


# ---- acu run ---------------------------------------------------------------------------------


def test_acu_run_both_engines_same_json(acu_json):
    for name in ("frontal-30mph", "frontal-8mph", "hammer", "door-slam", "deer", "pole-25mph"):
        a = acu_json("run", name, "--json", "--engine", "reference")
        b = acu_json("run", name, "--json", "--engine", "fast")
        assert a == b, name
        for key in (
            "pulse",
            "deployed",
            "ttf_ms",
            "ttf_wakeup_ms",
            "rttf_ms",
            "margin_ms",
            "stages",
            "paths",
            "safing",
            "faults",
        ):
            assert key in a


def test_acu_run_fires_30mph_before_rttf_and_not_8mph_or_abuse(acu_json):
    r = acu_json("run", "frontal-30mph", "--json")
    assert r["deployed"] and r["ttf_ms"] <= r["rttf_ms"] and r["margin_ms"] > 0
    assert r["ttf_wakeup_ms"] < r["ttf_ms"]
    assert not acu_json("run", "frontal-8mph", "--json")["deployed"]
    for name, e in LIBRARY.items():
        if e.kind.startswith("abuse/"):
            assert not acu_json("run", name, "--json")["deployed"], name


def test_acu_run_trace_csv(tmp_path, capsys):
    path = tmp_path / "t.csv"
    assert main(["run", "frontal-30mph", "--trace", str(path), "--engine", "reference"]) == 0
    lines = path.read_text().splitlines()
    assert lines[0].split(",")[1:] == list(TRACE_FIELDS)
    assert lines[1].split(",")[:4] == ["ms", "sample", "g", "g"]  # the units row
    assert (
        len(lines)
        == sample_for_module(library_pulse("frontal-30mph"), load_calibration()).n_samples + 2
    )


def test_run_pulse_belted_pretensioner(cal):
    r = run_pulse(library_pulse("frontal-35mph"), cal, belted=True)
    assert r.result.stages["pretensioner"] is not None


def _bad_inputs(ic):
    """(what, kwargs) that no engine may run: each a clear ValueError, never a result."""
    n = 200
    x = np.zeros(n, np.int64)
    return [
        ("a column of flags", dict(present=np.zeros((n, 1), bool))),  # each row "present"
        ("a short flag list", dict(present=[True])),
        ("short flags", dict(present=np.zeros(5, bool))),
        ("a short y", dict(counts_y=np.zeros(3, np.int64))),
        ("a 2-D x", dict(counts_x=x.reshape(n, 1))),
        ("x above its ADC", dict(counts_x=np.full(n, ic.counts_max + 1))),
        ("x below its ADC", dict(counts_x=np.full(n, ic.counts_min - (1 << 40)))),
        ("u above its ADC", dict(counts_u=np.full(n, ic.u_counts_max + 1))),
        ("a short u", dict(counts_u=np.zeros(n - 1, np.int64))),
    ]


def _frontal_runs(ic):
    """Each engine's run on a fresh engine (a reference engine runs once from power-up)."""
    return (
        lambda *a, **k: ReferenceEngine(ic).run(*a, **k),
        lambda *a, **k: FastEngine(ic).run(*a, **k),
        lambda *a, **k: _run_many(ic, *a, **k),
    )


def _run_many(ic, counts_x, counts_y=None, counts_u=None, **kw):
    assert not kw
    return FastEngine(ic).run_many([(counts_x, counts_y, counts_u)])[0]


@given(
    stream=st.sampled_from(["counts_x", "counts_y", "counts_u"]),
    k=st.integers(0, 199),
    value=st.one_of(
        st.floats(-2000.0, 2000.0).filter(lambda v: v != int(v)),
        st.sampled_from([float("nan"), float("inf"), -float("inf")]),
    ),
)
@settings(max_examples=60, deadline=None)
def test_a_code_that_is_no_integer_is_an_input_error_in_every_frontal_engine(cal, stream, k, value):
    """A g value (or m/s^2, or NaN) passed where ADC counts go: the engines truncated it to a
    code (0.37 g read as 0: a quiet stream, a silent no-fire); now an error naming the sample."""
    ic = to_int_calibration(cal)
    kw = {c: np.zeros(200) for c in ("counts_x", "counts_y", "counts_u")}
    kw[stream][k] = value
    for run in _frontal_runs(ic):
        with pytest.raises(ValueError, match=f"sample {k} is .*not an ADC code"):
            run(**kw)


def test_whole_float_codes_run_as_the_same_integers_in_every_frontal_engine(cal, sampled):
    """np.round's output (whole floats) is a code: the same result as the integers."""
    ic = to_int_calibration(cal)
    cx, cy = _streams(sampled["frontal-30mph"])
    for run in _frontal_runs(ic):
        want = run(np.asarray(cx, np.int64), counts_y=None if cy is None else np.asarray(cy))
        got = run(np.asarray(cx, float), counts_y=None if cy is None else np.asarray(cy, float))
        assert got == want and got.fire_index is not None


def test_run_many_checks_each_stream_on_its_own(cal):
    """Joined, a u of 660 beside an x of 640 and a u of 180 beside an x of 200 made one length:
    the second stream's samples shifted by 20 (a fire 20 samples off)."""
    ic = to_int_calibration(cal)
    z = np.zeros
    with pytest.raises(ValueError, match="stream 0: stream u has 660 samples, stream x 640"):
        FastEngine(ic).run_many(
            [(z(640, np.int64), None, z(660, np.int64)), (z(200, np.int64), None, z(180, np.int64))]
        )
    with pytest.raises(ValueError, match="stream 1 x is one-dimensional"):
        FastEngine(ic).run_many([(z(10, np.int64), None), (np.int64(3), None)])


@pytest.mark.parametrize(
    ("codes_x", "match"),
    [
        (np.zeros(200, bool), "booleans are not ADC codes"),  # flags in a codes argument
        (np.full(200, 2**64 - 1, np.uint64), "outside its ADC range"),  # wrapped to -1 before
        (np.array([2**70] * 200, object), "outside its ADC range"),
        (np.array([True] * 200, object), "not an ADC code"),
        (np.array(["1"] * 200), "not ADC codes"),
    ],
)
def test_codes_no_sensor_sends_are_refused_alike_in_every_frontal_engine(cal, codes_x, match):
    ic = to_int_calibration(cal)
    for run in _frontal_runs(ic):
        with pytest.raises(ValueError, match=match):
            run(codes_x)


def test_float16_and_float32_whole_codes_run_without_a_warning(cal, sampled):
    import warnings

    ic = to_int_calibration(cal)
    cx, _ = _streams(sampled["frontal-30mph"])
    want = ReferenceEngine(ic).run(np.asarray(cx, np.int64))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for dtype in (np.float16, np.float32):
            for run in _frontal_runs(ic):
                assert run(np.asarray(cx, dtype)) == want


@pytest.mark.parametrize("present", [np.full(200, 0.5), np.full(200, 2), np.array(["yes"] * 200)])
def test_presence_flags_that_are_no_flags_are_an_input_error_in_both_engines(cal, present):
    """0.5 or 2 is no presence flag: read as True it would count a missing sample present."""
    ic = to_int_calibration(cal)
    for run in (ReferenceEngine(ic).run, FastEngine(ic).run):
        with pytest.raises(ValueError, match="flags are True/False"):
            run(np.zeros(200, np.int64), present=present)


@pytest.mark.parametrize("i", range(9))
def test_a_malformed_stream_is_an_input_error_in_both_engines(cal, i):
    """The kernel read a short array past its end (garbage faults) and overflowed on codes no
    ADC can send; the reference counted a column's every row as present."""
    ic = to_int_calibration(cal)
    what, bad = _bad_inputs(ic)[i]
    kw = dict(counts_x=np.zeros(200, np.int64)) | bad
    cx = kw.pop("counts_x")
    for run in (ReferenceEngine(ic).run, FastEngine(ic).run):
        with pytest.raises(ValueError, match="one-dimensional|samples, stream x|ADC range"):
            run(cx, **kw)
