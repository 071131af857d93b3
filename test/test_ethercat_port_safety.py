"""The EtherCAT bridge's port safety and start-up errors on a real veth (root only).

Each test makes its own network namespace with a veth pair in it (no frame can leave
it), runs the real ``ethercat_bridge`` executable inside, and checks the one-line error
and exit code 2 of each start-up failure that needs a port: an addressed interface
(IPv4, IPv6), the default route, no slave answered, a slave of the wrong identity, no
raw-socket permission; and that the override (``ethercat.allow_addressed_interface``)
warns and goes on, and that the soft slave's unaddressed veth starts. The refusals are
checked with the interface's own packet counter: nothing was sent (IPv6 is switched off
on the pair so the kernel's own neighbour discovery does not move the counter, and the
override run shows the counter does move when the master does send). Without root the
tests skip LOUDLY.
"""

import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sea_vsic_ros.ethercat.soft_slave.netns import (MASTER_IF, SLAVE_IF, in_netns,
                                                    virtual_segment, why_unavailable)

pytestmark = [pytest.mark.root, pytest.mark.ros]

REASON = why_unavailable()
if REASON:
    print(f'\n*** EtherCAT port-safety tests SKIPPED: {REASON} ***\n', file=sys.stderr)

ROOT = Path(__file__).resolve().parents[1]
PEDAL = ROOT / 'config' / 'brake_pedal.yaml'
ECAT = ROOT / 'config' / 'ethercat' / 'brake_pedal_ethercat.yaml'
SLAVE_CFG = ROOT / 'config' / 'ethercat' / 'sea_pedal_drive.yaml'


def ip(ns, *args):
    subprocess.run(['ip', '-n', ns, *args], check=True, capture_output=True, timeout=10)


def sysctl(ns, key, value):
    subprocess.run(in_netns(ns, ['sysctl', '-q', '-w', f'{key}={value}']), check=True,
                   capture_output=True, timeout=10)


def counters(ns, dev=MASTER_IF):
    out = subprocess.run(in_netns(ns, ['cat', f'/sys/class/net/{dev}/statistics/tx_packets',
                                       f'/sys/class/net/{dev}/statistics/tx_bytes']),
                         check=True, capture_output=True, text=True, timeout=10).stdout
    return tuple(int(x) for x in out.split())


@pytest.fixture
def segment():
    if REASON:
        pytest.skip(f'the port-safety tests need a private network namespace: {REASON}')
    with virtual_segment('sv_port') as ns:
        for dev in (MASTER_IF, SLAVE_IF):   # no IPv6 neighbour discovery on the counter
            sysctl(ns, f'net.ipv6.conf.{dev}.disable_ipv6', 1)
        yield ns


def executable():
    from ament_index_python.packages import get_package_prefix
    return os.path.join(get_package_prefix('sea_vsic_ros'), 'lib', 'sea_vsic_ros',
                        'ethercat_bridge')


def bridge_argv(tmp_path, ethercat: dict):
    p = tmp_path / 'port_override.yaml'
    items = ', '.join(f'{k}: {v}' for k, v in {'interface': MASTER_IF, 'rt_priority': 0,
                                               'bring_up_attempts': 1, **ethercat}.items())
    p.write_text(f'/**/ethercat_bridge:\n  ros__parameters:\n    ethercat: {{{items}}}\n')
    return [sys.executable, executable(), '--ros-args', '-r', '__ns:=/sea', '--params-file',
            str(PEDAL), '--params-file', str(ECAT), '--params-file', str(p)]


def run_bridge(ns, tmp_path, env, ethercat=None, wrap=None, timeout=90):
    argv = bridge_argv(tmp_path, ethercat or {})
    if wrap is not None:
        argv = wrap(argv)
    return subprocess.run(in_netns(ns, argv), capture_output=True, text=True,
                          timeout=timeout, env=env)


def one_line_error(r, *needles):
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith('ethercat_bridge: error: ')]
    assert r.returncode == 2, f'exit {r.returncode}\n{r.stderr[-3000:]}'
    assert 'Traceback' not in r.stderr, r.stderr[-3000:]
    assert len(lines) == 1 and '; fix: ' in lines[0], r.stderr[-3000:]
    for needle in needles:
        assert needle in lines[0], f'{needle!r} not in {lines[0]!r}'
    return lines[0]


