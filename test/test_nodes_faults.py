"""Fault handling of the real-time pipeline (three real processes over DDS on loopback):
SIGKILL of the controller -> plant safe state within the watchdog time, latched until
plant/enable; malformed and non-finite messages counted and ignored; a late or lost
reference flagged (and the controller refuses to output on a stale one)."""

import os
import signal
import sys
import threading
import time

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from nodes_support import Probe  # noqa: E402

from sensor_msgs.msg import JointState  # noqa: E402
from sea_vsic_ros.bringup import Bringup  # noqa: E402
from sea_vsic_ros.nodes import contract as c  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = [os.path.join(ROOT, 'config', 'brake_pedal.yaml')]
WATCHDOG = 0.25   # s; generous: this 2-core box runs at load 6 (other agents); delay is reported
RT = {'loop.mode': 'realtime'}
MOVING = {'coupling.type': 'motion_source', 'excitation.type': 'sine',
          'excitation.amplitude': 0.02, 'excitation.frequency': 12.566}
OVERRIDES = {'plant_sim': {**RT, **MOVING, 'watchdog.timeout': WATCHDOG},
             'vsic_controller': {**RT, 'input_timeout': 0.15},
             'reference_generator': RT}


def now():
    """System time [s]: real-time plant/state stamps are the system time of the sample."""
    return time.time_ns() * 1e-9


def applied_after(probe, t0):
    """(sample time, applied tau_m) of the states sampled after system time t0 [s]
    (a subscriber may lag; the stamps say when the plant did what)."""
    with probe.lock:
        return [(c.stamp_to_ns(m.header.stamp) * 1e-9, m.effort[0])
                for m in probe.msgs[c.STATE_TOPIC] if c.stamp_to_ns(m.header.stamp) * 1e-9 > t0]


def running_ok(probe):
    d = probe.last_diagnostics('plant_sim')
    return d and d.get('latched') == 'no' and int(d.get('commands', 0)) > 300


@pytest.mark.ros
@pytest.mark.slow
def test_sigkill_controller_gives_latched_safe_state(ros_env, tmp_path):
    probe = Probe(record=(c.STATE_TOPIC,))
    try:
        with Bringup(FILES, overrides=OVERRIDES, env=ros_env, log_dir=str(tmp_path)) as b:
            b.wait_connected(timeout=40)
            probe.wait_diagnostics('plant_sim', lambda d: running_ok(probe) or False, 20)
            assert any(tau != 0.0 for _, tau in applied_after(probe, now() - 0.5))
            t_kill = now()
            b.kill('vsic_controller', signal.SIGKILL)
            probe.wait_for(lambda: any(tau == 0.0 for _, tau in applied_after(probe, t_kill)),
                           5.0, 'a safe-state sample')
            t_safe = next(t for t, tau in applied_after(probe, t_kill) if tau == 0.0)
            delay = t_safe - t_kill
            d = probe.wait_diagnostics('plant_sim', lambda d: d.get('latched', 'no') != 'no',
                                       5.0)
            print(f'\nSIGKILL -> first safe-state sample {delay * 1e3:.1f} ms; '
                  f'plant: last command -> trip {d.get("watchdog_trip_delay_ms")} ms '
                  f'(watchdog.timeout {WATCHDOG * 1e3:g} ms)')
            assert 'watchdog' in d['latched']
            # within the watchdog time plus one diagnostics-free margin for a loaded box
            assert float(d['watchdog_trip_delay_ms']) <= WATCHDOG * 1e3 + 30.0
            assert delay <= WATCHDOG + 0.05

            # a "controller" comes back: its commands are ignored while latched ...
            stop = threading.Event()

            def fake_controller():
                while not stop.is_set():
                    states = probe.snapshot(c.STATE_TOPIC)
                    if states:
                        stamp = c.stamp_to_ns(states[-1].header.stamp)
                        probe.publish(c.COMMAND_TOPIC, c.make_command(
                            c.Command(stamp, 'torque', 0.25)))
                    time.sleep(0.002)

            th = threading.Thread(target=fake_controller, daemon=True)
            th.start()
            try:
                t1 = now()
                time.sleep(1.0)
                latched = applied_after(probe, t1)
                assert len(latched) > 200 and all(tau == 0.0 for _, tau in latched)
                # ... until plant/enable true
                assert probe.enable(True).success
                t2 = now()
                probe.wait_for(lambda: any(tau == 0.25 for _, tau in applied_after(probe, t2)),
                               5.0, 'commands applied after enable')
            finally:
                stop.set()
                th.join(1.0)
            probe.wait_diagnostics('plant_sim', lambda d: d.get('latched', 'no') != 'no', 5.0)
    finally:
        probe.close()


