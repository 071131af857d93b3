"""The software slave at frame level, without a network (no root): ESC registers, SII,
mailbox SDO, AL state rules, PDO remapping checks and the process-data watchdog."""

import struct

import pytest

from sea_vsic_ros.ethercat.soft_slave.esc import (AL_INVALID_OUTPUT_CONFIG, AL_SM_WATCHDOG,
                                                   CMD_APWR, CMD_BRD, CMD_FPRD, CMD_FPWR,
                                                   CMD_LRW, OP, PREOP, SAFEOP, SM_INPUTS,
                                                   SM_MBX_IN, SM_MBX_OUT, SM_OUTPUTS, SoftEsc)
from sea_vsic_ros.ethercat.soft_slave.objects import ABORT_STATE

STATION = 0x1001


class Clock:
    t = 10.0

    def __call__(self):
        return self.t


def frame(*datagrams):
    """Ethernet frame with EtherCAT datagrams (cmd, adp, ado, data)."""
    body = b''
    for k, (cmd, adp, ado, data) in enumerate(datagrams):
        more = 0x8000 if k < len(datagrams) - 1 else 0
        body += struct.pack('<BBHHHH', cmd, k, adp, ado, len(data) | more, 0) + data + b'\0\0'
    eth = b'\xff' * 6 + b'\x01' * 6 + b'\x88\xa4'
    return eth + struct.pack('<H', len(body) | 0x1000) + body


def datagrams(reply):
    pos, out = 16, []
    while True:
        _, _, _, _, lenf, _ = struct.unpack_from('<BBHHHH', reply, pos)
        n = lenf & 0x7FF
        out.append((reply[pos + 10:pos + 10 + n], struct.unpack_from('<H', reply, pos + 10 + n)[0]))
        if not lenf & 0x8000:
            return out
        pos += 12 + n


def xfer(esc, *dgs):
    return datagrams(esc.handle_frame(frame(*dgs)))


def fprd(esc, ado, n):
    return xfer(esc, (CMD_FPRD, STATION, ado, bytes(n)))[0]


def fpwr(esc, ado, data):
    return xfer(esc, (CMD_FPWR, STATION, ado, data))[0][1]


def sm_bytes(spec, length=None):
    return struct.pack('<HHBBBB', spec.start, spec.length if length is None else length,
                       spec.control, 0, 1, 0)


def sdo(esc, cmd, index, sub, data=b'\0\0\0\0'):
    mbx = struct.pack('<HHBB', 10, 0, 0, 0x13) + struct.pack('<HBHB', 2 << 12, cmd, index, sub) + data
    assert fpwr(esc, SM_MBX_OUT.start, mbx + bytes(SM_MBX_OUT.length - len(mbx))) == 1
    status = fprd(esc, 0x080D, 1)[0][0]
    assert status & 0x08                      # response waiting in the read mailbox
    reply, wkc = fprd(esc, SM_MBX_IN.start, SM_MBX_IN.length)
    assert wkc == 1 and not fprd(esc, 0x080D, 1)[0][0] & 0x08  # read clears "full"
    return reply


def to_preop(esc):
    assert xfer(esc, (CMD_APWR, 0, 0x0010, struct.pack('<H', STATION)))[0][1] == 1
    fpwr(esc, 0x0800, sm_bytes(SM_MBX_OUT) + sm_bytes(SM_MBX_IN))
    fpwr(esc, 0x0120, struct.pack('<H', PREOP))
    assert esc.al_state == PREOP


def test_broadcast_read_counts_and_eeprom_reads_identity():
    esc = SoftEsc(log=lambda m: None)
    assert xfer(esc, (CMD_BRD, 0, 0x0000, b'\0\0'))[0][1] == 1
    to_preop(esc)
    fpwr(esc, 0x0502, struct.pack('<HI', 0x0100, 0x0008))   # read SII word 8 (vendor)
    data, _ = fprd(esc, 0x0508, 4)
    assert struct.unpack('<I', data)[0] == 0xDE5


