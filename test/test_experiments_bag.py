"""bag_recorder against real DDS traffic: counts, read-back, SIGINT/SIGTERM/SIGKILL."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from sea_experiments.bag import joint_state_arrays, read_bag

pytestmark = pytest.mark.ros

RECORDER = [sys.executable, '-m', 'sea_experiments.bag_recorder', '--ros-args']


def start_recorder(env, out, storage='mcap'):
    p = subprocess.Popen(RECORDER + ['-p', f'output:={out}', '-p', f'storage:={storage}'],
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seen = []
    for _ in range(20):
        seen.append(p.stdout.readline())
        if seen[-1].startswith('bag_recorder: recording'):
            return p
    raise AssertionError(''.join(seen))


def traffic(env, count, rate=1000.0):
    return subprocess.Popen([sys.executable, '-m', 'sea_experiments.traffic', '--rate', str(rate),
                             '--count', str(count)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def summary_of(output: str) -> dict:
    for line in output.splitlines():
        if line.startswith('bag_recorder summary: '):
            return json.loads(line.split(': ', 1)[1])
    raise AssertionError(f'no summary in recorder output:\n{output}')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_recording_1khz_drops_nothing_and_reads_back(ros_env, tmp_path, storage):
    out = tmp_path / 'bag'
    rec = start_recorder(ros_env, out, storage)
    pub = traffic(ros_env, 3000)
    pub_out, _ = pub.communicate(timeout=40)
    assert pub.returncode == 0, pub_out
    time.sleep(0.5)
    rec.send_signal(signal.SIGINT)
    rec_out, _ = rec.communicate(timeout=30)
    s = summary_of(rec_out)
    assert rec.returncode == 0, rec_out
    for t in ('/sea/plant/state', '/sea/reference/torque', '/sea/controller/command'):
        assert s['topics'][t]['received'] == 3000, s
        assert s['topics'][t]['written'] == 3000, s
    assert s['dropped'] == 0
    bag = read_bag(out)
    for t, c in s['topics'].items():
        assert bag.counts.get(t, 0) == c['written'], (t, bag.counts)
    assert bag.msgtypes['/sea/plant/state'] == 'sensor_msgs/msg/JointState'
    assert bag.qos['/sea/plant/state'], 'offered QoS of the publisher missing from metadata'
    assert json.loads(bag.custom_data['sea_vsic.recording_counts'])['/sea/plant/state'][
        'written'] == 3000
    st = joint_state_arrays(bag.messages['/sea/plant/state'])
    assert np.array_equal(st['effort'][:, 1], np.arange(3000.0))   # every sample, in order


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_mid_run_leaves_a_complete_bag(ros_env, tmp_path, sig):
    out = tmp_path / 'bag'
    rec = start_recorder(ros_env, out)
    pub = traffic(ros_env, 10000)
    assert 'publishing' in pub.stdout.readline()
    time.sleep(1.5)                       # mid-run: the publisher is still going
    assert pub.poll() is None
    rec.send_signal(sig)
    rec_out, _ = rec.communicate(timeout=30)
    pub.kill()
    pub.wait()
    s = summary_of(rec_out)
    assert s['topics']['/sea/plant/state']['received'] > 100
    assert s['dropped'] == 0
    bag = read_bag(out, deserialize=False)
    for t, c in s['topics'].items():
        assert bag.counts.get(t, 0) == c['written'] == c['received']


def test_sigkill_loses_metadata_and_open_chunk(ros_env, tmp_path):
    """Documents what SIGKILL loses: no metadata.yaml (rosbags cannot open the bag)."""
    out = tmp_path / 'bag'
    rec = start_recorder(ros_env, out)
    pub = traffic(ros_env, 6000)
    assert 'publishing' in pub.stdout.readline()
    time.sleep(2.0)
    rec.send_signal(signal.SIGKILL)
    rec.wait(10)
    pub.kill()
    pub.wait()
    assert not (out / 'metadata.yaml').exists()
    assert (out / 'bag.mcap').exists()
    with pytest.raises(Exception):
        read_bag(out)


def test_receive_times_are_wall_clock_in_order_inside_the_recording(ros_env, tmp_path):
    """The log time of each message is its receive time on the system (wall) clock: it
    lies inside [recorder started, recorder stopped] as this process's time.time_ns()
    sees it, and it does not go backwards along the publisher's sequence. (A monotonic
    or steady receive time, seconds since boot, lies decades before the span.)"""
    out = tmp_path / 'bag'
    t_start = time.time_ns()
    rec = start_recorder(ros_env, out)
    pub = traffic(ros_env, 600)
    pub_out, _ = pub.communicate(timeout=40)
    assert pub.returncode == 0, pub_out
    time.sleep(0.3)
    rec.send_signal(signal.SIGINT)
    rec_out, _ = rec.communicate(timeout=30)
    t_stop = time.time_ns()
    assert rec.returncode == 0, rec_out
    bag = read_bag(out)
    for topic in ('/sea/plant/state', '/sea/reference/torque', '/sea/controller/command'):
        st = joint_state_arrays(bag.messages[topic])
        recv = st['recv_ns'].astype(np.int64)
        assert len(recv) == 600, (topic, len(recv))
        assert t_start <= recv.min() and recv.max() <= t_stop, \
            (topic, t_start, int(recv.min()), int(recv.max()), t_stop)
        seq = st['effort'][:, -1]                     # the publisher's counter k
        assert np.array_equal(np.sort(seq), np.arange(600.0))
        by_seq = recv[np.argsort(seq, kind='stable')]
        assert np.all(np.diff(by_seq) >= 0), f'{topic}: receive times go backwards'
        # spread like the 1 kHz publication (0.6 s), not collapsed or stretched
        assert 0.3e9 < recv.max() - recv.min() < (t_stop - t_start)
