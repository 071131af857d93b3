"""Message contract of the nodes: builders round-trip, every malformed / non-finite
message is refused with a reason (docs/architecture.md section 3)."""

import math

import pytest
from sensor_msgs.msg import JointState

from sea_vsic_ros.nodes import contract as c


def test_state_round_trip_and_stamps():
    s = c.PlantState(c.step_stamp_ns(1234, c.period_ns(1000.0)), 0.1, 0.2, 1.0, 2.0, 3.0, 4.0)
    got, why = c.parse_state(c.make_state(s))
    assert why == '' and got == s and got.stamp_ns == 1_234_000_000
    assert c.stamp_to_ns(c.ns_to_stamp(5_000_000_123)) == 5_000_000_123


#: malformed / non-finite plant/state messages, as mutations of a valid one
BAD_STATES = [
    lambda m: setattr(m, 'name', ['motor']),
    lambda m: setattr(m, 'name', ['end_effector', 'motor']),
    lambda m: setattr(m, 'position', [0.0]),
    lambda m: setattr(m, 'effort', [0.0, 0.0, 0.0]),
    lambda m: setattr(m, 'velocity', []),
    lambda m: setattr(m, 'position', [float('nan'), 0.0]),
    lambda m: setattr(m, 'effort', [0.0, float('inf')]),
]


@pytest.mark.parametrize('mutate', BAD_STATES)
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


# -- the serialized fast path (publish(bytes), raw=True subscriptions) -------------------

def _random_values(rng, n):
    special = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-300, 1e300)
    return [float(rng.choice(special)) if rng.random() < 0.05 else float(rng.uniform(-1e3, 1e3))
            for _ in range(n)]


def test_serialized_messages_equal_the_built_ones():
    """Independent reference: rclpy's own (Fast CDR) deserializer gives back exactly the
    message make_* builds, for any stamp and value."""
    import random
    from rclpy.serialization import deserialize_message
    rng = random.Random(7)
    for _ in range(2000):
        k = rng.randrange(0, 2 ** 31 * 10 ** 9)
        v = _random_values(rng, 6)
        s = c.PlantState(k, *v)
        got = deserialize_message(c.serialize_state(s), JointState)
        want = c.make_state(s)
        assert got.header == want.header and list(got.name) == list(want.name)
        for f in ('position', 'velocity', 'effort'):     # bitwise (NaN != NaN)
            assert [x.hex() for x in getattr(got, f)] == [x.hex() for x in getattr(want, f)]
        if math.isfinite(v[0]):
            assert deserialize_message(c.serialize_reference(k, v[0]), JointState) == \
                c.make_reference(k, v[0])
            for mode in ('torque', 'velocity'):
                cmd = c.Command(k, mode, v[0])
                assert deserialize_message(c.serialize_command(cmd), JointState) == \
                    c.make_command(cmd)


def test_serialized_parsers_agree_with_the_message_parsers():
    """parse_*_cdr of any payload (ours, rclpy's serialization, malformed) gives the
    verdict and reason of parse_* on the message."""
    import random
    from rclpy.serialization import serialize_message
    rng = random.Random(11)
    for _ in range(1000):
        k = rng.randrange(0, 2 ** 31 * 10 ** 9)
        v = _random_values(rng, 6)
        s = c.PlantState(k, *v)
        want = c.parse_state(c.make_state(s))
        for data in (c.serialize_state(s), serialize_message(c.make_state(s))):
            got = c.parse_state_cdr(data)
            assert got[1] == want[1] and (got[0] == want[0] if want[0] else got[0] is None)
        ref = c.make_reference(k, v[1])
        for data in (c.serialize_reference(k, v[1]), serialize_message(ref)):
            assert c.parse_reference_cdr(data) == c.parse_reference(ref)
        for mode in ('torque', 'velocity'):
            cmd = c.make_command(c.Command(k, mode, v[2]))
            for plant_mode in ('torque', 'velocity'):
                for data in (c.serialize_command(c.Command(k, mode, v[2])),
                             serialize_message(cmd)):
                    assert c.parse_command_cdr(data, plant_mode) == \
                        c.parse_command(cmd, plant_mode)


@pytest.mark.parametrize('mutate', BAD_STATES + [
    lambda m: setattr(m.header, 'frame_id', 'pedal'),     # off the fast path, still valid
])
def test_serialized_malformed_state_takes_the_full_path(mutate):
    from rclpy.serialization import serialize_message
    m = c.make_state(c.PlantState(5, 0.1, 0.2, 0.0, 0.0, 0.0, 0.0))
    mutate(m)
    assert c.parse_state_cdr(serialize_message(m)) == c.parse_state(m)


def test_undecodable_payload_is_refused_with_a_reason():
    for data in (b'', b'garbage', c.serialize_state(c.PlantState(0, *[0.0] * 6))[:-9]):
        got, why = c.parse_state_cdr(data)
        assert got is None and why
    assert c.parse_command_cdr(b'\x00\x01\x00\x00', 'torque')[0] is None
    assert c.parse_state_cdr(c.serialize_reference(1, 2.0))[1].startswith('state names')
