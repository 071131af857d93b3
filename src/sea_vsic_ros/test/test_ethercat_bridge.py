"""The bridge's cycle, safety latches and recovery, against the fake transport (no root)."""

import math
from pathlib import Path

import pytest

from sea_vsic_ros.ethercat import cia402
from sea_vsic_ros.ethercat.bridge import BridgeParams, EthercatBridge
from sea_vsic_ros.ethercat.bus_lifecycle import BridgeError, MappingSizeError
from sea_vsic_ros.ethercat.fake_transport import FakeTransport
from sea_vsic_ros.ethercat.slave_config import load_slave_config
from sea_vsic_ros.ethercat.transport import OP, SAFEOP, ProcessDataLengthError

ROOT = Path(__file__).resolve().parents[3]
CFG = load_slave_config(ROOT / 'config' / 'ethercat' / 'sea_pedal_drive.yaml')
EE_CFG = load_slave_config(ROOT / 'config' / 'ethercat' / 'sea_pedal_drive_ee_encoder.yaml')
N = 38.1


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def make(cfg=CFG, **kw):
    clock = Clock()
    fake = FakeTransport(clock=clock)
    params = BridgeParams(**{'recovery_min_interval_s': 0.2, 'enable_ramp_s': 0.0, **kw})
    bridge = EthercatBridge(fake, cfg, params, clock=clock)
    bridge.bring_up()
    return bridge, fake, clock


def run(bridge, clock, cycles, command=None, dt=0.001):
    out = []
    for _ in range(cycles):
        clock.t += dt
        if command is not None:
            bridge.set_command(command)
        s = bridge.step()
        if s is not None:
            out.append(s)
    return out


def state(fake):
    return cia402.decode_statusword(fake.drive.od.get(0x6041))


def enable(bridge, clock, command=0.0):
    ok, msg = bridge.set_enabled(True)
    assert ok, msg
    run(bridge, clock, 10, command)
    assert state(bridge.t) is cia402.DriveState.OPERATION_ENABLED


def test_bring_up_writes_startup_sdos_and_mapping_and_reaches_op():
    bridge, fake, clock = make()
    od = fake.drive.od
    assert od.get(0x2010) == pytest.approx(0.0576)       # startup SDO from the YAML
    assert od.get(0x6072) == 2000
    assert fake.drive.mapping('rx') == [(0x6040, 0, 16), (0x6060, 0, 8), (0x6071, 0, 16),
                                        (0x60FF, 0, 32)]
    assert fake.drive.mapping('tx')[-1] == (0x2200, 0, 32)
    assert fake.al_state == OP and bridge.phase == 'operational'
    assert fake.watchdog_ms == 100.0


def test_identity_mismatch_is_refused():
    fake = FakeTransport(identity=(0x2, 0x12345678, 1))
    bridge = EthercatBridge(fake, CFG, BridgeParams())
    with pytest.raises(BridgeError, match='vendor 0x00000002 product 0x12345678'):
        bridge.bring_up()


def test_remapped_config_changes_the_mapping():
    bridge, fake, clock = make(EE_CFG)
    assert fake.io_sizes(0) == (5, 14)
    assert fake.drive.mapping('tx')[-1] == (0x60E4, 1, 32)
    enable(bridge, clock)
    s = run(bridge, clock, 50, 0.0)[-1]
    assert s.tau_s == pytest.approx(252.0 * (s.th_e - s.th_m), abs=1e-9)


def test_drive_enabled_only_on_request_and_command_scaled_to_the_drive():
    bridge, fake, clock = make()
    run(bridge, clock, 200, command=3.0)
    assert state(fake) is cia402.DriveState.SWITCH_ON_DISABLED     # commands alone: no
    assert fake.drive.od.get(0x6071) == 0
    enable(bridge, clock, 3.0)
    run(bridge, clock, 5, 3.0)
    assert fake.drive.od.get(0x6060) == cia402.MODE_CST
    assert fake.drive.od.get(0x6071) == round(3.0 / N * 2000)        # output -> motor side
    s = run(bridge, clock, 5, 3.0)[-1]
    assert s.tau_m == pytest.approx(3.0, abs=N * 5e-4)               # 0x6077 back, * n
    assert s.enabled and s.drive_state == 'operation_enabled'


def test_state_is_output_side_and_tau_s_from_deflection():
    bridge, fake, clock = make()
    s = run(bridge, clock, 300)[-1]
    m = fake.drive.model
    assert s.th_m == pytest.approx(m.th_m / N, abs=2 * math.pi / 8192 / N)
    defl = s.th_e - s.th_m
    assert s.tau_s == pytest.approx(252.0 * defl)
    assert defl == pytest.approx(m.th_e() - m.th_m / N, abs=2e-5)


