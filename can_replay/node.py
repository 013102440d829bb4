"""The emulated module as a CAN node: a python-can ``Listener`` fed by a ``Notifier`` thread,
and a client of the firmware model. It is not a bus subclass and does not know the transport.

Every sample frame is validated: ID, DLC, E2E CRC, alive counter (a repeat or a freeze marks
the data stale), sample-counter continuity (a gap becomes that many *missing* samples, a repeat
or an old counter is dropped and counted), range (counts outside the 12-bit code). The firmware
is fed strictly by sample counter, never by arrival time, so a replay from a file, the virtual
bus or vcan gives the same decision. Invalid or missing data reach the firmware as not-present
samples: it never fires on them, and its front end faults the channel after two missing
periods (``timeout``). The node sends the deploy frame from the receiving thread the moment the
firmware fires, and a status frame every ``status_every`` samples; decisions go to ``log`` as
JSON lines with the sample-time TTF and the wall-clock latency.
"""

from __future__ import annotations

import json
import threading
import time
from typing import IO

import can

from firmware_model.engine import ReferenceEngine
from firmware_model.intcal import IntCalibration, to_int_calibration
from sensing.calibration import Calibration

from .codec import (
    ID_DEPLOY,
    ID_DIAG_REQ,
    ID_DIAG_RESP,
    ID_SAMPLE,
    ID_SAMPLES_FD,
    ID_STATUS,
    ID_VEHICLE,
    decode_message,
    decode_sample,
    decode_samples_fd,
    encode_message,
)
from .errors import FrameError
from .stats import LatencyHistogram

STATE_SLEEP, STATE_AWAKE, STATE_DEPLOYED, STATE_FAULT = 0, 1, 2, 3
RECENT = 64  # a counter up to this far behind is a repeat or a late frame; further back, a restart


