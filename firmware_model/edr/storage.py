"""Crash-proof EDR memory: a file-backed image with A/B copies per slot and a CRC per record.

Image layout: a 64-byte header (magic, slot count, events seen, events not recorded because the
memory was full, CRC-32), then for each of ``SLOTS`` slots two copies of ``RECORD_SIZE`` bytes.
A record is written into the copy that is *not* the slot's current one, with a sequence number
one higher, then flushed and fsync'ed; the CRC sits at the end of the record, so a write cut
short by a power loss (or kill -9) leaves a copy whose CRC fails: it is reported as incomplete
and never used, and the slot's other copy, written and synced before, is still there. A locked
record's slot is never chosen for another event, so nothing can touch it. The header goes the
same way (its own two copies).

Reading (``analyse_image``, ``read_image_file``) never writes: a missing file is an error, not an
erased image. Every copy gets a state: ``valid``, ``erased`` (all ones, or all ones but for a few
bit errors, noted), ``corrupt`` (CRC fails, or implausible contents) or
``unsupported version`` (another record or image format's magic). A slot's state follows from its
two copies: ``valid``, ``corrupt copy`` (a record shown, the other copy corrupt), ``only copy
corrupt`` / ``both copies corrupt`` (nothing readable: a record was there and is lost),
``unsupported version`` or ``erased``. ``newest`` says whether what is shown is certainly the
slot's newest write: not when the other copy is unreadable, unless the shown record is locked and
complete (nothing is written into a slot after that, so the unreadable copy is the older one).
An image with no valid or erased copy anywhere is "not an EDR image".
"""

from __future__ import annotations

import os
import struct
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

from ..errors import EdrStorageError
from .record import (
    FLAG_COMPLETE,
    FLAG_LOCKED,
    MAGIC,
    RECORD_SIZE,
    EventRecord,
    crc_ok,
    unpack,
)

SLOTS = 3
HEADER_SIZE = 64
_HDR = struct.Struct("<8sHIII")  # magic, slots, seq, events_seen, events_not_recorded_full
# 5: the records are format 5 (``record.MAGIC``), a size of their own: an image of format 4 (or
# older) has another size and is refused as an unsupported image version, never read as this one
HDR_MAGIC = b"ACUEDR5\0"
IMAGE_SIZE = 2 * HEADER_SIZE + SLOTS * 2 * RECORD_SIZE


# copy states
VALID, ERASED, CORRUPT, UNSUPPORTED = "valid", "erased", "corrupt", "unsupported version"
# slot (and header) states beyond those
CORRUPT_COPY, ONLY_COPY_CORRUPT, BOTH_CORRUPT = (
    "corrupt copy",
    "only copy corrupt",
    "both copies corrupt",
)
SLOT_STATES = (VALID, CORRUPT_COPY, BOTH_CORRUPT, ONLY_COPY_CORRUPT, UNSUPPORTED, ERASED)
# An erased copy with at most this many zero bits is erased flash with bit errors, not a record:
# a record's magic alone has more zero bits, and a cut-short write leaves whole 256-byte pages.
ERASED_BIT_ERRORS = 8
_MAGIC_NAME = MAGIC.rstrip(b"\0").decode()
FS_RANGE_HZ = (500, 20_000)  # the calibration's module.fs_hz range: outside it is no record of ours


@dataclass
class CopyState:
    state: str  # VALID, ERASED, CORRUPT or UNSUPPORTED
    seq: int | None = None  # valid copies: the write's sequence number
    detail: str = ""


@dataclass
class SlotState:
    record: EventRecord | None
    copy: int  # which copy (0/1) holds it, -1 if none
    incomplete_copies: int  # copies present but unusable (failing their CRC, or unsupported)
    copies: tuple[CopyState, ...] = ()
    state: str = ERASED  # one of SLOT_STATES
    newest: bool = True  # the record shown (or the emptiness) is certainly the newest write
    detail: str = ""

    @property
    def data_lost(self) -> bool:
        """Something written here cannot be read, or may be newer than what is shown."""
        return not self.newest


@dataclass
class Header:
    seq: int = 0
    events_seen: int = 0
    events_not_recorded_full: int = 0


@dataclass
class HeaderState:
    header: Header
    copies: tuple[CopyState, ...]
    state: str
    newest: bool
    detail: str = ""


