"""CoE object dictionary and SDO server (expedited and normal transfers) of the soft slave.

The server speaks the mailbox framing SOEM uses (``ecx_SDOread`` / ``ecx_SDOwrite``):
mailbox header (length u16, address u16, channel/priority u8, type|counter u8), CoE
header (number:9, service:4 -> 2 = SDO request, 3 = SDO response), SDO command byte,
index u16, sub-index u8, 4 data bytes (expedited) or size u32 + data (normal).
Complete access is not supported and answered with an abort (the SII does not
advertise it, so SOEM never asks).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Callable

# CiA 301 abort codes used here
ABORT_UNSUPPORTED_ACCESS = 0x06010000
ABORT_READ_ONLY = 0x06010002
ABORT_NO_OBJECT = 0x06020000
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_PDO_LENGTH = 0x06040042
ABORT_LENGTH = 0x06070010
ABORT_NO_SUBINDEX = 0x06090011
ABORT_VALUE_RANGE = 0x06090030
ABORT_STATE = 0x08000022
ABORT_GENERAL = 0x08000000
ABORT_COMMAND = 0x05040001

FORMATS = {'uint8': 'B', 'int8': 'b', 'uint16': 'H', 'int16': 'h', 'uint32': 'I',
           'int32': 'i', 'real32': 'f', 'string': None}


class SdoAbort(Exception):
    def __init__(self, code: int, what: str = ''):
        super().__init__(f'SDO abort 0x{code:08X} {what}')
        self.code = code


@dataclass
class Entry:
    """One (index, sub-index) of the dictionary."""

    dtype: str
    value: object
    writable: bool = False
    pdo: str = ''        # '' not mappable, 'rx' outputs of the master, 'tx' inputs
    preop_only: bool = False  # mapping/assign objects: written only in PRE-OP

    @property
    def bits(self) -> int:
        if self.dtype == 'string':
            return 8 * len(self.value)
        return 8 * struct.calcsize('<' + FORMATS[self.dtype])

    def encode(self) -> bytes:
        if self.dtype == 'string':
            return self.value.encode('ascii')
        return struct.pack('<' + FORMATS[self.dtype], self.value)

    def decode(self, data: bytes):
        if self.dtype == 'string':
            return data.decode('ascii', 'replace')
        size = struct.calcsize('<' + FORMATS[self.dtype])
        if len(data) != size:
            raise SdoAbort(ABORT_LENGTH, f'expected {size} bytes, got {len(data)}')
        return struct.unpack('<' + FORMATS[self.dtype], data)[0]


class ObjectDictionary:
    """Dict of (index, sub) -> Entry with a write hook for side effects / validation."""

    def __init__(self):
        self.entries: dict[tuple[int, int], Entry] = {}
        self.on_write: Callable[[int, int, object], None] | None = None
        self.allow_preop_write: Callable[[], bool] = lambda: True

    def add(self, index: int, sub: int, dtype: str, value, **kw) -> Entry:
        entry = Entry(dtype, value, **kw)
        self.entries[(index, sub)] = entry
        return entry

    def get(self, index: int, sub: int = 0):
        return self.entries[(index, sub)].value

    def set(self, index: int, sub: int, value) -> None:
        """Device-side update (no access check)."""
        self.entries[(index, sub)].value = value

    def entry(self, index: int, sub: int) -> Entry:
        if (index, sub) not in self.entries:
            if any(i == index for i, _ in self.entries):
                raise SdoAbort(ABORT_NO_SUBINDEX, f'{index:04X}:{sub:02X}')
            raise SdoAbort(ABORT_NO_OBJECT, f'{index:04X}')
        return self.entries[(index, sub)]

    def read(self, index: int, sub: int) -> bytes:
        return self.entry(index, sub).encode()

    def write(self, index: int, sub: int, data: bytes) -> None:
        entry = self.entry(index, sub)
        if not entry.writable:
            raise SdoAbort(ABORT_READ_ONLY, f'{index:04X}:{sub:02X}')
        if entry.preop_only and not self.allow_preop_write():
            raise SdoAbort(ABORT_STATE, f'{index:04X}:{sub:02X} only in PRE-OP')
        value = entry.decode(data)
        if self.on_write is not None:
            self.on_write(index, sub, value)  # may raise SdoAbort
        entry.value = value

    # ---- mailbox protocol -------------------------------------------------
    def handle_mailbox(self, request: bytes) -> bytes | None:
        """Answer one CoE mailbox request; returns the whole response mailbox or None."""
        if len(request) < 6:
            return None
        length, _address, _prio, mtype = struct.unpack_from('<HHBB', request, 0)
        if (mtype & 0x0F) != 0x03 or length < 2:  # not CoE
            return None
        counter = mtype & 0x70
        coe, = struct.unpack_from('<H', request, 6)
        if (coe >> 12) != 2 or length < 10:  # only SDO requests
            return None
        cmd, index, sub = struct.unpack_from('<BHB', request, 8)
        data = request[12:6 + length]
        try:
            if cmd & 0x10:
                raise SdoAbort(ABORT_UNSUPPORTED_ACCESS, 'complete access')
            ccs = cmd >> 5
            if ccs == 1:      # initiate download
                if cmd & 0x02:  # expedited
                    size = 4 - ((cmd >> 2) & 0x03) if cmd & 0x01 else 4
                    payload = data[:size]
                else:
                    size, = struct.unpack_from('<I', data, 0)
                    payload = data[4:4 + size]
                    if len(payload) != size:
                        raise SdoAbort(ABORT_LENGTH, 'segmented download not supported')
                self.write(index, sub, bytes(payload))
                body = struct.pack('<BHBI', 0x60, index, sub, 0)
            elif ccs == 2:    # initiate upload
                value = self.read(index, sub)
                if len(value) <= 4:
                    body = struct.pack('<BHB', 0x43 | ((4 - len(value)) << 2), index, sub) \
                        + value + b'\x00' * (4 - len(value))
                else:
                    body = struct.pack('<BHBI', 0x41, index, sub, len(value)) + value
            else:
                raise SdoAbort(ABORT_COMMAND, f'command 0x{cmd:02X}')
        except SdoAbort as exc:
            body = struct.pack('<BHBI', 0x80, index, sub, exc.code)
        payload = struct.pack('<H', 3 << 12) + body
        return struct.pack('<HHBB', len(payload), 0, 0, 0x03 | counter) + payload
