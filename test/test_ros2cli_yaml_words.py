"""A bare ``off`` from the real ``ros2`` command line and in params files (issue 14).

YAML 1.1 reads a bare ``off`` as the bool false: ``ros2 param set`` and ``ros2 param
load`` parse every value as YAML (the dump's quoted ``'off'`` too), and rcl parses a
params file's values the same way. ``passivity_observer.mode`` (off | monitor | control)
and ``passivity_guard`` (enforce | warn | off) are strings, so each of these reached the
node as a bool and was refused for its type (the params file: the node did not start).
The node takes the bool for the one choice YAML read it from; a read-only parameter
stays read-only, and a bool that is no choice's word is still refused.

The CLI comes from the same place as test_ros2cli.py's (skips, saying why, without it).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from test_ros2cli import Cli, ros2_bin, ros_domain_candidates  # noqa: E402,F401 - the fixtures, by name

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CTRL = '/sea/vsic_controller'
MODE = 'passivity_observer.mode'


def test_bare_off_from_ros2_param_set_load_and_a_params_file(ros2_bin, ros_env, tmp_path):
    """The CLI for what a user types (set, dump, load); the probe for the reads, so that
    the test makes few CLI calls (each one is seconds on a loaded machine)."""
    from nodes_support import Probe
    cli = Cli(ros2_bin, ros_env)
    params = tmp_path / 'off.yaml'
    # unquoted, as a user types it
    params.write_text('/**:\n  ros__parameters:\n    passivity_guard: off\n'
                      '/**/vsic_controller:\n  ros__parameters:\n'
                      '    passivity_observer: {mode: off}\n')
    log_path = tmp_path / 'node.log'
    log = open(log_path, 'wb')
    proc = subprocess.Popen(['ros2', 'run', 'sea_vsic_ros', 'vsic_controller', '--ros-args',
                             '-r', '__ns:=/sea', '--params-file', str(params)], env=cli.env,
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    probe = None
    try:
        cli.start_daemon()          # while the node starts
        t_end = time.monotonic() + 60.0
        while b'waiting for a subscriber' not in log_path.read_bytes():
            assert proc.poll() is None, log_path.read_text()
            assert time.monotonic() < t_end, log_path.read_text()
            time.sleep(0.2)
        assert 'guard=off' in log_path.read_text()
        probe = Probe(record=())

        def get(name):
            return probe.get_parameters('vsic_controller', name)[name]
        assert get('passivity_guard') == 'off' and get(MODE) == 'off'

        # ros2 param set ... off (bare), from another mode
        assert probe.set_parameters('vsic_controller', **{MODE: 'monitor'})[0].successful
        r = cli.param('set', CTRL, MODE, 'off')
        assert 'Set parameter successful' in r.stdout, r.stdout + r.stderr
        assert get(MODE) == 'off'

        # dump / load round trip of off
        dump = tmp_path / 'dump.yaml'
        dump.write_text(cli.param('dump', CTRL).stdout)
        assert probe.set_parameters('vsic_controller', **{MODE: 'control'})[0].successful
        loaded = cli.param('load', CTRL, str(dump))
        said = loaded.stdout + loaded.stderr
        assert f'Set parameter {MODE} successful' in said, said
        # the only lines that fail are the read-only ones (passivity_guard among them)
        failed = [ln for ln in said.splitlines() if 'failed' in ln]
        assert failed and all('read-only' in ln for ln in failed), failed
        assert any('passivity_guard' in ln for ln in failed), failed
        assert get(MODE) == 'off'

        # passivity_guard off at run time: refused as read-only (not as a wrong type)
        r = cli.param('set', CTRL, 'passivity_guard', 'off', check=False)
        said = r.stdout + r.stderr
        assert 'read-only' in said and 'Wrong parameter type' not in said, said
        # a bool that is no choice's word is still refused, and changes nothing
        r = cli.param('set', CTRL, MODE, 'on', check=False)
        said = r.stdout + r.stderr
        assert 'failed' in said and 'successful' not in said, said
        assert get(MODE) == 'off'
    finally:
        if probe is not None:
            probe.close()
        os.killpg(proc.pid, signal.SIGINT)
        try:
            cli.stop_daemon()       # while the node shuts down
        finally:
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            log.close()