class FirmwareNode(can.Listener):
    def __init__(
        self,
        bus: can.BusABC,
        cal: Calibration | IntCalibration,
        belted: bool = False,
        status_every: int = 20,
        log: IO[str] | None = None,
        watch_timeouts: bool = False,
        recorder=None,
    ) -> None:
        self.bus = bus
        self.ic = cal if isinstance(cal, IntCalibration) else to_int_calibration(cal, belted)
        self.engine = ReferenceEngine(self.ic)
        self.status_every = status_every
        self.log = log
        self.watch_timeouts = watch_timeouts
        self.recorder = recorder
        self.period_s = 1.0 / self.ic.fs_hz
        self.lock = threading.Lock()
        self.expected_counter: int | None = None
        self.last_alive: int | None = None
        self.processed = 0  # sample and vehicle frames taken (flow control and settling read this)
        self.counts = {
            k: 0
            for k in (
                "frames_received",
                "samples_fed",
                "frames_lost",
                "crc_errors",
                "counter_errors",
                "dlc_errors",
                "range_errors",
                "repeated",
                "out_of_order",
                "foreign_ids",
                "bus_errors",
                "timeouts",
                "status_sent",
                "deploy_sent",
                "send_errors",
                "restarts",
            )
        }
        self.latency = LatencyHistogram()  # frame receive timestamp -> firmware step done
        self.deploy_latency_us: float | None = None
        self.deploy_events: list[dict] = []
        self.vehicle: dict = {}
        self.last_rx_wall: float | None = None
        self._alive_out = 0
        self._stages_sent = set()
        self.uds = None

    # ---- python-can Listener ---------------------------------------------------------------
    def on_message_received(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            self.counts["bus_errors"] += 1
            return
        aid = msg.arbitration_id
        if aid == ID_SAMPLE or aid == ID_SAMPLES_FD:
            self._on_samples(msg)
        elif aid == ID_VEHICLE:
            try:
                self.vehicle = decode_message(ID_VEHICLE, bytes(msg.data))
                if self.recorder is not None:
                    self.recorder.vehicle_frame(self.engine.k, self.vehicle)
            except FrameError as e:
                self._count_frame_error(e)
            self.processed += 1
        elif aid in (ID_DEPLOY, ID_STATUS, ID_DIAG_REQ, ID_DIAG_RESP):
            # our own kinds of frames from another node, and diagnostics (the ISO-TP stack has its
            # own listener on the same notifier)
            pass  # our own kind of frames from another node: not for us
        else:
            self.counts["foreign_ids"] += 1

    def on_error(self, exc: Exception) -> None:
        self.counts["bus_errors"] += 1

    def power_cycle(self) -> None:
        """ECUReset (hard): the firmware starts again from power-up; the EDR memory persists."""
        with self.lock:
            if self.recorder is not None:
                self.recorder.flush()
            self.engine.power_up()
            self.expected_counter = None
            self.last_alive = None
            self._stages_sent = set()
            self.deploy_events = []
            self.deploy_latency_us = None

    def stop(self) -> None:
        pass

    # ---- samples ---------------------------------------------------------------------------
    def _count_frame_error(self, e: FrameError) -> None:
        key = {"crc": "crc_errors", "dlc": "dlc_errors", "range": "range_errors"}.get(
            e.kind, "dlc_errors"
        )
        self.counts[key] += 1

    def _on_samples(self, msg: can.Message) -> None:
        self.counts["frames_received"] += 1
        now = time.time()
        if (
            self.watch_timeouts
            and self.last_rx_wall is not None
            and now - self.last_rx_wall > 2 * self.period_s
        ):
            self.counts["timeouts"] += 1
        self.last_rx_wall = now
        fd = msg.arbitration_id == ID_SAMPLES_FD
        try:
            frames = decode_samples_fd(bytes(msg.data)) if fd else [decode_sample(bytes(msg.data))]
        except FrameError as e:
            self._count_frame_error(e)
            self.processed += 1
            return
        first = frames[0]
        if self.expected_counter is None:
            self.expected_counter = first.counter
        gap = (first.counter - self.expected_counter) & 0xFFFF
        if gap >= 0x8000:  # behind what we already have
            behind = 0x10000 - gap
            if behind <= RECENT:  # a repeat or a late frame: its sample was already handled
                if gap == (-len(frames)) & 0xFFFF and self.last_alive == first.alive:
                    self.counts["repeated"] += 1
                else:
                    self.counts["out_of_order"] += 1
                self.processed += 1
                return
            # far behind: the sender restarted its counter; resynchronise (no samples were lost)
            self.counts["restarts"] += 1
            self.expected_counter = first.counter
            self.last_alive = None
        # E2E alive counter, once per frame: a repeat means the sender's data are stale;
        # a jump that the sample counter does not explain is a counter error
        stale = self.last_alive is not None and first.alive == self.last_alive
        if stale:
            self.counts["counter_errors"] += 1
        elif (
            self.last_alive is not None
            and not fd
            and ((first.alive - self.last_alive) & 0xF) != ((gap + 1) & 0xF)
        ):
            self.counts["counter_errors"] += 1
        self.last_alive = first.alive
        for f in frames:
            self._on_sample(f, msg.timestamp, stale)
        self.processed += 1

    def _on_sample(self, f, rx_timestamp: float, stale: bool) -> None:
        ic = self.ic
        gap = (f.counter - self.expected_counter) & 0xFFFF
        step = self.engine.step
        for _ in range(gap):  # lost samples reach the firmware as missing
            step(0, 0, False)
            self._after_step(rx_timestamp)
        self.counts["frames_lost"] += gap
        ok_range = ic.counts_min <= f.x <= ic.counts_max and ic.counts_min <= f.y <= ic.counts_max
        if not ok_range:
            self.counts["range_errors"] += 1
        step(f.x, f.y, ok_range and not stale)
        self.expected_counter = (f.counter + 1) & 0xFFFF
        self._after_step(rx_timestamp)
        self.latency.add((time.time() - rx_timestamp) * 1e6)

    def _after_step(self, rx_timestamp: float) -> None:
        eng = self.engine
        k = eng.k - 1
        self.counts["samples_fed"] += 1
        if self.recorder is not None:
            self.recorder.sample(eng)
        for stage, idx in (
            ("first", eng.fired_k),
            ("second", eng.second_k),
            ("pretensioner", eng.pret_k),
        ):
            if idx == k and stage not in self._stages_sent:
                self._send_deploy(stage, k, rx_timestamp)
        if k % self.status_every == 0:
            self._send_status(k)

    def _send_deploy(self, stage: str, k: int, rx_timestamp: float) -> None:
        eng = self.engine
        self._stages_sent.add(stage)
        ttf_wake_ms = 1000.0 * (k - eng.wake_k) / self.ic.fs_hz
        data = encode_message(
            ID_DEPLOY,
            self._next_alive(),
            Pretensioner=int(eng.pret_k >= 0),
            Stage1=int(eng.fired_k >= 0),
            Stage2=int(eng.second_k >= 0),
            DecisionSample=k & 0xFFFF,
            TtfWakeup=min(ttf_wake_ms, 32767.5),
            DeltaVAtFire=max(-327.68, min(327.67, round(self.ic.dv_kmh(eng.dv), 2))),
        )
        self._send(can.Message(arbitration_id=ID_DEPLOY, data=data, is_extended_id=False))
        sent = time.time()
        lat = (sent - rx_timestamp) * 1e6
        if stage == "first":
            self.deploy_latency_us = lat
        ev = {
            "event": "deploy",
            "stage": stage,
            "sample": k,
            "ttf_wakeup_ms": ttf_wake_ms,
            "wake_sample": eng.wake_k,
            "delta_v_kmh": round(self.ic.dv_kmh(eng.dv), 3),
            "latency_us": round(lat, 1),
        }
        self.deploy_events.append(ev)
        self.counts["deploy_sent"] += 1
        self._log(ev)

    def state(self) -> tuple[int, int]:
        eng = self.engine
        bits = 0
        fx = eng.fe_x.fault
        bits |= {"saturation": 1, "stuck": 2, "timeout": 4}.get(fx, 0)
        if eng.fe_y.fault:
            bits |= 8
        if self.counts["crc_errors"]:
            bits |= 16
        if self.counts["counter_errors"]:
            bits |= 32
        if self.counts["timeouts"]:
            bits |= 64
        if fx:
            st = STATE_FAULT
        elif eng.fired_k >= 0:
            st = STATE_DEPLOYED
        else:
            st = STATE_AWAKE if eng.awake else STATE_SLEEP
        return st, bits

    def _send_status(self, k: int) -> None:
        st, bits = self.state()
        lamp = int(bool(self.engine.fe_x.fault or self.engine.fe_y.fault))
        data = encode_message(
            ID_STATUS,
            self._next_alive(),
            State=st,
            FaultBits=bits,
            WarningLamp=lamp,
            LastSample=k & 0xFFFF,
            FramesLost=min(self.counts["frames_lost"], 0xFFFF),
        )
        self._send(can.Message(arbitration_id=ID_STATUS, data=data, is_extended_id=False))
        self.counts["status_sent"] += 1

    def _send(self, msg: can.Message) -> None:
        try:
            self.bus.send(msg)
        except can.CanError:
            self.counts["send_errors"] += 1

    def _next_alive(self) -> int:
        self._alive_out = (self._alive_out + 1) & 0xF
        return self._alive_out

    def _log(self, obj: dict) -> None:
        if self.log is not None:
            self.log.write(json.dumps(obj) + "\n")
            self.log.flush()

    # ---- reporting ---------------------------------------------------------------------------
    def result(self, t0_index: int = 0):
        return self.engine.result(t0_index)

    def can_stats(self) -> dict:
        out = dict(self.counts)
        out["decision_latency_us"] = self.latency.summary()
        out["deploy_latency_us"] = (
            None if self.deploy_latency_us is None else round(self.deploy_latency_us, 1)
        )
        return out
