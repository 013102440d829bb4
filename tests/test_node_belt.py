"""The node's belt: the driver's belt on VEHICLE_STATE selects the thresholds when the node
takes its belt from the bus (``belted=None``, ``acu node``'s default), as a module reads its
buckle switch, taken before the first sample and fixed until power-up; a node with a fixed belt
says when the bus disagrees. Helper 28 found ``acu node`` running unbelted thresholds on a bus
that said buckled, the EDR recording "buckled": a decision and a record that disagree."""

import logging

import can
import pytest

from acu.cli import build_parser
from can_replay import codec
from can_replay.node import FirmwareNode
from can_replay.offline import CollectBus, feed, stream
from firmware_model.intcal import to_int_calibration
from firmware_model.runner import run_pulse
from sensing.calibration import load_calibration
from sensing.library import library_pulse

PULSE = "frontal-35mph"  # belted: the pretensioner fires too, and the first stage a sample later


@pytest.fixture(scope="module")
def cal():
    return load_calibration(None)


def _decision(res) -> dict:
    return res.to_json(PULSE, None, "reference")


@pytest.mark.parametrize("buckled", [False, True])
def test_the_bus_s_belt_selects_the_thresholds(cal, buckled):
    s = stream(PULSE, cal, belted=buckled)
    node = FirmwareNode(CollectBus(), cal, None)
    feed(node, s.msgs)
    want = run_pulse(library_pulse(PULSE), cal, belted=buckled).result
    assert node.ic.belted is buckled
    assert _decision(node.result(s.t0)) == _decision(want)
    assert node.counts["belt_refused"] == 0


def test_the_two_belts_decide_differently_here(cal):
    """Else the test above could not tell the belts apart."""
    a = run_pulse(library_pulse(PULSE), cal, belted=False).result
    b = run_pulse(library_pulse(PULSE), cal, belted=True).result
    assert _decision(a) != _decision(b)


def _vehicle(alive: int, **signals) -> can.Message:
    return can.Message(
        arbitration_id=codec.ID_VEHICLE,
        data=codec.encode_message(codec.ID_VEHICLE, alive, **signals),
        is_extended_id=False,
    )


def test_a_belt_change_under_a_running_algorithm_is_counted_and_kept(cal):
    s = stream(PULSE, cal, belted=False)
    msgs = list(s.msgs)
    # a buckle mid-stream (20 sample frames in: the start-up window confirmed, samples fed):
    # the unbelted table stays
    samples = [i for i, m in enumerate(msgs) if m.arbitration_id == codec.ID_SAMPLE]
    msgs.insert(samples[20], _vehicle(9, BeltDriver=1, UpfrontFitted=1))
    node = FirmwareNode(CollectBus(), cal, None)
    feed(node, msgs)
    assert node.counts["belt_refused"] >= 1 and not node.ic.belted
    want = run_pulse(library_pulse(PULSE), cal, belted=False).result
    assert _decision(node.result(s.t0)) == _decision(want)
    node.call(node.power_cycle)  # after power-up the belt is taken again
    feed(node, [_vehicle(10, BeltDriver=1)])
    assert node.ic.belted


def test_a_fixed_belt_is_kept_and_a_bus_that_disagrees_is_said(cal, caplog):
    s = stream(PULSE, cal, belted=True)
    node = FirmwareNode(CollectBus(), cal, False)
    with caplog.at_level(logging.WARNING, logger="can_replay.node"):
        feed(node, s.msgs)
    assert not node.ic.belted
    said = [r.getMessage() for r in caplog.records if "driver's belt" in r.getMessage()]
    assert said == [
        "VEHICLE_STATE says the driver's belt is buckled; the module's thresholds are fixed "
        "unbelted (the EDR records the bus's belt)"
    ]


def test_the_bus_s_belt_needs_both_tables(cal):
    with pytest.raises(ValueError, match="needs a Calibration"):
        FirmwareNode(CollectBus(), to_int_calibration(cal, False), None)


def test_acu_node_takes_the_bus_s_belt_unless_told():
    parse = build_parser().parse_args
    assert parse(["node"]).belted is None
    assert parse(["node", "--belted"]).belted is True
    assert parse(["node", "--unbelted"]).belted is False
    with pytest.raises(SystemExit):
        parse(["node", "--belted", "--unbelted"])
