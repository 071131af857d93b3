"""Holes of issue #11 in the guard's integrity, each on real processes over DDS:

* a forged ``/parameter_events`` message cannot move the guard's view of its peer (the
  event is only a hint: the peer is asked again and its answer counts);
* safety parameters (``passivity_guard``, ``passivity_model``, ``limits.*``,
  ``safety.*``) are read-only at run time, also inside an atomic request with a gain;
* the reference generator on ``off`` cannot let a non-passive VE in while the controller
  enforces (the controller owns the joint check);
* the plant's timeouts only go down while the drive is enabled;
* a non-passive pair seen in force under ``enforce`` takes the loop to its safe state,
  latched, and the controller says why.
"""

import os
import sys
import time

import pytest
import rclpy
from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParametersAtomically
from rclpy.executors import SingleThreadedExecutor

sys.path.insert(0, os.path.dirname(__file__))
from nodes_support import NS, Probe, param_msg  # noqa: E402

from sea_vsic_ros.bringup import Bringup  # noqa: E402
from sea_vsic_ros.nodes.clients import SpinThread  # noqa: E402
from sea_vsic_ros.nodes.guard_peers import PeerParameters  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = [os.path.join(ROOT, 'config', 'brake_pedal.yaml')]
PEER = '/sea/peer'
VALUES = {'environment.stiffness': 260.0, 'environment.damping': 0.0}


def _double(x):
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=x)


def _wait(pred, timeout):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and not pred():
        time.sleep(0.01)
    return pred()


@pytest.mark.ros
def test_forged_parameter_event_does_not_move_the_peer_view(ros_domain):
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    peer = rclpy.create_node('peer', namespace='/sea', context=ctx,
                             start_parameter_services=False)
    asked = []

    def answer(req, res):
        asked.append(list(req.names))
        res.values = [_double(VALUES[n]) for n in req.names]
        return res
    peer.create_service(GetParameters, f'{PEER}/get_parameters', answer)
    node = rclpy.create_node('tracker', namespace='/sea', context=ctx)
    forger = rclpy.create_node('forger', context=ctx)
    pub = forger.create_publisher(ParameterEvent, '/parameter_events', 10)
    ex = SingleThreadedExecutor(context=ctx)
    for n in (peer, node, forger):
        ex.add_node(n)
    spin = SpinThread(ex, 0.02).start()
    try:
        seen = []
        tracker = PeerParameters(node, PEER, VALUES, seen.append, retry_s=0.05)
        assert _wait(lambda: tracker.known and seen, 10)
        n_asked = len(asked)
        assert _wait(lambda: pub.get_subscription_count() >= 1, 10)
        ev = ParameterEvent(node=PEER, changed_parameters=[
            Parameter(name='environment.stiffness', value=_double(0.0))])
        for _ in range(5):
            pub.publish(ev)
            time.sleep(0.05)
        # the hint made the tracker ask the peer again; the peer's answer still says 260
        assert _wait(lambda: len(asked) > n_asked and tracker.events >= 1, 10)
        time.sleep(0.3)
        assert tracker.values == VALUES and seen == [VALUES], tracker.values
    finally:
        spin.stop()
        ex.shutdown()
        for n in (peer, node, forger):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.mark.ros