@dataclass
class ImageState:
    header: HeaderState
    slots: list[SlotState]

    @property
    def data_lost(self) -> bool:
        return not self.header.newest or any(s.data_lost for s in self.slots)


def _zero_bits(blob: bytes) -> int:
    return sum(bin(b ^ 0xFF).count("1") for b in blob)


def _erased(blob: bytes) -> CopyState | None:
    if blob == b"\xff" * len(blob):
        return CopyState(ERASED)
    n = _zero_bits(blob) if blob.count(0xFF) >= len(blob) - ERASED_BIT_ERRORS else None
    if n is not None and n <= ERASED_BIT_ERRORS:
        return CopyState(ERASED, detail=f"erased flash with {n} bit error(s)")
    return None


def _record_copy(blob: bytes) -> tuple[CopyState, EventRecord | None]:
    e = _erased(blob)
    if e is not None:
        return e, None
    magic = blob[: len(MAGIC)]
    if magic != MAGIC:
        if magic[:4] == MAGIC[:4]:
            # another version's magic; but if our magic makes the CRC good, it is one of our
            # records with a flipped version byte, i.e. corrupt, not another format
            fixed = MAGIC + blob[len(MAGIC) :]
            ver = magic.rstrip(b"\0").decode("ascii", "replace")
            if crc_ok(fixed):
                return CopyState(
                    CORRUPT,
                    detail=f"version field damaged: reads {ver!r}, an unsupported version, but "
                    f"the CRC checks with {_MAGIC_NAME!r}",
                ), None
            return CopyState(
                UNSUPPORTED,
                detail=f"record format {ver!r}; this reader knows {_MAGIC_NAME!r}",
            ), None
        if not crc_ok(blob):
            return CopyState(CORRUPT, detail="CRC mismatch"), None
        return CopyState(CORRUPT, detail="not an EDR record (magic)"), None
    if not crc_ok(blob):
        return CopyState(CORRUPT, detail="CRC mismatch"), None
    try:
        rec = unpack(blob)
    except (ValueError, struct.error) as e:
        return CopyState(CORRUPT, detail=f"cannot parse: {e}"), None
    if not FS_RANGE_HZ[0] <= rec.fs_hz <= FS_RANGE_HZ[1]:
        # CRC-valid but implausible: a crafted or foreign record; its times cannot be converted
        return CopyState(CORRUPT, detail=f"implausible sample rate {rec.fs_hz} Hz"), None
    return CopyState(VALID, seq=rec.seq), rec


def _slot_state(copies: list[tuple[CopyState, EventRecord | None]]) -> SlotState:
    states = tuple(c for c, _ in copies)
    valid = [(r.seq, i, r) for i, (c, r) in enumerate(copies) if r is not None]
    bad = sum(c.state in (CORRUPT, UNSUPPORTED) for c in states)
    kinds = {c.state for c in states}
    if valid:
        seq, i, rec = max(valid, key=lambda t: (t[0], -t[1]))
        other = states[1 - i]
        if other.state in (VALID, ERASED):
            return SlotState(rec, i, bad, states, VALID, True)
        final = rec.has(FLAG_LOCKED) and rec.has(FLAG_COMPLETE)
        state = UNSUPPORTED if other.state == UNSUPPORTED else CORRUPT_COPY
        detail = f"copy {'AB'[1 - i]} {other.state}"
        if other.detail:
            detail += f" ({other.detail})"
        if final:
            detail += "; the record shown is locked and complete, so it is the newest write"
        else:
            detail += (
                f"; the record shown (copy {'AB'[i]}, write {seq}) may be OLDER than the "
                "unreadable copy"
            )
        return SlotState(rec, i, bad, states, state, final, detail)
    if kinds == {ERASED}:
        notes = "; ".join(c.detail for c in states if c.detail)
        return SlotState(None, -1, 0, states, ERASED, True, notes)
    details = "; ".join(
        f"copy {'AB'[i]} {c.state}" + (f" ({c.detail})" if c.detail else "")
        for i, c in enumerate(states)
        if c.state != ERASED
    )
    if UNSUPPORTED in kinds:
        state = UNSUPPORTED
    elif ERASED in kinds:
        state = ONLY_COPY_CORRUPT
    else:
        state = BOTH_CORRUPT
    return SlotState(None, -1, bad, states, state, False, details + "; no readable record")


