"""AUTOSAR end-to-end protection, profiles 2 and 5, table-driven.

Written by hand because the hot path needs it: ``cantools.autosar`` computes the same CRCs
through ``crccheck`` at about 7.5 us each, and every sample frame is checked twice (sender and
node) at 2 kHz and up to 20,000 frames/s in fast replay. The tests check these functions against
``cantools.autosar.compute_profile2_crc`` / ``compute_profile5_crc`` byte for byte.

Profile 2: CRC-8 polynomial 0x2F (init 0xFF, final xor 0xFF) over bytes 1..n-1 then the data ID
chosen by the 4-bit counter in byte 1 (low nibble) from a 16-entry DataIDList; CRC in byte 0.
Profile 5: CRC-16/CCITT (0x1021, init 0xFFFF) over bytes 2..n-1 then the 16-bit data ID (low byte
first); CRC in bytes 0-1, little endian.
"""

from __future__ import annotations


def _crc8_table(poly: int) -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = ((c << 1) ^ poly) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        table.append(c)
    return tuple(table)


def _crc16_table(poly: int) -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ poly) & 0xFFFF if c & 0x8000 else (c << 1) & 0xFFFF
        table.append(c)
    return tuple(table)


CRC8_2F = _crc8_table(0x2F)
CRC16_CCITT = _crc16_table(0x1021)


def data_id_list(base: int) -> tuple[int, ...]:
    """The 16 data IDs of a profile-2 message (one per counter value), from the DBC's
    ``E2EDataIdBase`` attribute: ``(base + i) & 0xFF``."""
    return tuple((base + i) & 0xFF for i in range(16))


def crc8_profile2(payload, data_id: int) -> int:
    t = CRC8_2F
    crc = 0xFF
    for b in payload[1:]:
        crc = t[crc ^ b]
    crc = t[crc ^ data_id]
    return crc ^ 0xFF


def crc16_profile5(payload, data_id: int) -> int:
    t = CRC16_CCITT
    crc = 0xFFFF
    for b in payload[2:]:
        crc = ((crc << 8) & 0xFFFF) ^ t[(crc >> 8) ^ b]
    for b in (data_id & 0xFF, (data_id >> 8) & 0xFF):
        crc = ((crc << 8) & 0xFFFF) ^ t[(crc >> 8) ^ b]
    return crc
