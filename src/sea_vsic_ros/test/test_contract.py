"""Message contract of the nodes: builders round-trip, every malformed / non-finite
message is refused with a reason (docs/architecture.md section 3)."""

import math

import numpy as np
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


def test_bulk_unpack_takes_exactly_what_the_fast_path_takes_with_its_values():
    """unpack_jointstate_bulk of many payloads (ours, rclpy's, a byte changed anywhere,
    trailing bytes, cut short, other shapes) = _unpack_jointstate of each, for every
    payload of the exact layout; every other one is left to the per-message parser."""
    import random
    from rclpy.serialization import serialize_message
    rng = random.Random(12)
    shapes = [(c.STATE_NAMES, 2, 2, 2), ((c.END_EFFECTOR,), 0, 0, 1), ((c.MOTOR,), 0, 1, 0)]
    for names, n_pos, n_vel, n_eff in shapes:
        size = c._jointstate_layout(names, n_pos, n_vel, n_eff)[0].size
        records = []
        for _ in range(400):
            v = _random_values(rng, n_pos + n_vel + n_eff)
            k = rng.randrange(0, 2 ** 31 * 10 ** 9)
            data = c._jointstate_cdr(k, names, v[:n_pos], v[n_pos:n_pos + n_vel],
                                     v[n_pos + n_vel:])
            kind = rng.randrange(6)
            if kind == 1:                      # one byte changed, anywhere
                i = rng.randrange(len(data))
                data = data[:i] + bytes([data[i] ^ (1 << rng.randrange(8))]) + data[i + 1:]
            elif kind == 2:
                data = data + b'\x00' * rng.randrange(1, 9)
            elif kind == 3:
                data = data[:rng.randrange(len(data))]
            elif kind == 4:                    # rclpy's serialization of another shape
                m = JointState(name=list(names)[:1], position=[0.5] * rng.randrange(3))
                data = bytes(serialize_message(m))
            records.append(data)
        rows, stamp, values = c.unpack_jointstate_bulk(records, names, n_pos, n_vel, n_eff)
        taken = dict(zip(rows.tolist(), zip(stamp.tolist(), values.tolist())))
        assert 100 < len(taken) < len(records)
        for i, data in enumerate(records):
            fast = c._unpack_jointstate(data, names, n_pos, n_vel, n_eff)
            if len(data) != size:
                assert i not in taken
                continue
            if fast is None:
                assert i not in taken, (names, data)
                continue
            k, pos, vel, eff = fast
            got_k, got_v = taken[i]
            assert got_k == k and \
                np.array_equal(got_v, [*pos, *vel, *eff], equal_nan=True), (names, data)
