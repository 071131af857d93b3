"""Message authentication of the loop (``trust.authenticate: enforce``, the default).

Without it a foreign publisher on a loop topic can only be reported (the rclpy wheels'
MessageInfo has no publisher GID), and a forged message at a stamp the stream admits
still enters the loop once per stamp: a forger that answers every plant state first
drives the controller or the plant. With it every loop message carries a MAC of the
session key (``nodes/trust.py``), and the consumers drop and count the rest; the joint
guard's reserve/confirm requests are signed with the same key, so a forged confirmation
of a non-passive set is dropped instead of tripping the joint fault. The composed
layout's hot path is direct calls: forged messages on its topics change nothing.
"""

import os
import stat
import sys
import threading
import time

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from nodes_support import Probe  # noqa: E402
from test_nodes_faults import FILES, OVERRIDES, running_unlatched  # noqa: E402

from sea_vsic_ros.bringup import Bringup  # noqa: E402
from sea_vsic_ros.config import ConfigError  # noqa: E402
from sea_vsic_ros.nodes import contract as c  # noqa: E402
from sea_vsic_ros.nodes import trust  # noqa: E402


def _auth(tmp_path, name='k'):
    return trust.MessageAuth(trust.load_key(trust.create_key_file(str(tmp_path / name))),
                             '/sea')


