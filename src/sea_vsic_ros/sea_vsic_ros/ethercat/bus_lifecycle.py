"""The EtherCAT bridge's bus, on its way to OP and back: bring-up (open -> scan ->
identity -> startup SDOs + PDO mapping -> SAFE-OP -> OP) and the bounded, rate-limited
recovery that escalates from reconfiguration (acknowledge / reconfigure / re-address the
slave, back to OP) to a full re-initialisation (close, scan, map, OP). ROS-free.

``BusLifecycle`` is a part of ``bridge.EthercatBridge`` (its base class): it works on the
bridge's transport, slave config, parameters and bus state (``phase``, ``al``,
``recovery_*``), which the bridge's constructor sets up.
"""

from __future__ import annotations

import time

from . import cia402
from .transport import OP, SAFEOP, STATE_ACK, TransportError


class BridgeError(RuntimeError):
    """Bring-up failed in a way recovery cannot fix (wrong slave, wrong mapping)."""


class MappingSizeError(BridgeError):
    """The mapped process-data sizes differ from the slave config's PDOs."""


class BusLifecycle:
    """Bring-up and recovery of ``EthercatBridge``'s bus (see the module docstring)."""

    # ---------------------------------------------------------------- bring-up
    def _startup_sdos(self) -> None:
        for w in self.slave.startup_writes():
            self.t.sdo_write(self.pos, w.index, w.sub_index, w.encode())

    def bring_up(self) -> None:
        """open -> scan -> identity -> startup SDOs + PDO mapping -> SAFE-OP -> OP.

        A bus error or a mapped size that differs from the config is tried again, up to
        ``bring_up_attempts`` in all: SOEM reads the PDO mapping over CoE and silently
        counts an SDO it lost as an empty PDO. A wrong slave (identity) is not retried.
        """
        attempts = int(self.p.bring_up_attempts)
        for attempt in range(1, attempts + 1):
            try:
                self._bring_up_once()
                return
            except (TransportError, MappingSizeError) as exc:
                self.log(f'bring-up attempt {attempt}/{attempts} failed: {exc}')
                try:
                    self.t.close()
                except Exception:  # noqa: BLE001 - closing a half-open master
                    pass
                if attempt == attempts:
                    raise

    def _bring_up_once(self) -> None:
        self.phase = 'down'
        self.t.open()
        ids = self.t.scan()
        if self.pos >= len(ids):
            raise BridgeError(f'slave position {self.pos} not on the bus ({len(ids)} found)')
        ident = ids[self.pos]
        if (ident.vendor_id, ident.product_id) != (self.slave.vendor_id, self.slave.product_id):
            raise BridgeError(
                f'slave {self.pos} is {ident.name!r} vendor 0x{ident.vendor_id:08X} product '
                f'0x{ident.product_id:08X}; config expects vendor 0x{self.slave.vendor_id:08X} '
                f'product 0x{self.slave.product_id:08X}')
        if self.slave.revision_id is not None and ident.revision != self.slave.revision_id:
            raise BridgeError(f'slave {self.pos} revision 0x{ident.revision:08X} != '
                              f'0x{self.slave.revision_id:08X}')
        if self.t.wait_state(self.pos, 2, 2.0) != 2:
            raise TransportError('slave did not reach PRE-OP')
        self.t.set_preop_hook(self.pos, self._startup_sdos)
        self.t.map()
        sizes = self.t.io_sizes(self.pos)
        if sizes != (self.outputs.size, self.inputs.size):
            raise MappingSizeError(f'mapped process data {sizes} bytes (out, in) differs '
                                   f'from the config ({self.outputs.size}, '
                                   f'{self.inputs.size})')
        self._go_op(after_map=True)
        self.log(f'bring-up done: {ident.name!r} in OP, {sizes[0]} output / {sizes[1]} '
                 f'input bytes, expected WKC {self.t.expected_wkc}')

    def _arm_watchdog(self) -> None:
        if self.slave.output_watchdog:
            self.t.set_process_watchdog(self.pos, self.slave.sm_watchdog_ms)

    def _safe_image(self) -> bytes:
        values = {'control_word': cia402.CW_DISABLE_VOLTAGE, 'mode_of_operation': self.mode}
        for name in ('effort', 'velocity'):
            if name in self.outputs.by_interface:
                values[name] = 0.0
        return self.outputs.pack(values)

    def _go_op(self, after_map: bool = False) -> None:
        if self.t.wait_state(self.pos, SAFEOP, 2.0) != SAFEOP:
            raise TransportError(f'slave not in SAFE-OP ({self.t.al_status(self.pos).describe()})')
        self._arm_watchdog()
        safe = self._safe_image()
        self.t.write_outputs(self.pos, safe)
        self.t.exchange(0.002)
        self.t.request_state(self.pos, OP)
        deadline = self.clock() + self.p.op_timeout_s
        while True:
            self.t.write_outputs(self.pos, safe)
            self.t.exchange(0.002)
            if self.t.wait_state(self.pos, OP, 0.001) == OP:
                break
            if self.clock() > deadline:
                raise TransportError(f'slave did not reach OP '
                                     f'({self.t.al_status(self.pos).describe()})')
            time.sleep(0.001)
        wkc = self.t.exchange(0.002)
        if wkc < self.t.expected_wkc:
            raise TransportError(f'OP but WKC {wkc} < expected {self.t.expected_wkc}')
        self.al = self.t.al_status(self.pos)
        self.phase = 'operational'
        self.wkc_consecutive = 0
        self.stats.restart()

    # ---------------------------------------------------------------- recovery
    def _start_recovery(self, reason: str) -> None:
        if self.phase == 'operational':
            self.log(f'bus fault ({reason}): recovery starts')
        self.phase = 'recovering'
        self.recovery_reason = reason
        self.stats.restart()

    def _recovery_step(self, now: float) -> None:
        if self.phase != 'recovering':
            return
        if now - self._last_attempt < self.p.recovery_min_interval_s:
            return
        self._last_attempt = now
        self.recovery_attempts += 1
        if self.recovery_attempts > self.p.recovery_max_attempts:
            self.phase = 'failed'
            self.log(f'recovery gave up after {self.p.recovery_max_attempts} attempts: '
                     f'{self.last_recovery_error}')
            return
        level = ('reconfigure' if self.recovery_attempts <= self.p.reconfigure_attempts
                 else 'reinit')
        try:
            if level == 'reconfigure':
                self._reconfigure()
            else:
                self.t.close()
                self._bring_up_once()     # recovery counts its own attempts
        except (TransportError, BridgeError, OSError) as exc:
            self.last_recovery_error = f'{level}: {exc}'
            self.log(f'recovery attempt {self.recovery_attempts} ({level}) failed: {exc}')
            self.phase = 'recovering'
            return
        self.recoveries[level] += 1
        self.log(f'recovered by {level} after {self.recovery_attempts} attempt(s); '
                 f'drive stays disabled until enable')
        self.recovery_attempts = 0
        self.psm = cia402.PowerStateMachine()
        if self.slave.auto_fault_reset:
            self.psm.request_fault_reset()

    def _reconfigure(self) -> None:
        st = self.t.al_status(self.pos)
        if not st.reachable:
            if not self.t.recover(self.pos):
                raise TransportError('slave unreachable (no answer at its station address)')
            st = self.t.al_status(self.pos)
        if st.reachable and st.state == OP and not st.error:
            # the slave stayed in OP (frames were lost, not the slave): resume if the
            # working counter is back, without knocking the slave out of OP
            safe, wkc = self._safe_image(), -1
            for _ in range(3):
                self.t.write_outputs(self.pos, safe)
                wkc = self.t.exchange(0.002)
            if wkc >= self.t.expected_wkc:
                self.al = st
                self.phase = 'operational'
                self.wkc_consecutive = 0
                self.stats.restart()
                return
        if st.state in (SAFEOP, OP) and st.reachable:
            if st.error or st.state != SAFEOP:
                self.t.request_state(self.pos, SAFEOP | STATE_ACK)
        else:
            state = self.t.reconfigure(self.pos)
            if state != SAFEOP:
                raise TransportError(f'reconfigure reached state {state}, not SAFE-OP')
        self._go_op()