def malformed_messages():
    bad_state = c.make_state(c.PlantState(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    bad_state.name = ['motor']                                  # wrong names
    nan_state = c.make_state(c.PlantState(0, float('nan'), 0.0, 0.0, 0.0, 0.0, 0.0))
    short_state = c.make_state(c.PlantState(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    short_state.effort = [0.0]                                  # wrong length
    nan_ref = c.make_reference(0, float('inf'))
    bad_ref = JointState(name=['end_effector'], effort=[1.0, 2.0])
    nan_cmd = c.make_command(c.Command(0, 'torque', float('nan')))
    wrong_cmd = JointState(name=['motor'], velocity=[1.0])     # velocity in torque mode
    return {c.STATE_TOPIC: [bad_state, nan_state, short_state],
            c.REFERENCE_TOPIC: [nan_ref, bad_ref],
            c.COMMAND_TOPIC: [nan_cmd, wrong_cmd]}


@pytest.mark.ros
@pytest.mark.slow
def test_malformed_messages_and_late_lost_reference(ros_env, tmp_path):
    probe = Probe(record=(c.STATE_TOPIC,))
    try:
        with Bringup(FILES, overrides=OVERRIDES, env=ros_env, log_dir=str(tmp_path)) as b:
            b.wait_connected(timeout=40)
            probe.wait_diagnostics('plant_sim', lambda d: running_ok(probe) or False, 20)
            before = {n: int(probe.last_diagnostics(n).get('rejected_messages', 0))
                      for n in ('plant_sim', 'vsic_controller', 'reference_generator')}
            bad = malformed_messages()
            for _ in range(5):
                for topic, msgs in bad.items():
                    for m in msgs:
                        probe.publish(topic, m)
                        time.sleep(0.01)
            # counted and dropped, nothing applied (no latch, finite state). Real-time inputs
            # are best-effort keep-last-1, so a malformed sample that a valid one overwrites
            # before the executor takes it is never seen: require >= 1 per node (the exact
            # per-message verdicts are unit-tested in src/sea_vsic_ros/test/test_contract.py)
            for node in ('plant_sim', 'vsic_controller', 'reference_generator'):
                probe.wait_diagnostics(node, lambda d, node=node: int(
                    d.get('rejected_messages', 0)) > before[node], 5.0)
            d = probe.last_diagnostics('plant_sim')
            assert d['latched'] == 'no'
            t0 = now()
            time.sleep(0.3)
            assert all(tau == tau for _, tau in applied_after(probe, t0))

            # late / lost reference: freeze the reference generator for 0.4 s
            b.kill('reference_generator', signal.SIGSTOP)
            time.sleep(0.6)
            b.kill('reference_generator', signal.SIGCONT)
            d = probe.wait_diagnostics(
                'vsic_controller', lambda d: int(d.get('stale_inputs', 0)) > 0
                and int(d.get('lost_references', 0)) > 0, 5.0)
            assert int(d['late_references']) > 0 and int(d['refused_outputs']) > 0
            assert 'reference stale' in d.get('last_refusal', '')
            # no commands while stale -> the plant's watchdog took the safe state
            p = probe.wait_diagnostics('plant_sim', lambda d: d.get('latched', 'no') != 'no',
                                       5.0)
            assert 'watchdog' in p['latched']
    finally:
        probe.close()
