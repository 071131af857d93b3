"""Run-time tuning from a fourth process (this test) over the standard parameter
services: a passive change applies at one cycle boundary (the recorded stream is
reproduced exactly by the core with the change at that one stamp), non-passive changes
are rejected with the violated bound and the largest passive value while the old values
keep running, and NaN / wrong type / out-of-range / read-only values are rejected."""

import os
import re
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from nodes_support import Probe, param_msg  # noqa: E402

from sea_vsic_ros.analysis import passive_range  # noqa: E402
from sea_vsic_ros.bringup import Bringup  # noqa: E402
from sea_vsic_ros.config import SystemConfig  # noqa: E402
from sea_vsic_ros.nodes import contract as c  # noqa: E402
from sea_vsic_ros.nodes.core_adapter import (build_controller, build_reference,  # noqa: E402
                                             controller_limits)
from sea_vsic_ros.runtime.guard_decision import fmt_inward  # noqa: E402
from sea_plant_sim.offline import node_parameters  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = [os.path.join(ROOT, 'config', 'brake_pedal.yaml')]
OVERRIDES = {'plant_sim': {'coupling.type': 'motion_source', 'excitation.type': 'sine',
                           'excitation.amplitude': 0.02, 'excitation.frequency': 12.566,
                           'lockstep.wait_subscribers': 3, 'lockstep.autostart': False}}
APPLIED = re.compile(r'applied at the cycle of stamp ([0-9.]+) s')


def by_stamp(msgs):
    out = {}
    for m in msgs:
        out.setdefault(c.stamp_to_ns(m.header.stamp), m)
    return out


def guard_range(cfg, name, layout):
    """The range the guard of ``layout`` reports (its model at that layout's delay)."""
    from sea_vsic_ros.analysis import layout_delay
    return passive_range(cfg, name, model=cfg.passivity_model,
                         delay_samples=layout_delay('composed' if layout == 'composed'
                                                    else 'any'))


def combined(ctrl_changes=(), env_changes=()):
    flat = node_parameters('vsic_controller', FILES)
    flat.update({k: v for k, v in node_parameters('reference_generator', FILES).items()
                 if k.startswith('environment.')})
    flat.update(dict(ctrl_changes))
    flat.update(dict(env_changes))
    return SystemConfig.from_flat(flat)


