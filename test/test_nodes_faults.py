"""Fault handling of the real-time pipeline (three real processes over DDS on loopback):
SIGKILL of the controller -> plant safe state within the watchdog time, latched until
plant/enable; malformed and non-finite messages counted and ignored; a late or lost
reference flagged (and the controller refuses to output on a stale one)."""

import math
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
from sea_vsic_ros.runtime.baseline import MachineBaseline  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = [os.path.join(ROOT, 'config', 'brake_pedal.yaml')]
WATCHDOG = 0.25   # s; generous: the suite shares 2 cores with other work; delay is reported
RT = {'loop.mode': 'realtime', 'rt_priority': 10}   # SCHED_FIFO if permitted (root here)
MOVING = {'coupling.type': 'motion_source', 'excitation.type': 'sine',
          'excitation.amplitude': 0.02, 'excitation.frequency': 12.566}
OVERRIDES = {'plant_sim': {**RT, **MOVING, 'watchdog.timeout': WATCHDOG},
             'vsic_controller': {**RT, 'input_timeout': 0.15},
             'reference_generator': RT}


def now():
    """System time [s]: real-time plant/state stamps are the system time of the sample."""
    return time.time_ns() * 1e-9


START_ENABLES = 3   # start-up latches the test clears with plant/enable before it gives up


def running_unlatched(probe, extra=lambda d: True):
    """Until the real-time plant applies commands unlatched (300 more since the last enable).

    The controller's first answers after discovery can be later than the watchdog on a
    loaded 2-core box, and the plant then rightly latches its safe state; an operator
    enables it, and so does this test, up to START_ENABLES times, each printed (a host
    that steals the CPU in bursts, scripts/host_steal.py, can delay more than one first
    answer). This is the start-up, not what the tests check; every latch after it fails
    them.
    """
    base = 0
    for n in range(START_ENABLES + 1):
        d = probe.wait_diagnostics('plant_sim', lambda d: d.get('latched') == 'true' or (
            int(d.get('commands', 0)) > base + 300 and extra(d)), 20)
        if d.get('latched') == 'false':
            return d
        if n == START_ENABLES:
            break
        print(f"\nstart-up latch {n + 1} ({d['latch_reason']}): plant/enable")
        assert probe.enable(True).success
        base = int(d.get('commands', 0))
        probe.wait_diagnostics('plant_sim', lambda d: d.get('latched') == 'false', 5)
    raise AssertionError(f'plant latched {START_ENABLES + 1} times at start-up: '
                         f'{d["latch_reason"]}')


@pytest.mark.realtime
@pytest.mark.ros
@pytest.mark.slow
def test_sigkill_controller_gives_latched_safe_state(ros_env, tmp_path):
    # no 1 kHz recording here: this (normally scheduled) process would lag the SCHED_FIFO
    # nodes on a loaded box; the plant reports when and what it applied in diagnostics
    probe = Probe(record=())
    try:
        # the test stands in for the killed controller, unsigned: authentication off
        with Bringup(FILES, overrides=OVERRIDES, env=ros_env, log_dir=str(tmp_path),
                     layout='separate', authenticate=False) as b:
            b.wait_connected(timeout=40)
            running_unlatched(probe, lambda d: float(d['last_applied_command']) != 0.0)
            # the machine's own stalls around the kill (empty 1 kHz loops, one per CPU,
            # above the nodes' priority): the trip may be late by those, never by more
            with MachineBaseline(priority=11) as base:
                t_kill = now()
                t_kill_ns = time.monotonic_ns()
                b.kill('vsic_controller', signal.SIGKILL)
                d = probe.wait_diagnostics('plant_sim',
                                           lambda d: d.get('latched') == 'true', 10.0)
            stall_ms = base.worst_stall_ns(t_kill_ns - 100_000_000, base.stopped_ns) * 1e-6
            delay = float(d['latched_at_unix_s']) - t_kill
            print(f'\nSIGKILL -> safe state after {delay * 1e3:.1f} ms; plant: last command '
                  f'-> trip {d.get("watchdog_trip_delay_ms")} ms (watchdog.timeout '
                  f'{WATCHDOG * 1e3:g} ms; the machine stalled {stall_ms:.1f} ms)')
            assert 'watchdog' in d['latch_reason']
            # timeout + 2 periods + 1 ms of unreported wake-up lateness + the stall
            assert float(d['watchdog_trip_delay_ms']) <= WATCHDOG * 1e3 + 3.0 + stall_ms, d
            # from the kill: the watchdog time plus whatever stall preceded the kill
            assert 0.0 < delay <= WATCHDOG + 0.1 + stall_ms * 1e-3
            probe.wait_diagnostics('plant_sim', lambda d: float(d['last_applied_command'])
                                   == 0.0, 5.0)

            # a "controller" comes back: its commands are ignored while latched ...
            # It answers the newest plant state with that state's stamp, as a restarted
            # controller does (the plant refuses a command stamped well after its newest
            # state as from the future)
            stop = threading.Event()
            newest = [None]
            probe.node.create_subscription(
                JointState, c.STATE_TOPIC,
                lambda m: newest.__setitem__(0, c.stamp_to_ns(m.header.stamp)),
                c.input_qos('realtime', 1))

            def fake_controller():
                while not stop.is_set():
                    if newest[0] is not None:
                        probe.publish(c.COMMAND_TOPIC, c.make_command(
                            c.Command(newest[0], 'torque', 0.25)))
                    time.sleep(0.002)

            th = threading.Thread(target=fake_controller, daemon=True)
            th.start()
            try:
                ign = int(probe.last_diagnostics('plant_sim')['ignored_commands'])
                time.sleep(1.5)
                d = probe.wait_diagnostics('plant_sim', lambda d: int(
                    d['ignored_commands']) > ign + 100, 5.0)
                assert d['latched'] == 'true' and float(d['last_applied_command']) == 0.0
                # ... until plant/enable true
                assert probe.enable(True).success
                d = probe.wait_diagnostics('plant_sim', lambda d: d['latched'] == 'false' and
                                           float(d['last_applied_command']) == 0.25, 10.0)
            finally:
                stop.set()
                th.join(1.0)
            # and the watchdog trips again when the stand-in controller stops
            probe.wait_diagnostics('plant_sim', lambda d: d.get('latched') == 'true', 5.0)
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


