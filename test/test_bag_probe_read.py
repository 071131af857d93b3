"""The composed suite's final read (``Suite.final_arrays``) and the bulk read-back of its
bag (``runs.bag_probe.read_loop_bag``), against a real suite's bag.

One short lockstep chirp on the composed suite, read with ``final_arrays``: no next
segment is opened, the bag is complete from sample 0 and the data are, sample for
sample, the per-message parser's decoding of the bag (the contract's ``parse_*_cdr``,
rosbags for a state the contract refuses). A copy of that bag with odd records put in
(a non-finite state, a state with a frame_id, one with trailing bytes, a refused
reference) reads back as the per-message parser reads it too.
"""

from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader

from sea_experiments.bag import TYPESTORE, BagSink
from sea_experiments.experiment_spec import parse_experiment
from sea_experiments.runs import excitation as X
from sea_experiments.runs.bag_probe import BagProbe, read_loop_bag
from sea_experiments.runs.params_file import write_params_file
from sea_experiments.runs.suite import Suite
from sea_vsic_ros.nodes import contract as c

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CHIRP = {'name': 'final_read', 'kind': 'excitation',
         'system': {'torque_controller.type': 'p', 'environment.type': 'spring',
                    'environment.stiffness': 100.0, 'passivity_dissipation': 0.1},
         'excitation': {'signal': 'chirp', 'amplitude': 0.02, 'omega_start': 4.0,
                        'omega_end': 15.5, 'duration': 2.0, 'settle_time': 0.5,
                        'cycles_per_window': 2}}
T = 2.0
STATE_T, REF_T, CMD_T = '/sea/plant/state', '/sea/reference/torque', '/sea/controller/command'


def per_message(path: Path) -> tuple[dict, dict]:
    """The bag decoded one record at a time, as the probe read it before the bulk
    decoder: the oracle the bulk read is held to."""
    state, ref = {}, {}
    with Reader(path) as reader:
        conns = [x for x in reader.connections if x.topic in (STATE_T, REF_T)]
        for conn, _, raw in reader.messages(connections=conns):
            if conn.topic == STATE_T:
                s, _ = c.parse_state_cdr(raw)
                if s is not None:
                    state[s.stamp_ns] = (s.th_m, s.th_e, s.w_m, s.w_e, s.tau_m, s.tau_s)
                    continue
                m = TYPESTORE.deserialize_cdr(raw, conn.msgtype)
                if len(m.position) == 2 and len(m.effort) == 2:
                    k = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                    state[k] = (m.position[0], m.position[1],
                                *(list(m.velocity) + [np.nan, np.nan])[:2],
                                m.effort[0], m.effort[1])
            else:
                r, _ = c.parse_reference_cdr(raw)
                if r is not None:
                    ref[r[0]] = r[1]
    return state, ref


def assert_same(got: dict, want: dict):
    assert list(got) == list(want)                   # the same stamps, in the same order
    g = np.array(list(got.values()), float)
    w = np.array(list(want.values()), float)
    np.testing.assert_array_equal(g, w)              # bit for bit; NaN where NaN
    assert [type(v) for v in got.values()][:1] == [type(v) for v in want.values()][:1]


@pytest.fixture(scope='module')
def final_run(tmp_path_factory):
    # module scope: the conftest fixtures are per test; one domain for the module's suite
    from sea_experiments.runs.domains import acquire_domain, suite_env
    tmp = tmp_path_factory.mktemp('final_read')
    domain, lock = acquire_domain()
    try:
        env = suite_env(domain)
        spec = parse_experiment(CHIRP, 'final_read')
        pf = write_params_file(tmp / 'p.yaml', spec.base_config,
                               plant_sim=X.excitation_parameters(spec.excitation))
        suite = Suite(pf, tmp / 'logs', env, bag_path=tmp / 'bags' / 'base',
                      layout='composed').start()
        try:
            probe = suite.probe
            assert isinstance(probe, BagProbe)
            suite.wait_sim_time(T)
            data, closing = suite.final_arrays(0.0, T)
        except BaseException:
            suite.close()
            raise
        closing.join()
        yield tmp, suite, probe, data
    finally:
        lock.close()


