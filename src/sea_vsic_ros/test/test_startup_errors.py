"""Start-up errors of the node executables: one line on stderr naming the cause and the
fix, exit code 2, no traceback (``sea_vsic_ros.startup``), and the EtherCAT bridge's
port checks that need no root (no interface, no such interface, the loopback). The
cases that need a network namespace (an addressed veth, the default route, no slave,
wrong identity, no raw-socket permission) are in test/test_ethercat_port_safety.py.

Each case runs the real executable as a process; none gets as far as opening a socket
(the checks come first), so these run without root and send nothing.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from sea_vsic_ros.ethercat.port_check import check_port, interface_problems
from sea_vsic_ros.startup import StartupError

pytestmark = [pytest.mark.ros]

ROOT = Path(__file__).resolve().parents[3]
PEDAL = ROOT / 'config' / 'brake_pedal.yaml'
ECAT = ROOT / 'config' / 'ethercat' / 'brake_pedal_ethercat.yaml'
PACKAGES = {'ethercat_bridge': 'sea_vsic_ros', 'plant_sim': 'sea_plant_sim',
            'vsic_controller': 'sea_vsic_ros'}


def executable(exe):
    """The installed entry point, as ``ros2 run`` finds it."""
    from ament_index_python.packages import get_package_prefix
    pkg = PACKAGES[exe]
    return os.path.join(get_package_prefix(pkg), 'lib', pkg, exe)


def run_exe(exe, ros_args, env, *, prefix=(), timeout=60):
    argv = [*prefix, sys.executable, executable(exe), '--ros-args', '-r', '__ns:=/sea',
            *ros_args]
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=env)


def assert_one_line_error(r, exe, *needles):
    """Exit 2, no traceback, exactly one '<exe>: error: ...; fix: ...' line that holds
    every needle; returns that line."""
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith(f'{exe}: error: ')]
    assert r.returncode == 2, f'exit {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}'
    assert 'Traceback' not in r.stderr, r.stderr[-3000:]
    assert len(lines) == 1, r.stderr[-3000:]
    line = lines[0]
    assert '; fix: ' in line, line
    for needle in needles:
        assert needle in line, f'{needle!r} not in {line!r}'
    return line


def override(tmp_path, text):
    p = tmp_path / 'override.yaml'
    p.write_text('/**/ethercat_bridge:\n  ros__parameters:\n' + text)
    return str(p)


def bridge_args(*extra):
    return ['--params-file', str(PEDAL), '--params-file', str(ECAT), *extra]


# -- the port checks as functions ------------------------------------------------------
def test_check_port_refuses_empty_missing_and_loopback():
    with pytest.raises(StartupError, match='ethercat.interface is empty') as e:
        check_port('')
    assert 'ip link' in e.value.fix
    with pytest.raises(StartupError, match='no such network interface') as e:
        check_port('sv_nope0')
    assert 'ip link' in e.value.fix
    assert 'it is the loopback interface' in interface_problems('lo')
    with pytest.raises(StartupError, match='loopback') as e:
        check_port('lo')
    assert 'allow_addressed_interface' in e.value.fix
    warning = check_port('lo', allow_addressed=True)      # the override: a warning
    assert 'loopback' in warning and 'allow_addressed_interface is true' in warning


def test_shipped_files_name_no_port():
    import yaml
    doc = yaml.safe_load(ECAT.read_text())
    assert 'interface' not in doc['/**/ethercat_bridge']['ros__parameters']['ethercat']
    assert 'ip link' in ECAT.read_text()
    from sea_vsic_ros.nodes.ethercat_bridge import specs
    spec = {s.name: s for s in specs()}
    assert spec['ethercat.interface'].default == ''
    assert spec['ethercat.allow_addressed_interface'].default is False


# -- the executables ---------------------------------------------------------------------
def test_bridge_without_interface_names_the_parameter(ros_env):
    r = run_exe('ethercat_bridge', bridge_args(), ros_env)
    assert_one_line_error(r, 'ethercat_bridge', 'ethercat.interface is empty', 'ip link')


def test_bridge_refuses_a_missing_interface_and_the_loopback(ros_env):
    r = run_exe('ethercat_bridge', bridge_args('-p', 'ethercat.interface:=sv_nope0'), ros_env)
    assert_one_line_error(r, 'ethercat_bridge', "'sv_nope0': no such network interface")
    r = run_exe('ethercat_bridge', bridge_args('-p', 'ethercat.interface:=lo'), ros_env)
    assert_one_line_error(r, 'ethercat_bridge', "'lo' does not look like an EtherCAT port",
                          'loopback', 'allow_addressed_interface')


def test_bridge_bad_slave_yaml_and_missing_slave_config(ros_env, tmp_path):
    bad = tmp_path / 'bad_slave.yaml'
    bad.write_text('vendor_id: 0x1\nproduct_id: [unclosed\n')
    r = run_exe('ethercat_bridge', bridge_args(
        '--params-file', override(tmp_path, f'    ethercat: {{slave_config: "{bad}"}}\n')),
        ros_env)
    assert_one_line_error(r, 'ethercat_bridge', 'bad EtherCAT slave config', 'not valid YAML',
                          'ethercat.slave_config')
    bad.write_text('vendor_id: 0x1\nproduct_id: 0x2\nrpdo: []\n')
    r = run_exe('ethercat_bridge', bridge_args(
        '--params-file', override(tmp_path, f'    ethercat: {{slave_config: "{bad}"}}\n')),
        ros_env)
    assert_one_line_error(r, 'ethercat_bridge', 'bad EtherCAT slave config')
    r = run_exe('ethercat_bridge', bridge_args(
        '--params-file', override(tmp_path, '    ethercat: {slave_config: /sv/none.yaml}\n')),
        ros_env)
    assert_one_line_error(r, 'ethercat_bridge', "'/sv/none.yaml': no such file")


def test_bridge_slave_config_that_does_not_fit_the_command_mode(ros_env, tmp_path):
    # the ee-encoder variant maps no velocity channel: velocity mode cannot run on it
    cfg = ROOT / 'config' / 'ethercat' / 'sea_pedal_drive_ee_encoder.yaml'
    ov = override(tmp_path, f'    command_mode: velocity\n    ethercat: {{slave_config: '
                            f'"{cfg}", interface: lo, allow_addressed_interface: true}}\n')
    r = run_exe('ethercat_bridge', bridge_args('--params-file', ov), ros_env)
    assert_one_line_error(r, 'ethercat_bridge', 'does not fit', 'velocity channel')


@pytest.mark.parametrize('exe', ['ethercat_bridge', 'plant_sim', 'vsic_controller'])
def test_parameter_out_of_range_and_unreadable_params_file(ros_env, exe):
    r = run_exe(exe, ['-p', 'plant.stiffness:=-1.0'] if exe != 'vsic_controller'
                else ['-p', 'loop.rate_hz:=-5.0'], ros_env)
    assert_one_line_error(r, exe, 'parameter refused', 'out of range', '--help')
    r = run_exe(exe, ['--params-file', '/sv/none/params.yaml'], ros_env)
    assert_one_line_error(r, exe, 'cannot read the params file', '--params-file')


def test_bag_recorder_start_up_errors(ros_env, tmp_path):
    rec = [sys.executable, '-m', 'sea_experiments.bag_recorder', '--ros-args']
    (tmp_path / 'old_bag').mkdir()
    for args, needles in (
            (['-p', f'output:={tmp_path / "old_bag"}'], ('old_bag exists', 'does not exist')),
            (['-p', f'output:={tmp_path / "new"}', '-p', 'storage:=foo'],
             ("storage must be one of", 'mcap or sqlite3')),
            (['--params-file', '/sv/none/params.yaml'], ('cannot read the params file',))):
        r = subprocess.run(rec + args, capture_output=True, text=True, timeout=60, env=ros_env)
        assert_one_line_error(r, 'bag_recorder', *needles)


def test_old_plant_side_names_are_refused_naming_the_new_ones(ros_env, tmp_path):
    # issue #10: one set of plant-side names (the supervisor's) for the simulator and
    # the bridge; a params file written for the old bridge names says what to write
    p = override(tmp_path, '    ethercat: {command_timeout: 0.02}\n'
                           '    limits: {deflection: 0.3}\n')
    r = run_exe('ethercat_bridge', bridge_args('--params-file', p), ros_env)
    assert_one_line_error(r, 'ethercat_bridge', "'ethercat.command_timeout'",
                          "renamed: write 'watchdog.timeout'", "'limits.deflection'",
                          "renamed: write 'safety.max_deflection'")


def test_composed_suite_plant_choice(ros_env):
    exe = executable('vsic_controller').replace('vsic_controller', 'sea_suite')
    r = subprocess.run([sys.executable, exe, '--plant', 'hardware', '--ros-args', '-r',
                        '__ns:=/sea'], capture_output=True, text=True, timeout=60, env=ros_env)
    assert_one_line_error(r, 'sea_suite', "--plant: expected one of ['sim', 'ethercat']",
                          "got 'hardware'")
    # the composed EtherCAT suite checks the port as the bridge executable does
    r = subprocess.run([sys.executable, exe, '--plant', 'ethercat', '--ros-args', '-r',
                        '__ns:=/sea', *bridge_args()], capture_output=True, text=True,
                       timeout=60, env=ros_env)
    assert_one_line_error(r, 'sea_suite', 'ethercat.interface is empty', 'ip link')
