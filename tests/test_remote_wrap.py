"""A remote module's 16-bit sample fields (ACU_DEPLOY.DecisionSample, ACU_STATUS.LastSample)
read against the replay's unwrapped sample index.

Limits restated: both fields are the module's sample index & 0xFFFF; a status frame goes out
every 20 samples, so LastSample moves less than half the 16-bit range between two; a decision
lies within 32,767 samples (16 s at 2 kHz) of time zero."""

from __future__ import annotations

import can
import pytest
from hypothesis import given
from hypothesis import strategies as st

from can_replay import codec
from can_replay.session import RemoteWatcher, near_16bit, remote_decision, remote_processed

FS = 2000.0


@given(st.integers(0, 10_000_000), st.integers(-32767, 32767))
def test_property_a_16_bit_field_unwraps_next_to_its_reference(ref, offset):
    k = ref + offset
    if k < 0:
        return
    assert near_16bit(k & 0xFFFF, ref) == k


def _deploy(k: int) -> can.Message:
    data = codec.encode_message(
        codec.ID_DEPLOY, 0, Stage1=1, DecisionSample=k & 0xFFFF, TtfWakeup=33
    )
    return can.Message(arbitration_id=codec.ID_DEPLOY, data=data, is_extended_id=False)


def _status(alive: int, k: int) -> can.Message:
    data = codec.encode_status(alive, 1, 0, 0, k, 0)
    return can.Message(arbitration_id=codec.ID_STATUS, data=data, is_extended_id=False)


@given(st.integers(0, 600_000), st.integers(0, 400))
def test_property_the_remote_fire_time_is_from_time_zero_past_a_counter_wrap(lead_n, fire_n):
    """A lead-in of 34 s (68,000 samples) wrapped DecisionSample: `acu replay --no-node` said
    'first stage -32758.0 ms ... fired before time zero' where the module fired at 10.0 ms
    (helper 31)."""
    t0 = lead_n + 40
    w = RemoteWatcher()
    w.on_message_received(_deploy(t0 + fire_n))
    d = remote_decision(w, "p", 22.3, t0, FS)
    assert d["ttf_ms"] == 1000.0 * fire_n / FS


def test_the_remote_module_s_progress_unwraps_past_65536_samples():
    """The fast replay's flow control reads LastSample: wrapped, the module seemed to stop at
    65,535 and `--fast` failed with 'no module takes the frames' (helper 31)."""
    w = RemoteWatcher()
    assert remote_processed(w) == -1
    for i, k in enumerate(range(0, 140_000, 20)):
        w.on_message_received(_status(i, k))
        assert remote_processed(w) == k


@pytest.mark.parametrize(
    ("fs", "n", "ms"), [(4000.0, 33, 8.25), (3000.0, 25, 25 / 3), (2000.0, 17, 8.5)]
)
def test_the_deploy_frame_s_time_from_wake_up_is_exact_at_any_rate(fs, n, ms):
    """ACU_DEPLOY.TtfWakeup was ms in 0.5 ms steps: at 4 kHz a module that fired 8.25 ms after
    its wake-up sent 8.0 (helper 40). It counts samples, as DecisionSample does."""
    w = RemoteWatcher()
    data = codec.encode_message(codec.ID_DEPLOY, 0, Stage1=1, DecisionSample=100, TtfWakeup=n)
    w.on_message_received(
        can.Message(arbitration_id=codec.ID_DEPLOY, data=data, is_extended_id=False)
    )
    assert remote_decision(w, "p", None, 0, fs)["ttf_wakeup_ms"] == pytest.approx(ms, abs=1e-12)
