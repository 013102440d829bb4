"""The emulated module as a CAN node: a python-can ``Listener`` fed by a ``Notifier``, and a client
of the firmware model. It is not a bus subclass and does not know the transport.

**One owner of module state.** The engine, the recorder, the sequence state and the counters
belong to one thread, the module thread (``start()``). The notifier thread only queues frames
(``on_message_received``); UDS requests and power cycles are posted to the same queue
(``call``) and answered from it, so no request can land in the middle of a step and no lock is
needed. A node that was not started is driven synchronously by whoever calls it (unit tests,
tools that feed frames one by one): that caller is then the owner.

**Frame checks** are declared per frame in ``RX_CHECKS`` (ID, standard or extended, classic or
FD, length), as panda declares its receive checks: the node checks the ID, the frame format and
kind here, the frame's decoder its length (the declared one: ``tests/test_node_contract.py``
ties the two). Anything else is counted, never fed:
an extended (29-bit) frame whose ID happens to be 0x080 is not the standard frame 0x080.

**Sample-stream rules** (the firmware is fed strictly by sample counter, never by arrival time,
so a replay from a file, the virtual bus or vcan gives the same decision):

* *In sequence*: the frame whose counter is the next one expected. An unauthenticated frame is
  held until the next frame arrives (or the bus goes quiet for ``IDLE_FLUSH_S``, or ``stop()``)
  and only then fed: a second frame with the same counter and a different payload that arrives
  meanwhile is a *conflict*, and the sample is fed as invalid rather than on either payload.
  This costs one frame of wall-clock latency (0.5 ms classic, 7 ms FD at 14 samples a frame),
  never a sample of decision time. With a satellite fitted, a quiet bus does not feed a held
  frame whose satellite samples have not arrived: the next central frame does. Authenticated frames (SecOC, ``secoc``) are fed at once.
* *Repeat*: a counter already fed (up to ``RECENT`` back) with the same payload: counted
  (``repeated``), dropped. With a different payload: a *conflict* (``conflicts``): the next
  sample is fed as invalid, and a leaky bucket (+8 per conflict, -1 per sample fed, fault at 16)
  latches the ``stream`` fault, after which every sample is fed as invalid until power-up: a
  second sender that shadows the stream (one counter ahead, say) faults the module within three
  samples instead of hijacking it.
* *Jump*: any other counter (ahead, or further back than ``RECENT``) is a candidate, not
  history. A lone outlier is counted (``outliers``) and dropped the moment the stream goes on in
  sequence. A new position is taken only after ``CONFIRM`` consecutive consistent frames with no
  frame of the current stream between them:
  - ahead by G: the G samples were lost; they reach the firmware as missing (at most
    ``GAP_FEED_MAX`` of them: enough to latch the channel's timeout fault, not G samples of
    history), and ``frames_lost`` counts all G;
  - back to near 0 (counter < ``RESTART_MAX``) after a silence of at least the firmware's
    timeout (``missing_n`` sample periods, by receive timestamp): a sender restart
    (``restarts``); any other backward jump is refused (``restarts_refused``): an old recording
    replayed into a running stream is not a restart.
* *No sequence*: ``CONFIRM`` frames in a row none of which is in sequence or consistent with the
  one before (every other frame lost, say): the stream is taken where the last one is, the
  samples between lost (the channel's timeout fault latches); ``STREAK_FAULT`` frames in a row
  out of sequence latch the ``stream`` fault. A stream the node cannot follow is never ignored
  silently.
* *Start-up*: the first ``CONFIRM`` consistent frames after power-up define the stream and the
  firmware's sample index (= the sample counter). Two payloads for one counter among them make
  that sample invalid. A forged frame that precedes the legitimate first frame with the
  counter just before it cannot be told from the stream's own start: without SecOC, the
  start-up window is trusted as production modules trust their initialisation phase.
* E2E alive counter: a repeat marks the sample stale (fed as invalid); a jump that the sample
  counter does not explain is a ``counter_errors``.

**The upfront satellite** (``UFS_SAMPLE``, its own node) is variant coding first: the
``UpfrontFitted`` bit of VEHICLE_STATE, taken while no sample has been fed since power-up
(later changes are counted, ``variant_refused``, and ignored: the coding cannot change under
a running algorithm). The driver's belt (``BeltDriver``) selects the thresholds the same way
when the node takes its belt from the bus (``belted=None``, ``acu node``'s default): taken
before the first sample, later changes counted (``belt_refused``) and ignored until power-up. Not coded: central-only, UFS frames counted (``ufs_unexpected``) and
ignored, no satellite fault. Coded: each satellite frame is checked (length, CRC, its own alive
counter against its sample counter) and kept by sample counter, from the next central sample
to be fed up to ``UFS_AHEAD`` ahead (``ufs_late`` behind it, ``ufs_outliers`` beyond). When
the central sample of counter c is fed, the satellite's sample of counter c goes with it; none
there (lost, corrupt, late, forged with a wrong counter), or two payloads for c
(``ufs_conflicts``), or out of the satellite's range: the satellite sample is fed as missing
(the front end's timeout fault after two in a row, then central-only). The one-frame hold of
the central stream is what gives the satellite frame, sent right after its central frame, time
to arrive. The satellite's frames are E2E-protected only, also with SecOC: what a forger can
do with them is bounded by the central (authenticated) safing and guard, which every path
needs to fire.

**The lateral module** (side impact and rollover: ``firmware_model.lateral``) runs beside the
frontal engine when VEHICLE_STATE codes a side satellite or the gyro (taken and fixed as the
upfront coding is). Its LAT_SAMPLE frames are aligned by sample counter as the satellite's are,
and checked the same way (``can_replay.lateral_rx``): a missing, corrupt, late, conflicting,
out-of-window or (with a key) unauthenticated frame, or a value out of its channel's range, is
fed as missing, and a channel missing two samples in a row latches its timeout fault and never
fires anything. The door pressure sensors' DOOR_SAMPLE frames (coded by ``DoorLeftFitted``,
``DoorRightFitted``) follow the same rules with counts of their own (``door_*``). Its central Y
is the central frame's. The lateral deploy frame (ACU_DEPLOY_LAT) goes out the moment it fires,
before any recording work, as the frontal one does; the lateral channels' faults are in
ACU_STATUS (``LatYFault`` .. ``GyroFault``) and light the warning lamp.

E2E profiles 2 and 5 detect faults, not attackers: their data IDs are in the DBC. Against a
forger, use authenticated sample frames (``secoc_key``): with a key the node takes only
``ACC_SAMPLES_FD_AUTH`` frames whose MAC and freshness check (``mac_errors``,
``freshness_errors``); unauthenticated sample frames are counted (``unauthenticated``) and
dropped. The lateral module's samples likewise come only from ``LAT_SAMPLES_FD_AUTH`` frames
that verify (a verifier of their own: their own freshness ordering; the same ``mac_errors``
and ``freshness_errors``); a plain LAT_SAMPLE is counted (``lat_unauthenticated``) and dropped,
and its samples are missing (two in a row latch the channel's timeout fault). The door samples
come only from ``DOOR_SAMPLES_FD_AUTH`` frames that verify (a third verifier; a plain
DOOR_SAMPLE counted ``door_unauthenticated`` and dropped). Without a key an authenticated frame
cannot be checked: counted (``unauthenticated``, ``lat_unauthenticated``,
``door_unauthenticated``) and dropped.

**The deploy frame goes out first**: the moment the firmware fires, before any recording work.
An exception anywhere in the module's handling of a frame is logged, counted
(``internal_errors``) and raised as an internal fault (DTC, status bit 7): never swallowed, never
allowed to stop the frame after it. Decisions go to ``log`` as JSON lines with the sample-time
TTF and the wall-clock latency.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import IO, Any

import can

from firmware_model.edr.record import SPEED_NOT_AVAILABLE_KMH
from firmware_model.engine import ReferenceEngine, upfront_status
from firmware_model.intcal import IntCalibration, to_int_calibration
from firmware_model.lateral import LateralIntCal, LateralResult, to_lateral_int_calibration
from firmware_model.paths.registry import fault_status_bit
from sensing.calibration import Calibration

from . import lateral_rx, secoc
from .codec import (
    EVENT_TIME_ZERO,
    ID_DEPLOY,
    ID_DEPLOY_LAT,
    ID_DIAG_FUNCTIONAL,
    ID_DIAG_REQ,
    ID_DIAG_RESP,
    ID_DOOR_SAMPLE,
    ID_DOOR_SAMPLES_FD_AUTH,
    ID_LAT_SAMPLE,
    ID_LAT_SAMPLES_FD_AUTH,
    ID_SAMPLE,
    ID_SAMPLES_FD,
    ID_SAMPLES_FD_AUTH,
    ID_STATUS,
    ID_TEST_EVENT,
    ID_UFS_SAMPLE,
    ID_VEHICLE,
    check_central_scale,
    decode_door_sample,
    decode_door_samples_fd_auth,
    decode_lat_sample,
    decode_lat_samples_fd_auth,
    decode_message,
    decode_sample_frame,
    decode_ufs_sample,
    encode_message,
)
from .errors import FrameError
from .stats import LatencyHistogram

log = logging.getLogger(__name__)

STATE_SLEEP, STATE_AWAKE, STATE_DEPLOYED, STATE_FAULT = 0, 1, 2, 3
RECENT = 64  # counters this far back are remembered (payload) for repeats and conflicts
CONFIRM = 3  # consecutive consistent frames before a jump, restart or resync is taken
STREAK_FAULT = 16  # this many frames in a row out of sequence latch the stream fault
GAP_FEED_MAX = 64  # missing samples fed for a confirmed forward jump (timeout latches at 2)
RESTART_MAX = 64  # a sender restart starts again below this counter
CONFLICT_UP, CONFLICT_LIMIT = 8, 16
IDLE_FLUSH_S = 0.005
# A sample stream silent this long while the EDR captures has ended (a replay that stopped, a
# sensor that died) when a diagnostic request asks (``settle_capture``): the capture is then
# committed with what it holds, as at the end of a replay's data, so a retrieval tool never
# waits for, or downloads, a slot still being written (helper 30). Only a request does it: a
# pause in the stream alone never cuts one event in two (helper 31: a 1.5 s delivery gap
# mid-crash made a 'complete' record of the first 50 ms and a second event of the rest).
CAPTURE_SILENCE_S = 1.0
FAULT_BIT_STREAM = 128
# satellite samples kept ahead of the next central sample to feed: a held CAN FD frame (14
# samples) and the next frame's satellite samples arriving before it, with margin (< RECENT)
UFS_AHEAD = 48


@dataclass(frozen=True)
class RxCheck:
    """What a received frame must be to be taken: panda's receive-check line, as data."""

    name: str
    length: int
    fd: bool
    handler: str
    extended: bool = False