def test_sdo_upload_download_and_abort_over_the_mailbox():
    esc = SoftEsc(log=lambda m: None)
    to_preop(esc)
    reply = sdo(esc, 0x40, 0x1018, 2)
    assert reply[8] == 0x43 and struct.unpack_from('<I', reply, 12)[0] == 0x5EA40201
    reply = sdo(esc, 0x23, 0x2010, 0, struct.pack('<f', 0.25))   # expedited download
    assert reply[8] == 0x60 and esc.drive.od.get(0x2010) == pytest.approx(0.25)
    reply = sdo(esc, 0x40, 0x7777, 0)
    assert reply[8] == 0x80 and struct.unpack_from('<I', reply, 12)[0] == 0x06020000


def _to_safeop(esc):
    out_len, in_len = esc.drive.mapped_bytes('rx'), esc.drive.mapped_bytes('tx')
    fpwr(esc, 0x0810, sm_bytes(SM_OUTPUTS, out_len) + sm_bytes(SM_INPUTS, in_len))
    fmmu_out = struct.pack('<IHBBHBBB3x', 0, out_len, 0, 7, SM_OUTPUTS.start, 0, 2, 1)
    fmmu_in = struct.pack('<IHBBHBBB3x', out_len, in_len, 0, 7, SM_INPUTS.start, 0, 1, 1)
    fpwr(esc, 0x0600, fmmu_out + fmmu_in)
    fpwr(esc, 0x0120, struct.pack('<H', SAFEOP))
    return out_len, in_len


def test_pdo_remap_only_in_preop_and_sm_length_must_match_mapping():
    esc = SoftEsc(log=lambda m: None)
    to_preop(esc)
    sdo(esc, 0x2F, 0x1C13, 0, b'\0\0\0\0')                       # unassign
    sdo(esc, 0x2F, 0x1A00, 0, b'\0\0\0\0')
    reply = sdo(esc, 0x23, 0x1A00, 1, struct.pack('<I', 0x60410010))
    assert reply[8] == 0x60
    sdo(esc, 0x2F, 0x1A00, 0, b'\x01\0\0\0')
    sdo(esc, 0x2B, 0x1C13, 1, struct.pack('<I', 0x1A00))
    sdo(esc, 0x2F, 0x1C13, 0, b'\x01\0\0\0')
    assert esc.drive.mapped_bytes('tx') == 2
    # SM2 length that does not match the output mapping -> refused with 0x001D
    fpwr(esc, 0x0810, sm_bytes(SM_OUTPUTS, 3) + sm_bytes(SM_INPUTS, 2))
    fpwr(esc, 0x0120, struct.pack('<H', SAFEOP))
    assert esc.al_state == PREOP and esc.al_error and esc.al_code == AL_INVALID_OUTPUT_CONFIG
    fpwr(esc, 0x0120, struct.pack('<H', PREOP | 0x10))          # acknowledge
    _to_safeop(esc)
    assert esc.al_state == SAFEOP and not esc.al_error
    reply = sdo(esc, 0x2F, 0x1A00, 0, b'\0\0\0\0')               # remap outside PRE-OP
    assert reply[8] == 0x80 and struct.unpack_from('<I', reply, 12)[0] == ABORT_STATE


