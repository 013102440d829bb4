"""Crash-proof EDR memory: a file-backed image with A/B copies per slot and a CRC per record.

Image layout: a 64-byte header (magic, slot count, events seen, events not recorded because the
memory was full, CRC-32), then for each of ``SLOTS`` slots two copies of ``RECORD_SIZE`` bytes.
A record is written into the copy that is *not* the slot's current one, with a sequence number
one higher, then flushed and fsync'ed; the CRC sits at the end of the record, so a write cut
short by a power loss (or kill -9) leaves a copy whose CRC fails: it is reported as incomplete
and never used, and the slot's other copy, written and synced before, is still there. A locked
record's slot is never chosen for another event, so nothing can touch it. The header goes the
same way (its own two copies).
"""

from __future__ import annotations

import os
import struct
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

from ..errors import EdrStorageError
from .record import RECORD_SIZE, EventRecord, crc_ok, unpack

SLOTS = 3
HEADER_SIZE = 64
_HDR = struct.Struct("<8sHIII")  # magic, slots, seq, events_seen, events_not_recorded_full
HDR_MAGIC = b"ACUEDR1\0"
IMAGE_SIZE = 2 * HEADER_SIZE + SLOTS * 2 * RECORD_SIZE


@dataclass
class SlotState:
    record: EventRecord | None
    copy: int  # which copy (0/1) holds it, -1 if none
    incomplete_copies: int  # copies present but failing their CRC (a cut-short write)


@dataclass
class Header:
    seq: int = 0
    events_seen: int = 0
    events_not_recorded_full: int = 0


class EdrStore:
    def __init__(self, path: str | Path, fsync: bool = True, page_program_s: float = 0.0) -> None:
        """``page_program_s``: time to program one page (a module's flash takes about 1 ms);
        0 writes at file speed. Power-loss tests set it so that a kill lands inside a write as
        often as it would on the module, not only when the scheduler happens to allow it."""
        self.path = Path(path)
        self.fsync = fsync
        self.page_program_s = page_program_s
        if not self.path.exists():
            self.path.write_bytes(b"\xff" * IMAGE_SIZE)  # erased flash reads all ones
            self._sync_dir()
        if self.path.stat().st_size != IMAGE_SIZE:
            raise EdrStorageError(
                f"{self.path}: {self.path.stat().st_size} bytes, an EDR image has {IMAGE_SIZE}"
            )

    # ---- low level ---------------------------------------------------------------------------
    def _sync_dir(self) -> None:
        if self.fsync:
            fd = os.open(self.path.parent, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)

    def read_image(self) -> bytes:
        return self.path.read_bytes()

    PAGE = 256

    def _write_at(self, offset: int, data: bytes) -> None:
        # page by page, as flash is programmed: a power loss can stop between any two pages
        with open(self.path, "r+b") as f:
            f.seek(offset)
            for i in range(0, len(data), self.PAGE):
                f.write(data[i : i + self.PAGE])
                f.flush()
                if self.page_program_s:
                    time.sleep(self.page_program_s)
            if self.fsync:
                os.fsync(f.fileno())

    @staticmethod
    def _slot_offset(slot: int, copy: int) -> int:
        return 2 * HEADER_SIZE + (2 * slot + copy) * RECORD_SIZE

    # ---- header ------------------------------------------------------------------------------
    def header(self, image: bytes | None = None) -> Header:
        image = image or self.read_image()
        best = None
        for c in range(2):
            blob = image[c * HEADER_SIZE : (c + 1) * HEADER_SIZE]
            body, crc = blob[: _HDR.size], struct.unpack_from("<I", blob, _HDR.size)[0]
            if zlib.crc32(body) != crc:
                continue
            magic, _slots, seq, seen, full = _HDR.unpack(body)
            if magic == HDR_MAGIC and (best is None or seq > best.seq):
                best = Header(seq, seen, full)
        return best or Header()

    def write_header(self, h: Header) -> None:
        h = Header(h.seq + 1, h.events_seen, h.events_not_recorded_full)
        body = _HDR.pack(HDR_MAGIC, SLOTS, h.seq, h.events_seen, h.events_not_recorded_full)
        blob = (body + struct.pack("<I", zlib.crc32(body))).ljust(HEADER_SIZE, b"\0")
        self._write_at((h.seq % 2) * HEADER_SIZE, blob)

    # ---- slots -------------------------------------------------------------------------------
    def slots(self, image: bytes | None = None) -> list[SlotState]:
        image = image or self.read_image()
        out = []
        for s in range(SLOTS):
            best, best_copy, bad = None, -1, 0
            for c in range(2):
                o = self._slot_offset(s, c)
                blob = image[o : o + RECORD_SIZE]
                if blob == b"\xff" * RECORD_SIZE:
                    continue  # erased
                if not crc_ok(blob):
                    bad += 1
                    continue
                try:
                    rec = unpack(blob)
                except ValueError:
                    bad += 1
                    continue
                if best is None or rec.seq > best.seq:
                    best, best_copy = rec, c
            out.append(SlotState(best, best_copy, bad))
        return out

    def write_record(self, slot: int, rec: EventRecord) -> None:
        """A/B commit: into the slot's other copy with the next sequence number, then fsync."""
        state = self.slots()[slot]
        if (
            state.record is not None
            and state.record.has(1)
            and state.record.event_id != rec.event_id
        ):
            raise EdrStorageError(f"slot {slot} holds a locked record of another event")
        rec.seq = (state.record.seq + 1) if state.record is not None else 1
        copy = 1 - state.copy if state.copy >= 0 else 0
        self._write_at(self._slot_offset(slot, copy), rec.pack())

    def records(self) -> list[EventRecord]:
        return [s.record for s in self.slots() if s.record is not None]
