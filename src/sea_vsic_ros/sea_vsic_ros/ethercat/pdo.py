"""Process-data (PDO) layout, packing and scaling. ROS-free, no pysoem.

Channel scaling follows ICube ethercat_driver_ros2 (``EcPdoChannelManager``):

    state value   = factor * raw + offset          (TxPDO, slave -> master)
    raw command   = factor * value + offset        (RxPDO, master -> slave), rounded

A command that does not fit the channel's integer type saturates (and is counted);
a non-finite command is never packed: the channel's ``default`` is used and the
rejection counted. Every packed image has exactly the mapped length, and
``check_length`` is applied to every image handed to the transport.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

# type name -> (struct format, bits)   (byte-aligned types only)
TYPES = {
    'int8': ('b', 8), 'uint8': ('B', 8), 'int16': ('h', 16), 'uint16': ('H', 16),
    'int32': ('i', 32), 'uint32': ('I', 32), 'int64': ('q', 64), 'uint64': ('Q', 64),
    'real32': ('f', 32), 'real64': ('d', 64),
}
_INT_RANGE = {name: ((-(1 << (b - 1)), (1 << (b - 1)) - 1) if f.islower() else (0, (1 << b) - 1))
              for name, (f, b) in TYPES.items() if f not in 'fd'}


class PdoError(ValueError):
    """A layout that cannot be mapped, or an image of the wrong length."""


@dataclass(frozen=True)
class Channel:
    """One PDO entry: object index/sub-index/type and its ROS-side meaning."""

    index: int
    sub_index: int
    type: str
    interface: str | None = None   # command_interface (rpdo) / state_interface (tpdo)
    factor: float = 1.0
    offset: float = 0.0
    default: float = 0.0           # raw-side default for commands (ICube: 'default')

    def __post_init__(self):
        if self.type not in TYPES:
            raise PdoError(f'channel 0x{self.index:04X}:{self.sub_index}: type {self.type!r} '
                           f'not supported (byte-aligned types only: {sorted(TYPES)})')
        if not (0 <= self.index <= 0xFFFF and 0 <= self.sub_index <= 0xFF):
            raise PdoError(f'channel index/sub-index out of range: {self.index}, {self.sub_index}')
        if not (math.isfinite(self.factor) and math.isfinite(self.offset)) or self.factor == 0:
            raise PdoError(f'channel 0x{self.index:04X}: factor must be finite and non-zero, '
                           f'offset finite')

    @property
    def bits(self) -> int:
        return TYPES[self.type][1]

    @property
    def mapping_entry(self) -> int:
        """The u32 written to 0x16xx/0x1Axx: index << 16 | sub-index << 8 | bit length."""
        return (self.index << 16) | (self.sub_index << 8) | self.bits


@dataclass(frozen=True)
class Pdo:
    index: int                       # 0x16xx (rpdo) or 0x1Axx (tpdo)
    channels: tuple[Channel, ...]


@dataclass
class PackStats:
    saturated: int = 0
    non_finite: int = 0
    length_errors: int = 0


class PdoLayout:
    """The byte image of one direction (all PDOs assigned to one sync manager)."""

    def __init__(self, pdos: tuple[Pdo, ...] | list[Pdo]):
        self.pdos = tuple(pdos)
        self.channels: list[Channel] = [c for p in self.pdos for c in p.channels]
        fmt = '<' + ''.join(TYPES[c.type][0] for c in self.channels)
        self._struct = struct.Struct(fmt)
        self.size = self._struct.size
        self.by_interface = {}
        for i, c in enumerate(self.channels):
            if c.interface:
                if c.interface in self.by_interface:
                    raise PdoError(f'interface {c.interface!r} mapped twice')
                self.by_interface[c.interface] = i
        self.stats = PackStats()

    def check_length(self, data: bytes | bytearray) -> None:
        if len(data) != self.size:
            self.stats.length_errors += 1
            raise PdoError(f'process-data image has {len(data)} bytes, mapping needs {self.size}')

    # -- outputs -----------------------------------------------------------------
    def _raw(self, c: Channel, value) -> int | float:
        if value is None:
            raw = c.default
        else:
            value = float(value)
            if not math.isfinite(value):
                self.stats.non_finite += 1
                raw = c.default
            else:
                raw = c.factor * value + c.offset
        if c.type in ('real32', 'real64'):
            return float(raw)
        if not math.isfinite(raw):
            raw = 0
        raw = int(round(raw))
        lo, hi = _INT_RANGE[c.type]
        if raw < lo or raw > hi:
            self.stats.saturated += 1
            raw = min(hi, max(lo, raw))
        return raw

    def pack(self, values: dict[str, float]) -> bytes:
        """Image from {interface: engineering value}; unnamed channels get ``default``."""
        unknown = set(values) - set(self.by_interface)
        if unknown:
            raise PdoError(f'no channel for interfaces {sorted(unknown)}')
        raws = [self._raw(c, values.get(c.interface) if c.interface else None)
                for c in self.channels]
        data = self._struct.pack(*raws)
        self.check_length(data)
        return data

    # -- inputs -------------------------------------------------------------------
    def unpack_raw(self, data: bytes | bytearray) -> tuple:
        self.check_length(data)
        return self._struct.unpack(bytes(data))

    def unpack(self, data: bytes | bytearray) -> dict[str, float]:
        raws = self.unpack_raw(data)
        return {c.interface: c.factor * r + c.offset
                for c, r in zip(self.channels, raws) if c.interface}

    def raw_of(self, data: bytes | bytearray, interface: str) -> int | float:
        return self.unpack_raw(data)[self.by_interface[interface]]


@dataclass
class MappingWrite:
    """One startup SDO write: (index, sub-index, type, value)."""

    index: int
    sub_index: int
    type: str
    value: float | int

    def encode(self) -> bytes:
        fmt, _ = TYPES[self.type]
        value = float(self.value) if fmt in 'fd' else int(self.value)
        return struct.pack('<' + fmt, value)


def remap_sequence(sm_assign_index: int, pdos: tuple[Pdo, ...]) -> list[MappingWrite]:
    """CiA 301/ETG.1000.6 PDO (re)mapping: clear assignment, fill mappings, assign.

    0x1C1n:00 = 0; for each PDO: pdo:00 = 0, pdo:k = entry, pdo:00 = count;
    0x1C1n:k = pdo index; 0x1C1n:00 = number of PDOs.
    """
    seq = [MappingWrite(sm_assign_index, 0, 'uint8', 0)]
    for pdo in pdos:
        seq.append(MappingWrite(pdo.index, 0, 'uint8', 0))
        for k, ch in enumerate(pdo.channels, 1):
            seq.append(MappingWrite(pdo.index, k, 'uint32', ch.mapping_entry))
        seq.append(MappingWrite(pdo.index, 0, 'uint8', len(pdo.channels)))
    for k, pdo in enumerate(pdos, 1):
        seq.append(MappingWrite(sm_assign_index, k, 'uint16', pdo.index))
    seq.append(MappingWrite(sm_assign_index, 0, 'uint8', len(pdos)))
    return seq


__all__ = ['Channel', 'Pdo', 'PdoLayout', 'PdoError', 'MappingWrite', 'remap_sequence',
           'TYPES']
