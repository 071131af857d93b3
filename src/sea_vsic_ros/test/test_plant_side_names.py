"""One set of plant-side names for the simulator and the EtherCAT bridge (issue #10).

``watchdog.timeout`` and ``safety.max_torque|max_velocity|max_deflection|max_torque_rate``
are declared once (parameters.yaml) by both plant hosts; a params
file with an old bridge name is refused at start-up with the new name in the message;
the supervisor's diagnostics say ``latched`` true/false and ``latch_reason``.
"""

import math
import sys
from pathlib import Path

from sea_plant_sim.plant_sim_node import specs as sim_specs
from sea_vsic_ros.params_yaml import check_params_files
from sea_vsic_ros.ethercat.bridge import BridgeParams, EthercatBridge
from sea_vsic_ros.ethercat.fake_transport import FakeTransport
from sea_vsic_ros.nodes.diagnostics import format_diagnostic_value
from sea_vsic_ros.nodes.ethercat_bridge import specs as bridge_specs
from sea_vsic_ros.runtime.supervisor import PlantSupervisor

sys.path.insert(0, str(Path(__file__).parent))
from test_ethercat_bridge import CFG, Clock, enable, run  # noqa: E402

PLANT_SIDE = {'watchdog.timeout', 'safety.max_torque', 'safety.max_velocity',
              'safety.max_deflection', 'safety.max_torque_rate'}


def test_both_plant_hosts_declare_the_same_plant_side_names():
    sim = {s.name for s in sim_specs()}
    bridge = {s.name for s in bridge_specs()}
    assert PLANT_SIDE <= sim and PLANT_SIDE <= bridge
    for old in ('ethercat.command_timeout', 'limits.torque', 'limits.velocity',
                'limits.deflection'):
        assert old not in bridge, old


def test_an_old_bridge_name_in_a_params_file_is_refused_naming_the_new_one(tmp_path):
    p = tmp_path / 'old.yaml'
    p.write_text('/**/ethercat_bridge:\n  ros__parameters:\n'
                 '    ethercat: {command_timeout: 0.02, wkc_miss_limit: 3}\n'
                 '    limits: {torque: 30.0, velocity: 50.0, deflection: 0.3}\n')
    known = [s.name for s in bridge_specs()]
    errors, _ = check_params_files([str(p)], '/sea/ethercat_bridge', known)
    assert len(errors) == 4, errors
    for old, new in (('ethercat.command_timeout', 'watchdog.timeout'),
                     ('limits.torque', 'safety.max_torque'),
                     ('limits.velocity', 'safety.max_velocity'),
                     ('limits.deflection', 'safety.max_deflection')):
        assert any(repr(old) in e and f'renamed: write {new!r}' in e for e in errors), \
            (old, errors)
    # the controller's own limits.* stay valid where the controller reads them
    p.write_text('/**/vsic_controller:\n  ros__parameters:\n'
                 '    limits: {torque: 30.0}\n')
    assert check_params_files([str(p)], '/sea/vsic_controller',
                              ['limits.torque']) == ([], [])


class _Plant:
    def safe_state(self):
        pass

    def enable(self):
        pass


def test_supervisor_diagnostics_words_and_velocity_limit():
    sup = PlantSupervisor(_Plant(), command_mode='velocity', max_velocity=2.0)
    r = sup.report()
    assert format_diagnostic_value(r['latched']) == 'false' and r['latch_reason'] == ''
    assert sup.command(5.0) == 2.0 and sup.command(-5.0) == -2.0
    assert sup.report()['velocity_limited_commands'] == 2
    sup.latch('estop')
    r = sup.report()
    assert format_diagnostic_value(r['latched']) == 'true' and r['latch_reason'] == 'estop'
    assert sup.command(1.0) == 0.0


def test_bridge_reports_the_supervisor_words_and_latches_through_it():
    clock = Clock()
    fake = FakeTransport(clock=clock)
    b = EthercatBridge(fake, CFG, BridgeParams(watchdog_timeout=0.02, enable_ramp_s=0.0,
                                               max_torque_rate=1000.0),
                       clock=clock)
    b.bring_up()
    snap = b.snapshot()
    assert snap['latched'] is False and snap['enabled'] is False   # not enabled: no latch
    assert snap['trip_reason'] == 'not enabled yet' and snap['drive_held_disabled']
    enable(b, clock, 0.0)
    # the supervisor's rate clamp (1000 Nm/s = 1 Nm per 1 ms cycle) shapes the command
    run(b, clock, 3, 10.0)
    assert b.supervisor.rate_limited >= 2 and 0 < b.applied_command <= 3.0 + 1e-9
    run(b, clock, 30)                        # no command: the supervisor's watchdog
    snap = b.snapshot()
    assert snap['latched'] is True and snap['latch_reason'].startswith('watchdog')
    assert b.trips['watchdog'] == 1 and b.applied_command == 0.0
    assert math.isfinite(snap['watchdog_trip_delay_ms'])
    assert 20.0 <= snap['watchdog_trip_delay_ms'] <= 22.0          # timeout + one cycle


def test_the_bridge_cycle_and_the_loop_driver_import_without_ros():
    """The bridge's cycle stays ROS-free: its supervisor, loop driver and period
    statistics come from runtime/, which the ROS nodes share."""
    import subprocess
    code = ('import sys, sea_vsic_ros.ethercat.bridge, sea_vsic_ros.ethercat.cycle_thread, '
            'sea_vsic_ros.runtime.loop, '
            'sea_vsic_ros.runtime.cycle, sea_vsic_ros.runtime.stats; '
            'print([m for m in sys.modules if m.split(".")[0] in '
            '("rclpy", "diagnostic_msgs", "rcl_interfaces", "std_srvs")])')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == '[]', out
