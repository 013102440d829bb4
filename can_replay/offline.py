"""Driving the module without a bus: a pulse's frames fed one by one to a node that is not
started (the calling thread owns it), with receive timestamps from the schedule, and a bus stub
that keeps what the module sends. Deterministic: the tests and `tools/hostile.py` use it to put
forged, repeated or late frames exactly where they want them."""

from __future__ import annotations

from dataclasses import dataclass

import can

from firmware_model.runner import sample_for_module, stream_of, upfront_of
from sensing.library import library_pulse
from sensing.pulse import Pulse

from . import codec
from .node import FirmwareNode
from .replayer import sample_schedule
from .session import coded_vehicle_signals, lateral_of, with_vehicle_frames


class CollectBus:
    """The module's side of the bus: everything the node sends is kept, in order."""

    def __init__(self) -> None:
        self.sent: list[can.Message] = []

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent.append(msg)

    def lateral_deploys(self) -> list[dict]:
        """ACU_DEPLOY_LAT frames as signals (without the E2E alive counter and CRC)."""
        out = []
        for m in self.sent:
            if m.arbitration_id == codec.ID_DEPLOY_LAT:
                d = codec.decode_message(codec.ID_DEPLOY_LAT, bytes(m.data))
                out.append({k: v for k, v in d.items() if k not in ("AliveCounter", "CRC")})
        return out

    def deploys(self) -> list[dict]:
        """Deploy frames as signals, without the E2E alive counter and CRC (which count every
        frame the module sent, status frames included)."""
        out = []
        for m in self.sent:
            if m.arbitration_id == codec.ID_DEPLOY:
                d = codec.decode_message(codec.ID_DEPLOY, bytes(m.data))
                out.append({k: v for k, v in d.items() if k not in ("AliveCounter", "CRC")})
        return out


@dataclass
class Stream:
    msgs: list[can.Message]  # with timestamps = due time in s
    t0: int  # sample index of the crash's time zero
    fs_hz: float
    n_samples: int


def stream(
    name: str,
    cal,
    lead_in_ms: float = 0.0,
    vehicle: bool = True,
    upfront: bool = True,
    pulse: Pulse | None = None,
    lateral: bool = True,
    belted: bool = False,
    **kw,
) -> Stream:
    """A library pulse's frames (or ``pulse``'s) as the replayer would send them, stamped with
    their due time. ``upfront``: with its satellite's UFS frames, when the pulse has a
    satellite channel and ``vehicle`` (the coding that fits it rides on the VEHICLE_STATE
    frames: a stream without them is central frames only, and runs central-only). ``lateral``
    likewise: the LAT_SAMPLE frames and their coding, when the pulse has side satellites or a
    gyro. ``belted``: the driver's belt the VEHICLE_STATE frames carry."""
    p = pulse or library_pulse(name)
    sp = sample_for_module(p, cal)
    cx, cy = stream_of(sp)
    cu = upfront_of(sp) if upfront and vehicle else None
    lat = lateral_of(sp) if lateral and vehicle else None
    lead = int(round(lead_in_ms * sp.fs_hz / 1000))
    sched = sample_schedule(
        cx,
        cy,
        sp.fs_hz,
        lead,
        1,
        None,
        sp.t0_index,
        cu=cu,
        lat=None if lat is None else lat[0],
        **kw,
    )
    if vehicle:
        coding = coded_vehicle_signals(p, belted, cu is not None, None if lat is None else lat[1])
        sched = with_vehicle_frames(sched, coding, sp.fs_hz)
    msgs = []
    for s in sched:
        m = s.msg
        m.timestamp = s.due_s
        msgs.append(m)
    return Stream(msgs, lead + sp.t0_index, sp.fs_hz, lead + len(cx))


def sample_msg(
    counter: int,
    x: int,
    y: int = 0,
    alive: int | None = None,
    ts: float = 0.0,
    extended: bool = False,
) -> can.Message:
    """One ACC_SAMPLE frame (a valid E2E CRC; the alive counter follows the sample counter)."""
    a = counter if alive is None else alive
    return can.Message(
        arbitration_id=codec.ID_SAMPLE,
        data=codec.encode_sample(counter, a, x, y),
        is_extended_id=extended,
        timestamp=ts,
    )


def feed(node: FirmwareNode, msgs) -> None:
    for m in msgs:
        node.on_message_received(m)
    node.flush()
