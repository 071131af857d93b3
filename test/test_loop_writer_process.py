"""The composed suite's bag writer process (``nodes.loop_recorder.writer_main``) when its
suite dies: the bag it had open is closed completely, metadata.yaml included, with every
whole frame that arrived, also when the suite died in the middle of writing a frame."""

import json

import pytest

from sea_experiments.bag import read_bag
from sea_vsic_ros.nodes.loop_recorder import REC, _FRAME
from sea_vsic_ros.runtime import spare_writer
from sea_vsic_ros.runtime.bag_format import bag_counts_path

N = 100            # records per frame


def _records(k0: int, n: int) -> bytes:
    # stamp, receive time, flags (1: a reference, 2: a command), 8 doubles
    return b''.join(REC.pack(k * 1_000_000, k * 1_000_000, 3, *(float(k),) * 8)
                    for k in range(k0, k0 + n))


def _open(tmp_path):
    proc = spare_writer.spawn()
    spec = {'path': str(tmp_path / 'bag'), 'storage': 'mcap', 'namespace': '/sea',
            'mode': 'torque', 'depth': 10, 'monitor': ''}
    data = json.dumps(spec).encode()
    proc.stdin.write(_FRAME.pack(b'O', len(data)) + data)
    proc.stdin.flush()
    assert proc.stdout.readline().strip() == b'ready'
    for f in range(3):
        data = _records(f * N, N)
        proc.stdin.write(_FRAME.pack(b'R', len(data)) + data)
    return proc


def _end(proc):
    proc.stdin.close()                    # what a SIGKILL of the suite does to the pipe
    assert proc.wait(60) == 0, proc.stderr.read().decode()[-2000:]


@pytest.mark.parametrize('cut', [1, REC.size // 2, N * REC.size // 2, N * REC.size - 1])
def test_a_frame_cut_by_the_suites_death_is_dropped_and_the_bag_closes(tmp_path, cut):
    proc = _open(tmp_path)
    data = _records(3 * N, N)
    proc.stdin.write(_FRAME.pack(b'R', len(data)) + data[:cut])      # then the suite died
    _end(proc)
    bag = read_bag(tmp_path / 'bag', deserialize=False)         # metadata.yaml is there
    assert bag.counts == {t: 3 * N for t in ('/sea/plant/state', '/sea/reference/torque',
                                             '/sea/controller/command')}, bag.counts
    counts = json.loads(bag_counts_path(tmp_path / 'bag').read_text())
    assert counts['written'] == 9 * N
    assert counts['error'] == 'the suite ended without closing the recording'


def test_a_frame_the_writer_cannot_read_is_reported_and_the_bag_still_closes(tmp_path):
    proc = _open(tmp_path)
    data = _records(3 * N, 1)[:-1]          # whole as a frame, not as records
    proc.stdin.write(_FRAME.pack(b'R', len(data)) + data)
    data = _records(3 * N, N)
    proc.stdin.write(_FRAME.pack(b'R', len(data)) + data)
    _end(proc)
    bag = read_bag(tmp_path / 'bag', deserialize=False)
    assert bag.counts['/sea/plant/state'] == 4 * N, bag.counts
    counts = json.loads(bag_counts_path(tmp_path / 'bag').read_text())
    assert 'error' in counts['error'] and 'unpack' in counts['error'], counts['error']
