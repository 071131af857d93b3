"""Message contract of the nodes: builders round-trip, every malformed / non-finite
message is refused with a reason (ARCHITECTURE.md section 3)."""

import math

import pytest
from sensor_msgs.msg import JointState

from sea_vsic_ros.nodes import contract as c


def test_state_round_trip_and_stamps():
    s = c.PlantState(c.step_stamp_ns(1234, c.period_ns(1000.0)), 0.1, 0.2, 1.0, 2.0, 3.0, 4.0)
    got, why = c.parse_state(c.make_state(s))
    assert why == '' and got == s and got.stamp_ns == 1_234_000_000
    assert c.stamp_to_ns(c.ns_to_stamp(5_000_000_123)) == 5_000_000_123


@pytest.mark.parametrize('mutate', [
    lambda m: setattr(m, 'name', ['motor']),
    lambda m: setattr(m, 'name', ['end_effector', 'motor']),
    lambda m: setattr(m, 'position', [0.0]),
    lambda m: setattr(m, 'effort', [0.0, 0.0, 0.0]),
    lambda m: setattr(m, 'velocity', []),
    lambda m: setattr(m, 'position', [float('nan'), 0.0]),
    lambda m: setattr(m, 'effort', [0.0, float('inf')]),
])
def test_malformed_state_refused(mutate):
    m = c.make_state(c.PlantState(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    mutate(m)
    got, why = c.parse_state(m)
    assert got is None and why


def test_reference_and_command():
    assert c.parse_reference(c.make_reference(7, 1.5)) == ((7, 1.5), '')
    for bad in (c.make_reference(0, float('nan')), JointState(name=['motor'], effort=[1.0]),
                JointState(name=['end_effector'], effort=[1.0, 2.0])):
        assert c.parse_reference(bad)[0] is None
    cmd = c.Command(9, 'torque', -0.5)
    assert c.parse_command(c.make_command(cmd), 'torque') == (cmd, '')
    vel = c.Command(9, 'velocity', 2.0)
    assert c.parse_command(c.make_command(vel), 'velocity') == (vel, '')
    assert c.parse_command(c.make_command(vel), 'torque')[0] is None     # wrong mode
    assert c.parse_command(c.make_command(c.Command(0, 'torque', math.inf)), 'torque')[0] \
        is None
    assert c.parse_command(JointState(name=['motor'], effort=[1.0], position=[0.0]),
                           'torque')[0] is None
