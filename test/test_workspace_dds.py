"""Two real processes exchange JointState messages over DDS on loopback."""

import os
import subprocess
import sys

import pytest

HELPERS = os.path.join(os.path.dirname(__file__), 'helpers')


@pytest.mark.ros
def test_talker_listener_over_dds(ros_env):
    wanted = 20
    listener = subprocess.Popen(
        [sys.executable, os.path.join(HELPERS, 'joint_state_listener.py'), '/sea_test/chatter',
         str(wanted)], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    talker = subprocess.Popen(
        [sys.executable, os.path.join(HELPERS, 'joint_state_talker.py'), '/sea_test/chatter',
         '50'], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = listener.communicate(timeout=60)
    finally:
        talker.terminate()
        talker.wait(timeout=10)
    assert listener.returncode == 0, err
    lines = [line.split() for line in out.splitlines() if line.startswith('msg')]
    assert len(lines) == wanted
    values = [(int(a), int(b)) for _, a, b in lines]
    # The listener joins late, so the first k is arbitrary, but what arrives is the
    # talker's numbered stream: consecutive (reliable QoS on loopback), position = [k, -k].
    first = values[0][0]
    assert values == [(first + i, -(first + i)) for i in range(wanted)]


def test_environment_keeps_dds_local(ros_env):
    assert ros_env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 0 <= int(ros_env['ROS_DOMAIN_ID']) < 232
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run(
        ['bash', '-c', 'unset ROS_AUTOMATIC_DISCOVERY_RANGE; source env.sh; '
         'echo "$ROS_AUTOMATIC_DISCOVERY_RANGE $ROS_HOME"'],
        cwd=root, capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == 'LOCALHOST'
    assert out[1].startswith(root)
    for script in ('.ci/run', 'scripts/setup.sh', 'scripts/test.sh'):
        text = open(os.path.join(root, script)).read()
        assert 'env.sh' in text or 'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in text, script
