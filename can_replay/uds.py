"""EDR download over the diagnostic CAN: UDS (ISO 14229) over ISO-TP (ISO 15765-2).

The transport is can-isotp's ``NotifierBasedCanStack`` on the node's own notifier; requests are
parsed and responses built with udsoncan's ``Request`` / ``Response`` (only the dispatch below is
ours: udsoncan is a client library). Data identifiers:

    0xF190  module identification (ASCII)
    0xFA00  the image header (both copies, 128 bytes)
    0xFA01 .. 0xFA06  slot 1..3, copy A/B (raw, as stored: the reader checks the CRCs)
    0xFA10  ignition cycle count at download (uint16)

Services: ReadDataByIdentifier (0x22), DiagnosticSessionControl (0x10), ECUReset (0x11: a hard
reset power-cycles the emulated firmware), TesterPresent (0x3E). Negative responses per ISO
14229: serviceNotSupported, subFunctionNotSupported, incorrectMessageLengthOrInvalidFormat,
requestOutOfRange (unknown identifier), responseTooLong.
"""

from __future__ import annotations

import threading
from pathlib import Path

import can
import isotp
import udsoncan
from udsoncan import Request, Response, services
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection

from firmware_model.edr.record import RECORD_SIZE
from firmware_model.edr.storage import HEADER_SIZE, SLOTS

from .codec import ID_DIAG_REQ, ID_DIAG_RESP

DID_IDENT, DID_HEADER, DID_IGNITION = 0xF190, 0xFA00, 0xFA10
DID_SLOTS = tuple(0xFA01 + i for i in range(2 * SLOTS))
ISOTP_PARAMS = {
    "tx_padding": 0xCC,
    "tx_data_min_length": 8,
    "max_frame_size": 4095,
    "blocking_send": False,
    "stmin": 0,
    "blocksize": 0,
}
Code = Response.Code


def _address(server: bool) -> isotp.Address:
    if server:
        return isotp.Address(
            isotp.AddressingMode.Normal_11bits, rxid=ID_DIAG_REQ, txid=ID_DIAG_RESP
        )
    return isotp.Address(isotp.AddressingMode.Normal_11bits, rxid=ID_DIAG_RESP, txid=ID_DIAG_REQ)


class UdsServer:
    def __init__(self, bus: can.BusABC, notifier: can.Notifier, node) -> None:
        self.node = node
        self.stack = isotp.NotifierBasedCanStack(
            bus, notifier, address=_address(True), params=ISOTP_PARAMS
        )
        self.stop_event = threading.Event()
        self.thread = threading.Thread(target=self._serve, name="uds-server", daemon=True)
        self.requests = 0

    def start(self) -> UdsServer:
        self.stack.start()
        self.thread.start()
        return self

    def stop(self) -> None:
        self.stop_event.set()
        self.thread.join(timeout=2)
        self.stack.stop()

    def _serve(self) -> None:
        while not self.stop_event.is_set():
            payload = self.stack.recv(block=True, timeout=0.1)
            if payload is None:
                continue
            self.requests += 1
            self.stack.send(self.handle(bytes(payload)))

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

    def handle(self, payload: bytes) -> bytes:
        if not payload:  # an empty ISO-TP payload has no service id to answer for
            return bytes([0x7F, 0x00, Code.IncorrectMessageLengthOrInvalidFormat])
        try:
            req = Request.from_payload(payload)
        except Exception:  # udsoncan raises plain exceptions for unknown service ids
            sid = payload[0] if payload else 0
            return bytes([0x7F, sid, Code.ServiceNotSupported])
        svc = req.service
        data = req.data or b""
        if svc is services.ReadDataByIdentifier:
            if len(data) == 0 or len(data) % 2:
                return Response(svc, Code.IncorrectMessageLengthOrInvalidFormat).get_payload()
            out = bytearray()
            for i in range(0, len(data), 2):
                did = int.from_bytes(data[i : i + 2], "big")
                value = self._did(did)
                if value is None:
                    return Response(svc, Code.RequestOutOfRange).get_payload()
                out += data[i : i + 2] + value
            if len(out) + 1 > ISOTP_PARAMS["max_frame_size"]:
                return Response(svc, Code.ResponseTooLong).get_payload()
            return Response(svc, Code.PositiveResponse, data=bytes(out)).get_payload()
        if svc is services.DiagnosticSessionControl:
            if len(data) != 0 or req.subfunction not in (1, 3):
                code = (
                    Code.IncorrectMessageLengthOrInvalidFormat
                    if data
                    else Code.SubFunctionNotSupported
                )
                return Response(svc, code).get_payload()
            timing = bytes([0x00, 0x32, 0x01, 0xF4])  # P2 50 ms, P2* 5000 ms
            return Response(
                svc, Code.PositiveResponse, data=bytes([req.subfunction]) + timing
            ).get_payload()
        if svc is services.ECUReset:
            if req.subfunction != 1 or data:
                return Response(
                    svc,
                    Code.SubFunctionNotSupported
                    if not data
                    else Code.IncorrectMessageLengthOrInvalidFormat,
                ).get_payload()
            self.node.power_cycle()
            return Response(svc, Code.PositiveResponse, data=b"\x01").get_payload()
        if svc is services.TesterPresent:
            if req.subfunction != 0:
                return Response(svc, Code.SubFunctionNotSupported).get_payload()
            return Response(svc, Code.PositiveResponse, data=b"\x00").get_payload()
        return bytes([0x7F, payload[0], Code.ServiceNotSupported])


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


def download_image(bus: can.BusABC, out: str | Path) -> dict:
    """Read the EDR image like a retrieval tool: header and every slot copy, byte for byte."""
    notifier = can.Notifier(bus, [], timeout=0.05)
    try:
        with _client(bus, notifier) as client:
            ident = client.read_data_by_identifier(DID_IDENT).service_data.values[DID_IDENT]
            parts = [client.read_data_by_identifier(DID_HEADER).service_data.values[DID_HEADER]]
            for did in DID_SLOTS:
                parts.append(client.read_data_by_identifier(did).service_data.values[did])
            ign = client.read_data_by_identifier(DID_IGNITION).service_data.values[DID_IGNITION]
    finally:
        notifier.stop()
    image = b"".join(parts)
    Path(out).write_bytes(image)
    return {
        "module": ident.decode(errors="replace"),
        "bytes": len(image),
        "out": str(out),
        "ignition_cycles_at_download": int.from_bytes(ign, "little"),
    }


def ecu_reset(bus: can.BusABC) -> None:
    notifier = can.Notifier(bus, [], timeout=0.05)
    try:
        with _client(bus, notifier) as client:
            client.ecu_reset(1)
    finally:
        notifier.stop()