# -- the MAC itself (no ROS graph) --------------------------------------------------------
def test_signed_loop_messages_verify_and_everything_else_is_refused(tmp_path):
    from rclpy.serialization import deserialize_message
    a, other = _auth(tmp_path), _auth(tmp_path, 'other')
    got = []
    on_state = a.verified(c.STATE_TOPIC, got.append)
    name = a.full(c.STATE_TOPIC).encode()
    s = c.PlantState(12_345_678_901, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    cdr = c.serialize_state(s)
    signed = a.sign(name, cdr)
    # observers and bags read an ordinary JointState; the MAC is header.frame_id
    msg = deserialize_message(signed, c.JointState)
    assert len(msg.header.frame_id) == trust.MAC_HEX and list(msg.effort) == [0.5, 0.6]
    on_state(signed)
    assert got == [cdr] and c.parse_state_cdr(got[0]) == (s, '')   # the fast path reads it
    on_state(signed)                                 # a lockstep re-send: same stamp passes
    assert len(got) == 2
    # unsigned, another key, another topic, one value changed, an older stamp (replay)
    forged_value = c.serialize_state(c.PlantState(s.stamp_ns, 0.1, 0.2, 0.3, 0.4, 99.0, 0.6))
    older = a.sign(name, c.serialize_state(c.PlantState(s.stamp_ns - 1, *[0.0] * 6)))
    for bad in (cdr, other.sign(name, cdr),
                a.sign(a.full(c.REFERENCE_TOPIC).encode(), cdr),
                signed[:-16] + forged_value[-16:], older):
        on_state(bad)
    assert len(got) == 2, 'a refused message reached the callback'
    assert a.refused == {'plant/state: no_mac': 1, 'plant/state: bad_mac': 3,
                         'plant/state: replayed': 1}, a.refused
    # the other loop messages sign the same way
    for topic, raw in ((c.REFERENCE_TOPIC, c.serialize_reference(5, -1.5)),
                       (c.COMMAND_TOPIC, c.serialize_command(c.Command(5, 'torque', 2.0))),
                       (c.COMMAND_TOPIC, c.serialize_command(c.Command(5, 'velocity', 2.)))):
        n = a.full(topic).encode()
        assert a.unsigned(n, a.sign(n, raw)) == (raw, '')
    # the joint guard's requests
    svc, vals = 'passivity_guard/confirm', {'environment.stiffness': 260.0}
    mac = a.request_mac(svc, vals, 7, 'enforce')
    assert a.request_ok(svc, vals, 7, 'enforce', mac)
    for args in (('passivity_guard/reserve', vals, 7, 'enforce', mac),
                 (svc, {'environment.stiffness': 260.0001}, 7, 'enforce', mac),
                 (svc, vals, 8, 'enforce', mac), (svc, vals, 7, 'off', mac),
                 (svc, vals, 7, 'enforce', None),
                 (svc, vals, 7, 'enforce', other.request_mac(svc, vals, 7, 'enforce'))):
        assert not a.request_ok(*args), args


def test_the_mac_costs_microseconds_per_message(tmp_path):
    """Sign + verify of a plant state, per message, in CPU time of this process (wall
    time on a loaded 2-core box measures the other processes): 1 kHz leaves 1000 us a
    cycle; the bound is 10x what this box measures, the number is printed."""
    a = _auth(tmp_path)
    name = a.full(c.STATE_TOPIC).encode()
    cdr = c.serialize_state(c.PlantState(1, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6))
    sink = []
    verify = a.verified(c.STATE_TOPIC, sink.append)
    n = 20000
    t0 = time.process_time()
    for _ in range(n):
        verify(a.sign(name, cdr))
    us = (time.process_time() - t0) / n * 1e6
    print(f'sign + verify: {us:.2f} us per message')
    assert len(sink) == n and us < 100.0, us


def test_the_key_file_must_be_private(tmp_path):
    path = trust.create_key_file(str(tmp_path / 'session.key'))
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    assert len(trust.load_key(path)) == trust.KEY_BYTES
    with pytest.raises(FileExistsError):            # a key is never silently replaced
        trust.create_key_file(path)
    os.chmod(path, 0o640)
    with pytest.raises(ConfigError, match='chmod 600'):
        trust.load_key(path)
    os.chmod(path, 0o600)
    with open(path, 'w') as fh:
        fh.write('abcd\n')
    with pytest.raises(ConfigError, match='at least 32 hex digits'):
        trust.load_key(path)
    with pytest.raises(ConfigError, match='key_file is empty'):
        trust.load_key('')
    with pytest.raises(ConfigError, match='No such file'):
        trust.load_key(str(tmp_path / 'missing.key'))


# -- the suite over DDS ---------------------------------------------------------------------
class Forger:
    """Answers every plant state the probe sees first: a reference one period ahead of
    it and a command at its stamp, both far out of range (what the stamp rules alone
    admit once per stamp)."""

    def __init__(self, probe, tau_d=-1.0e4, tau_m=1.0e3, period_ns=1_000_000):
        self.probe, self.tau_d, self.tau_m, self.period_ns = probe, tau_d, tau_m, period_ns
        self.sent = 0
        self.on = threading.Event()
        self.probe.publish(c.REFERENCE_TOPIC, c.make_reference(0, 0.0))   # publishers
        self.probe.publish(c.COMMAND_TOPIC, c.make_command(c.Command(0, 'torque', 0.0)))
        self._sub = probe.node.create_subscription(c.JointState, c.STATE_TOPIC, self._cb,
                                                   c.input_qos('realtime'))

    def _cb(self, msg):
        if not self.on.is_set():
            return
        k = c.stamp_to_ns(msg.header.stamp)
        self.probe.pubs[c.REFERENCE_TOPIC].publish(c.make_reference(k + self.period_ns,
                                                                    self.tau_d))
        self.probe.pubs[c.COMMAND_TOPIC].publish(c.make_command(
            c.Command(k, 'torque', self.tau_m)))
        self.sent += 1

    def run(self, seconds, readers=True, at_least=300, timeout=60.0):
        """Forge for ``seconds`` and until ``at_least`` states were answered (a loaded
        box may starve this process)."""
        for topic in (c.REFERENCE_TOPIC, c.COMMAND_TOPIC) if readers else ():
            pub = self.probe.pubs[topic]
            self.probe.wait_for(lambda: pub.get_subscription_count() >= 1, 20,
                                f'a reader of {topic}')
        time.sleep(0.3)
        self.on.set()
        t_end = time.monotonic() + timeout
        time.sleep(seconds)
        while self.sent < at_least and time.monotonic() < t_end:
            time.sleep(0.1)
        self.on.clear()
        time.sleep(0.3)


def _counts(probe):
    ctrl = probe.last_diagnostics('vsic_controller')
    plant = probe.last_diagnostics('plant_sim')
    return (int(ctrl['commands']), int(plant['torque_limited_commands']), int(ctrl.get('rejected_messages', 0)),
            int(plant.get('rejected_messages', 0)))


def _no_forged_reference(ctrl, forger):
    """No command of the controller was computed with a tau_d anywhere near the forged
    one (the VE's springs render tens of Nm, the forger -1e4)."""
    assert float(ctrl['reference_torque_min']) > 0.01 * forger.tau_d, ctrl
    assert float(ctrl['reference_torque_max']) < -0.01 * forger.tau_d, ctrl


def _fresh(probe, before, timeout=10):
    """Diagnostics published after ``before`` (monotonic s) for both nodes."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        with probe.lock:
            seen = {s.name.split(': ')[0].rsplit('/', 1)[-1] for t, s in probe.diagnostics
                    if t > before}
        if {'vsic_controller', 'plant_sim'} <= seen:
            return
        time.sleep(0.1)
    raise AssertionError('no fresh diagnostics')


@pytest.mark.realtime
@pytest.mark.ros
@pytest.mark.slow
def test_authenticated_suite_drops_forged_messages_and_requests(ros_env, tmp_path):
    """Real time, three processes, ``Bringup(authenticate=True)``: a forger that answers
    every state first with a -1e4 Nm reference and a 1e3 Nm command never moves the loop
    (no command computed from the forged reference, no torque-limited plant command, the
    loop runs on);
    its messages are counted as unauthenticated. A forged confirmation of a non-passive
    VE set is dropped (no joint fault), while the generator's own signed requests still
    get changes checked and applied."""
    probe = Probe(record=())
    try:
        with Bringup(FILES, overrides=OVERRIDES, env=ros_env, log_dir=str(tmp_path),
                     authenticate=True, layout='separate') as b:
            assert stat.S_IMODE(os.stat(b.key_file).st_mode) == 0o600
            b.wait_connected(timeout=60)
            assert probe.enable(True).success
            running_unlatched(probe)
            forger = Forger(probe)
            t0 = time.monotonic()
            _fresh(probe, t0)
            cmd0, lim0, rej_c0, rej_p0 = _counts(probe)
            forger.run(2.0)
            _fresh(probe, time.monotonic())
            cmd1, lim1, rej_c1, rej_p1 = _counts(probe)
            ctrl = probe.last_diagnostics('vsic_controller')
            plant = probe.last_diagnostics('plant_sim')
            assert forger.sent >= 300, forger.sent
            assert cmd1 - cmd0 > 500, (cmd0, cmd1)            # the loop ran on
            # no forged command reached the plant (none torque-limited), and no forged
            # reference the controller: no command was computed with a tau_d anywhere
            # near the forged -1e4 Nm (the VE's springs render tens of Nm). Saturated
            # cycles are no such sign: a loaded machine's late states saturate the
            # velocity loop legitimately, 1,010 of ~2,600 cycles under 50 % CPU steal.
            # The exact per-message verdicts are the first test's.
            assert lim1 == lim0, (ctrl, plant)
            _no_forged_reference(ctrl, forger)
            assert rej_c1 - rej_c0 > 50 and rej_p1 - rej_p0 > 50, (ctrl, plant)
            assert 'unauthenticated' in ctrl['last_rejected_message'], ctrl
            assert 'unauthenticated' in plant['last_rejected_message'], plant
            assert int(ctrl['unauthenticated_reference/torque: no_mac']) > 50, ctrl
            assert plant['latched'] in ('no', 'false'), plant

            # -- the joint guard's requests ------------------------------------------
            from rcl_interfaces.srv import SetParametersAtomically
            from sea_vsic_ros.nodes import guard_joint
            bad = guard_joint._request({'environment.type': 'spring',
                                  'environment.stiffness': 1.0e6,
                                  'environment.damping': 0.0,
                                  'environment.mass': 0.0}, 2**62, 'enforce')
            res = probe.call(SetParametersAtomically,
                             f'/sea/vsic_controller/{guard_joint.CONFIRM_SERVICE}', bad)
            assert not res.result.successful and 'unauthenticated' in res.result.reason
            res = probe.call(SetParametersAtomically,
                             f'/sea/vsic_controller/{guard_joint.RESERVE_SERVICE}', bad)
            assert not res.result.successful and 'unauthenticated' in res.result.reason
            ok = probe.set_parameters('reference_generator', **{
                'environment.stiffness': 200.0})
            assert ok[0].successful, ok[0].reason
            refused = probe.set_parameters('reference_generator', **{
                'environment.stiffness': 1.0e6})
            assert not refused[0].successful and 'passiv' in refused[0].reason, refused
            d = probe.wait_diagnostics('vsic_controller', lambda d: int(
                d['unauthenticated_guard_requests']) >= 2 and int(
                d['peer_confirmations']) >= 2, 10)
            assert d['joint_fault'] == 'none', d
            assert probe.wait_diagnostics('reference_generator', lambda d: int(
                d['applied_parameter_sets']) >= 1, 10)
    finally:
        probe.close()


@pytest.mark.realtime
@pytest.mark.ros
@pytest.mark.slow
def test_composed_loop_ignores_forged_messages_on_its_topics(ros_env, tmp_path):
    """The composed suite (authentication off): its loop reads no topic, so the same
    forger changes nothing, and no node of it subscribes a loop topic."""
    probe = Probe(record=())
    try:
        with Bringup(FILES, overrides=OVERRIDES, env=ros_env, log_dir=str(tmp_path),
                     layout='composed', authenticate=False) as b:
            b.wait_connected(timeout=60)
            assert probe.enable(True).success
            running_unlatched(probe)
            for topic in (c.STATE_TOPIC, c.REFERENCE_TOPIC, c.COMMAND_TOPIC):
                subs = [i.node_name for i in
                        probe.node.get_subscriptions_info_by_topic(f'/sea/{topic}')
                        if i.node_name != 'test_probe']
                assert subs == [], (topic, subs)
            forger = Forger(probe)
            _fresh(probe, time.monotonic())
            cmd0, lim0, rej_c0, rej_p0 = _counts(probe)
            forger.run(2.0, readers=False)           # (there are none to wait for)
            _fresh(probe, time.monotonic())
            cmd1, lim1, rej_c1, rej_p1 = _counts(probe)
            assert forger.sent >= 300, forger.sent
            ctrl = probe.last_diagnostics('vsic_controller')
            assert cmd1 - cmd0 > 500 and lim1 == lim0, (ctrl, probe.last_diagnostics('plant_sim'))
            _no_forged_reference(ctrl, forger)
            assert (rej_c1, rej_p1) == (rej_c0, rej_p0)        # nothing even arrived
    finally:
        probe.close()


@pytest.mark.ros
@pytest.mark.slow
def test_authenticated_lockstep_is_bit_exact_under_forgery(ros_env, tmp_path):
    """Lockstep, three processes, authenticated, with the forger answering every state:
    the trajectory still equals the core run directly (the MAC changes no value and no
    forged message enters), and every loop message on the wire carries its MAC."""
    import numpy as np
    from test_nodes_lockstep import OVERRIDES as LOCKSTEP, STEPS, dedupe
    from sea_plant_sim.offline import run_lockstep
    probe = Probe()
    try:
        with Bringup(FILES, overrides=LOCKSTEP, env=ros_env, log_dir=str(tmp_path),
                     authenticate=True, layout='separate') as b:
            b.wait_connected(timeout=40)
            forger = Forger(probe)
            forger.on.set()
            probe.start_lockstep()
            assert b.wait_exit('plant_sim', timeout=60) == 0, b.log('plant_sim')
            forger.on.clear()
            probe.wait_for(lambda: len(dedupe(probe.snapshot(c.STATE_TOPIC))) > STEPS, 10)
            d = probe.wait_diagnostics('vsic_controller', lambda d: int(
                d.get('rejected_messages', 0)) >= 10 and int(d['commands']) >= STEPS, 10)
        states = [m for m in probe.snapshot(c.STATE_TOPIC)]
        genuine = [m for m in states if m.header.frame_id]
        assert all(len(m.header.frame_id) == trust.MAC_HEX for m in genuine)
        assert len(dedupe(genuine)) == STEPS + 1
        tau_s = np.array([v[3][1] for _, v in dedupe(genuine)])
        direct = run_lockstep(FILES, STEPS, LOCKSTEP)
        np.testing.assert_allclose(tau_s, direct['tau_s'], rtol=0, atol=1e-9)
        # what the controller says it was asked to render: the core's own tau_d range
        # (the realtime tests read forged references off these two figures)
        tau_d = direct['tau_d'][np.isfinite(direct['tau_d'])]
        assert float(d['reference_torque_min']) == pytest.approx(tau_d.min(), abs=1e-6), d
        assert float(d['reference_torque_max']) == pytest.approx(tau_d.max(), abs=1e-6), d
        assert forger.sent >= 20, forger.sent     # (a loaded box starves the probe)
        assert 'unauthenticated' in d['last_rejected_message'], d
    finally:
        probe.close()


def test_a_node_without_a_key_file_finds_or_creates_one(tmp_path, monkeypatch):
    """``trust.key_file`` empty: ``$ROS_HOME/sea_vsic/session.key``, created 0600 in a
    0700 directory by the first node, the same key for every node after it."""
    monkeypatch.setenv('ROS_HOME', str(tmp_path / 'ros'))
    path = trust.default_key_file()
    assert path == str(tmp_path / 'ros' / 'sea_vsic' / 'session.key')
    key = trust.node_key({'trust.key_file': ''})
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    assert stat.S_IMODE(os.stat(os.path.dirname(path)).st_mode) == 0o700
    assert trust.node_key({'trust.key_file': ''}) == key == trust.load_key(path)
    assert [p for p in os.listdir(os.path.dirname(path))] == ['session.key']   # no tmp left
    monkeypatch.delenv('ROS_HOME')
    assert trust.default_key_file() == os.path.join(os.path.expanduser('~'), '.ros',
                                                    'sea_vsic', 'session.key')
    # a key it cannot use: the cause and the fix
    os.chmod(path, 0o644)
    with pytest.raises(trust.KeyFileError, match='0644') as err:
        trust.node_key({'trust.key_file': path})
    assert err.value.fix == f'chmod 600 {path}'
    with pytest.raises(trust.KeyFileError, match='No such file') as err:
        trust.node_key({'trust.key_file': str(tmp_path / 'copy.key')})
    assert 'scp -p' in err.value.fix


@pytest.mark.ros
def test_a_node_that_cannot_read_its_key_refuses_to_start(ros_env, tmp_path):
    """Started by hand (``ros2 run``'s executable), with authentication on by default
    and a key file that is not there: one line with the fix, exit 2."""
    import subprocess
    from sea_vsic_ros.bringup import executable
    missing = str(tmp_path / 'from_the_plant_host.key')
    proc = subprocess.run([executable('sea_vsic_ros', 'vsic_controller'), '--ros-args',
                           '-r', '__ns:=/sea', '--params-file', FILES[0],
                           '-p', f'trust.key_file:={missing}'],
                          env=ros_env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.splitlines() == [
        f'vsic_controller: error: trust.key_file {missing}: No such file or directory; '
        f"fix: copy the key file of the suite's other host here (scp -p HOST:KEY {missing}; "
        f'chmod 600 {missing}), or name the key in trust.key_file, or set '
        'trust.authenticate: off'], proc.stderr
