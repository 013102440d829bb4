"""EDR download and diagnostics over the diagnostic CAN: UDS (ISO 14229) over ISO-TP (ISO 15765-2).

The transport is can-isotp's ``NotifierBasedCanStack`` on the node's own notifier; requests are
parsed and responses built with udsoncan's ``Request`` / ``Response`` (udsoncan is a client
library: only the dispatch below is ours). Every request is executed on the module thread
(``FirmwareNode.call``), so a request never lands in the middle of a firmware step and never reads
a half-written EDR record.

Addressing: physical requests on 0x7E0, functional (every module) on 0x7DF; responses on 0x7E8.
Functional requests are answered for TesterPresent and ReadDataByIdentifier 0xF190 only, and,
as ISO 14229-1 says, their negative responses serviceNotSupported, subFunctionNotSupported and
requestOutOfRange are not sent.

Data identifiers (0x22): 0xF190 module identification (ASCII); 0xFA00 the image header (both
copies); 0xFA01 .. 0xFA06 slot 1..3, copy A/B (raw: the reader checks the CRCs); 0xFA10 ignition
cycle count at download (uint16).

Services and their security:

| service | sessions | security | |
|---|---|---|---|
| 0x10 DiagnosticSessionControl 01/03 | any | none | default and extended session; S3 timeout 5 s |
| 0x3E TesterPresent 00 | any | none | also functional; 0x80 (suppress) gets no response |
| 0x22 ReadDataByIdentifier | any | none | F190 also functional; the EDR header and slots: NRC 0x22 while the EDR captures |
| 0x11 ECUReset 01 (hard) | any | none | NRC 0x22 while awake, deployed, capturing or moving |
| 0x27 SecurityAccess 01/02 (level 1) | extended | - | seed 4 bytes; key = AES-128 CMAC(secret, seed)[:4] |
| 0x31 RoutineControl 01 0x0E01 | extended | level 1 | clear the unlocked EDR records (locked kept) |
| 0x31 RoutineControl 01 0x0E02 | extended | level 1 | clear every EDR record: NRC 0x22 if any is locked |

SecurityAccess: a wrong key is NRC 0x35 invalidKey; the third wrong key in a row is 0x36
exceededNumberOfAttempts and starts a 10 s delay, during which a seed request is 0x37
requiredTimeDelayNotExpired; a key without a seed is 0x24 requestSequenceError; an already
unlocked module answers a zero seed. The secret comes from a key file (``acu node
--security-key FILE``: 16 raw bytes or 32 hex digits); without one the module uses the published
development secret ``DEV_SECURITY_SECRET``, as development modules do (a production module's
secret is never in its documentation). A suppress-positive-response bit (0x80 in the
sub-function) suppresses positive responses only.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from pathlib import Path

import can
import isotp
import udsoncan
from cryptography.hazmat.primitives.ciphers import algorithms
from cryptography.hazmat.primitives.cmac import CMAC
from udsoncan import Request, Response, services
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection

from firmware_model.edr.record import FLAG_LOCKED, RECORD_SIZE
from firmware_model.edr.storage import HEADER_SIZE, SLOTS

from .codec import ID_DIAG_FUNCTIONAL, ID_DIAG_REQ, ID_DIAG_RESP

log = logging.getLogger(__name__)

DID_IDENT, DID_HEADER, DID_IGNITION = 0xF190, 0xFA00, 0xFA10
DID_SLOTS = tuple(0xFA01 + i for i in range(2 * SLOTS))
EDR_DIDS = frozenset({DID_HEADER, *DID_SLOTS})
RID_CLEAR_UNLOCKED, RID_CLEAR_ALL = 0x0E01, 0x0E02
DEV_SECURITY_SECRET = bytes.fromhex("00112233445566778899aabbccddeeff")
SECURITY_ATTEMPTS = 3
SECURITY_DELAY_S = 10.0
S3_TIMEOUT_S = 5.0
ISOTP_PARAMS = {
    "tx_padding": 0xCC,
    "tx_data_min_length": 8,
    "max_frame_size": 4095,
    "blocking_send": False,
    "stmin": 0,
    "blocksize": 0,
}
Code = Response.Code
# negative responses not sent to a functional request (ISO 14229-1, 7.5)
_QUIET_FUNCTIONAL = {
    Code.ServiceNotSupported,
    Code.SubFunctionNotSupported,
    Code.RequestOutOfRange,
    Code.ServiceNotSupportedInActiveSession,
    Code.SubFunctionNotSupportedInActiveSession,
}


def security_key(secret: bytes, seed: bytes) -> bytes:
    """The level-1 key for a seed: AES-128 CMAC of the seed under the secret, first 4 bytes."""
    c = CMAC(algorithms.AES(secret))
    c.update(seed)
    return c.finalize()[:4]


def _address(server: bool, functional: bool = False) -> isotp.Address:
    if server:
        rx = ID_DIAG_FUNCTIONAL if functional else ID_DIAG_REQ
        return isotp.Address(isotp.AddressingMode.Normal_11bits, rxid=rx, txid=ID_DIAG_RESP)
    return isotp.Address(isotp.AddressingMode.Normal_11bits, rxid=ID_DIAG_RESP, txid=ID_DIAG_REQ)


class UdsServer:
    """The transport side: ISO-TP stacks (physical and functional) and the serving thread. The
    dispatch (``Diagnostics``) runs on the module thread through ``node.call``."""

    def __init__(
        self,
        bus: can.BusABC,
        notifier: can.Notifier,
        node,
        secret: bytes | None = None,
        clock=time.monotonic,
    ) -> None:
        self.node = node
        self.diagnostics = Diagnostics(node, secret, clock)
        self.handle = self.diagnostics.handle
        self.stack = isotp.NotifierBasedCanStack(
            bus, notifier, address=_address(True), params=ISOTP_PARAMS
        )
        self.functional = isotp.NotifierBasedCanStack(
            bus, notifier, address=_address(True, functional=True), params=ISOTP_PARAMS
        )
        self.stop_event = threading.Event()
        self.thread = threading.Thread(target=self._serve, name="uds-server", daemon=True)
        self.requests = 0

    def start(self) -> UdsServer:
        self.stack.start()
        self.functional.start()
        self.thread.start()
        return self

    def stop(self) -> None:
        self.stop_event.set()
        self.thread.join(timeout=2)
        self.stack.stop()
        self.functional.stop()

    def _serve(self) -> None:
        while not self.stop_event.is_set():
            for stack, functional in ((self.stack, False), (self.functional, True)):
                payload = stack.recv(block=not functional, timeout=0.02)
                if payload is None:
                    continue
                self.requests += 1
                payload = bytes(payload)
                try:
                    # executed by the module thread: one owner of the module's state
                    response = self.node.call(self.handle, payload, functional)
                except Exception as e:
                    log.exception("UDS request %s failed: answered generalReject", payload.hex())
                    self.node.internal_fault = f"UDS: {type(e).__name__}: {e}"
                    response = bytes([0x7F, payload[0] if payload else 0, Code.GeneralReject])
                if response is not None:
                    self.stack.send(response)  # physical response, also to a functional request


class Diagnostics:
    """The UDS dispatch and its session and security state (see the module docstring)."""

    def __init__(self, node, secret: bytes | None = None, clock=time.monotonic) -> None:
        self.node = node
        self.secret = DEV_SECURITY_SECRET if secret is None else secret
        self.clock = clock
        self.session = 1
        self.unlocked = False
        self._seed: bytes | None = None
        self._failed = 0
        self._delay_until = 0.0
        self._last_request = clock()

    # ---- the dispatch ----------------------------------------------------------------------------
    def _did(self, did: int) -> bytes | None:
        rec = self.node.recorder
        if did == DID_IDENT:
            return b"ACU-EMULATOR 0.1"
        if rec is None:
            return None
        image = rec.store.read_image()
        if did == DID_HEADER:
            return image[: 2 * HEADER_SIZE]
        if did in DID_SLOTS:
            i = DID_SLOTS.index(did)
            o = 2 * HEADER_SIZE + i * RECORD_SIZE
            return image[o : o + RECORD_SIZE]
        if did == DID_IGNITION:
            return int(rec.vehicle.get("IgnitionCycle", 0)).to_bytes(2, "little")
        return None

    def handle(self, payload: bytes, functional: bool = False) -> bytes | None:
        """The response to one request, or None when none is sent."""
        if not payload:  # an empty ISO-TP payload has no service id to answer for
            return (
                None
                if functional
                else bytes([0x7F, 0x00, Code.IncorrectMessageLengthOrInvalidFormat])
            )
        now = self.clock()
        if now - self._last_request > S3_TIMEOUT_S and self.session != 1:
            self._to_default()  # S3 expired: back to the default session, locked
        self._last_request = now
        try:
            req = Request.from_payload(payload)
        except Exception:  # udsoncan raises plain exceptions for unknown service ids
            req = None
        svc = None if req is None else req.service
        if svc is None:
            return None if functional else bytes([0x7F, payload[0], Code.ServiceNotSupported])
        if functional and svc not in (services.TesterPresent, services.ReadDataByIdentifier):
            return None
        if svc.use_subfunction() and len(payload) < 2:
            return self._neg(svc, Code.IncorrectMessageLengthOrInvalidFormat, functional)
        settle = getattr(self.node, "settle_capture", None)
        if settle is not None:  # a silent stream's capture has ended: commit it before reading
            settle()
        out = self._dispatch(svc, req, payload, functional)
        if out is None:
            return None
        if out[0] == 0x7F:
            return None if functional and out[2] in _QUIET_FUNCTIONAL else out
        if req.suppress_positive_response:
            return None
        return out

    @staticmethod
    def _neg(svc, code: int, functional: bool = False) -> bytes | None:
        if functional and code in _QUIET_FUNCTIONAL:
            return None
        return Response(svc, code).get_payload()

    def _to_default(self) -> None:
        self.session = 1
        self.unlocked = False
        self._seed = None

    def _dispatch(self, svc, req: Request, payload: bytes, functional: bool) -> bytes | None:
        data = req.data or b""
        sub = req.subfunction
        if svc is services.ReadDataByIdentifier:
            if len(data) == 0 or len(data) % 2:
                return Response(svc, Code.IncorrectMessageLengthOrInvalidFormat).get_payload()
            dids = [int.from_bytes(data[i : i + 2], "big") for i in range(0, len(data), 2)]
            rec = self.node.recorder
            if rec is not None and rec.capturing and any(d in EDR_DIDS for d in dids):
                # a slot being written: its newest copy is half an event, which a retrieval
                # tool would report as a power loss (helper 30); the capture ends on its own
                return Response(svc, Code.ConditionsNotCorrect).get_payload()
            out = bytearray()
            for i in range(0, len(data), 2):
                did = int.from_bytes(data[i : i + 2], "big")
                value = self._did(did) if not functional or did == DID_IDENT else None
                if value is None:
                    return Response(svc, Code.RequestOutOfRange).get_payload()
                out += data[i : i + 2] + value
            if len(out) + 1 > ISOTP_PARAMS["max_frame_size"]:
                return Response(svc, Code.ResponseTooLong).get_payload()
            return Response(svc, Code.PositiveResponse, data=bytes(out)).get_payload()
        if svc is services.DiagnosticSessionControl:
            if data:
                return Response(svc, Code.IncorrectMessageLengthOrInvalidFormat).get_payload()
            if sub not in (1, 3):
                return Response(svc, Code.SubFunctionNotSupported).get_payload()
            if sub != self.session:
                self._to_default()
                self.session = sub
            timing = bytes([0x00, 0x32, 0x01, 0xF4])  # P2 50 ms, P2* 5000 ms
            return Response(svc, Code.PositiveResponse, data=bytes([sub]) + timing).get_payload()
        if svc is services.ECUReset:
            if data:
                return Response(svc, Code.IncorrectMessageLengthOrInvalidFormat).get_payload()
            if sub != 1:
                return Response(svc, Code.SubFunctionNotSupported).get_payload()
            why = self.node.reset_refusal()
            if why is not None:
                log.info("ECUReset refused: %s", why)
                return Response(svc, Code.ConditionsNotCorrect).get_payload()
            self.node.power_cycle()
            self._to_default()
            return Response(svc, Code.PositiveResponse, data=b"\x01").get_payload()
        if svc is services.TesterPresent:
            if data:
                return Response(svc, Code.IncorrectMessageLengthOrInvalidFormat).get_payload()
            if sub != 0:
                return Response(svc, Code.SubFunctionNotSupported).get_payload()
            return Response(svc, Code.PositiveResponse, data=b"\x00").get_payload()
        if svc is services.SecurityAccess:
            return self._security(svc, sub, data)
        if svc is services.RoutineControl:
            return self._routine(svc, sub, data)
        return Response(svc, Code.ServiceNotSupported).get_payload()

    def _security(self, svc, sub: int, data: bytes) -> bytes:
        if self.session != 3:
            return Response(svc, Code.ServiceNotSupportedInActiveSession).get_payload()
        if sub == 1:  # requestSeed, level 1
            if data:
                return Response(svc, Code.IncorrectMessageLengthOrInvalidFormat).get_payload()
            if self.clock() < self._delay_until:
                return Response(svc, Code.RequiredTimeDelayNotExpired).get_payload()
            if self.unlocked:
                return Response(svc, Code.PositiveResponse, data=b"\x01" + bytes(4)).get_payload()
            self._seed = os.urandom(4)
            return Response(svc, Code.PositiveResponse, data=b"\x01" + self._seed).get_payload()
        if sub == 2:  # sendKey, level 1
            if self._seed is None:
                return Response(svc, Code.RequestSequenceError).get_payload()
            if len(data) != 4:
                return Response(svc, Code.IncorrectMessageLengthOrInvalidFormat).get_payload()
            seed, self._seed = self._seed, None  # one key per seed
            if data != security_key(self.secret, seed):
                self._failed += 1
                if self._failed >= SECURITY_ATTEMPTS:
                    self._failed = 0
                    self._delay_until = self.clock() + SECURITY_DELAY_S
                    log.warning(
                        "SecurityAccess: %d wrong keys, %.0f s delay",
                        SECURITY_ATTEMPTS,
                        SECURITY_DELAY_S,
                    )
                    return Response(svc, Code.ExceedNumberOfAttempts).get_payload()
                return Response(svc, Code.InvalidKey).get_payload()
            self._failed = 0
            self.unlocked = True
            return Response(svc, Code.PositiveResponse, data=b"\x02").get_payload()
        return Response(svc, Code.SubFunctionNotSupported).get_payload()

    def _routine(self, svc, sub: int, data: bytes) -> bytes:
        if sub != 1:
            return Response(svc, Code.SubFunctionNotSupported).get_payload()
        if len(data) != 2:
            return Response(svc, Code.IncorrectMessageLengthOrInvalidFormat).get_payload()
        rid = int.from_bytes(data, "big")
        if rid not in (RID_CLEAR_UNLOCKED, RID_CLEAR_ALL):
            return Response(svc, Code.RequestOutOfRange).get_payload()
        if self.session != 3:
            return Response(svc, Code.ServiceNotSupportedInActiveSession).get_payload()
        if not self.unlocked:
            return Response(svc, Code.SecurityAccessDenied).get_payload()
        rec = self.node.recorder
        if rec is None or rec.capturing:
            return Response(svc, Code.ConditionsNotCorrect).get_payload()
        slots = rec.store.slots()
        locked = [
            i for i, s in enumerate(slots) if s.record is not None and s.record.has(FLAG_LOCKED)
        ]
        if rid == RID_CLEAR_ALL and locked:
            log.info("clear all EDR records refused: %d locked", len(locked))
            return Response(svc, Code.ConditionsNotCorrect).get_payload()
        cleared = 0
        for i, s in enumerate(slots):
            if i in locked or s.record is None:  # a corrupt slot may be a locked one: kept
                continue
            rec.store.erase_slot(i)
            cleared += 1
        log.info("EDR: %d unlocked record(s) cleared, %d locked kept", cleared, len(locked))
        return Response(
            svc, Code.PositiveResponse, data=b"\x01" + data + bytes([cleared, len(locked)])
        ).get_payload()


class RawCodec(udsoncan.DidCodec):
    def encode(self, *args) -> bytes:
        return bytes(args[0])

    def decode(self, payload: bytes) -> bytes:
        return bytes(payload)

    def __len__(self) -> int:
        raise udsoncan.DidCodec.ReadAllRemainingData


def _client(bus: can.BusABC, notifier: can.Notifier) -> Client:
    stack = isotp.NotifierBasedCanStack(bus, notifier, address=_address(False), params=ISOTP_PARAMS)
    conn = PythonIsoTpConnection(stack)
    dids = {d: RawCodec for d in (DID_IDENT, DID_HEADER, DID_IGNITION, *DID_SLOTS)}
    return Client(
        conn,
        config={
            "data_identifiers": dids,
            "request_timeout": 10.0,
            "p2_timeout": 10.0,
            "p2_star_timeout": 20.0,
        },
    )


# how long a retrieval waits for a capture in progress to end (NRC 0x22 on the EDR's DIDs):
# a request ends one whose stream has been silent for ``node.CAPTURE_SILENCE_S``
CAPTURE_WAIT_S = 10.0


def download_image(bus: can.BusABC, out: str | Path, wait_s: float = CAPTURE_WAIT_S) -> dict:
    """Read the EDR image like a retrieval tool: header and every slot copy, byte for byte.
    While the module captures an event it answers the EDR's DIDs with NRC 0x22: the download
    starts again, for up to ``wait_s``, so it is always one image, never half an event."""
    deadline = time.monotonic() + wait_s
    with can.Notifier(bus, [], timeout=0.05) as notifier, _client(bus, notifier) as client:
        ident = client.read_data_by_identifier(DID_IDENT).service_data.values[DID_IDENT]
        while True:
            try:
                parts = [
                    client.read_data_by_identifier(did).service_data.values[did]
                    for did in (DID_HEADER, *DID_SLOTS)
                ]
                break
            except udsoncan.exceptions.NegativeResponseException as e:
                if e.response.code != Code.ConditionsNotCorrect or time.monotonic() > deadline:
                    raise
                time.sleep(0.2)  # the module is capturing an event
        ign = client.read_data_by_identifier(DID_IGNITION).service_data.values[DID_IGNITION]
    image = b"".join(parts)
    Path(out).write_bytes(image)
    return {
        "module": ident.decode(errors="replace"),
        "bytes": len(image),
        "out": str(out),
        "ignition_cycles_at_download": int.from_bytes(ign, "little"),
    }


def ecu_reset(bus: can.BusABC) -> None:
    with can.Notifier(bus, [], timeout=0.05) as notifier, _client(bus, notifier) as client:
        client.ecu_reset(1)
