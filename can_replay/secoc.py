"""Authenticated sample frames, in the manner of AUTOSAR SecOC (Secure Onboard Communication).

Why: AUTOSAR E2E (profiles 2 and 5) protects against *faults* (corruption, loss, repetition,
delay), not against an *attacker*: its data IDs are in the DBC and the CRC is public, so anyone on
the bus can compute a valid frame. SecOC adds a message authentication code over a freshness
value with a key shared by sender and receiver.

Three frames (CAN FD, 64 bytes, layouts in ``acu.dbc``) share one layout around their
samples: ``ACC_SAMPLES_FD_AUTH`` (0x082, the central X and Y), ``LAT_SAMPLES_FD_AUTH`` (0x085,
the lateral module's central Z, roll-rate gyro and B-pillar satellites, sent instead of
LAT_SAMPLE whenever the central samples are authenticated: otherwise a forged Z could arm the
rollover safing of a module whose user believes it protected) and ``DOOR_SAMPLES_FD_AUTH``
(0x087, the door pressure sensors, instead of DOOR_SAMPLE: otherwise a forged door rise would
arm the door path, which needs the B-pillar satellite beside it but not the central safing)::

    bytes 0-1   E2E profile 5 CRC-16 (over bytes 2..59 and the frame's own E2E data ID)
    byte  2     alive counter, bytes 3-4 sample counter (16 bit), byte 5 NSamples
    bytes 6-53  0x082: 12 x (AccelX, AccelY) int16; 0x085: 6 x (AccelZ, RollRate, AccelSL,
                AccelSR) int16; 0x087: 12 x (DoorPressureL, DoorPressureR) int16
    bytes 54-59 freshness value, 48 bit little endian: the frame's first sample as 0.5 ms ticks
                since the Unix epoch on the sender's clock (a time-based freshness value)
    bytes 60-63 MAC: AES-128 CMAC (NIST SP 800-38B) over the data ID (the frame's CAN ID, 2
                bytes, big endian) and bytes 0..59, truncated to its 32 most significant bits
                (SecOC's truncated MAC): a central frame's bytes never verify as lateral ones,
                nor as door ones (0x082 and 0x087 have the same layout)

The doors have a frame of their own rather than a place in LAT_SAMPLES_FD_AUTH: its 48 bytes of
samples are full (6 x 4 int16), and fitting the doors in would mean 4 samples a frame, a new
layout for every existing log and tool, and door bytes in every variant without door sensors.
12 door samples a frame end where every central frame does, so the side decision, which under
SecOC waits for the central frame anyway, loses no time to them.

Receiver rules (``Verifier``, one per frame: each stream has its own freshness ordering): the
MAC must match (else ``mac_errors``); the freshness value must be strictly greater than the last
one accepted for that frame and not older than ``FRESHNESS_WINDOW_S`` on the receiver's clock
(else ``freshness_errors``): a recording replayed later, or the same frame sent twice, is
rejected. The freshness check is the only place where the node reads a wall clock: it is
a question of *when a frame was made*, not of the firmware's sample time, which stays the sample
counter. A 32-bit MAC gives a forger one chance in 4.3e9 per frame.

The CMAC is the ``cryptography`` package's (OpenSSL); nothing cryptographic is written here.
"""

from __future__ import annotations

import time
from pathlib import Path

from cryptography.hazmat.primitives.ciphers import algorithms
from cryptography.hazmat.primitives.cmac import CMAC

from .errors import SecOCKeyError

MAC_BYTES = 4
FV_BYTES = 6
TICKS_PER_S = 2000  # freshness ticks: 0.5 ms
FRESHNESS_WINDOW_S = 2.0


def load_key(path: str | Path) -> bytes:
    """A 128-bit key from a file: 16 raw bytes, or 32 hexadecimal digits (whitespace ignored).

    :raises SecOCKeyError: the file is missing, unreadable or not a 128-bit key
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise SecOCKeyError(f"--secoc-key {path}: cannot read: {e.strerror or e}") from None
    if len(raw) == 16:
        return raw
    text = raw.decode("ascii", errors="replace").strip().replace(" ", "")
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != 16:
        raise SecOCKeyError(
            f"--secoc-key {path}: expected 16 raw bytes or 32 hex digits (AES-128), "
            f"found {len(raw)} bytes"
        )
    return key


def mac(key: bytes, data_id: int, authentic: bytes) -> bytes:
    """Truncated AES-128 CMAC over the data ID and the authentic part of the frame."""
    c = CMAC(algorithms.AES(key))
    c.update(data_id.to_bytes(2, "big") + authentic)
    return c.finalize()[:MAC_BYTES]


def now_ticks(clock=time.time) -> int:
    return int(clock() * TICKS_PER_S)


class Verifier:
    """The receiving side's SecOC state: key, last accepted freshness value, error counts."""

    def __init__(self, key: bytes, data_id: int, clock=time.time) -> None:
        self.key = key
        self.data_id = data_id
        self.clock = clock
        self.last_fv = -1

    def check(self, frame: bytes) -> str | None:
        """None when ``frame`` is authentic and fresh, else "mac" or "freshness"."""
        n = len(frame) - MAC_BYTES
        if mac(self.key, self.data_id, frame[:n]) != frame[n:]:
            return "mac"
        fv = int.from_bytes(frame[n - FV_BYTES : n], "little")
        if fv <= self.last_fv or fv < now_ticks(self.clock) - FRESHNESS_WINDOW_S * TICKS_PER_S:
            return "freshness"
        self.last_fv = fv
        return None
