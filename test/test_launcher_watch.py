"""A suite whose starter died without stopping it ends by itself, in its safe state
(``runtime.launcher_watch``): the starter here is a Python process that brings up a
lockstep composed suite that steps on its own, then is SIGKILLed."""

import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

STARTER = r'''
import os, sys, time
from sea_vsic_ros.bringup import Bringup
b = Bringup([os.path.join(sys.argv[1], 'config', 'brake_pedal.yaml')], env=dict(os.environ),
            log_dir=sys.argv[2], layout=sys.argv[3],
            overrides={'plant_sim': {'lockstep.autostart': True,
                                     'lockstep.wait_subscribers': 0}})
b.start()
b.wait_connected(60)
print(' '.join(str(p.pid) for p in b.procs.values()), flush=True)
time.sleep(600)
'''


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # an exited child of a dead starter is reaped by its new parent; a zombie is gone too
    with open(f'/proc/{pid}/stat') as fh:
        return fh.read().split(') ', 1)[1][0] != 'Z'


@pytest.mark.parametrize('layout', ['composed', 'separate'])
def test_nodes_end_when_their_starter_is_killed(ros_env, tmp_path, layout):
    starter = subprocess.Popen([sys.executable, '-c', STARTER, ROOT, str(tmp_path), layout],
                               env=ros_env, stdout=subprocess.PIPE, text=True)
    pids = []
    try:
        pids += [int(p) for p in starter.stdout.readline().split()]
        assert pids, 'the starter printed no node'
        assert all(_alive(p) for p in pids)
        starter.send_signal(signal.SIGKILL)
        starter.wait(10)
        t_end = time.monotonic() + 20
        while any(_alive(p) for p in pids) and time.monotonic() < t_end:
            time.sleep(0.1)
        assert not any(_alive(p) for p in pids), \
            [open(tmp_path / f, errors='replace').read()[-1500:] for f in os.listdir(tmp_path)]
    finally:
        if starter.poll() is None:
            starter.kill()
        for p in pids:                   # what a failed watch leaves
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass
    # each ended through its orderly stop: the plant in its safe state
    logs = {f: (tmp_path / f).read_text(errors='replace') for f in os.listdir(tmp_path)
            if f.endswith('.log')}
    plant = logs['sea_suite.log' if layout == 'composed' else 'plant_sim.log']
    assert 'shutdown: safe state' in plant, plant[-2000:]
    assert not any('Traceback' in t for t in logs.values()), logs