def _header_copy(blob: bytes) -> tuple[CopyState, Header | None]:
    e = _erased(blob)
    if e is not None:
        return e, None
    body, crc = blob[: _HDR.size], struct.unpack_from("<I", blob, _HDR.size)[0]
    magic, slots, seq, seen, full = _HDR.unpack(body)
    if zlib.crc32(body) != crc:
        if magic[:6] == HDR_MAGIC[:6] and magic != HDR_MAGIC:
            fixed = HDR_MAGIC + body[len(HDR_MAGIC) :]
            if zlib.crc32(fixed) != crc:
                return CopyState(UNSUPPORTED, detail=f"image format {magic!r}"), None
        return CopyState(CORRUPT, detail="CRC mismatch"), None
    if magic != HDR_MAGIC:
        if magic[:6] == HDR_MAGIC[:6]:
            return CopyState(UNSUPPORTED, detail=f"image format {magic!r}"), None
        return CopyState(CORRUPT, detail="not an EDR header (magic)"), None
    if slots != SLOTS:
        return CopyState(UNSUPPORTED, detail=f"{slots} slots; this reader knows {SLOTS}"), None
    detail = ""
    if blob[_HDR.size + 4 :] != b"\0" * (HEADER_SIZE - _HDR.size - 4):
        # the padding is outside the CRC: the counts are intact and stay usable (the writer keeps
        # numbering events from them), but failing flash is worth reporting
        detail = "padding bytes damaged (outside the CRC; the counts are intact)"
    return CopyState(VALID, seq=seq, detail=detail), Header(seq, seen, full)


def _header_state(image: bytes) -> HeaderState:
    copies = [_header_copy(image[c * HEADER_SIZE : (c + 1) * HEADER_SIZE]) for c in range(2)]
    states = tuple(c for c, _ in copies)
    valid = [(h.seq, i, h) for i, (_, h) in enumerate(copies) if h is not None]
    if valid:
        seq, i, h = max(valid, key=lambda t: (t[0], -t[1]))
        other = states[1 - i]
        if other.state in (VALID, ERASED):
            notes = "; ".join(
                f"copy {'AB'[j]} {c.detail}" for j, c in enumerate(states) if c.detail
            )
            return HeaderState(h, states, VALID, True, notes)
        state = UNSUPPORTED if other.state == UNSUPPORTED else CORRUPT_COPY
        return HeaderState(
            h,
            states,
            state,
            False,
            f"copy {'AB'[1 - i]} {other.state}"
            + (f" ({other.detail})" if other.detail else "")
            + f"; the counts shown (copy {'AB'[i]}, write {seq}) may be older than the unreadable "
            "copy",
        )
    kinds = {c.state for c in states}
    if kinds == {ERASED}:
        return HeaderState(Header(), states, ERASED, True)
    state = (
        UNSUPPORTED
        if UNSUPPORTED in kinds
        else (ONLY_COPY_CORRUPT if ERASED in kinds else BOTH_CORRUPT)
    )
    details = "; ".join(
        f"copy {'AB'[i]} {c.state}" + (f" ({c.detail})" if c.detail else "")
        for i, c in enumerate(states)
        if c.state != ERASED
    )
    return HeaderState(
        Header(), states, state, False, f"{details}; no readable header: event counts unknown"
    )


def _slot_states(image: bytes) -> list[SlotState]:
    """Every slot's state from its two copies."""
    out = []
    for s in range(SLOTS):
        copies = []
        for c in range(2):
            o = EdrStore._slot_offset(s, c)
            copies.append(_record_copy(image[o : o + RECORD_SIZE]))
        out.append(_slot_state(copies))
    return out