def test_final_read_opens_no_segment_and_the_bag_is_complete(final_run):
    tmp, suite, probe, data = final_run
    assert probe.open_segment is None and probe.segments == [tmp / 'bags' / 'base']
    assert sorted(p.name for p in (tmp / 'bags').iterdir() if p.is_dir()) == ['base']
    assert suite.probe is None                       # closed, beside the read-back
    s = suite.bag_summary
    assert len(s['segments']) == 1 and s['dropped'] == 0, s
    # from sample 0, every 1 ms step up to T
    ms = np.round(data['t'] * 1000).astype(int)
    assert ms[0] == 0 and np.array_equal(ms, np.arange(len(ms))) and ms[-1] == T * 1000
    assert np.all(np.isfinite(data['tau_d']))
    for topic in (STATE_T, REF_T, CMD_T):
        assert s['topics'][topic]['received'] == s['topics'][topic]['written'] >= T * 1000


def test_bulk_read_equals_the_per_message_parser_on_the_suites_bag(final_run):
    tmp, _, probe, data = final_run
    bag = tmp / 'bags' / 'base'
    state, ref = read_loop_bag(bag)
    want_state, want_ref = per_message(bag)
    assert len(want_state) > T * 1000
    assert_same(state, want_state)
    assert_same(ref, want_ref)
    # and the probe's arrays are those data
    keys = [k for k in want_state if 0 <= k * 1e-9 <= T]
    np.testing.assert_array_equal(data['tau_s'], [want_state[k][5] for k in keys])
    np.testing.assert_array_equal(data['tau_d'], [want_ref.get(k, np.nan) for k in keys])


def test_bulk_read_of_odd_records_equals_the_per_message_parser(final_run, tmp_path):
    """The suite's bag copied with odd records in place of some: each takes the
    per-message path and reads back as that parser reads it."""
    src = final_run[0] / 'bags' / 'base'
    with Reader(src) as reader:
        records = [(conn.topic, conn.msgtype, ts, raw) for conn, ts, raw in reader.messages()]
    states = [i for i, r in enumerate(records) if r[0] == STATE_T]
    refs = [i for i, r in enumerate(records) if r[0] == REF_T]

    def stamp_of(i):
        return c.parse_state_cdr(records[i][3])[0].stamp_ns if records[i][0] == STATE_T \
            else c.parse_reference_cdr(records[i][3])[0][0]

    odd = {}
    k = stamp_of(states[5])
    odd[states[5]] = c.serialize_state(c.PlantState(k, 0.1, float('nan'), 0.0, float('inf'),
                                                    0.0, -0.2))          # non-finite
    k = stamp_of(states[7])
    odd[states[7]] = bytes(serialize_message(c.make_state(
        c.PlantState(k, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6), frame_id='pedal')))  # another layout
    odd[states[9]] = records[states[9]][3] + b'\x00' * 4              # trailing bytes
    k = stamp_of(refs[3])
    odd[refs[3]] = c.serialize_reference(k, float('nan'))            # refused
    odd[refs[4]] = bytes(serialize_message(c.make_reference(stamp_of(refs[4]), 1.5)))
    out = tmp_path / 'odd'
    sink = BagSink(out, 'mcap')
    for i, (topic, msgtype, ts, raw) in enumerate(records):
        sink.register(topic, msgtype)
        sink.put(topic, msgtype, ts, odd.get(i, raw))
    sink.close()
    state, ref = read_loop_bag(out)
    want_state, want_ref = per_message(out)
    assert_same(state, want_state)
    assert_same(ref, want_ref)
    # the odd records did take the other paths
    nan_state = want_state[stamp_of(states[5])]
    assert np.isnan(nan_state[1]) and np.isinf(nan_state[3])
    assert want_state[stamp_of(states[7])] == (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    assert stamp_of(refs[3]) not in want_ref and want_ref[stamp_of(refs[4])] == 1.5
    rows, _, _ = c.unpack_jointstate_bulk([odd[states[5]], odd[states[7]], odd[states[9]]],
                                          c.STATE_NAMES, 2, 2, 2)
    assert rows.tolist() == [0]          # only the non-finite one is the fixed layout
