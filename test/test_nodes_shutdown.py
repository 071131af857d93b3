"""Each node executable ends cleanly (exit 0, no traceback) on SIGINT and SIGTERM."""

import os
import signal
import subprocess
import time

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
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(3.0)   # past construction: timers and the loop thread are running
    assert proc.poll() is None, proc.communicate()[0]
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out[-3000:]
    assert 'Traceback' not in out, out[-3000:]