RX_CHECKS: dict[int, RxCheck] = {
    ID_SAMPLE: RxCheck("ACC_SAMPLE", 8, False, "_on_samples"),
    ID_SAMPLES_FD: RxCheck("ACC_SAMPLES_FD", 64, True, "_on_samples"),
    ID_SAMPLES_FD_AUTH: RxCheck("ACC_SAMPLES_FD_AUTH", 64, True, "_on_samples"),
    ID_UFS_SAMPLE: RxCheck("UFS_SAMPLE", 6, False, "_on_ufs"),
    ID_LAT_SAMPLE: RxCheck("LAT_SAMPLE", 8, False, "_on_lat"),
    ID_LAT_SAMPLES_FD_AUTH: RxCheck("LAT_SAMPLES_FD_AUTH", 64, True, "_on_lat_auth"),
    ID_DOOR_SAMPLE: RxCheck("DOOR_SAMPLE", 5, False, "_on_door"),
    ID_DOOR_SAMPLES_FD_AUTH: RxCheck("DOOR_SAMPLES_FD_AUTH", 64, True, "_on_door_auth"),
    ID_VEHICLE: RxCheck("VEHICLE_STATE", 8, False, "_on_vehicle"),
}
# our own kinds of frames from another node, and diagnostics (the ISO-TP stacks have their own
# listeners on the same notifier): seen, not for the module's algorithm
DIAG_IDS = frozenset({ID_DIAG_REQ, ID_DIAG_RESP, ID_DIAG_FUNCTIONAL})
NOT_FOR_US = frozenset(
    {
        ID_DEPLOY,
        ID_DEPLOY_LAT,
        ID_STATUS,
        ID_TEST_EVENT,
        ID_DIAG_REQ,
        ID_DIAG_RESP,
        ID_DIAG_FUNCTIONAL,
    }
)

COUNTS = (
    "frames_received",
    "samples_fed",
    "frames_lost",
    "crc_errors",
    "counter_errors",
    "dlc_errors",
    "range_errors",
    "format_errors",
    "repeated",
    "out_of_order",
    "outliers",
    "conflicts",
    "foreign_ids",
    "bus_errors",
    "timeouts",
    "status_sent",
    "deploy_sent",
    "send_errors",
    "restarts",
    "restarts_refused",
    "resyncs",
    "mac_errors",
    "freshness_errors",
    "unauthenticated",
    "internal_errors",
    "time_zero_ignored",  # time-zero markers after the first since power-up, at another sample
    "sample_rate_refused",  # time-zero markers whose sample rate is not the module's
    "edr_errors",
    "ufs_frames",
    "ufs_crc_errors",
    "ufs_counter_errors",
    "ufs_range_errors",
    "ufs_late",
    "ufs_outliers",
    "ufs_repeated",
    "ufs_conflicts",
    "ufs_missing",
    "ufs_unexpected",
    "variant_refused",
    "belt_refused",
    "lat_deploy_sent",
    *lateral_rx.COUNTS,
)


def _signed16(v: int) -> int:
    v &= 0xFFFF
    return v - 0x10000 if v >= 0x8000 else v


class _Post:
    """A request posted to the module thread, answered from it."""

    __slots__ = ("fn", "args", "done", "result", "error")

    def __init__(self, fn: Callable, args: tuple) -> None:
        self.fn, self.args = fn, args
        self.done = threading.Event()
        self.result: Any = None
        self.error: BaseException | None = None