def test_velocity_mode_uses_csv_and_scales_velocity():
    bridge, fake, clock = make(command_mode='velocity')
    enable(bridge, clock, 0.5)
    run(bridge, clock, 3, 0.5)
    assert fake.drive.od.get(0x6060) == cia402.MODE_CSV
    assert fake.drive.od.get(0x60FF) == round(0.5 * N * 8192 / (2 * math.pi))
    assert fake.drive.od.get(0x6071) == 0


def test_limits_clamp_the_command():
    bridge, fake, clock = make(max_torque=2.0)
    enable(bridge, clock, 10.0)
    run(bridge, clock, 3, 10.0)
    assert fake.drive.od.get(0x6071) == round(2.0 / N * 2000)


def test_non_finite_command_refused():
    bridge, fake, clock = make()
    assert bridge.set_command(float('nan')) is False
    assert bridge.set_command(float('inf')) is False


def test_stale_command_trips_and_latches_until_enable():
    bridge, fake, clock = make(watchdog_timeout=0.02)
    enable(bridge, clock, 1.0)
    run(bridge, clock, 30)                      # controller stops answering
    assert bridge.latched and bridge.trip_reason.startswith('watchdog')
    assert state(fake) is cia402.DriveState.SWITCH_ON_DISABLED
    assert fake.drive.od.get(0x6071) == 0
    run(bridge, clock, 50, 1.0)                 # commands resume: still latched
    assert state(fake) is cia402.DriveState.SWITCH_ON_DISABLED
    enable(bridge, clock, 1.0)
    assert not bridge.latched


def test_single_wkc_miss_tolerated_consecutive_misses_trip_and_recover():
    bridge, fake, clock = make(wkc_miss_limit=3)
    enable(bridge, clock, 0.5)
    fake.drop_next(2)
    run(bridge, clock, 10, 0.5)
    assert not bridge.latched and bridge.wkc_misses == 2
    fake.drop_next(3)
    run(bridge, clock, 3, 0.5)
    assert bridge.latched and bridge.trip_reason.startswith('wkc_loss')
    assert bridge.phase == 'recovering'
    run(bridge, clock, 400, 0.5)                # slave answers again: reconfigure -> OP
    assert bridge.phase == 'operational' and bridge.recoveries['reconfigure'] == 1
    assert state(fake) is not cia402.DriveState.OPERATION_ENABLED  # still latched
    assert fake.drive.od.get(0x603F) == 0      # slave stayed in OP: resumed, no drive fault
    enable(bridge, clock, 0.5)


def test_slave_watchdog_trip_is_al_state_fault_then_ack_and_op():
    bridge, fake, clock = make()
    enable(bridge, clock, 0.5)
    clock.t += 0.15                             # master stalls for 150 ms > 100 ms
    fake._watchdog(clock.t)
    assert fake.al_state == SAFEOP and fake.al_code == 0x001B
    run(bridge, clock, 5, 0.5)
    assert bridge.latched
    assert bridge.trip_reason.split(':')[0] in ('al_state', 'wkc_loss')
    assert state(fake) is cia402.DriveState.FAULT
    run(bridge, clock, 400, 0.5)
    assert bridge.phase == 'operational' and fake.al_state == OP and not fake.al_error
    ok, _ = bridge.set_enabled(True)            # enable resets the drive fault
    assert ok
    run(bridge, clock, 20, 0.5)
    assert state(fake) is cia402.DriveState.OPERATION_ENABLED


def test_drive_fault_latches_and_enable_resets_it():
    bridge, fake, clock = make()
    enable(bridge, clock, 0.5)
    fake.drive.fault(0x5000)
    run(bridge, clock, 3, 0.5)
    assert bridge.latched and bridge.trip_reason.startswith('drive_fault')
    run(bridge, clock, 100, 0.5)
    assert state(fake) is cia402.DriveState.FAULT   # auto_fault_reset false: stays
    enable(bridge, clock, 0.5)
    assert fake.drive.od.get(0x603F) == 0


def test_auto_fault_reset_resets_but_keeps_the_latch():
    bridge, fake, clock = make(EE_CFG)
    enable(bridge, clock, 0.5)
    fake.drive.fault(0x5000)
    run(bridge, clock, 50, 0.5)
    assert bridge.latched
    assert state(fake) is cia402.DriveState.SWITCH_ON_DISABLED   # reset, not enabled


def test_restarted_slave_recovered_by_readdressing_and_reconfiguring():
    bridge, fake, clock = make()
    enable(bridge, clock, 0.5)
    fake.restart_slave()
    run(bridge, clock, 600, 0.5)
    assert bridge.phase == 'operational'
    assert fake.recovers >= 1 and fake.reconfigures >= 1
    assert fake.drive.od.get(0x2010) == pytest.approx(0.0576)   # startup SDOs re-applied
    assert fake.drive.mapping('tx')[-1] == (0x2200, 0, 32)
    enable(bridge, clock, 0.5)


