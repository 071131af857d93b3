"""SII (slave information interface) EEPROM image of the software slave.

Layout as ETG.1000.6 / ETG.2010 define it and as SOEM reads it (``ecx_config_init``,
``ecx_siifind``, ``ecx_siiSM``, ``ecx_siiFMMU``, ``ecx_siistring``):

* word 0x0008/0x000A/0x000C/0x000E: vendor id, product code, revision, serial (u32 each);
* word 0x0018: receive (master -> slave) mailbox offset and size, word 0x001A: send mailbox;
* word 0x001C: supported mailbox protocols (bit 2 = CoE);
* word 0x0040 onward: categories ``type u16, length in words u16, data``, ended by 0xFFFF.

Categories written: strings (10), general (30), FMMU (40), sync managers (41).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

CAT_STRINGS = 10
CAT_GENERAL = 30
CAT_FMMU = 40
CAT_SM = 41
CAT_END = 0xFFFF

MBXPROT_COE = 0x0004
COEDET_SDO = 0x01  # SDO supported; complete access (0x20) deliberately NOT advertised


@dataclass(frozen=True)
class SmSpec:
    """One sync manager: physical start, default length, control byte, activate byte."""

    start: int
    length: int
    control: int
    activate: int = 1


def _category(cat: int, data: bytes) -> bytes:
    if len(data) % 2:
        data += b'\x00'
    return struct.pack('<HH', cat, len(data) // 2) + data


def build_sii(*, vendor_id: int, product_code: int, revision: int, serial: int,
              name: str, mbx_out: SmSpec, mbx_in: SmSpec, outputs: SmSpec,
              inputs: SmSpec) -> bytes:
    """Return the EEPROM image (bytes, little endian words) of a CoE slave with 4 SMs."""
    head = bytearray(0x80)  # 64 words of header
    struct.pack_into('<IIII', head, 0x10, vendor_id, product_code, revision, serial)
    struct.pack_into('<HHHH', head, 0x30, mbx_out.start, mbx_out.length,
                     mbx_in.start, mbx_in.length)
    struct.pack_into('<H', head, 0x38, MBXPROT_COE)
    struct.pack_into('<H', head, 0x7C, 1)  # SII version

    name_b = name.encode('ascii')[:255]
    strings = bytes([1, len(name_b)]) + name_b
    general = bytearray(32)
    general[3] = 1            # name index -> string 1
    general[7] = COEDET_SDO   # CoE details (SOEM reads general + 0x07)
    fmmu = bytes([2, 1, 3, 0xFF])   # FMMU0 outputs, FMMU1 inputs, FMMU2 mailbox state
    sms = b''.join(struct.pack('<HHBBBB', s.start, s.length, s.control, 0, s.activate, 0)
                   for s in (mbx_out, mbx_in, outputs, inputs))
    body = (_category(CAT_STRINGS, strings) + _category(CAT_GENERAL, bytes(general))
            + _category(CAT_FMMU, fmmu) + _category(CAT_SM, sms)
            + struct.pack('<H', CAT_END))
    image = bytes(head) + body
    return image + b'\xff' * (-len(image) % 8 + 8)
