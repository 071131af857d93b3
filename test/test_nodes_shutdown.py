"""Each node executable ends cleanly (exit 0, no traceback) on SIGINT and SIGTERM."""

import os
import signal
import subprocess
import threading

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NODES = [('sea_plant_sim', 'plant_sim'), ('sea_vsic_ros', 'reference_generator'),
         ('sea_vsic_ros', 'vsic_controller'),
         ('sea_vsic_ros', 'sea_suite')]     # the composed layout: all three in one


@pytest.mark.ros
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('pkg,exe', NODES)
def test_node_exits_cleanly_on_signal(ros_env, pkg, exe, sig):
    path = os.path.join(ROOT, 'install', pkg, 'lib', pkg, exe)
    proc = subprocess.Popen(
        [path, '--ros-args', '-r', '__ns:=/sea', '--params-file',
         os.path.join(ROOT, 'config', 'brake_pedal.yaml')],
        env=dict(ros_env, PYTHONUNBUFFERED='1'), stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    # past construction: the loop thread logs what it waits for (a lone node: its
    # peers; the composed suite: that it is connected), and the timers run by then
    lines, running = [], threading.Event()

    def read():
        for line in proc.stdout:
            lines.append(line)
            if 'waiting for' in line or 'connected:' in line:
                running.set()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert running.wait(30.0), ''.join(lines)
    assert proc.poll() is None, ''.join(lines)
    proc.send_signal(sig)
    proc.wait(timeout=20)
    reader.join(10.0)
    out = ''.join(lines)
    assert proc.returncode == 0, out[-3000:]
    assert 'Traceback' not in out, out[-3000:]