@pytest.mark.realtime
@pytest.mark.ros
@pytest.mark.slow
def test_malformed_messages_and_late_lost_reference(ros_env, tmp_path):
    probe = Probe(record=())   # see the SIGKILL test: no 1 kHz recording here
    try:
        # the malformed messages must reach the parsers: authentication off (with it on
        # every one of them is refused first as unauthenticated)
        with Bringup(FILES, overrides=OVERRIDES, env=ros_env, log_dir=str(tmp_path),
                     layout='separate', authenticate=False) as b:
            b.wait_connected(timeout=40)
            trips = int(running_unlatched(probe)['watchdog_trips'])   # start-up latches
            stale = int(probe.wait_diagnostics('vsic_controller',
                                               lambda d: 'stale_inputs' in d)['stale_inputs'])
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
            assert d['latched'] == 'false'
            time.sleep(1.2)
            d = probe.last_diagnostics('plant_sim')
            assert d['latched'] == 'false' and math.isfinite(float(d['last_applied_command']))

            # run-time parameter changes (guard checks take 10-150 ms) run on the parameter
            # thread, not the loop thread: no stale input, no watchdog trip
            r = probe.set_parameters('reference_generator', **{'environment.stiffness': 1e4})
            assert not r[0].successful
            r = probe.set_parameters('vsic_controller', **{'torque_controller.kp': 9.0})
            assert r[0].successful, r[0].reason
            time.sleep(1.2)
            d = probe.last_diagnostics('plant_sim')
            assert d['latched'] == 'false' and int(d['watchdog_trips']) == trips
            assert int(probe.last_diagnostics('vsic_controller')['stale_inputs']) == stale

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
            p = probe.wait_diagnostics('plant_sim', lambda d: d.get('latched') == 'true',
                                       5.0)
            assert 'watchdog' in p['latch_reason']
    finally:
        probe.close()


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('layout', ['separate', 'composed'])
def test_lockstep_timeout_and_non_passive_start_refused(ros_env, tmp_path, layout):
    """A start-up VE that is non-passive with the controller's gains is refused under
    passivity_guard=enforce (both nodes report it and output nothing); the lockstep plant
    then times out into its latched safe state with an error -- and keeps serving."""
    ov = {'plant_sim': {'lockstep.start_timeout': 1.0, 'lockstep.timeout': 0.5},
          'reference_generator': {'environment.stiffness': 1000.0}}   # range [0, 263]
    probe = Probe(record=())
    try:
        with Bringup(FILES, overrides=ov, env=ros_env, log_dir=str(tmp_path),
                     layout=layout) as b:
            b.wait_connected(timeout=40)
            for node in ('vsic_controller', 'reference_generator'):
                d = probe.wait_diagnostics(node, lambda d: 'non-passive' in d['_message'], 10)
                assert d['_level'] == b'\x02' and d['passive'] == 'false'
                # the refusal names the sampled shortage and the declared dissipation
                assert 'sampled shortage of passivity' in d['_message'], d['_message']
                assert 'declared dissipation 0.1 Nms/rad' in d['_message'], d['_message']
            d = probe.wait_diagnostics('plant_sim', lambda d: d['latched'] == 'true', 10)
            assert 'lockstep: no command for state 0' in d['latch_reason']
            assert d['step'] == '0' and d['_level'] == b'\x02'
            assert 'SAFE STATE' in b.log('plant_sim')
            assert int(probe.last_diagnostics('vsic_controller')['commands']) == 0
            assert probe.enable(True).success                 # still serving, no hang
            assert all(b.running(n) for n in b.nodes)
    finally:
        probe.close()
