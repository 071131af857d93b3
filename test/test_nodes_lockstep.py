"""Lockstep pipeline of the three nodes as real processes over DDS on loopback:
the tau_s trajectory equals the core run directly (to 1e-9), and a second identical
run gives identical message streams."""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from nodes_support import Probe  # noqa: E402

from sea_vsic_ros.bringup import Bringup  # noqa: E402
from sea_vsic_ros.nodes import contract as c  # noqa: E402
from sea_plant_sim.offline import run_lockstep  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = [os.path.join(ROOT, 'config', 'brake_pedal.yaml')]
STEPS = 1200
OVERRIDES = {'plant_sim': {'coupling.type': 'motion_source', 'excitation.type': 'sine',
                           'excitation.amplitude': 0.02, 'excitation.frequency': 12.566,
                           'excitation.ramp_time': 0.1, 'max_steps': STEPS,
                           'exit_when_done': True, 'lockstep.wait_subscribers': 3,
                           'lockstep.autostart': False}}


def dedupe(msgs):
    """Messages by stamp (a re-sent state and its repeated answers appear once)."""
    out = {}
    for m in msgs:
        out.setdefault(c.stamp_to_ns(m.header.stamp),
                       (tuple(m.name), tuple(m.position), tuple(m.velocity), tuple(m.effort)))
    return [(k, out[k]) for k in sorted(out)]


def run_pipeline(ros_env, log_dir, clock=None, layout='separate'):
    probe = Probe()
    if clock is not None:      # /clock as a ROS 2 sim-time user receives it
        from rosgraph_msgs.msg import Clock
        probe.node.create_subscription(
            Clock, '/clock', lambda m: clock.append(c.stamp_to_ns(m.clock)), 10000)
    try:
        with Bringup(FILES, overrides=OVERRIDES, env=ros_env, log_dir=str(log_dir),
                     layout=layout) as b:
            b.wait_connected(timeout=40)
            probe.start_lockstep()
            assert b.wait_exit('plant_sim', timeout=50) == 0, b.log('plant_sim')
            for topic, n in ((c.STATE_TOPIC, STEPS + 1), (c.REFERENCE_TOPIC, STEPS),
                             (c.COMMAND_TOPIC, STEPS)):
                try:
                    probe.wait_for(lambda: len(dedupe(probe.snapshot(topic))) >= n, 10, topic)
                except AssertionError as exc:
                    got = [k // 1_000_000 for k, _ in dedupe(probe.snapshot(topic))]
                    missing = sorted(set(range(n)) - set(got))
                    raise AssertionError(f'{exc}: {len(got)} of {n} stamps, missing (ms) '
                                         f'{missing[:20]}{"..." if len(missing) > 20 else ""}')
        return {t: dedupe(probe.snapshot(t)) for t in probe.msgs}
    finally:
        probe.close()


@pytest.mark.ros
@pytest.mark.slow
def test_lockstep_spring_rendering_matches_core_and_repeats(ros_env, tmp_path):
    first = run_pipeline(ros_env, tmp_path / 'run1')
    states = first[c.STATE_TOPIC]
    period = c.period_ns(1000.0)
    assert [k for k, _ in states[:STEPS + 1]] == [k * period for k in range(STEPS + 1)]
    tau_s = np.array([v[3][1] for _, v in states[:STEPS + 1]])
    direct = run_lockstep(FILES, STEPS, OVERRIDES)
    assert np.max(np.abs(direct['tau_s'])) > 0.5           # a real rendering, not zeros
    np.testing.assert_allclose(tau_s, direct['tau_s'], rtol=0, atol=1e-9)
    tau_d = np.array([v[3][0] for _, v in first[c.REFERENCE_TOPIC][:STEPS]])
    np.testing.assert_allclose(tau_d, direct['tau_d'], rtol=0, atol=1e-9)
    cmd = np.array([v[3][0] for _, v in first[c.COMMAND_TOPIC][:STEPS]])
    np.testing.assert_allclose(cmd, direct['command'], rtol=0, atol=1e-9)

    second = run_pipeline(ros_env, tmp_path / 'run2')
    for topic in (c.STATE_TOPIC, c.REFERENCE_TOPIC, c.COMMAND_TOPIC):
        n = STEPS + 1 if topic == c.STATE_TOPIC else STEPS
        assert first[topic][:n] == second[topic][:n], topic      # bit-identical streams


@pytest.mark.ros
def test_lockstep_velocity_mode_matches_core(ros_env, tmp_path):
    """Velocity command mode (the simulated drive closes the motion loop): w_ref and
    tau_s of the three processes equal the core run directly."""
    global FILES
    files = [os.path.join(ROOT, 'config', 'structures', 'pp_spring_velocity_mode.yaml')]
    saved, FILES = FILES, files
    clock = []
    try:
        got = run_pipeline(ros_env, tmp_path, clock)
    finally:
        FILES = saved
    # lockstep publishes /clock at each state's stamp while somebody listens
    stamps = {k for k, _ in got[c.STATE_TOPIC]}
    assert len(clock) >= STEPS - 100 and set(clock) <= stamps, (len(clock), clock[:5])
    assert clock == sorted(clock)
    direct = run_lockstep(files, STEPS, OVERRIDES)
    w_ref = np.array([v[2][0] for _, v in got[c.COMMAND_TOPIC][:STEPS]])   # velocity field
    assert np.max(np.abs(w_ref)) > 1e-3
    np.testing.assert_allclose(w_ref, direct['command'], rtol=0, atol=1e-9)
    tau_s = np.array([v[3][1] for _, v in got[c.STATE_TOPIC][:STEPS + 1]])
    np.testing.assert_allclose(tau_s, direct['tau_s'], rtol=0, atol=1e-9)


@pytest.mark.ros
@pytest.mark.slow
def test_composed_lockstep_equals_three_processes(ros_env, tmp_path):
    """The composed suite (one process, one cycle thread, direct calls) publishes the
    same streams as the three processes, sample for sample (1e-9), and both equal the
    core run directly; the probe (an observer) misses no sample of the fast loop."""
    composed = run_pipeline(ros_env, tmp_path / 'composed', layout='composed')
    separate = run_pipeline(ros_env, tmp_path / 'separate')
    direct = run_lockstep(FILES, STEPS, OVERRIDES)
    assert np.max(np.abs(direct['tau_s'])) > 0.5
    for topic in (c.STATE_TOPIC, c.REFERENCE_TOPIC, c.COMMAND_TOPIC):
        n = STEPS + 1 if topic == c.STATE_TOPIC else STEPS
        a, b = composed[topic][:n], separate[topic][:n]
        assert [k for k, _ in a] == [k for k, _ in b] == \
            [k * c.period_ns(1000.0) for k in range(n)], topic
        for (_, va), (_, vb) in zip(a, b):
            assert va[0] == vb[0]
            np.testing.assert_allclose(np.r_[va[1], va[2], va[3]], np.r_[vb[1], vb[2], vb[3]],
                                       rtol=0, atol=1e-9)
    tau_s = np.array([v[3][1] for _, v in composed[c.STATE_TOPIC][:STEPS + 1]])
    np.testing.assert_allclose(tau_s, direct['tau_s'], rtol=0, atol=1e-9)