class FirmwareNode(can.Listener):
    def __init__(
        self,
        bus: can.BusABC,
        cal: Calibration | IntCalibration,
        belted: bool | None = False,
        status_every: int = 20,
        log: IO[str] | None = None,
        watch_timeouts: bool = False,
        recorder=None,
        secoc_key: bytes | None = None,
        trace: bool = False,
        lateral_cal: LateralIntCal | None = None,
    ) -> None:
        """``cal``: a Calibration (the lateral module's integers come from it too), or an
        IntCalibration with ``lateral_cal`` for a lateral variant (without it, a coding of
        lateral sensors is an internal fault: the module has no lateral calibration).
        ``belted``: the thresholds' belt, fixed (True, False), or None: the driver's belt as
        VEHICLE_STATE's ``BeltDriver`` says, taken as the variant coding is (before the first
        sample, fixed until power-up; unbelted until a frame says otherwise), which needs a
        Calibration (an IntCalibration has one belt's thresholds)."""
        self.bus = bus
        if belted is None and isinstance(cal, IntCalibration):
            raise ValueError("belted=None (the bus's belt) needs a Calibration, not one belt's")
        self._cal = None if isinstance(cal, IntCalibration) else cal
        self.belt_from_bus = belted is None
        self.belt_source = "the bus (VEHICLE_STATE BeltDriver)" if belted is None else "fixed"
        self._trace = trace
        self.ic = cal if isinstance(cal, IntCalibration) else to_int_calibration(cal, bool(belted))
        check_central_scale(self.ic.lsb_g)
        if lateral_cal is None and not isinstance(cal, IntCalibration):
            lateral_cal = to_lateral_int_calibration(cal)
        # trace: every internal signal; the satellite is fitted once VEHICLE_STATE codes it
        self.engine = ReferenceEngine(self.ic, trace=trace, upfront=False)
        self.status_every = status_every
        self.log = log
        self.watch_timeouts = watch_timeouts
        self.recorder = recorder
        self.period_s = 1.0 / self.ic.fs_hz
        self.silence_s = self.ic.missing_n * self.period_s
        self.verifier = (
            None
            if secoc_key is None
            else secoc.Verifier(secoc_key, ID_SAMPLES_FD_AUTH, clock=time.time)
        )
        # the lateral sensors' frames have their own sender and freshness values: a verifier of
        # their own, or a lateral frame's freshness value would be judged against the central's
        self.lat_verifier = (
            None
            if secoc_key is None
            else secoc.Verifier(secoc_key, ID_LAT_SAMPLES_FD_AUTH, clock=time.time)
        )
        self.door_verifier = (
            None
            if secoc_key is None
            else secoc.Verifier(secoc_key, ID_DOOR_SAMPLES_FD_AUTH, clock=time.time)
        )
        self.processed = 0  # frames handled (flow control and settling read this)
        self.counts = dict.fromkeys(COUNTS, 0)
        self.latency = LatencyHistogram()  # frame receive timestamp -> firmware step done
        self.deploy_latency_us: float | None = None
        self.deploy_events: list[dict] = []
        self.vehicle: dict = {}
        self.last_rx_wall: float | None = None
        self.internal_fault: str | None = None
        self._alive_out = 0
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._stopping = False
        self.uds = None
        self._variant_locked = False  # a sample was fed: the variant coding is fixed
        self._belt_said = False  # a fixed belt's disagreement with the bus was logged
        self._t0_counter: int | None = None  # the TEST_EVENT time zero's sample counter
        self._t0_restarts = 0  # the sender restarts counted when it came
        # the firmware's sample index at time zero (None: no marker, or its sample not fed yet)
        self.time_zero_sample: int | None = None
        self.time_zero_ignored = 0  # later markers at another sample, since power-up
        self._k_of: list[tuple[int, int] | None] = [None] * RECENT  # counter & 63 -> (c, k)
        # the lateral module: built when VEHICLE_STATE codes its sensors
        self.lat = lateral_rx.LateralLink(lateral_cal, self.counts, trace=trace)
        self._reset_stream()

    def _reset_stream(self) -> None:
        self.expected_counter: int | None = None
        self.last_alive: int | None = None
        self.last_rx_ts: float | None = None
        self._held: tuple | None = None  # (samples, rx_ts, stale, payload key)
        self._cand: list[tuple] = []  # frames of a candidate jump: (samples, rx_ts)
        self._streak = 0  # new candidates in a row (frames consistent with nothing before)
        self._unsequenced = 0  # sample frames in a row that were not in sequence
        self._presync: dict[int, tuple[int, int]] = {}  # before the first sync: counter -> x, y
        self._presync_conflicts: set[int] = set()
        self._hist: list[tuple | None] = [None] * RECENT  # counter & 63 -> (counter, x, y)
        self._invalid_next = 0
        self._conflict_score = 0
        self.stream_fault: str | None = None
        self.stream_fault_detail: str | None = None  # why, where the code alone does not say
        self._stages_sent: set[str] = set()
        # counter & 63 -> (counter, u, ok, alive) of a satellite sample not yet fed
        self._ufs: list[tuple | None] = [None] * RECENT
        self._ufs_last: tuple[int, int] | None = None  # (counter, alive) of the last one fed
        # satellite samples that came behind or far ahead of the stream (counted late or
        # outliers), or while a jump waited to be confirmed: a sender restart's own, sent while
        # its central frames wait, are taken back from here when the restart is confirmed
        # (``_resync``); the next in-sequence central frame drops them
        self._ufs_behind: dict[int, tuple] = {}
        self.lat.reset_stream()

    # ---- ownership -------------------------------------------------------------------------
    def start(self) -> FirmwareNode:
        """Run the module thread: from now on it alone touches the module's state."""
        if self._thread is None:
            self._stopping = False
            self._thread = threading.Thread(target=self._run, name="acu-module", daemon=True)
            self._thread.start()
        return self

    def __enter__(self) -> FirmwareNode:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def stop(self) -> None:
        """Handle what is queued, feed a held frame, stop the module thread (idempotent)."""
        t = self._thread
        if t is not None:
            self._stopping = True
            self._inbox.put(None)
            t.join(timeout=10)
            if t.is_alive():
                log.error("the module thread did not stop within 10 s")
            self._thread = None
        else:
            self._guarded(self.flush)

    def call(self, fn: Callable, *args, timeout: float = 5.0):
        """Run ``fn(*args)`` on the module thread and return its result (or raise its error)."""
        t = self._thread
        if t is None or threading.current_thread() is t:
            return fn(*args)
        post = _Post(fn, args)
        self._inbox.put(post)
        if not post.done.wait(timeout):
            raise TimeoutError(f"the module thread did not answer within {timeout} s")
        if post.error is not None:
            raise post.error
        return post.result

    def _run(self) -> None:
        get = self._inbox.get
        while True:
            wait = IDLE_FLUSH_S if self._held is not None else None
            try:
                item = get(timeout=wait) if wait is not None else get()
            except queue.Empty:  # the bus went quiet: feed the held frame
                if self._held is not None:
                    self._guarded(self._idle_flush)
                continue
            if item is None:
                if self._stopping:
                    while True:  # what was queued before stop() is still handled
                        try:
                            rest = self._inbox.get_nowait()
                        except queue.Empty:
                            break
                        if rest is not None:
                            self._dispatch_item(rest)
                    self._guarded(self.flush)
                    return
                continue
            self._dispatch_item(item)

    def _dispatch_item(self, item) -> None:
        if isinstance(item, _Post):
            try:
                item.result = item.fn(*item.args)
            except BaseException as e:  # handed back to the caller, who raises it
                item.error = e
            item.done.set()
        else:
            self._guarded(self._handle, item)

    def _guarded(self, fn: Callable, *args) -> None:
        """Run one unit of the module's work; an error is logged, counted, a DTC: never silent."""
        try:
            fn(*args)
        except Exception as e:
            self.counts["internal_errors"] += 1
            self.internal_fault = f"{type(e).__name__}: {e}"
            log.exception("internal fault in the module (counted, DTC set): %s", e)

    # ---- python-can Listener ---------------------------------------------------------------
    def on_message_received(self, msg: can.Message) -> None:
        if self._thread is not None:
            self._inbox.put(msg)
        else:
            self._guarded(self._handle, msg)

    def on_error(self, exc: Exception) -> None:
        n = self.counts["bus_errors"] = self.counts["bus_errors"] + 1
        # said at once, then at 2, 4, 8, ... errors: a bus off is thousands of them
        (log.warning if n & (n - 1) == 0 else log.debug)(
            "bus error %d reported by the notifier: %s", n, exc
        )

    def _handle(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            self.counts["bus_errors"] += 1
            return
        aid = msg.arbitration_id
        check = RX_CHECKS.get(aid)
        if check is None:
            if aid in NOT_FOR_US and not msg.is_extended_id:
                # handled as far as a replay's flow control is concerned, diagnostics apart
                # (their stacks answer them; they are not in any replay schedule)
                if aid not in DIAG_IDS:
                    self.processed += 1
                if aid == ID_TEST_EVENT:
                    self._on_time_zero(msg)
                return
            self.counts["foreign_ids"] += 1
            self.processed += 1
            return
        if msg.is_extended_id != check.extended:
            self.counts["foreign_ids"] += 1  # 0x00000080 is not the standard frame 0x080
            self.processed += 1
            return
        if msg.is_remote_frame or bool(msg.is_fd) != check.fd:
            self.counts["format_errors"] += 1
            self.processed += 1
            return
        getattr(self, check.handler)(msg)

    def _on_vehicle(self, msg: can.Message) -> None:
        try:
            self.vehicle = decode_message(ID_VEHICLE, bytes(msg.data))
            if self.recorder is not None:
                self.recorder.vehicle_frame(self.engine.k, self.vehicle)
            self._variant(bool(int(self.vehicle.get("UpfrontFitted", 0))))
            self._belt(bool(int(self.vehicle.get("BeltDriver", 0))))
            # may raise (a lateral coding without a lateral calibration): an internal fault,
            # counted by the caller; the frame still counts as handled for flow control
            self._lat_variant(lateral_rx.coding_from_vehicle(self.vehicle))
        except FrameError as e:
            self._count_frame_error(e)
        finally:
            self.processed += 1

    def _on_time_zero(self, msg: can.Message) -> None:
        """The test rig's time-zero marker: not for the algorithm (it never sees it), only for
        the times a summary gives from first contact. The first marker after power-up counts;
        its sample is found among the samples fed (the marker follows its sample's frame) or
        when it is fed."""
        try:
            ev = decode_message(ID_TEST_EVENT, bytes(msg.data))
        except FrameError as e:
            log.warning("a corrupt TEST_EVENT frame is ignored: %s", e)
            return
        if int(ev["EventCode"]) != EVENT_TIME_ZERO:
            return
        self._check_sample_rate(int(ev["SampleRate"]))
        c = int(ev["SampleCounter"]) & 0xFFFF
        if self._t0_counter is not None:
            # the same counter again is the same marker, unless the sender restarted since
            # (a second replay's counters start again: its marker has the first one's counter)
            if c != self._t0_counter or self.counts["restarts"] != self._t0_restarts:
                # a second replay into a module that was not power-cycled: the summary's times
                # stay from the first marker, and the summary says so (time_zero_ignored)
                self.counts["time_zero_ignored"] += 1
                self.time_zero_ignored += 1
                log.warning(
                    "a second time-zero marker (sample counter %d) is ignored: the times stay "
                    "from the first one after power-up (counter %d)",
                    c,
                    self._t0_counter,
                )
            return
        self._t0_counter = c
        self._t0_restarts = self.counts["restarts"]
        seen = self._k_of[c & (RECENT - 1)]
        if seen is not None and seen[0] == c:
            self.time_zero_sample = seen[1]

    def _check_sample_rate(self, rate_hz: int) -> None:
        """The replayer's sample rate (the marker's ``SampleRate``) against the module's.

        The firmware steps once per sample counter at its own rate: samples taken at another
        rate put every decision on a time base off by their ratio (a 1 kHz module fed a 2 kHz
        replay gave 19.0 ms for 9.5). Such a stream is refused as a stream fault, latched
        until power-up: every sample from here on is fed as missing, on every channel, so the
        module decides nothing on it; the fault is in ACU_STATUS (state FAULT, bit 7), the
        summary's ``can.stream_fault`` and the log. 0 is a sender that does not say its rate
        (``acu replay LOG`` takes 0 as not stated too); 0.5 Hz is the frame's rounding."""
        fs_hz = float(self.ic.fs_hz)
        if rate_hz == 0 or abs(rate_hz - fs_hz) <= 0.5:
            return
        self.counts["sample_rate_refused"] += 1
        if self.stream_fault is None:
            self.stream_fault = "sample_rate"
            self.stream_fault_detail = (
                f"the TEST_EVENT frame says the samples are at {rate_hz} Hz; the module samples "
                f"at {fs_hz:g} Hz (the calibration's module.fs_hz): every time would be off by "
                "their ratio, so the stream is refused (nothing is decided on it until power-up)"
            )
            log.error("stream refused: %s", self.stream_fault_detail)

    def _note_counter(self, counter: int) -> None:
        """The sample of ``counter`` is about to be fed as the firmware's sample index k."""
        k = self.engine.k
        self._k_of[counter & (RECENT - 1)] = (counter, k)
        if counter == self._t0_counter and self.time_zero_sample is None:
            self.time_zero_sample = k

    def _refused(self, count: str, message: str, *args) -> None:
        """A VEHICLE_STATE change the running algorithm cannot take: counted, and said at
        once, then at 2, 4, 8, ... such frames (a sender repeats it at 10 Hz)."""
        self.counts[count] += 1
        n = self.counts[count]
        (log.warning if n & (n - 1) == 0 else log.debug)(message, *args, n)

    def _variant(self, fitted: bool) -> None:
        """The coding from VEHICLE_STATE: taken before the first sample, fixed afterwards."""
        eng = self.engine
        if fitted == eng.upfront_fitted:
            return
        if self._variant_locked:
            self._refused(
                "variant_refused",
                "VEHICLE_STATE codes the upfront satellite %s while the algorithm runs: "
                "ignored until power-up (%d such frames)",
                "fitted" if fitted else "not fitted",
            )
            return
        # no sample stepped yet: the same as building the engine with ``upfront=fitted``
        eng.upfront_fitted = fitted
        log.info("variant coding: upfront satellite %s", "fitted" if fitted else "not fitted")

    def _belt(self, buckled: bool) -> None:
        """The driver's belt from VEHICLE_STATE: with the bus's belt, the thresholds' belt,
        taken before the first sample and fixed afterwards (a threshold change under a running
        algorithm could fire on a pulse judged against the other table); with a fixed belt, a
        bus that disagrees is said (once a power-up), never silently recorded by the EDR
        against the other thresholds."""
        if buckled == self.ic.belted:
            return
        if not self.belt_from_bus:
            if not self._belt_said:
                self._belt_said = True
                log.warning(
                    "VEHICLE_STATE says the driver's belt is %s; the module's thresholds are "
                    "fixed %s (the EDR records the bus's belt)",
                    "buckled" if buckled else "unbuckled",
                    "belted" if self.ic.belted else "unbelted",
                )
            return
        if self._variant_locked:
            self._refused(
                "belt_refused",
                "VEHICLE_STATE says the driver's belt is %s while the algorithm runs: the "
                "%s thresholds are kept until power-up (%d such frames)",
                "buckled" if buckled else "unbuckled",
                "belted" if self.ic.belted else "unbelted",
            )
            return
        # no sample stepped yet: the same as building the node with this belt
        self.ic = to_int_calibration(self._cal, buckled)
        self.engine = ReferenceEngine(
            self.ic, trace=self._trace, upfront=self.engine.upfront_fitted
        )
        log.info(
            "driver's belt from VEHICLE_STATE: %s thresholds", "belted" if buckled else "unbelted"
        )

    def _lat_variant(self, fitted: dict[str, bool]) -> None:
        """The lateral coding: as the upfront one, taken before the first sample only."""
        if fitted == self.lat.fitted:
            return
        if self._variant_locked:
            self._refused(
                "variant_refused",
                "VEHICLE_STATE codes other lateral sensors while the algorithm runs: ignored "
                "until power-up (%d such frames)",
            )
            return
        self.lat.code(fitted, self.engine.k)
        log.info(
            "variant coding: lateral sensors %s",
            ", ".join(c for c, on in fitted.items() if on) or "none",
        )

    # ---- the lateral module's frames ---------------------------------------------------------
    def _on_lat(self, msg: can.Message) -> None:
        # anyone can build a LAT_SAMPLE (public data IDs and CRC): with a key its samples
        # would arm the rollover safing by Z without any authenticated input
        self._on_plain("lat", msg, decode_lat_sample, self.lat_verifier, self.lat.on_frame)

    def _on_lat_auth(self, msg: can.Message) -> None:
        """LAT_SAMPLES_FD_AUTH: checked as ACC_SAMPLES_FD_AUTH is (CRC, then MAC and
        freshness), its samples placed by their 16-bit counters."""
        self._on_auth("lat", msg, decode_lat_samples_fd_auth, self.lat_verifier, self.lat.on_frame)

    def _on_door(self, msg: can.Message) -> None:
        # likewise: with a key a forged door rise would arm the door path, which asks the
        # B-pillar satellite but not the central safing
        self._on_plain("door", msg, decode_door_sample, self.door_verifier, self.lat.on_door_frame)

    def _on_door_auth(self, msg: can.Message) -> None:
        """DOOR_SAMPLES_FD_AUTH: checked as LAT_SAMPLES_FD_AUTH is, with its own verifier."""
        self._on_auth(
            "door", msg, decode_door_samples_fd_auth, self.door_verifier, self.lat.on_door_frame
        )

    def _on_plain(self, kind: str, msg: can.Message, decode, verifier, feed) -> None:
        """A satellite's classic sample frame (``kind`` "lat" or "door": its counts' prefix):
        dropped and counted under a key (it cannot be authenticated), else decoded and fed."""
        self.processed += 1
        self.counts[f"{kind}_frames"] += 1
        if verifier is not None:
            self.counts[f"{kind}_unauthenticated"] += 1
            return
        try:
            f = decode(bytes(msg.data))
        except FrameError as e:
            self.counts[f"{kind}_crc_errors" if e.kind == "crc" else "dlc_errors"] += 1
            return
        self.lat.pending = bool(self._cand)
        feed(f, self._next_to_feed())

    def _on_auth(self, kind: str, msg: can.Message, decode, verifier, feed) -> None:
        """A satellite's authenticated CAN FD frame: CRC, then MAC and freshness, its samples
        fed by their 16-bit counters."""
        self.processed += 1
        self.counts[f"{kind}_frames"] += 1
        data = bytes(msg.data)
        try:
            frames = decode(data)
        except FrameError as e:
            if e.kind == "crc":
                self.counts[f"{kind}_crc_errors"] += 1
            else:
                self._count_frame_error(e)
            return
        if not self._verified(verifier, data, f"{kind}_unauthenticated"):
            return
        ref = self._next_to_feed()
        self.lat.pending = bool(self._cand)
        for f in frames:
            feed(f, ref, wide=True)

    def _verified(self, verifier, data: bytes, no_key: str) -> bool:
        """An authenticated frame's MAC and freshness, counted when they fail; without a key
        (``verifier`` None) the MAC cannot be checked: counted in ``no_key``."""
        if verifier is None:
            self.counts[no_key] += 1
            return False
        bad = verifier.check(data)
        if bad is not None:
            self.counts["mac_errors" if bad == "mac" else "freshness_errors"] += 1
            return False
        return True

    def _next_to_feed(self) -> int | None:
        """The counter of the next central sample to be fed (None before the first sync)."""
        return self._held[0][0].counter if self._held is not None else self.expected_counter

    # ---- the upfront satellite ---------------------------------------------------------------
    def _on_ufs(self, msg: can.Message) -> None:
        self.processed += 1
        self.counts["ufs_frames"] += 1
        try:
            f = decode_ufs_sample(bytes(msg.data))
        except FrameError as e:
            key = "ufs_crc_errors" if e.kind == "crc" else "dlc_errors"
            self.counts[key] += 1
            return
        if not self.engine.upfront_fitted:
            self.counts["ufs_unexpected"] += 1
            return
        c = f.counter
        ref = self._next_to_feed()
        if ref is not None:
            d = _signed16(c - ref)
            if d < 0:  # its central sample was fed already (a late or replayed frame)
                self.counts["ufs_late"] += 1
                self._keep_ufs(c, f.u, f.alive, "ufs_late")
                return
            if d >= UFS_AHEAD:
                self.counts["ufs_outliers"] += 1
                self._keep_ufs(c, f.u, f.alive, "ufs_outliers")
                return
            if self._cand:  # a jump waits to be confirmed: a restart may want this one back
                self._keep_ufs(c, f.u, f.alive, None)
        self._store_ufs(c, f.u, f.alive)

    def _keep_ufs(self, c: int, u: int, alive: int, counted: str | None) -> None:
        if len(self._ufs_behind) < RECENT or c in self._ufs_behind:
            self._ufs_behind[c] = (u, alive, counted)

    def _store_ufs(self, c: int, u: int, alive: int) -> None:
        """A satellite sample for central sample ``c``, kept until that one is fed."""
        last = self._ufs_last
        if last is not None:
            # the alive counter must move as the sample counter does since the last satellite
            # sample fed (a reference no frame still waiting, a forged one say, can move)
            dc = _signed16(c - last[0])
            if 0 < dc < 16 and (alive - last[1]) & 0xF != dc:
                self.counts["ufs_counter_errors"] += 1
                return
        i = c & (RECENT - 1)
        slot = self._ufs[i]
        if slot is not None and slot[0] == c:
            if slot[1] == u:
                self.counts["ufs_repeated"] += 1
            else:  # two payloads for one sample: neither is used
                self.counts["ufs_conflicts"] += 1
                self._ufs[i] = (c, slot[1], False, slot[3])
            return
        ok = self.ic.u_counts_min <= u <= self.ic.u_counts_max
        if not ok:
            self.counts["ufs_range_errors"] += 1
        self._ufs[i] = (c, u, ok, alive)

    def _take_back_behind(self, head: int) -> None:
        """A sender restart at ``head`` is confirmed: the satellite samples it sent while its
        central frames waited (behind the old stream, counted late) are its own. Without
        them the confirming samples were fed without the satellites, which latched their
        timeout fault: an 8 mph barrier after a restart fired on the central-only fallback,
        and a side crash's satellites faulted and it did not fire (helper 31)."""
        self._ufs_last = None  # the old stream's alive counter says nothing of the new one
        behind, self._ufs_behind = self._ufs_behind, {}
        for c, (u, alive, counted) in behind.items():
            if 0 <= _signed16(c - head) < UFS_AHEAD:
                if counted is not None:
                    self.counts[counted] -= 1  # not late, not an outlier: the new stream's
                slot = self._ufs[c & (RECENT - 1)]
                if slot is None or slot[0] != c:
                    self._store_ufs(c, u, alive)
        self.lat.take_back_behind(head)

    def _take_ufs(self, counter: int) -> tuple[int, bool]:
        """The satellite's sample for central sample ``counter``: (counts, present)."""
        if not self.engine.upfront_fitted:
            return 0, False
        i = counter & (RECENT - 1)
        slot = self._ufs[i]
        if slot is None or slot[0] != counter:
            self.counts["ufs_missing"] += 1
            return 0, False
        self._ufs[i] = None
        if not slot[2]:
            self.counts["ufs_missing"] += 1
        else:
            self._ufs_last = (counter, slot[3])
        return slot[1], slot[2]

    # ---- requests (run on the module thread through ``call``) ------------------------------
    def reset_refusal(self) -> str | None:
        """Why an ECUReset is refused now (ISO 14229 NRC 0x22 conditionsNotCorrect), or None.

        As production modules do: not while the algorithm is awake, after a deployment, while
        the EDR is capturing an event, or while the vehicle moves (last VEHICLE_STATE speed)."""
        eng = self.engine
        if eng.fired_k >= 0:
            return "deployed"
        if eng.awake:
            return "algorithm awake"
        if self.recorder is not None and self.recorder.capturing:
            return "EDR capture in progress"
        # 0xFFFF is "not available" (no speed known), not a speed
        if 0.0 < float(self.vehicle.get("VehicleSpeed", 0.0) or 0.0) < SPEED_NOT_AVAILABLE_KMH:
            return "vehicle moving"
        return None

    def power_cycle(self) -> None:
        """ECUReset (hard): the firmware starts again from power-up; the EDR memory persists.
        Call it through ``call`` (the UDS server does)."""
        if self.recorder is not None:
            self.recorder.power_cycle()
        self.engine.power_up()
        self._variant_locked = False
        self._belt_said = False
        self._t0_counter = self.time_zero_sample = None
        self.time_zero_ignored = 0
        self._k_of = [None] * RECENT
        self._reset_stream()
        self.internal_fault = None
        self.deploy_events = []
        self.deploy_latency_us = None
        try:  # last: a coding it cannot build for leaves the rest of the module restarted
            self.lat.power_up()
        except ValueError as e:
            self.counts["internal_errors"] += 1
            self.internal_fault = f"lateral: {e}"
            log.error("lateral module not started after the power cycle: %s", e)

    # ---- samples ---------------------------------------------------------------------------
    def _count_frame_error(self, e: FrameError) -> None:
        key = {"crc": "crc_errors", "dlc": "dlc_errors", "range": "range_errors"}.get(
            e.kind, "dlc_errors"
        )
        self.counts[key] += 1

    def _on_samples(self, msg: can.Message) -> None:
        self.counts["frames_received"] += 1
        self.processed += 1
        now = time.time()
        if (
            self.watch_timeouts
            and self.last_rx_wall is not None
            and now - self.last_rx_wall > 2 * self.period_s
        ):
            self.counts["timeouts"] += 1
        self.last_rx_wall = now
        aid = msg.arbitration_id
        data = bytes(msg.data)
        authenticated = aid == ID_SAMPLES_FD_AUTH
        if self.verifier is not None and not authenticated:
            self.counts["unauthenticated"] += 1
            return
        try:
            frames = decode_sample_frame(aid, data)
        except FrameError as e:
            self._count_frame_error(e)
            return
        if authenticated and not self._verified(self.verifier, data, "unauthenticated"):
            return
        lo, hi = self.ic.counts_min, self.ic.counts_max
        for f in frames:  # counted on arrival; such a sample is fed as invalid
            if not (lo <= f.x <= hi and lo <= f.y <= hi):
                self.counts["range_errors"] += 1
        self._sequence(frames, msg.timestamp, authenticated)

    def _sequence(self, frames: list, rx_ts: float, authenticated: bool) -> None:
        first = frames[0]
        c = first.counter
        if self._held is not None and self._held[0][0].counter == c:
            self._compare_held(frames)
            return
        E = self.expected_counter
        delta = None if E is None else _signed16(c - E)
        if delta == 0:
            self._streak = self._unsequenced = 0
            if self._cand:
                self.counts["outliers"] += len(self._cand)
                self._cand = []
            if self._ufs_behind:  # the stream goes on: what came behind it was late
                self._ufs_behind = {}
            self.lat.drop_behind()
            self._accept(frames, rx_ts, authenticated)
            return
        if delta is not None and -RECENT <= delta < 0 and not self._restart_like(c, rx_ts):
            self._behind(frames)
            return
        # a jump (or the first frame since power-up): a candidate until confirmed
        if E is None:  # before the first sync: remember payloads, to see two for one counter
            for f in frames:
                seen = self._presync.setdefault(f.counter, (f.x, f.y))
                if seen != (f.x, f.y):
                    self._presync_conflicts.add(f.counter)
                    self.counts["conflicts"] += 1
            if len(self._presync) > RECENT:
                self._presync.clear()
        self._unsequenced += 1
        if self._unsequenced >= STREAK_FAULT and self.stream_fault is None:
            self.stream_fault = "sequence"
            log.warning("%d sample frames in a row out of sequence: stream fault", STREAK_FAULT)
        cand = self._cand
        if cand and cand[-1][0][-1].counter + 1 & 0xFFFF == c:
            cand.append((frames, rx_ts))
        else:
            self.counts["outliers"] += len(cand)
            self._cand = cand = [(frames, rx_ts)]
            self._streak += 1  # one more frame consistent with nothing before it
        if len(cand) < CONFIRM:
            if self._streak >= CONFIRM and (E is None or 0 < _signed16(c - E) <= 0x7FFF - RECENT):
                # frames go on arriving, none in sequence and none consistent with the one
                # before (say, every other frame lost): the stream is where the last one is
                self._cand = []
                self._streak = 0
                self._resync([(frames, rx_ts)], authenticated)
            return
        self._cand = []
        self._streak = 0
        head = cand[0][0][0].counter
        if E is not None:
            jump = _signed16(head - E)
            if (jump < 0 or jump > 0x7FFF - RECENT) and not self._restart_like(head, cand[0][1]):
                self.counts["restarts_refused"] += 1
                self.counts["outliers"] += len(cand)
                return
        self._resync(cand, authenticated)

    def _resync(self, cand: list, authenticated: bool) -> None:
        """Take the candidate's position: a sender restart, or a forward jump whose samples were
        lost (fed as missing, at most GAP_FEED_MAX; all counted)."""
        head = cand[0][0][0].counter
        rx_ts = cand[0][1]
        self._feed_held()
        E = self.expected_counter
        if E is None and self.engine.k == 0:
            # the first sync since power-up: the firmware's sample index is the stream's sample
            # counter, so times agree with the sender's whichever frames came first
            self.engine.k = head
            if self.lat.engine is not None:
                self.lat.engine.k = head
        if E is None:  # the lateral frames that came before the stream's first counter
            self.lat.resolve_presync(head)
        if E is not None:
            jump = _signed16(head - E)
            # a counter from 0 again after a silence is a restart whichever way it points,
            # unless it is a short loss across the counter's wrap (an old stream past counter
            # 32,768 made the next replay's 0 a forward jump of 30,896 lost frames: the
            # satellite's timeout latched and a 30 mph crash did not fire)
            restart = self._restart_like(head, rx_ts) and jump > GAP_FEED_MAX
            if 0 < jump <= 0x7FFF - RECENT and not restart:
                self.counts["resyncs"] += 1
                self.counts["frames_lost"] += jump
                for j in range(min(jump, GAP_FEED_MAX)):  # lost samples reach it as missing
                    c = (E + j) & 0xFFFF
                    u, u_ok = self._take_ufs(c)
                    self._note_counter(c)
                    self._step(0, 0, False, rx_ts, u, u_ok, self._take_lat(c))
            else:
                self.counts["restarts"] += 1
                self._take_back_behind(head)
                if self.recorder is not None and self.recorder.capturing:
                    # the old stream has ended (its data stopped before the capture window
                    # closed): the new one's samples are another event's, never this one's (a
                    # 35 mph crash's deployment was charged to the 8 mph event before it;
                    # helper 34)
                    self.recorder.flush()
                    log.info("a sender restart during an EDR capture: committed with what it holds")
        self.expected_counter = head
        self.last_alive = None
        doubtful = self._presync_conflicts
        for fr, ts in cand:
            self._accept(fr, ts, authenticated, invalid=any(f.counter in doubtful for f in fr))
        self._presync, self._presync_conflicts = {}, set()

    def _restart_like(self, c: int, rx_ts: float) -> bool:
        return (
            c < RESTART_MAX
            and self.last_rx_ts is not None
            and rx_ts - self.last_rx_ts >= self.silence_s
        )

    def _behind(self, frames: list) -> None:
        """Counters already fed: a repeat, a late frame, or a conflicting second payload."""
        conflict = known = False
        for f in frames:
            h = self._hist[f.counter & (RECENT - 1)]
            if h is not None and h[0] == f.counter:
                known = True
                if (h[1], h[2]) != (f.x, f.y):
                    conflict = True
        if conflict:
            self._conflict(mark_next=True)  # the sample was fed already: distrust the next
        elif known:
            self.counts["repeated"] += 1
        else:
            self.counts["out_of_order"] += 1

    def _conflict(self, mark_next: bool) -> None:
        self.counts["conflicts"] += 1
        if mark_next:
            self._invalid_next = 1
        self._conflict_score += CONFLICT_UP
        if self._conflict_score >= CONFLICT_LIMIT and self.stream_fault is None:
            self.stream_fault = "conflict"
            log.warning(
                "two payloads for the same sample counters, repeatedly: stream fault latched"
            )

    def _compare_held(self, frames: list) -> None:
        held = self._held[0]
        if [(f.x, f.y) for f in held] == [(f.x, f.y) for f in frames]:
            self.counts["repeated"] += 1
        else:
            # two payloads for one counter before either was fed: feed neither; and the alive
            # counter taken from the held one may be the forger's: check the next one afresh
            self._held = (held, self._held[1], True)
            self.last_alive = None
            self._conflict(mark_next=False)

    def _accept(
        self, frames: list, rx_ts: float, authenticated: bool, invalid: bool = False
    ) -> None:
        """An in-sequence frame: alive-counter check, then held (or fed, if authenticated)."""
        first = frames[0]
        stale = self.last_alive is not None and first.alive == self.last_alive
        if stale:
            self.counts["counter_errors"] += 1
        elif (
            self.last_alive is not None
            and len(frames) == 1
            and ((first.alive - self.last_alive) & 0xF) != 1
        ):
            self.counts["counter_errors"] += 1
        self.last_alive = first.alive
        self.last_rx_ts = rx_ts
        self.expected_counter = (frames[-1].counter + 1) & 0xFFFF
        # this frame is held (or fed) whatever feeding the previous one does: an error there
        # must not lose it, or every later sample would be fed one index early
        prev = self._held
        self._held = None if authenticated else (frames, rx_ts, stale or invalid)
        try:
            if prev is not None:
                self._feed(*prev)
        finally:
            if authenticated:
                self._feed(frames, rx_ts, stale or invalid)

    def _feed_held(self) -> None:
        if self._held is not None:
            frames, ts, invalid = self._held
            self._held = None
            self._feed(frames, ts, invalid)

    def flush(self) -> None:
        """Feed a held frame now (the bus went quiet, or the node stops)."""
        self._feed_held()

    def settle_capture(self) -> None:
        """Before a diagnostic request reads, clears or resets: an EDR capture whose sample
        stream has been silent ``CAPTURE_SILENCE_S`` is committed with what it holds (on the
        module thread: the UDS server's handler runs there)."""
        rec = self.recorder
        if rec is None or not rec.capturing:
            return
        if self.last_rx_wall is not None and time.time() - self.last_rx_wall < CAPTURE_SILENCE_S:
            return
        rec.flush()
        log.info(
            "no sample for %.1f s during an EDR capture and a diagnostic request: committed "
            "with what it holds",
            CAPTURE_SILENCE_S,
        )

    def _idle_flush(self) -> None:
        """The bus went quiet: feed the held frame, unless a fitted satellite's sample for it
        is still on its way (it is sent after the central frame: a host stall between the two
        must not turn it into a missing sample). The next central frame, or the end of the
        data, feeds it regardless."""
        held = self._held
        if held is not None and self.engine.upfront_fitted:
            for f in held[0]:
                slot = self._ufs[f.counter & (RECENT - 1)]
                if slot is None or slot[0] != f.counter:
                    return
        if held is not None and self.lat.active:
            if not all(self.lat.has(f.counter) for f in held[0]):
                return  # the lateral frames follow the central one too
        self.flush()

    def _feed(self, frames: list, rx_ts: float, invalid: bool) -> None:
        ic = self.ic
        lo, hi = ic.counts_min, ic.counts_max
        for f in frames:
            self._hist[f.counter & (RECENT - 1)] = (f.counter, f.x, f.y)
            self._note_counter(f.counter)
            ok_range = lo <= f.x <= hi and lo <= f.y <= hi
            ok = ok_range and not invalid and self.stream_fault is None
            if self._invalid_next:
                self._invalid_next -= 1
                ok = False
            if self._conflict_score > 0:
                self._conflict_score -= 1
            u, u_ok = self._take_ufs(f.counter)
            lat = self._take_lat(f.counter)
            if self.stream_fault == "sample_rate":
                # every input is on the wrong time base, not only the central one
                u_ok = False
                lat = None if lat is None else (0, False) * 6
            # one sample's error is that sample's: the batch's other samples are still fed
            self._guarded(self._step, f.x, f.y, ok, rx_ts, u, u_ok, lat)
            self.latency.add((time.time() - rx_ts) * 1e6)

    def _take_lat(self, counter: int) -> tuple | None:
        """The lateral sample for ``counter``; an error taking it is counted and logged, and
        the sample is fed as missing on every lateral channel (the index is kept: both
        engines stay on the same sample)."""
        if not self.lat.active:
            return None
        try:
            return self.lat.take(counter)
        except Exception as e:
            self.counts["internal_errors"] += 1
            self.internal_fault = f"lateral: {type(e).__name__}: {e}"
            log.exception("lateral sample %d could not be taken (counted, DTC set)", counter)
            return (0, False) * 6

    def _step(
        self,
        x: int,
        y: int,
        present: bool,
        rx_ts: float,
        u: int = 0,
        u_present: bool = False,
        lat: tuple | None = None,
    ) -> None:
        eng = self.engine
        self._variant_locked = True
        eng.step(x, y, present, u, u_present)
        k = eng.k - 1
        self.counts["samples_fed"] += 1
        # the deploy frame first: nothing after it (recording, status) may delay or stop it
        for stage, idx in (
            ("first", eng.fired_k),
            ("second", eng.second_k),
            ("pretensioner", eng.pret_k),
        ):
            if idx == k and stage not in self._stages_sent:
                self._send_deploy(stage, k, rx_ts)
        if lat is not None:
            # the lateral engine on the same sample (its Y is the central frame's), its deploy
            # frame at once; its error is counted and logged, and the frontal module's
            # recording and status still run
            try:
                fired = self.lat.step(y, present, lat, k)
            except Exception as e:
                fired = None
                self.counts["internal_errors"] += 1
                self.internal_fault = f"lateral: {type(e).__name__}: {e}"
                log.exception("lateral module failed at sample %d (counted, DTC set)", k)
            if fired:
                self._send_deploy_lat(fired, k, rx_ts)
        if self.recorder is not None:
            try:
                if self.lat.engine is None:
                    self.recorder.sample(eng)
                else:  # the EDR records the lateral event too
                    self.recorder.sample(eng, self.lat.engine)
            except Exception as e:
                self.counts["edr_errors"] += 1
                self.internal_fault = f"EDR: {type(e).__name__}: {e}"
                log.exception("EDR recording failed at sample %d (counted, DTC set)", k)
        if k % self.status_every == 0:
            self._send_status(k)

    def _send_deploy(self, stage: str, k: int, rx_timestamp: float) -> None:
        eng = self.engine
        self._stages_sent.add(stage)
        # in samples, as DecisionSample: in 0.5 ms steps it read 8.0 ms for 8.25 at 4 kHz
        # (helper 40); the receiver has the rate (TEST_EVENT's SampleRate)
        ttf_wake_n = k - eng.wake_k
        ttf_wake_ms = 1000.0 * ttf_wake_n / self.ic.fs_hz
        data = encode_message(
            ID_DEPLOY,
            self._next_alive(),
            Pretensioner=int(eng.pret_k >= 0),
            Stage1=int(eng.fired_k >= 0),
            Stage2=int(eng.second_k >= 0),
            DecisionSample=k & 0xFFFF,
            TtfWakeup=min(ttf_wake_n, 0xFFFF),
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
            "upfront": upfront_status(eng.upfront_fitted, eng.fe_u.fault),
        }
        self.deploy_events.append(ev)
        self.counts["deploy_sent"] += 1
        self._log(ev)

    def _send_deploy_lat(self, fired: list[str], k: int, rx_timestamp: float) -> None:
        data = encode_message(
            ID_DEPLOY_LAT, self._next_alive(), **self.lat.deploy_signals(fired, k)
        )
        self._send(can.Message(arbitration_id=ID_DEPLOY_LAT, data=data, is_extended_id=False))
        lat = (time.time() - rx_timestamp) * 1e6
        eng = self.lat.engine
        ev = {
            "event": "deploy_lateral",
            "outputs": fired,
            "fired_by": {o: eng.fired_by[o] for o in fired},
            "sample": k,
            "roll_direction": eng.roll_direction,
            "latency_us": round(lat, 1),
        }
        self.deploy_events.append(ev)
        self.counts["lat_deploy_sent"] += 1
        self._log(ev)

    def state(self) -> tuple[int, int]:
        eng = self.engine
        bits = 0
        fx = eng.fe_x.fault
        bits |= fault_status_bit(fx)  # the one fault table (firmware_model.paths.registry)
        if eng.fe_y.fault:
            bits |= 8
        if (
            self.counts["crc_errors"]
            or self.counts["ufs_crc_errors"]
            or self.counts["lat_crc_errors"]
            or self.counts["door_crc_errors"]
        ):
            bits |= 16
        if self.counts["counter_errors"] or self.counts["ufs_counter_errors"]:
            bits |= 32
        if self.counts["timeouts"]:
            bits |= 64
        if self.stream_fault or self.internal_fault:
            bits |= FAULT_BIT_STREAM
        lat = self.lat.engine
        if fx or self.stream_fault:
            st = STATE_FAULT
        elif eng.fired_k >= 0 or (
            lat is not None and any(v is not None for v in lat.outputs.values())
        ):
            st = STATE_DEPLOYED
        else:
            st = STATE_AWAKE if eng.awake else STATE_SLEEP
        return st, bits

    def _send_status(self, k: int) -> None:
        st, bits = self.state()
        eng = self.engine
        ufs_fault = int(bool(eng.upfront_fitted and eng.fe_u.fault))
        lat_faults = self.lat.fault_mask()
        lamp = int(
            bool(eng.fe_x.fault or eng.fe_y.fault or ufs_fault or lat_faults)
            or bool(self.stream_fault or self.internal_fault)
        )
        lat_bits = lateral_rx.fault_signals(lat_faults)
        data = encode_message(
            ID_STATUS,
            self._next_alive(),
            State=st,
            FaultBits=bits,
            WarningLamp=lamp,
            UpfrontFault=ufs_fault,
            **lat_bits,
            LastSample=k & 0xFFFF,
            FramesLost=min(self.counts["frames_lost"], 0xFFFF),
        )
        self._send(can.Message(arbitration_id=ID_STATUS, data=data, is_extended_id=False))
        self.counts["status_sent"] += 1

    def _send(self, msg: can.Message) -> None:
        try:
            self.bus.send(msg)
        except can.CanError as e:
            self.counts["send_errors"] += 1
            log.warning("send of 0x%03X failed: %s", msg.arbitration_id, e)

    def _next_alive(self) -> int:
        self._alive_out = (self._alive_out + 1) & 0xF
        return self._alive_out

    def _log(self, obj: dict) -> None:
        if self.log is not None:
            self.log.write(json.dumps(obj) + "\n")
            self.log.flush()

    # ---- reporting ---------------------------------------------------------------------------
    def result(self, t0_index: int = 0):
        """The firmware's result so far; a held frame is fed first (the end of the data)."""
        return self.call(self._result, t0_index)

    def _result(self, t0_index: int):
        self.flush()
        return self.engine.result(t0_index)

    def lateral_result(self, t0_index: int = 0) -> LateralResult | None:
        """The lateral module's result so far (None: no lateral sensors coded)."""
        return self.call(self._lateral_result, t0_index)

    def _lateral_result(self, t0_index: int) -> LateralResult | None:
        self.flush()
        return None if self.lat.engine is None else self.lat.engine.result(t0_index)

    def can_stats(self) -> dict:
        out = dict(self.counts)
        out["decision_latency_us"] = self.latency.summary()
        out["deploy_latency_us"] = (
            None if self.deploy_latency_us is None else round(self.deploy_latency_us, 1)
        )
        out["stream_fault"] = self.stream_fault
        if self.stream_fault_detail is not None:
            out["stream_fault_detail"] = self.stream_fault_detail
        out["internal_fault"] = self.internal_fault
        return out


__all__ = ["CONFIRM", "RECENT", "RX_CHECKS", "UFS_AHEAD", "FirmwareNode", "RxCheck"]
