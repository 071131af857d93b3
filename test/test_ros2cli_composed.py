"""The composed suite (the launch file's default) with the real ``ros2`` command line:
``ros2 launch sea_vsic_ros sim.launch.py record:=true`` starts one ``sea_suite`` process
that records its own complete bag, ``ros2 node info /sea/vsic_controller`` lists the
topics the controller publishes (on the node itself: the composed suite has no hidden
loop nodes), and Ctrl-C closes the bag: read with the ``mcap`` package, it holds every
state from state 0, each with its reference and its command.

The CLI comes from the same place as test_ros2cli.py's (skips, saying why, without it).
"""

from __future__ import annotations

import json
import os
import sys
import time

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from test_ros2cli import (Cli, _log, _sigint_down, _wait_connected,  # noqa: E402,F401
                          ros2_bin, ros_domain_candidates)
from test_composed_recording import LOOP, PERIOD, mcap_messages, stamps  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

COMMAND = '/sea/controller/command: sensor_msgs/msg/JointState'


def test_launch_composed_by_default_records_a_complete_bag(ros2_bin, ros_env, tmp_path):
    cli = Cli(ros2_bin, ros_env)
    bag = tmp_path / 'bag'
    proc = cli.launch('sim.launch.py', 'record:=true', f'bag:={bag}',
                      log_path=str(tmp_path / 'launch.log'))
    try:
        cli.start_daemon()          # while the suite starts
        _wait_connected(proc)
        text = _log(proc)
        assert '[sea_suite-1]' in text and 'bag_recorder' not in text, text[-3000:]
        # the daemon can list a node that has just come up a second or two late ('Unable
        # to find node', exit code 1), or without all its endpoints yet: ask again until
        # it lists the publisher, as a user would
        t_end = time.monotonic() + 30.0
        while True:
            r = cli.run('node', 'info', '/sea/vsic_controller', check=False)
            info = r.stdout + r.stderr
            pubs = info.split('Publishers:', 1)[-1].split('Service Servers:', 1)[0]
            if (r.returncode == 0 and COMMAND in pubs) or time.monotonic() > t_end:
                break
        assert r.returncode == 0 and 'Publishers:' in info and COMMAND in pubs, info
        time.sleep(1.0)                                # some seconds of sim time
    finally:
        text = _sigint_down(proc, meanwhile=cli.stop_daemon)
    assert 'recording closed' in text, text[-3000:]
    counts = json.loads((tmp_path / 'bag.counts.json').read_text())
    assert counts['error'] is None and counts['missing'] == 0, counts
    ours = mcap_messages(bag)
    states = sorted(set(stamps(ours[LOOP[0]])))
    assert len(states) > 1000 and states == list(range(0, states[-1] + 1, PERIOD))
    refs, cmds = set(stamps(ours[LOOP[1]])), set(stamps(ours[LOOP[2]]))
    # every state but possibly the newest (unanswered when Ctrl-C came) has both
    assert set(states[:-1]) <= refs & cmds
