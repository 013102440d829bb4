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