@pytest.mark.slow
def test_guard_integrity_on_the_suite(ros_env, tmp_path):
    overrides = {'plant_sim': {'coupling.type': 'motion_source', 'excitation.type': 'sine',
                               'excitation.amplitude': 0.02, 'excitation.frequency': 12.566,
                               'lockstep.wait_subscribers': 2, 'lockstep.timeout': 0.5},
                 # the VE node's own guard off: the controller still enforces the pair
                 'reference_generator': {'passivity_guard': 'off'}}
    probe = Probe(record=())
    try:
        # the test confirms a pair itself, unsigned: authentication off
        with Bringup(FILES, overrides=overrides, env=ros_env, log_dir=str(tmp_path),
                     layout='separate', authenticate=False) as b:
            b.wait_connected(timeout=60)
            probe.wait_diagnostics('vsic_controller',
                                   lambda d: d.get('peer_parameters_known') == 'true', 30)
            ctrl, ref = 'vsic_controller', 'reference_generator'

            # -- safety parameters are read-only -------------------------------------
            r = probe.set_parameters_atomically(ctrl, **{'passivity_guard': 'off',
                                                         'torque_controller.kp': 20.0})
            assert not r.successful and 'read-only' in r.reason, r.reason
            for node, name, value in ((ctrl, 'passivity_guard', 'off'),
                                      (ctrl, 'passivity_model', 'sampled'),
                                      (ctrl, 'limits.torque', 1e6),
                                      (ctrl, 'limits.deflection', 1e6),
                                      (ref, 'passivity_guard', 'enforce'),
                                      ('plant_sim', 'safety.max_deflection', 1e9)):
                (r,) = probe.set_parameters(node, **{name: value})
                assert not r.successful and 'read-only' in r.reason, (name, r.reason)
            assert probe.get_parameters(ctrl, 'torque_controller.kp',
                                        'passivity_guard') == {
                'torque_controller.kp': 10.0, 'passivity_guard': 'enforce'}

            # -- an unknown name is named in the rejection, with the close match ----
            (r,) = probe.set_parameters(ctrl, **{'torque_controller.kpp': 1.0})
            assert not r.successful and 'torque_controller.kpp' in r.reason \
                and 'did you mean torque_controller.kp' in r.reason, r.reason

            # -- the VE node on off: a non-passive VE is still refused by the owner ---
            (r,) = probe.set_parameters(ref, **{'environment.stiffness': 1000.0})
            assert not r.successful and 'environment.stiffness' in r.reason, r.reason
            (r,) = probe.set_parameters(ref, **{'environment.stiffness': 260.0})
            assert r.successful, r.reason                        # passive with Pt = 10

            # -- a forged /parameter_events message: "the VE stiffness is 0" ----------
            forger = probe.node.create_publisher(ParameterEvent, '/parameter_events', 10)
            ev = ParameterEvent(node=f'{NS}/{ref}', changed_parameters=[
                Parameter(name='environment.stiffness', value=_double(0.0))])
            for _ in range(5):
                forger.publish(ev)
                time.sleep(0.05)
            time.sleep(0.5)
            # Pt = 30 is passive with Kref = 0, not with the 260 really in force
            (r,) = probe.set_parameters(ctrl, **{'torque_controller.kp': 30.0})
            assert not r.successful and 'passivity guard' in r.reason, r.reason
            d = probe.wait_diagnostics(ctrl, lambda d: d.get('passive') == 'true', 10)
            assert d['joint_fault'] == 'none'

            # -- a non-passive pair seen in force: safe state, latched, says why -------
            req = SetParametersAtomically.Request(parameters=[
                param_msg('environment.type', 'spring'),
                param_msg('environment.stiffness', 1000.0),
                param_msg('environment.damping', 0.0), param_msg('environment.mass', 0.0),
                param_msg('environment.cutoff', 200.0),
                param_msg('environment.filter_stiffness', False)])
            res = probe.call(SetParametersAtomically,
                             f'{NS}/{ctrl}/passivity_guard/confirm', req)
            assert res.result.successful
            d = probe.wait_diagnostics(ctrl, lambda d: d.get('joint_fault', 'none') != 'none',
                                       10)
            assert d['_level'] == b'\x02' and 'non-passive' in d['joint_fault'], d
            # no command for the next state: the lockstep plant times out into its safe
            # state (zero torque, latched)
            p = probe.wait_diagnostics('plant_sim',
                                       lambda d: d.get('latched') == 'true', 10)
            reason = p['latch_reason']
            assert 'no command' in reason or 'watchdog' in reason, reason
            d = probe.wait_diagnostics(ctrl, lambda d: int(d['refused_outputs']) >= 1, 5)
            time.sleep(1.5)
            assert probe.last_diagnostics(ctrl)['joint_fault'] != 'none'     # latched
    finally:
        probe.close()


@pytest.mark.ros
def test_a_params_file_typo_stops_the_node_at_start(ros_env, tmp_path):
    bad = tmp_path / 'typo.yaml'
    bad.write_text('/**/vsic_controller:\n  ros__parameters:\n'
                   '    torque_controller: {kpp: 20.0}\n'
                   'vsic_controller:\n  ros__parameters:\n'
                   '    torque_controller: {kp: 20.0}\n')
    with Bringup(FILES + [str(bad)], nodes=['vsic_controller'], env=ros_env,
                 log_dir=str(tmp_path)) as b:
        code = b.wait_exit('vsic_controller', timeout=60)
        log = b.log('vsic_controller')
    assert code != 0, log
    assert "'torque_controller.kpp' is not a parameter" in log, log
    assert "did you mean 'torque_controller.kp'" in log, log
    assert "section 'vsic_controller' matches no node" in log, log


@pytest.mark.ros
def test_the_watchdog_is_not_loosened_while_the_drive_is_enabled(ros_env, tmp_path):
    """``watchdog.timeout`` 10 s set remotely would keep a dead controller's torque on the
    pedal for 10 s: while enabled a timeout may only go down; up needs plant/enable false."""
    probe = Probe(record=())
    try:
        with Bringup(FILES, nodes=['plant_sim'], env=ros_env, log_dir=str(tmp_path)):
            probe.wait_diagnostics('plant_sim', lambda d: d.get('enabled') == 'true', 30)
            for name, value in (('watchdog.timeout', 10.0), ('lockstep.timeout', 600.0)):
                (r,) = probe.set_parameters('plant_sim', **{name: value})
                assert not r.successful and 'plant/enable false' in r.reason, (name, r)
            (r,) = probe.set_parameters('plant_sim', **{'watchdog.timeout': 0.01})
            assert r.successful, r.reason                        # tightening is fine
            assert probe.enable(False).success
            (r,) = probe.set_parameters('plant_sim', **{'watchdog.timeout': 0.05})
            assert r.successful, r.reason                        # the operator step
            assert probe.get_parameters('plant_sim', 'watchdog.timeout') == {
                'watchdog.timeout': 0.05}
    finally:
        probe.close()


@pytest.mark.ros
def test_the_controller_input_timeout_is_read_only(ros_env, tmp_path):
    """``input_timeout`` 10 s set remotely would keep a dead reference generator's last
    tau_d on the pedal for 10 s (and the reference stamp gate keeps its start-up bounds)."""
    probe = Probe(record=())
    try:
        with Bringup(FILES, nodes=['vsic_controller'], env=ros_env, log_dir=str(tmp_path)):
            probe.wait_diagnostics('vsic_controller', lambda d: 'commands' in d, 30)
            (r,) = probe.set_parameters('vsic_controller', **{'input_timeout': 10.0})
            assert not r.successful and 'read-only' in r.reason, r
            assert probe.get_parameters('vsic_controller', 'input_timeout') == {
                'input_timeout': 0.005}
    finally:
        probe.close()