def analyse_image(image: bytes, source: str = "<image>") -> ImageState:
    """The state of every header and slot copy of an image (bytes); never writes anything.
    Raises ``EdrStorageError`` for a wrong size, an unsupported image format, or bytes that are
    no EDR image at all."""
    if len(image) != IMAGE_SIZE:
        if image[: len(HDR_MAGIC) - 2] == HDR_MAGIC[:-2] and image[: len(HDR_MAGIC)] != HDR_MAGIC:
            raise EdrStorageError(
                f"{source}: unsupported EDR image version {image[:8]!r} ({len(image)} bytes)"
            )
        n = f"more than {IMAGE_SIZE}" if len(image) > IMAGE_SIZE else str(len(image))
        raise EdrStorageError(f"{source}: {n} bytes, an EDR image has {IMAGE_SIZE}")
    header = _header_state(image)
    slots = _slot_states(image)
    every = [*header.copies, *(c for s in slots for c in s.copies)]
    if not any(c.state in (VALID, ERASED) for c in every):
        if all(c.state == UNSUPPORTED for c in header.copies):
            raise EdrStorageError(
                f"{source}: unsupported EDR image version ({header.copies[0].detail})"
            )
        raise EdrStorageError(
            f"{source}: not an EDR image (no valid or erased header or record copy)"
        )
    readable = any(c.state == VALID for c in header.copies) or any(s.record for s in slots)
    if header.state == UNSUPPORTED and not readable:
        raise EdrStorageError(
            f"{source}: unsupported EDR image version ({header.detail or header.copies[0].detail})"
        )
    return ImageState(header, slots)


def read_image_file(path: str | Path) -> bytes:
    """The bytes of an image file, opened read-only: a read command never creates or changes an
    image. A missing file or folder, or one we may not read, is an ``EdrStorageError``."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            # one byte more than an image: enough to tell a wrong size without reading a huge file
            return f.read(IMAGE_SIZE + 1)
    except FileNotFoundError:
        where = "" if p.parent.exists() else f" (folder {p.parent} does not exist)"
        raise EdrStorageError(f"{p}: no such EDR image{where}") from None
    except IsADirectoryError:
        raise EdrStorageError(f"{p}: is a folder, not an EDR image") from None
    except OSError as e:
        raise EdrStorageError(f"{p}: cannot read: {e.strerror or e}") from None


class EdrStore:
    def __init__(
        self,
        path: str | Path,
        fsync: bool = True,
        page_program_s: float = 0.0,
        create: bool = True,
    ) -> None:
        """``create=False`` for readers: a missing image is an error, not a new erased one.
        ``page_program_s``: time to program one page (a module's flash takes about 1 ms);
        0 writes at file speed. Power-loss tests set it so that a kill lands inside a write as
        often as it would on the module, not only when the scheduler happens to allow it."""
        self.path = Path(path)
        self.fsync = fsync
        self.page_program_s = page_program_s
        if not self.path.exists():
            if not create:
                read_image_file(self.path)  # raises the "no such image" error
            try:
                self.path.write_bytes(b"\xff" * IMAGE_SIZE)  # erased flash reads all ones
            except OSError as e:
                raise EdrStorageError(
                    f"{self.path}: cannot create the EDR image: {e.strerror or e}"
                ) from None
            self._sync_dir()
        # an existing file must be an EDR image (right size, something recognisable) before a
        # recorder writes into it: never program records over some other file's bytes
        analyse_image(read_image_file(self.path), str(self.path))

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
        return _header_state(image or self.read_image()).header

    def write_header(self, h: Header) -> None:
        h = Header(h.seq + 1, h.events_seen, h.events_not_recorded_full)
        body = _HDR.pack(HDR_MAGIC, SLOTS, h.seq, h.events_seen, h.events_not_recorded_full)
        blob = (body + struct.pack("<I", zlib.crc32(body))).ljust(HEADER_SIZE, b"\0")
        self._write_at((h.seq % 2) * HEADER_SIZE, blob)

    # ---- slots -------------------------------------------------------------------------------
    def slots(self, image: bytes | None = None) -> list[SlotState]:
        return _slot_states(image or self.read_image())

    def analyse(self) -> ImageState:
        return analyse_image(self.read_image(), str(self.path))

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

    def erase_slot(self, slot: int) -> None:
        """Erase both copies of an unlocked slot (UDS routine 0x0E01); a locked record is never
        erased (:raises EdrStorageError:)."""
        state = self.slots()[slot]
        if state.record is not None and state.record.has(1):
            raise EdrStorageError(f"slot {slot} holds a locked record: never erased")
        self._write_at(self._slot_offset(slot, 0), b"\xff" * (2 * RECORD_SIZE))