def test_recovery_is_rate_limited_escalates_and_gives_up():
    bridge, fake, clock = make(recovery_min_interval_s=0.1, recovery_max_attempts=4,
                               reconfigure_attempts=2)
    enable(bridge, clock, 0.5)
    fake.link_up = False
    scans0 = fake.scans
    run(bridge, clock, 250, 0.5)                # 250 ms: at most 3 attempts
    assert bridge.recovery_attempts <= 3
    run(bridge, clock, 1000, 0.5)
    assert bridge.phase == 'failed'
    assert fake.reconfigures + fake.recovers >= 2          # level 1 tried ...
    assert fake.scans > scans0 or 'reinit' in bridge.last_recovery_error  # ... then level 2
    assert 'reinit' in bridge.last_recovery_error
    fake.link_up = True
    ok, msg = bridge.set_enabled(True)           # enable after give-up: retry, not enable
    assert not ok and 'retrying' in msg
    run(bridge, clock, 600, 0.5)
    assert bridge.phase == 'operational'
    enable(bridge, clock, 0.5)


def test_estop_latches():
    bridge, fake, clock = make()
    enable(bridge, clock, 0.5)
    bridge.estop()
    run(bridge, clock, 3, 0.5)
    assert state(fake) is cia402.DriveState.SWITCH_ON_DISABLED
    assert bridge.trips['estop'] == 1


def test_output_length_is_checked_on_every_write():
    bridge, fake, clock = make()
    with pytest.raises(ProcessDataLengthError):
        fake.write_outputs(0, b'\x00' * 8)
    with pytest.raises(ProcessDataLengthError):
        fake.write_outputs(0, b'\x00' * 10)
    bridge.outputs = EE_CFG.outputs             # a layout of the wrong length ...
    run(bridge, clock, 2)
    assert bridge.length_errors >= 1 and bridge.trip_reason.startswith('length_error')


def test_snapshot_reports_measurements():
    bridge, fake, clock = make()
    run(bridge, clock, 100)
    snap = bridge.snapshot()
    assert snap['period_n'] == 99 and snap['period_p50_ms'] == pytest.approx(1.0)
    assert snap['al_state'].startswith('OP') and snap['wkc_expected'] == 3


def test_watchdog_shorter_than_three_cycles_is_refused():
    with pytest.raises(BridgeError, match='3 cycles'):
        EthercatBridge(FakeTransport(), CFG, BridgeParams(rate_hz=20.0))


def test_command_limit_ramps_up_after_enable():
    bridge, fake, clock = make(enable_ramp_s=0.1, max_torque=10.0)
    assert bridge.set_enabled(True)[0]
    raw = []
    for _ in range(150):
        run(bridge, clock, 1, 10.0)
        raw.append(fake.drive.od.get(0x6071))
    full = round(10.0 / N * 2000)
    first = next(i for i, r in enumerate(raw) if r > 0)
    assert 0 < raw[first] < 0.2 * full                  # no step to the full command
    assert raw[first + 50] == pytest.approx(0.5 * full, abs=0.1 * full)
    assert raw[-1] == full


def test_bring_up_tries_a_short_mapping_again_and_gives_up_after_its_attempts():
    clock = Clock()
    fake = FakeTransport(clock=clock)
    fake.short_maps = 1                   # SOEM lost one SDO of the mapping readout
    logs = []
    bridge = EthercatBridge(fake, CFG, BridgeParams(), clock=clock, log=logs.append)
    bridge.bring_up()
    assert bridge.phase == 'operational' and fake.io_sizes(0) == (9, 19)
    assert fake.scans == 2 and any('attempt 1/3 failed' in m and '(9, 15)' in m
                                   for m in logs), logs
    fake = FakeTransport(clock=clock)
    fake.short_maps = 3
    bridge = EthercatBridge(fake, CFG, BridgeParams(bring_up_attempts=3), clock=clock)
    with pytest.raises(MappingSizeError, match=r'\(9, 15\) bytes .* config \(9, 19\)'):
        bridge.bring_up()
    assert fake.scans == 3 and bridge.phase == 'down'
    with pytest.raises(ValueError, match='bring_up_attempts'):
        BridgeParams(bring_up_attempts=0)


def test_command_answering_a_too_old_state_is_refused():
    bridge, fake, clock = make(watchdog_timeout=0.05)
    enable(bridge, clock, command=1.0)
    now_ns = bridge.stamp_clock()
    assert not bridge.set_command(2.0, stamp_ns=now_ns - 60_000_000)   # 60 ms > 50 ms
    assert bridge.old_commands == 1 and bridge.snapshot()['old_commands'] == 1
    assert bridge.set_command(2.0, stamp_ns=now_ns - 10_000_000)       # 10 ms: applied
    assert bridge.old_commands == 1
    assert not bridge.set_command(float('nan'), stamp_ns=now_ns)        # still refused
