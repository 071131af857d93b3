"""CiA 402 (IEC 61800-7-201) power drive state machine, master side. ROS-free.

Statusword decode (object 0x6041) and the controlword (0x6040) the master sends to
walk the drive towards a wanted state:

    Switch on disabled --shutdown(0x06)--> Ready to switch on --switch on(0x07)-->
    Switched on --enable operation(0x0F)--> Operation enabled
    Fault --fault reset (rising edge of bit 7, 0x80)--> Switch on disabled

Modes of operation (0x6060): 9 = cyclic synchronous velocity (CSV),
10 = cyclic synchronous torque (CST); the controller's ``command_mode`` selects one.
"""

from __future__ import annotations

import enum

# statusword bits
SW_READY_TO_SWITCH_ON = 0x0001
SW_SWITCHED_ON = 0x0002
SW_OPERATION_ENABLED = 0x0004
SW_FAULT = 0x0008
SW_VOLTAGE_ENABLED = 0x0010
SW_QUICK_STOP = 0x0020
SW_SWITCH_ON_DISABLED = 0x0040
SW_WARNING = 0x0080
SW_REMOTE = 0x0200
SW_TARGET_REACHED = 0x0400

# controlword commands (CiA 402 Table "device control commands")
CW_DISABLE_VOLTAGE = 0x0000
CW_QUICK_STOP = 0x0002
CW_SHUTDOWN = 0x0006
CW_SWITCH_ON = 0x0007
CW_ENABLE_OPERATION = 0x000F
CW_FAULT_RESET = 0x0080

MODE_CSV = 9
MODE_CST = 10
MODE_FOR_COMMAND = {'velocity': MODE_CSV, 'torque': MODE_CST}


class DriveState(enum.Enum):
    NOT_READY_TO_SWITCH_ON = 'not_ready_to_switch_on'
    SWITCH_ON_DISABLED = 'switch_on_disabled'
    READY_TO_SWITCH_ON = 'ready_to_switch_on'
    SWITCHED_ON = 'switched_on'
    OPERATION_ENABLED = 'operation_enabled'
    QUICK_STOP_ACTIVE = 'quick_stop_active'
    FAULT_REACTION_ACTIVE = 'fault_reaction_active'
    FAULT = 'fault'


def decode_statusword(sw: int) -> DriveState:
    """Drive state from a statusword (masks of CiA 402 Table 30)."""
    sw = int(sw) & 0xFFFF
    if sw & 0x4F == 0x00:
        return DriveState.NOT_READY_TO_SWITCH_ON
    if sw & 0x4F == 0x40:
        return DriveState.SWITCH_ON_DISABLED
    if sw & 0x6F == 0x21:
        return DriveState.READY_TO_SWITCH_ON
    if sw & 0x6F == 0x23:
        return DriveState.SWITCHED_ON
    if sw & 0x6F == 0x27:
        return DriveState.OPERATION_ENABLED
    if sw & 0x6F == 0x07:
        return DriveState.QUICK_STOP_ACTIVE
    if sw & 0x4F == 0x0F:
        return DriveState.FAULT_REACTION_ACTIVE
    if sw & 0x4F == 0x08:
        return DriveState.FAULT
    # bit patterns outside the table: treat as a fault, the safe reading
    return DriveState.FAULT


def is_fault(state: DriveState) -> bool:
    return state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE)


class PowerStateMachine:
    """Master-side sequencer: statusword in, controlword out, one call per cycle.

    ``want_enabled`` True walks the drive to OPERATION_ENABLED; False sends
    ``disable voltage`` (power stage off, motor coasts: zero torque). A fault is reset
    (rising edge of bit 7 held for ``fault_reset_cycles`` cycles, then released) only
    when ``reset_fault`` is requested, so a fault stays latched unless the caller asks.
    """

    def __init__(self, fault_reset_cycles: int = 5):
        self.fault_reset_cycles = int(fault_reset_cycles)
        self._reset_count = 0
        self._reset_pending = False
        self.fault_resets = 0

    @property
    def reset_pending(self) -> bool:
        return self._reset_pending

    def request_fault_reset(self) -> None:
        self._reset_pending = True
        self._reset_count = 0

    def controlword(self, statusword: int, want_enabled: bool) -> int:
        state = decode_statusword(statusword)
        if is_fault(state):
            if state is DriveState.FAULT and self._reset_pending:
                # bit 7 low for one cycle, then high: the drive acts on the rising edge
                self._reset_count += 1
                if self._reset_count == 1:
                    return CW_DISABLE_VOLTAGE
                if self._reset_count <= 1 + self.fault_reset_cycles:
                    if self._reset_count == 2:
                        self.fault_resets += 1
                    return CW_FAULT_RESET
                self._reset_count = 0  # drive still faulted: try another edge
            return CW_DISABLE_VOLTAGE
        self._reset_pending = False
        self._reset_count = 0
        if not want_enabled:
            return CW_DISABLE_VOLTAGE
        if state in (DriveState.SWITCH_ON_DISABLED, DriveState.NOT_READY_TO_SWITCH_ON,
                     DriveState.QUICK_STOP_ACTIVE):
            return CW_SHUTDOWN
        if state is DriveState.READY_TO_SWITCH_ON:
            return CW_SWITCH_ON
        return CW_ENABLE_OPERATION  # SWITCHED_ON -> enable; OPERATION_ENABLED -> hold
