"""CiA 402 statusword decoding and the master-side power state machine."""

import pytest

from sea_vsic_ros.ethercat import cia402
from sea_vsic_ros.ethercat.cia402 import DriveState, PowerStateMachine, decode_statusword
from sea_vsic_ros.ethercat.soft_slave.drive import SeaDrive


@pytest.mark.parametrize('sw, state', [
    (0x0000, DriveState.NOT_READY_TO_SWITCH_ON),
    (0x0040, DriveState.SWITCH_ON_DISABLED),
    (0x0250, DriveState.SWITCH_ON_DISABLED),       # extra bits (remote, voltage) ignored
    (0x0021, DriveState.READY_TO_SWITCH_ON),
    (0x0031, DriveState.READY_TO_SWITCH_ON),
    (0x0023, DriveState.SWITCHED_ON),
    (0x0027, DriveState.OPERATION_ENABLED),
    (0x0637, DriveState.OPERATION_ENABLED),
    (0x0007, DriveState.QUICK_STOP_ACTIVE),
    (0x000F, DriveState.FAULT_REACTION_ACTIVE),
    (0x0008, DriveState.FAULT),
    (0x0218, DriveState.FAULT),
])
def test_decode_statusword_table(sw, state):
    assert decode_statusword(sw) is state


def test_sequencer_controlwords_per_state():
    psm = PowerStateMachine()
    assert psm.controlword(0x0040, True) == cia402.CW_SHUTDOWN
    assert psm.controlword(0x0021, True) == cia402.CW_SWITCH_ON
    assert psm.controlword(0x0023, True) == cia402.CW_ENABLE_OPERATION
    assert psm.controlword(0x0027, True) == cia402.CW_ENABLE_OPERATION
    for sw in (0x0040, 0x0021, 0x0023, 0x0027):
        assert psm.controlword(sw, False) == cia402.CW_DISABLE_VOLTAGE


def test_fault_is_latched_until_reset_requested():
    psm = PowerStateMachine()
    for _ in range(20):  # a faulted drive is never reset on its own
        assert psm.controlword(0x0008, True) == cia402.CW_DISABLE_VOLTAGE
    psm.request_fault_reset()
    words = [psm.controlword(0x0008, True) for _ in range(4)]
    assert words[0] == cia402.CW_DISABLE_VOLTAGE          # bit 7 low first ...
    assert words[1] == cia402.CW_FAULT_RESET              # ... then the rising edge
    assert psm.fault_resets == 1


def _walk(drive, psm, want, cycles=10):
    for _ in range(cycles):
        drive.od.set(0x6040, 0, psm.controlword(drive.od.get(0x6041), want))
        drive.step(0.001)
    return decode_statusword(drive.od.get(0x6041))


def test_sequencer_walks_the_emulated_drive_to_operation_enabled_and_back():
    drive, psm = SeaDrive(), PowerStateMachine()
    assert decode_statusword(drive.od.get(0x6041)) is DriveState.SWITCH_ON_DISABLED
    assert _walk(drive, psm, True) is DriveState.OPERATION_ENABLED
    assert _walk(drive, psm, False) is DriveState.SWITCH_ON_DISABLED


def test_fault_reset_through_the_emulated_drive():
    drive, psm = SeaDrive(), PowerStateMachine()
    _walk(drive, psm, True)
    drive.fault(0x5000)
    assert _walk(drive, psm, True) is DriveState.FAULT   # no reset without a request
    assert drive.od.get(0x603F) == 0x5000
    psm.request_fault_reset()
    assert _walk(drive, psm, True, cycles=20) is DriveState.OPERATION_ENABLED
    assert drive.od.get(0x603F) == 0
