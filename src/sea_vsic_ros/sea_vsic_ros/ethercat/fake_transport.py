"""A Transport without a network, for unit tests of the bridge (no root, no pysoem).

Behind it sits the soft slave's device (``soft_slave.drive.SeaDrive``: object dictionary,
remappable PDOs, CiA 402 state machine, SEA model), driven at object level instead of
through frames, plus an AL state machine and a process-data watchdog with the same
rules as the ESC emulation. Faults are injected by the test: ``link_up = False``
(every exchange and probe answers WKC 0), ``drop_next(n)``, ``restart_slave()``
(power cycle: INIT, station address lost, mapping back to defaults), ``drive.fault()``,
``short_maps = n`` (the next n ``map`` calls count the last TxPDO entry as missing, as
SOEM does when it loses an SDO of the CoE mapping readout).
"""

from __future__ import annotations

import time
from typing import Callable

from .soft_slave.drive import (ERR_AL_LEFT_OP, ERR_WATCHDOG, PRODUCT_CODE, REVISION,
                               VENDOR_ID, SeaDrive)
from .soft_slave.objects import SdoAbort
from .transport import (INIT, OP, PREOP, SAFEOP, STATE_ACK, AlStatus,
                        ProcessDataLengthError, SlaveIdentity, Transport, TransportError)


class FakeTransport(Transport):
    def __init__(self, *, clock: Callable[[], float] = time.monotonic,
                 identity=(VENDOR_ID, PRODUCT_CODE, REVISION), drive: SeaDrive | None = None):
        self.clock = clock
        self.identity = identity
        self.drive = drive or SeaDrive()
        self.link_up = True
        self.reachable = True
        self._drop = 0
        self.short_maps = 0
        self.al_state, self.al_error, self.al_code = INIT, False, 0
        self._hook = None
        self._sizes = None
        self._image = b''
        self.watchdog_ms = None
        self._last_output = None
        self._last_step = None
        self.opened = 0
        self.scans = 0
        self.reconfigures = 0
        self.recovers = 0
        self.exchanges = 0
        self.written_images: list[bytes] = []
        self.drive.od.allow_preop_write = lambda: self.al_state == PREOP

    # -- test controls -----------------------------------------------------------------
    def drop_next(self, n: int) -> None:
        self._drop = int(n)

    def restart_slave(self) -> None:
        """Power-cycle the slave: fresh device, INIT, no station address."""
        model = self.drive.model
        self.drive = SeaDrive(model)
        self.drive.od.allow_preop_write = lambda: self.al_state == PREOP
        self.al_state, self.al_error, self.al_code = INIT, False, 0
        self.reachable = False
        self._last_output = None

    def _alive(self) -> bool:
        return self.link_up and self._drop <= 0

    def _set_al(self, state, error=False, code=0):
        if self.al_state == OP and state != OP:
            self.drive.communication_lost(ERR_WATCHDOG if code == 0x001B else ERR_AL_LEFT_OP)
        self.al_state, self.al_error, self.al_code = state, error, code

    def _watchdog(self, now):
        if self.al_state == OP and self.watchdog_ms and self._last_output is not None \
                and now - self._last_output > self.watchdog_ms * 1e-3:
            self._set_al(SAFEOP, True, 0x001B)

    # -- Transport ----------------------------------------------------------------------
    def open(self) -> None:
        self.opened += 1

    def close(self) -> None:
        self._sizes = None

    def scan(self):
        self.scans += 1
        if not self.link_up:
            raise TransportError('no EtherCAT slave answered')
        self.reachable = True
        self._set_al(INIT)
        self._set_al(PREOP)
        return [SlaveIdentity(0, 'fake', *self.identity)]

    def set_preop_hook(self, position, hook):
        self._hook = hook

    def sdo_write(self, position, index, sub, data):
        if not self._alive() or not self.reachable:
            raise TransportError('SDO write: no answer')
        try:
            self.drive.od.write(index, sub, bytes(data))
        except SdoAbort as exc:
            raise TransportError(f'SDO write 0x{index:04X}:{sub:02X} aborted: 0x{exc.code:08X}')

    def sdo_read(self, position, index, sub):
        try:
            return self.drive.od.read(index, sub)
        except SdoAbort as exc:
            raise TransportError(f'SDO read aborted: 0x{exc.code:08X}')

    def _to_safeop(self):
        if self._hook:
            self._hook()
        self._sizes = (self.drive.mapped_bytes('rx'), self.drive.mapped_bytes('tx'))
        if self.short_maps > 0:
            self.short_maps -= 1
            last_entry_bytes = self.drive.mapping('tx')[-1][2] // 8
            self._sizes = (self._sizes[0], self._sizes[1] - last_entry_bytes)
        self._image = bytes(self._sizes[0])
        self._set_al(SAFEOP)

    def map(self):
        self._to_safeop()
        return sum(self._sizes)

    def io_sizes(self, position):
        if self._sizes is None:
            raise TransportError('not mapped')
        return self._sizes

    @property
    def expected_wkc(self):
        return 3

    def request_state(self, position, state):
        if not self._alive() or not self.reachable:
            return
        target = state & 0x0F
        if state & STATE_ACK:
            self.al_error, self.al_code = False, 0
        elif self.al_error:
            return
        if target == OP and self.al_state == SAFEOP:
            self._set_al(OP)
            self._last_output = self.clock()
        elif target <= self.al_state:
            self._set_al(target)

    def wait_state(self, position, state, timeout_s):
        return self.al_state if self._alive() and self.reachable else 0

    def al_status(self, position):
        self._watchdog(self.clock())
        if not self._alive() or not self.reachable:
            return AlStatus(0, False, 0, False)
        return AlStatus(self.al_state, self.al_error, self.al_code, True)

    def set_process_watchdog(self, position, ms):
        self.watchdog_ms = float(ms)

    def write_outputs(self, position, data):
        if self._sizes is None or len(data) != self._sizes[0]:
            raise ProcessDataLengthError(f'output image of {len(data)} bytes, mapped '
                                         f'{None if self._sizes is None else self._sizes[0]}')
        self._image = bytes(data)

    def read_inputs(self, position):
        return self._inputs

    def exchange(self, timeout_s):
        self.exchanges += 1
        now = self.clock()
        if self._last_step is not None:
            self.drive.step(max(0.0, min(0.01, now - self._last_step)))
        self._last_step = now
        self._watchdog(now)
        if self._drop > 0:
            self._drop -= 1
            return 0
        if not self.link_up or not self.reachable:
            return 0
        wkc = 0
        if self.al_state == OP:
            self.drive.unpack_outputs(self._image)
            self.written_images.append(self._image)
            self._last_output = now
            wkc += 2
        if self.al_state in (SAFEOP, OP):
            self._inputs = self.drive.pack_inputs()
            wkc += 1
        return wkc

    _inputs = b''

    def reconfigure(self, position):
        self.reconfigures += 1
        if not self._alive() or not self.reachable:
            return 0
        self._set_al(INIT)
        self._set_al(PREOP)
        self._to_safeop()
        return self.al_state

    def recover(self, position):
        self.recovers += 1
        if self.link_up:
            self.reachable = True
        return self.reachable and self.link_up