def test_lrw_working_counter_and_process_data_watchdog():
    clock = Clock()
    esc = SoftEsc(clock=clock, log=lambda m: None)
    to_preop(esc)
    out_len, in_len = _to_safeop(esc)
    lrw = lambda: xfer(esc, (CMD_LRW, 0, 0, bytes(out_len + in_len)))[0]  # noqa: E731
    assert lrw()[1] == 1                        # SAFE-OP: inputs only
    fpwr(esc, 0x0120, struct.pack('<H', OP))
    data, wkc = lrw()
    assert esc.al_state == OP and wkc == 3      # OP: outputs (2) + inputs (1)
    status, = struct.unpack_from('<H', data, out_len)
    assert status & 0x40                        # statusword: switch on disabled
    assert esc.watchdog_time() == pytest.approx(0.1)
    for _ in range(5):
        clock.t += 0.05
        lrw()
        esc.tick()
    assert esc.al_state == OP                   # fed every 50 ms: fine
    clock.t += 0.15
    esc.tick()                                  # 150 ms without outputs
    assert esc.al_state == SAFEOP and esc.al_error and esc.al_code == AL_SM_WATCHDOG
    assert esc.watchdog_trips == 1
    assert fprd(esc, 0x0130, 6)[0] == struct.pack('<HHH', SAFEOP | 0x10, 0, AL_SM_WATCHDOG)
    fpwr(esc, 0x0120, struct.pack('<H', OP))    # not acknowledged: refused
    assert esc.al_state == SAFEOP
    fpwr(esc, 0x0120, struct.pack('<H', SAFEOP | 0x10))
    fpwr(esc, 0x0120, struct.pack('<H', OP))
    assert esc.al_state == OP and not esc.al_error


def test_own_replies_and_foreign_frames_are_ignored():
    esc = SoftEsc(log=lambda m: None)
    reply = esc.handle_frame(frame((CMD_BRD, 0, 0, b'\0\0')))
    assert reply[6] & 0x02                      # marked as processed
    assert esc.handle_frame(reply) is None
    assert esc.handle_frame(b'\xff' * 12 + b'\x08\x00' + bytes(46)) is None


def test_netns_helper_says_why_it_cannot_run(monkeypatch):
    from sea_vsic_ros.ethercat.soft_slave import netns
    monkeypatch.setattr(netns.os, 'geteuid', lambda: 1000)
    assert 'not root' in netns.why_unavailable()
    with pytest.raises(netns.NetnsUnavailable, match='not root'):
        with netns.virtual_segment():
            pass
    monkeypatch.setattr(netns.os, 'geteuid', lambda: 0)
    monkeypatch.setattr(netns.shutil, 'which', lambda name: None)
    assert 'iproute2' in netns.why_unavailable()


def test_lost_mailbox_read_is_repeated_on_the_repeat_request():
    # SOEM's ecx_mbxreceive: the frame that emptied the read mailbox never came back;
    # it toggles SM1 repeat request (0x080E bit 1), waits for the ack (0x080F bit 1),
    # then reads the same response again
    esc = SoftEsc(log=lambda m: None)
    to_preop(esc)
    first = sdo(esc, 0x40, 0x1018, 2)                     # consumed: mailbox empty now
    assert fprd(esc, SM_MBX_IN.start, SM_MBX_IN.length)[1] == 0
    status, activate = fprd(esc, 0x080D, 2)[0]
    assert fpwr(esc, 0x080D, bytes([status, activate ^ 0x02])) == 1   # toggle request
    assert fprd(esc, 0x080F, 1)[0][0] & 0x02 == (activate ^ 0x02) & 0x02   # acknowledged
    again, wkc = fprd(esc, SM_MBX_IN.start, SM_MBX_IN.length)
    assert wkc == 1 and again == first and esc.mailbox_repeats == 1
    assert fprd(esc, SM_MBX_IN.start, SM_MBX_IN.length)[1] == 0       # emptied again
    # a new request after the repeat gets its own answer, and re-writing the SM1
    # configuration (activate byte back to 0x01) is not a repeat request
    assert sdo(esc, 0x40, 0x1018, 1)[12:16] != first[12:16]
    fpwr(esc, 0x0808, sm_bytes(SM_MBX_IN))
    assert esc.mailbox_repeats == 1 and not fprd(esc, 0x080D, 1)[0][0] & 0x08
    assert fprd(esc, 0x080F, 1)[0][0] & 0x02 == 0
