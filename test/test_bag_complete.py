"""An experiment's bag is complete from the first sample, read by a second reader.

The suite (lockstep) starts only once the recorder and the probe have matched every
loop topic's publishers and every publisher has matched them (the start gate in
``runs.suite.Suite``). The bag is then read with the standard library's sqlite3 and
rclpy's deserializer, not with rosbags (which wrote it): state 0 is in it, and every
state has its reference and its command. The recorder's counts are compared with what
each node says it published (its final diagnostics).
"""

import glob
import os
import sqlite3

import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from sea_experiments.runs.suite import Suite

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LOOP = ('/sea/plant/state', '/sea/reference/torque', '/sea/controller/command')


def read_sqlite_bag(folder) -> dict[str, list[int]]:
    """topic -> header stamps (ns) of its JointState messages, in bag order."""
    (db,) = glob.glob(os.path.join(folder, '*.db3'))
    con = sqlite3.connect(db)
    try:
        topics = dict(con.execute('SELECT id, name FROM topics'))
        out: dict[str, list[int]] = {t: [] for t in topics.values()}
        for topic_id, data in con.execute('SELECT topic_id, data FROM messages ORDER BY id'):
            name = topics[topic_id]
            if name in LOOP:
                msg = deserialize_message(bytes(data), JointState)
                out[name].append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        return out
    finally:
        con.close()


def test_bag_complete_from_the_first_sample_and_counts_match_the_publishers(ros_env, tmp_path):
    bag = tmp_path / 'bag'
    with Suite(os.path.join(ROOT, 'config', 'brake_pedal.yaml'), tmp_path / 'logs', ros_env,
               bag_path=bag, storage='sqlite3') as suite:
        assert suite.gated
        suite.wait_first_state(60)
        suite.wait_sim_time(2.0, timeout=120)
    s = suite.bag_summary
    assert s['error'] is None and s['dropped'] == 0, s
    for t in LOOP:
        c = s['topics'][t]
        # the publishers' own final counts, compared with what the recorder received
        assert c['publishers_final'] and c['published'] > 1000, c
        assert c['missing'] == 0 and c['received'] == c['published'], c
    assert s['missing'] == 0

    stamps = read_sqlite_bag(bag)
    period = 1_000_000                                   # 1 kHz
    states = sorted(set(stamps['/sea/plant/state']))
    assert states[0] == 0, f'first recorded state is {states[0]} ns, not state 0'
    assert states == list(range(0, states[-1] + 1, period)), 'a state is missing'
    assert states[-1] >= 2_000_000_000
    refs, cmds = set(stamps['/sea/reference/torque']), set(stamps['/sea/controller/command'])
    # every state but possibly the newest (unanswered when the suite stopped) has both
    unanswered = [k for k in states[:-1] if k not in refs or k not in cmds]
    assert not unanswered, f'{len(unanswered)} states without reference/command, ' \
        f'first {unanswered[:5]}'
    # and the counts of the second reader agree with the recorder's
    for t in LOOP:
        assert len(stamps[t]) == s['topics'][t]['received'], t