def applied_stamps(log):
    return [int(round(float(x) * 1e9)) for x in APPLIED.findall(log)]


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('layout', ['separate', 'composed'])
def test_run_time_tuning_from_a_fourth_process(ros_env, tmp_path, layout):
    probe = Probe()
    try:
        with Bringup(FILES, overrides=OVERRIDES, env=ros_env, log_dir=str(tmp_path),
                     layout=layout) as b:
            b.wait_connected(timeout=40)
            probe.start_lockstep()
            probe.wait_for(lambda: probe.count(c.STATE_TOPIC) > 200, 30, '200 states')

            # -- reference generator: passive change, then a non-passive one --------
            res = probe.set_parameters('reference_generator', **{'environment.stiffness': 150.0})
            assert res[0].successful, res[0].reason
            res = probe.set_parameters('reference_generator', **{'environment.stiffness': 1000.0})
            assert not res[0].successful
            lo, hi = guard_range(combined(env_changes={'environment.stiffness': 1000.0}),
                                 'environment.stiffness', layout)
            assert 'passivity guard' in res[0].reason and 'violated bound' in res[0].reason
            assert ('largest passive value of environment.stiffness is '
                    f'{fmt_inward(hi, "down")}') \
                in res[0].reason, res[0].reason

            # -- controller: structural + gain change at once (atomic), then too far ---
            r = probe.set_parameters_atomically('vsic_controller', **{
                'torque_controller.type': 'lead_lag', 'torque_controller.eta': 0.2})
            assert r.successful, r.reason
            res = probe.set_parameters('vsic_controller', **{'torque_controller.eta': 5.0})
            assert not res[0].successful
            _, eta_hi = guard_range(combined({'torque_controller.type': 'lead_lag',
                                              'torque_controller.eta': 5.0},
                                             {'environment.stiffness': 150.0}),
                                    'torque_controller.eta', layout)
            assert ('largest passive value of torque_controller.eta is '
                    f'{fmt_inward(eta_hi, "down")}') \
                in res[0].reason, res[0].reason

            # -- bad values --------------------------------------------------------
            bad = {
                'nan': param_msg('torque_controller.kp', float('nan')),
                'wrong type (string)': param_msg('torque_controller.kp', 'fast'),
                'wrong type (int)': param_msg('torque_controller.kp', 10),
                'out of range': param_msg('velocity_filter.cutoff', -5.0),
                'unknown choice': param_msg('torque_controller.type', 'pid'),
                'read-only': param_msg('plant.stiffness', 300.0),
                'read-only mode': param_msg('command_mode', 'velocity'),
            }
            for what, p in bad.items():
                (r,) = probe.set_parameters_raw('vsic_controller', [p])
                assert not r.successful and r.reason, what
            (r,) = probe.set_parameters_raw('reference_generator',
                                            [param_msg('environment.mass', float('inf'))])
            assert not r.successful
            now = probe.get_parameters('vsic_controller', 'torque_controller.kp',
                                       'torque_controller.eta', 'torque_controller.type',
                                       'velocity_filter.cutoff')
            assert now == {'torque_controller.kp': 10.0, 'torque_controller.eta': 0.2,
                           'torque_controller.type': 'lead_lag',
                           'velocity_filter.cutoff': 0.0}
            # the probe is an observer behind the loop (lockstep runs ahead by up to the
            # outbox queue + the writers' history): wait for 300 ms of every topic past
            # the later of the two applied stamps, as the loop saw them
            def logs():
                return b.log('reference_generator'), b.log('vsic_controller')
            probe.wait_for(lambda: all(applied_stamps(log) for log in logs()), 30,
                           'both changes applied')
            ref_log, ctrl_log = logs()
            after = max(applied_stamps(ref_log) + applied_stamps(ctrl_log)) \
                + 300 * c.period_ns(1000.0)

            def newest(topic):
                msgs = probe.snapshot(topic)
                return c.stamp_to_ns(msgs[-1].header.stamp) if msgs else -1
            probe.wait_for(lambda: all(newest(t) > after for t in (
                c.STATE_TOPIC, c.REFERENCE_TOPIC, c.COMMAND_TOPIC)), 30,
                '300 ms of every topic past both changes')
    finally:
        probe.close()

    (k_ref,) = applied_stamps(ref_log)          # exactly one accepted change each
    (k_ctrl,) = applied_stamps(ctrl_log)
    states = by_stamp(probe.snapshot(c.STATE_TOPIC))
    refs = by_stamp(probe.snapshot(c.REFERENCE_TOPIC))
    cmds = by_stamp(probe.snapshot(c.COMMAND_TOPIC))
    stamps = [s for s in sorted(states) if s in refs and s in cmds]
    assert stamps[0] == 0 and len(stamps) > 500
    assert stamps == list(range(0, stamps[-1] + 1, c.period_ns(1000.0)))[:len(stamps)]
    assert 0 < k_ref < stamps[-1] and 0 < k_ctrl < stamps[-1]

    # reference generator replayed on the core: the change lands at k_ref, not a step
    # earlier or later, and the rejected stiffness never ran
    fr = node_parameters('reference_generator', FILES)
    cfg_r = SystemConfig.from_flat(fr)
    new_env = cfg_r.with_values(**{'environment.stiffness': 150.0}).environment

    def replay_ref(k_change):
        ref = build_reference(cfg_r, fr['bumpless_time_constant'])
        out = []
        for s in stamps:
            if s == k_change:
                ref.reconfigure(new_env)
            out.append(ref.step(states[s].position[1]))
        return np.array(out)

    recorded = np.array([refs[s].effort[0] for s in stamps])
    np.testing.assert_allclose(replay_ref(k_ref), recorded, rtol=0, atol=1e-12)
    for other in (k_ref - c.period_ns(1000.0), k_ref + c.period_ns(1000.0)):
        assert np.max(np.abs(replay_ref(other) - recorded)) > 1e-9

    # controller replayed on the core with the recorded inputs: type + eta together at
    # k_ctrl (atomic), eta = 5 never ran
    fc = node_parameters('vsic_controller', FILES)
    cfg_c = SystemConfig.from_flat(fc)
    new_c = cfg_c.with_values(**{'torque_controller.type': 'lead_lag',
                                 'torque_controller.eta': 0.2})

    def replay_ctrl(k_change):
        ctrl = build_controller(cfg_c, controller_limits(fc))
        out = []
        for s in stamps:
            if s == k_change:
                ctrl.reconfigure(new_c, controller_limits(fc))
            st = states[s]
            out.append(ctrl.step(st.position[0], st.position[1], refs[s].effort[0]).command)
        return np.array(out)

    recorded = np.array([cmds[s].effort[0] for s in stamps])
    np.testing.assert_allclose(replay_ctrl(k_ctrl), recorded, rtol=0, atol=1e-12)
    assert np.max(np.abs(replay_ctrl(k_ctrl + c.period_ns(1000.0)) - recorded)) > 1e-12
