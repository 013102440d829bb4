"""Where a crash record starts: before time zero the vehicle is at rest, and the module, powered
long before the crash, takes its first sample as its zero-g offset.

Limits restated: a record that starts at time zero gets 20 ms of rest (0 g) before it
(``sensing.io.common.REST_LEAD_MS``, the library's lead-in); an X channel that averages
beyond +/-5 g over the 20 ms before time zero is refused
(``sensing.io.plausibility.REST_BIAS_G``)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from acu.cli import main
from firmware_model.runner import run_pulse
from sensing.calibration import load_calibration
from sensing.errors import PulsePlausibilityError
from sensing.io import load_pulse
from sensing.io.common import REST_LEAD_MS
from sensing.io.plausibility import REST_BIAS_G
from sensing.library import LEAD_IN_MS

FS = 10_000.0
CAL = load_calibration()


def _csv(path, t_s: np.ndarray, x_g: np.ndarray) -> str:
    rows = "\n".join(f"{a!r},{b!r}" for a, b in zip(t_s.tolist(), x_g.tolist(), strict=True))
    path.write_text("time_s,accel_x_g\n" + rows + "\n")
    return str(path)


def _square(level_g: float, length_ms: float, pre_ms: float, bias_g: float = 0.0):
    """A square crash pulse of ``level_g`` from time zero for ``length_ms``, the record starting
    ``pre_ms`` before time zero, every sample offset by ``bias_g`` (the sensor's offset)."""
    n_pre = int(round(pre_ms * FS / 1000.0))
    t = (np.arange(n_pre + int(0.15 * FS)) - n_pre) / FS
    x = np.where((t >= 0) & (t < length_ms / 1000.0), level_g, 0.0) + bias_g
    return t, x


def test_restated_limits():
    assert REST_LEAD_MS == 20.0 == LEAD_IN_MS
    assert REST_BIAS_G == 5.0


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(level_g=st.floats(2.0, 25.0), length_ms=st.floats(20.0, 100.0))  # RTTF >= 0
def test_property_a_record_from_time_zero_decides_as_the_crash_with_its_rest_before(
    tmp_path, level_g, length_ms
):
    """Without a pre-crash sample the module would take the crash's first sample for rest (a
    20 g square pulse from time zero read as 0 g: no fire). With the rest put before it, the
    record decides exactly as the same crash recorded with 20 ms of rest."""
    bare = load_pulse(_csv(tmp_path / "bare.csv", *_square(level_g, length_ms, 0.0)))
    rested = load_pulse(_csv(tmp_path / "rested.csv", *_square(level_g, length_ms, LEAD_IN_MS)))
    assert bare.t0_index == rested.t0_index == int(REST_LEAD_MS * FS / 1000.0)
    assert np.array_equal(bare.accel_g, rested.accel_g)
    assert any("the record starts at time zero" in n for n in bare.meta.notes)
    assert not any("the record starts at time zero" in n for n in rested.meta.notes)
    a, b = run_pulse(bare, CAL).result, run_pulse(rested, CAL).result
    assert (a.fire_index, a.paths, a.stages, a.wake_index) == (
        b.fire_index,
        b.paths,
        b.stages,
        b.wake_index,
    )


def test_a_square_pulse_from_time_zero_fires_and_says_how_it_was_read(tmp_path, capsys):
    f = _csv(tmp_path / "sq.csv", *_square(20.0, 100.0, 0.0))
    assert main(["run", f]) == 0
    out = capsys.readouterr().out
    assert ": DEPLOY (" in out
    assert "input: the record starts at time zero: 20 ms at rest (0 g) put before it" in out


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(bias_g=st.floats(-12.0, 12.0), pre_ms=st.floats(0.5, 40.0))
def test_property_a_record_not_at_rest_before_time_zero_is_refused(tmp_path, bias_g, pre_ms):
    """A channel offset within 5 g is the sensor's (removed as the pre-trigger bias, and the
    crash reads the same); beyond it the record is refused, naming the channel and its mean:
    before, the bias removal subtracted the crash and called the file's polarity wrong."""
    t, x = _square(20.0, 100.0, pre_ms, bias_g)
    n_pre = min(int(round(pre_ms * FS / 1000.0)), int(0.020 * FS))
    if n_pre < 1:
        return
    path = _csv(tmp_path / "b.csv", t, x)
    if abs(bias_g) > REST_BIAS_G + 1e-9:
        with pytest.raises(PulsePlausibilityError, match=r"x averages [+-]\d+\.\d g over the"):
            load_pulse(path)
        return
    p = load_pulse(path)
    assert run_pulse(p, CAL).result.deployed


def test_time_zero_after_contact_is_refused_not_called_a_polarity_error(tmp_path):
    t, x = _square(20.0, 100.0, 5.0)
    x[t < 0] = 20.0  # the crash began 5 ms before the file's time zero
    with pytest.raises(PulsePlausibilityError) as e:
        load_pulse(_csv(tmp_path / "late.csv", t, x))
    assert "x averages +20.0 g over the 5.0 ms before time zero: not a vehicle at rest" in str(
        e.value
    )
    assert "polarity" not in str(e.value)


# ---- a short pre-trigger: the CFC filter's start and the offset's estimate ----------------


@settings(max_examples=20, deadline=None)
@given(level_g=st.floats(5.0, 25.0), pre_ms=st.sampled_from([0.1, 0.3, 1.0, 5.0, 12.0]))
def test_property_a_short_pre_trigger_filters_as_the_whole_rest_would(level_g, pre_ms):
    """The CFC filter's odd-reflection start reflected the crash itself into a short
    pre-trigger: a noise-free square pulse with 0.1 ms before time zero had its RTTF 0.4 ms off
    the same pulse's with 20 ms. The pre-trigger is now made up to 20 ms of rest
    (``sensing.conditioning.FILTER_REST_MS``) before the filter: the RTTF is the same."""
    from sensing.analysis import summarise
    from sensing.conditioning import FILTER_REST_MS
    from sensing.pulse import Pulse, PulseMeta

    assert FILTER_REST_MS == 20.0

    def rttf(pre):
        t, x = _square(level_g, 120.0, pre)
        p = Pulse(x[None, :], FS, PulseMeta(name="square"), int(round(pre * FS / 1000.0)))
        return summarise(p)["rttf_ms"]

    # every record has 20 ms of made-up rest before it (the filter's start on a noisy first
    # sample), so the rest before the pulse is 20 ms + pre: the filter's start is 20 ms or more
    # away, 1e-5 ms of RTTF at most (it was 0.4 ms)
    assert rttf(pre_ms) == pytest.approx(rttf(20.0), abs=1e-4)


def _cut(p, pre_ms: float, start: int | None = None):
    """``p`` with ``pre_ms`` of pre-trigger data (taken from ``start`` samples into the
    record's pre-trigger: another noise realisation), then its data from time zero."""
    from dataclasses import replace

    n = int(round(pre_ms * p.fs_hz / 1000.0))
    s = p.t0_index - n if start is None else start
    pre = p.accel_g[:, s : s + n]
    return replace(p, accel_g=np.hstack([pre, p.accel_g[:, p.t0_index :]]), t0_index=n)


def test_an_offset_from_a_short_pre_trigger_gives_an_rttf_range_and_says_so(nhtsa_dir):
    """A real record cut to 0.5 ms before time zero: its offset is the mean of 6 noisy samples,
    and its RTTF moved 1.7 ms (27.2 to 25.5 ms) without a word. The summary now gives the RTTF
    for the offset 3 standard errors either way (AR(1) effective samples), and a caution that
    `acu run` prints; the whole 20 ms window gives none."""
    from sensing.analysis import summarise

    p = load_pulse(str(nhtsa_dir / "v07292.145"))
    full = summarise(p)
    assert "rttf_range_ms" not in full and "rttf_note" not in full
    s = summarise(_cut(p, 0.5))
    lo, hi = s["rttf_range_ms"]
    assert lo <= s["rttf_ms"] <= hi and hi - lo > 1.0
    assert s["rttf_note"].startswith("caution: only 0.5 ms (6 samples) before time zero")
    assert f"{lo:.1f}-{hi:.1f} ms" in s["rttf_note"]
    # over other noise realisations of a 1 ms pre-trigger, the range holds the full-window RTTF
    # in most (the estimate is not a bound: 14 of 15 at the time of writing, kept at 12)
    held = 0
    for start in range(0, 150, 10):
        lo, hi = summarise(_cut(p, 1.0, start))["rttf_range_ms"]
        held += lo - 0.01 <= full["rttf_ms"] <= hi + 0.01
    assert held >= 12
    one = summarise(_cut(p, 0.08))
    assert one["rttf_range_ms"] is None and "cannot be told" in one["rttf_note"]


def test_acu_run_prints_the_caution_of_a_short_pre_trigger(tmp_path, capsys):
    t, x = _square(15.0, 120.0, 1.0)
    rng = np.random.default_rng(7)
    x = x + rng.normal(0.0, 0.8, x.size)  # a noisy sensor: the 10 samples' mean is uncertain
    assert main(["run", _csv(tmp_path / "short.csv", t, x)]) == 0
    out = capsys.readouterr().out
    assert "caution: only 1.0 ms (10 samples) before time zero" in out


def test_the_rttf_range_of_a_known_offset_error_is_its_closed_form():
    """A constant offset error e over a constant deceleration A: the free flight is
    (A + e) t^2 / 2, so the 127 mm point is at sqrt(2 d / (A + e)): the range's ends are the
    closed form's at e = -/+ 3 standard errors (pure white noise, r = 0 by construction)."""
    from sensing.analysis import _rttf_range
    from sensing.conditioning import RestedX

    fs, a_g = 10_000.0, 10.0
    a = RestedX(np.full(int(0.2 * fs), a_g), fs, n_before=0, own_from=0)
    se = 0.1
    rttf0 = np.sqrt(2 * 0.127 / (a_g * 9.80665)) - 0.030
    lo, hi = _rttf_range(a, rttf0, 1.0, 10, se)["rttf_range_ms"]
    for end, e in ((lo, 3 * se), (hi, -3 * se)):
        closed = 1000.0 * (np.sqrt(2 * 0.127 / ((a_g + e) * 9.80665)) - 0.030)
        assert end == pytest.approx(closed, abs=0.01)  # the sampled integral's error


# ---- the module powered long before the record starts ------------------------------------


def test_a_record_at_rest_from_its_first_sample_is_fed_as_it_is():
    from sensing.library import library_pulse
    from sensing.sensor import powered_at_rest

    p = library_pulse("frontal-30mph")
    assert powered_at_rest(p) is p
    t, x = _square(15.0, 60.0, 20.0, bias_g=0.7)  # a constant offset is its own rest
    from sensing.pulse import Pulse, PulseMeta

    q = Pulse(x[None, :], FS, PulseMeta(name="biased"), int(round(0.020 * FS)))
    assert powered_at_rest(q) is q


def test_the_module_powers_up_on_the_rest_level_not_on_a_noisy_first_sample(tmp_path):
    """A noisy record's first sample had been the module's zero-g offset: a +3 g spike there
    shifted every corrected sample by 3 g. The module is fed 20 ms of the record's rest level
    first (``sensing.sensor.POWERED_REST_MS``), and decides as on the record without the
    spike; the float reference never read the first sample."""
    from sensing.sensor import POWERED_REST_MS, REST_WINDOW_MS

    assert POWERED_REST_MS == 20.0 == REST_WINDOW_MS
    t, x = _square(9.0, 100.0, 20.0)
    rng = np.random.default_rng(3)
    x = x + rng.normal(0.0, 0.2, x.size)
    spiked = x.copy()
    spiked[0] += 3.0
    a = run_pulse(load_pulse(_csv(tmp_path / "a.csv", t, x)), CAL, engine="reference").result
    b = run_pulse(load_pulse(_csv(tmp_path / "b.csv", t, spiked)), CAL, engine="reference").result
    assert a.deployed and (b.ttf_ms, b.stages) == (a.ttf_ms, a.stages)


def test_the_edr_lateral_delta_v_of_7292_is_the_record_s(nhtsa_dir, tmp_path):
    """7292's Y reads +1.66 g at its first sample, 0.0 g on average before time zero: taken
    for the offset, the EDR's lateral delta-V drifted to -35 km/h at 300 ms; the record's own
    (pre-trigger mean removed, from the module's wake-up) peaks near -23 km/h (helper 32)."""
    from firmware_model.edr import EdrStore

    img = tmp_path / "e.img"
    path = str(nhtsa_dir / "v07292.145")
    assert main(["run", path, "--channel", "146", "--edr-out", str(img)]) == 0
    (r,) = EdrStore(img).records()
    assert -25.0 < r.max_dv_lat_dkmh / 10.0 < -20.0
    assert 58.0 < r.max_dv_long_dkmh / 10.0 < 64.0  # 61.3 by the record's own integral