def test_addressed_interface_is_refused_and_nothing_is_sent(segment, tmp_path, ros_env):
    ip(segment, 'addr', 'add', '192.0.2.1/24', 'dev', MASTER_IF)
    time.sleep(0.3)
    before = counters(segment)
    r = run_bridge(segment, tmp_path, ros_env)
    after = counters(segment)
    one_line_error(r, f"'{MASTER_IF}' does not look like an EtherCAT port",
                   'global IPv4 address 192.0.2.1', 'allow_addressed_interface')
    assert after == before, f'tx packets/bytes {before} -> {after}: a frame was sent'
    # the witness is not blind: with the override, the master opens the port and its
    # frames move the same counter (no slave on the other end: start-up fails after)
    r = run_bridge(segment, tmp_path, ros_env, {'allow_addressed_interface': 'true'})
    assert any('allow_addressed_interface is true, using it anyway' in ln and 'WARN' in ln
               for ln in r.stderr.splitlines()), r.stderr[-3000:]
    one_line_error(r, 'no EtherCAT slave answered', 'cable')
    assert counters(segment)[0] > after[0]


def test_global_ipv6_address_is_refused(segment, tmp_path, ros_env):
    sysctl(segment, f'net.ipv6.conf.{MASTER_IF}.disable_ipv6', 0)
    ip(segment, '-6', 'addr', 'add', '2001:db8::1/64', 'dev', MASTER_IF, 'nodad')
    r = run_bridge(segment, tmp_path, ros_env)
    one_line_error(r, 'global IPv6 address 2001:db8::1')


def test_default_route_is_refused_and_nothing_is_sent(segment, tmp_path, ros_env):
    ip(segment, 'route', 'add', 'default', 'dev', MASTER_IF)    # no address at all
    time.sleep(0.3)
    before = counters(segment)
    r = run_bridge(segment, tmp_path, ros_env)
    line = one_line_error(r, 'carries the IPv4 default route')
    assert 'address' not in line.split('; fix:')[0], line    # only the check that failed
    assert counters(segment) == before


def test_no_slave_answered(segment, tmp_path, ros_env):
    one_line_error(run_bridge(segment, tmp_path, ros_env),
                   f"no EtherCAT slave answered on '{MASTER_IF}'", 'drive is powered')


def test_no_raw_socket_permission(segment, tmp_path, ros_env):
    # root without CAP_NET_RAW in the bounding set: what a normal user sees
    def drop(argv):
        return ['capsh', '--drop=cap_net_raw', '--', '-c', 'exec ' + shlex.join(argv)]
    before = counters(segment)
    r = run_bridge(segment, tmp_path, ros_env, wrap=drop)
    one_line_error(r, 'no permission to open a raw socket', 'root', 'cap_net_raw')
    assert counters(segment) == before


class SoftSlave:
    def __init__(self, ns):
        self.p = subprocess.Popen(in_netns(ns, [sys.executable, '-m',
                                                'sea_vsic_ros.ethercat.soft_slave', SLAVE_IF]),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.p.stdout.readline()
        assert line.startswith('READY'), (line, self.p.stderr.read() if self.p.poll() else '')

    def stop(self):
        self.p.terminate()
        try:
            self.p.wait(5)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait(5)


def test_wrong_slave_identity(segment, tmp_path, ros_env):
    wrong = tmp_path / 'other_drive.yaml'
    wrong.write_text(SLAVE_CFG.read_text().replace('product_id: 0x5ea40201',
                                                   'product_id: 0x12345678'))
    slave = SoftSlave(segment)
    try:
        r = run_bridge(segment, tmp_path, ros_env, {'slave_config': f'"{wrong}"'})
    finally:
        slave.stop()
    one_line_error(r, 'refused the slave', 'product 0x5EA40201', 'product 0x12345678',
                   'ESI')


def test_soft_slave_veth_without_address_starts(segment, tmp_path, ros_env):
    slave, p = SoftSlave(segment), None
    try:
        p = subprocess.Popen(in_netns(segment, bridge_argv(tmp_path, {})), env=ros_env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines, t_end = [], time.monotonic() + 60
        while time.monotonic() < t_end:
            line = p.stdout.readline()
            if not line:
                break
            lines.append(line)
            if 'ethercat_bridge running at' in line:
                break
        assert any('ethercat_bridge running at' in ln and MASTER_IF in ln for ln in lines), \
            ''.join(lines)[-3000:]
        assert not any('WARN' in ln and 'allow_addressed' in ln for ln in lines)
        p.send_signal(signal.SIGINT)
        rest, _ = p.communicate(timeout=20)
        assert p.returncode == 0, ''.join(lines)[-2000:] + rest[-3000:]
    finally:
        if p is not None and p.poll() is None:
            p.kill()
        slave.stop()
