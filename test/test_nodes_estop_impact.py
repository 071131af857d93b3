"""plant/impact and plant/estop of the simulated pedal, over DDS (three real processes).

Lockstep spring rendering of the brake pedal with an inertia on the pedal: the pedal is at
rest until plant/impact kicks it; plant/estop then latches the safe state (zero motor
torque in every later sample) until plant/enable true, after which commands apply again.
"""

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from nodes_support import Probe  # noqa: E402

from sea_vsic_ros.bringup import Bringup  # noqa: E402
from sea_vsic_ros.nodes import contract as c  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = [os.path.join(ROOT, 'config', 'brake_pedal.yaml')]
OVERRIDES = {'plant_sim': {'coupling.type': 'inertia', 'coupling.mass': 0.05,
                           'impact.torque': 2.0, 'impact.duration': 0.01},
             'reference_generator': {'environment.type': 'spring',
                                     'environment.stiffness': 100.0}}


def stamp(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.mark.ros
@pytest.mark.slow
def test_impact_then_estop_latches_until_enable(ros_env, tmp_path):
    probe = Probe(record=(c.STATE_TOPIC,))
    try:
        with Bringup(FILES, overrides=OVERRIDES, env=ros_env, log_dir=str(tmp_path)) as b:
            b.wait_connected(timeout=40)
            probe.wait_for(lambda: probe.count(c.STATE_TOPIC) > 100, 30, 'first states')
            rest = probe.snapshot(c.STATE_TOPIC)
            assert max(abs(m.position[1]) for m in rest) < 1e-6, 'pedal not at rest'

            assert probe.trigger(c.IMPACT_SERVICE).success
            n0 = probe.count(c.STATE_TOPIC)
            probe.wait_for(lambda: probe.count(c.STATE_TOPIC) > n0 + 300, 30, 'impact response')
            kicked = probe.snapshot(c.STATE_TOPIC)[n0:]
            peak = max(abs(m.position[1]) for m in kicked)
            assert peak > 1e-4, f'impact moved the pedal only {peak} rad'
            assert any(abs(m.effort[0]) > 1e-3 for m in kicked), 'controller never answered'

            res = probe.trigger(c.ESTOP_SERVICE)
            assert res.success
            d = probe.wait_diagnostics('plant_sim', lambda d: 'estop' in d.get('latched', ''),
                                       10.0)
            n1 = probe.count(c.STATE_TOPIC)
            probe.wait_for(lambda: probe.count(c.STATE_TOPIC) > n1 + 200, 30, 'latched states')
            latched = probe.snapshot(c.STATE_TOPIC)[n1:]
            # the pedal still moves (it was kicked) but the motor torque is zero throughout
            assert all(m.effort[0] == 0.0 for m in latched), 'torque applied while latched'
            assert max(abs(m.velocity[1]) for m in latched) > 0.0

            assert probe.enable(True).success
            probe.wait_diagnostics('plant_sim', lambda d: d.get('latched') == 'no', 10.0)
            n2 = probe.count(c.STATE_TOPIC)
            assert probe.trigger(c.IMPACT_SERVICE).success   # the controller must answer it
            probe.wait_for(lambda: probe.count(c.STATE_TOPIC) > n2 + 200, 30, 'enabled states')
            after = probe.snapshot(c.STATE_TOPIC)[n2:]
            assert any(abs(m.effort[0]) > 1e-3 for m in after), 'no command after enable'
            stamps = [stamp(m) for m in probe.snapshot(c.STATE_TOPIC)]
            assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
            assert d['latched'].startswith('estop')
    finally:
        probe.close()
