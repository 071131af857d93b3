"""The composed suite's recorder: its loop topics into a rosbag2 bag without DDS.

As rosbag2's recorder component records inside the process of the nodes it records
(rosbag2_transport), the composed suite (``nodes.composed``) records ``plant/state``,
``reference/torque``, ``controller/command`` and, when the run-time monitor publishes,
``controller/monitor`` itself: every record of its cycle from the first one after the
recording starts (sample 0 when it starts with the suite), as the bytes the suite
publishes (the contract's serialisers), so the bag equals, sample for sample, the one
``bag_recorder`` writes over DDS. Receive times are the system clock at the sample's
read (bag_recorder's: at its receipt).

Three stages, each bounded:

1. the cycle thread appends its ``CycleRecord`` to a bounded queue (``record``: one
   ``len`` and one ``append`` of a deque, no lock, no serialising);
2. a sender thread of the suite packs what is queued into fixed-size binary records
   (``REC``, ~1 us each) and writes them down a pipe;
3. a writer process (``python -m sea_vsic_ros.nodes.loop_recorder``, like the guard's
   worker process; one per suite, started at its first recording, one bag at a time)
   serialises the messages and writes the bag with the workspace's one bag writer
   (``sea_vsic_ros.runtime.bag_writer.BagSink``, bounded ``offer``).

Serialising and writing three messages takes ~36 us of Python per step; in the suite's
process it would hold the GIL beside the cycle and halve a lockstep run's speed. In the
writer process it runs on the other core. A writer that falls behind fills the pipe,
then the suite's queue: lockstep then holds the loop back (``record`` waits, nothing is
lost); real time never waits: the record is dropped and counted per topic
(``dropped_queue_full`` in the summary, the bag's custom_data and ``<bag>.counts.json``;
``missing`` = what the suite produced and the bag lacks; ``record_dropped`` in the
plant's diagnostics). The writer process ignores SIGINT and SIGTERM and closes the bag
when its pipe closes, so a bag is complete up to its last queued record however the
suite ends, SIGKILL included.

Counts file layout: ``bag_recorder``'s (``BagSink.summary``), with ``published`` per topic
= the records the suite produced while recording (``sea_suite`` is the publisher).
"""

from __future__ import annotations

import collections
import json
import math
import os
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

from rclpy.serialization import serialize_message

from ..runtime import bounded_queue, spare_writer
from ..runtime.bag_format import STORAGE_NAMES, BagError, bag_counts_path
from ..runtime.guard_worker import _children_at_normal_priority
from . import contract as c

JOINT_STATE = 'sensor_msgs/msg/JointState'
#: records the suite's queue holds (lockstep waits when it is full; real time drops):
#: 2 s of a 1 kHz loop
DEFAULT_CAPACITY = 2000
#: one cycle record on the pipe: stamp_ns, receive time (system ns), flags (1: tau_d,
#: 2: command), th_m, th_e, w_m, w_e, tau_m, tau_s, tau_d, command
REC = struct.Struct('<qqB8d')
_FRAME = struct.Struct('<cI')           # kind (R records, M monitor, C close), length
_T_NS = struct.Struct('<q')
#: the sender thread's nap when the queue is empty
SEND_IDLE_S = 0.002


def _topics(namespace: str, monitor_topic: str | None):
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return (f'{ns}/{c.STATE_TOPIC}', f'{ns}/{c.REFERENCE_TOPIC}',
            f'{ns}/{c.COMMAND_TOPIC}', f'{ns}/{monitor_topic}' if monitor_topic else None)


class LoopRecorder:
    """The suite side: queue, sender thread, writer process (see module doc)."""

    def __init__(self, path: str | Path, storage: str, namespace: str, command_mode: str,
                 *, lockstep: bool, capacity: int = DEFAULT_CAPACITY, qos_depth: int = 100,
                 monitor_topic: str | None = None, start_timeout: float = 60.0,
                 writer: 'WriterProcess | None' = None):
        self.path = Path(path).absolute()
        if storage not in STORAGE_NAMES:
            raise BagError(f'storage must be one of {list(STORAGE_NAMES)}, got {storage!r}')
        if self.path.exists():
            raise BagError(f'{self.path} exists; rosbag2 bags are written to a new directory')
        self.storage = storage
        self.lockstep = bool(lockstep)
        self.capacity = max(2, int(capacity))
        self.topics = _topics(namespace, monitor_topic)
        self.has_monitor = monitor_topic is not None
        self._q: collections.deque = collections.deque()
        self._to_system_ns = time.time_ns() - time.monotonic_ns()
        #: records produced / dropped while recording: state, ref, cmd, monitor
        self.produced = [0, 0, 0, 0]
        self.dropped_by_topic = [0, 0, 0, 0]
        self.first_stamp_ns: int | None = None
        self.last_stamp_ns: int | None = None
        self.sent = 0
        self.summary: dict | None = None
        self._closing = False
        self._writer = writer or WriterProcess()
        self._pipe = self._writer.open_bag(
            {'path': str(self.path), 'storage': storage, 'namespace': namespace,
             'mode': command_mode, 'depth': int(qos_depth), 'monitor': monitor_topic or ''},
            start_timeout)
        self._thread = threading.Thread(target=self._send, name='recorder', daemon=True)
        self._thread.start()

    # -- the cycle thread ---------------------------------------------------------------
    def record(self, rec) -> None:
        """Queue one cycle record: real time never waits (a full queue drops it,
        counted); lockstep waits for room (see module doc)."""
        if self.first_stamp_ns is None:
            self.first_stamp_ns = rec.stamp_ns
        self.last_stamp_ns = rec.stamp_ns
        n = self.produced
        ref, cmd = rec.tau_d is not None, rec.command is not None
        n[0] += 1
        n[1] += ref
        n[2] += cmd
        if not self._offer(rec):
            d = self.dropped_by_topic
            d[0] += 1
            d[1] += ref
            d[2] += cmd

    def record_monitor(self, msg) -> None:
        """Queue one controller/monitor message (the controller's cycle publishes it)."""
        if not self.has_monitor:
            return
        self.produced[3] += 1
        if not self._offer((time.time_ns(), msg)):
            self.dropped_by_topic[3] += 1

    def _offer(self, item) -> bool:
        if self._closing:
            return False
        return bounded_queue.offer(self._q, item, self.capacity, self.lockstep,
                                   self._thread, lambda: self._closing)

    @property
    def dropped(self) -> int:
        return self.dropped_by_topic[0]

    def pending(self) -> int:
        return len(self._q)

    # -- the sender thread --------------------------------------------------------------
    def _send(self):
        q, pack, off = self._q, REC.pack, self._to_system_ns
        nan = math.nan
        try:
            while True:
                if not q:
                    if self._closing:
                        break
                    time.sleep(SEND_IDLE_S)
                    continue
                n = min(len(q), 4096)
                chunk = []
                monitor = []
                for _ in range(n):
                    r = q.popleft()
                    if isinstance(r, tuple):
                        monitor.append(r)
                        continue
                    s = r.sample
                    flags = (r.tau_d is not None) | ((r.command is not None) << 1)
                    chunk.append(pack(r.stamp_ns, r.t_read_ns + off, flags, s.th_m, s.th_e,
                                      s.w_m, s.w_e, s.tau_m, s.tau_s,
                                      nan if r.tau_d is None else r.tau_d,
                                      nan if r.command is None else r.command))
                data = b''.join(chunk)
                self._pipe.write(_FRAME.pack(b'R', len(data)) + data)
                self.sent += len(chunk)
                if monitor:
                    for t_ns, msg in monitor:
                        raw = _T_NS.pack(t_ns) + serialize_message(msg)
                        self._pipe.write(_FRAME.pack(b'M', len(raw)) + raw)
                self._pipe.flush()
        except (BrokenPipeError, OSError, ValueError):
            pass        # the writer process died: close() reports its error

    # -- the end --------------------------------------------------------------------------
    def close(self, timeout: float = 60.0) -> dict:
        """Drain the queue, close the bag, write the counts; the summary. Idempotent."""
        if self.summary is not None:
            return self.summary
        self._closing = True
        self._thread.join(timeout)
        info = {'produced': self.produced, 'dropped': self.dropped_by_topic,
                'first_stamp_ns': self.first_stamp_ns, 'last_stamp_ns': self.last_stamp_ns}
        self.summary = self._writer.close_bag(info, timeout) or {
            'path': str(self.path), 'storage': self.storage, 'topics': {}, 'written': 0,
            'dropped_queue_full': sum(self.dropped_by_topic),
            'error': f'bag writer process failed: {self._writer.error_text()}'}
        return self.summary


class WriterProcess:
    """The writer process of a suite: started once (at the suite's first recording),
    it writes one bag at a time, so a ``record/start`` costs the
    opening of a bag, not the start of a Python process."""

    def __init__(self):
        _children_at_normal_priority()    # the writer never runs at real-time priority
        self._lock = threading.Lock()
        # the one the entry point started before the suite's imports, if it guessed
        # that this suite records (``runtime.spare_writer``), else a new one
        self.proc = spare_writer.take() or spare_writer.spawn()

    def _readline(self, timeout: float) -> bytes:
        out = []
        t = threading.Thread(target=lambda: out.append(self.proc.stdout.readline()),
                             daemon=True)
        t.start()
        t.join(timeout)
        return out[0] if out else b''

    def _frame(self, kind: bytes, data: bytes):
        self.proc.stdin.write(_FRAME.pack(kind, len(data)) + data)
        self.proc.stdin.flush()

    def open_bag(self, spec: dict, timeout: float):
        """Open a bag; the pipe to send its record frames down."""
        try:
            self._frame(b'O', json.dumps(spec).encode())
        except (BrokenPipeError, OSError, ValueError):
            pass
        line = self._readline(timeout)
        if not line.startswith(b'ready'):
            raise BagError(f'bag writer for {spec["path"]}: '
                           f'{line.decode(errors="replace").strip() or self.error_text()}')
        return self.proc.stdin

    def close_bag(self, info: dict, timeout: float) -> dict | None:
        try:
            self._frame(b'C', json.dumps(info).encode())
        except (BrokenPipeError, OSError, ValueError):
            return None
        line = self._readline(timeout)
        return json.loads(line[8:]) if line.startswith(b'summary ') else None

    def error_text(self) -> str:
        if self.proc.poll() is None:
            return 'no answer'
        return self.proc.stderr.read().decode(errors='replace')[-2000:].strip()

    def stop(self, timeout: float = 10.0):
        try:
            self.proc.stdin.close()
        except (BrokenPipeError, OSError, ValueError):
            pass
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()


# -- the writer process ---------------------------------------------------------------------

def _read_exact(f, n: int) -> bytes:
    buf = f.read(n)
    return buf if buf is not None else b''


def _open(spec: dict):
    from ..runtime.bag_writer import BagSink, qos_from_rclpy  # lazy: rosbags only in a process that writes
    state_t, ref_t, cmd_t, mon_t = _topics(spec['namespace'], spec['monitor'] or None)
    offered = [qos_from_rclpy(c.loop_qos(int(spec['depth'])))]
    unpack, mode = REC.iter_unpack, spec['mode']

    def expand(item):
        kind, data = item
        if kind == b'M':
            return ((mon_t, JOINT_STATE, _T_NS.unpack_from(data)[0], data[_T_NS.size:]),)
        out = []
        for stamp, t, flags, th_m, th_e, w_m, w_e, tau_m, tau_s, tau_d, u in unpack(data):
            out.append((state_t, JOINT_STATE, t, c.serialize_state(
                c.PlantState(stamp, th_m, th_e, w_m, w_e, tau_m, tau_s))))
            if flags & 1:
                out.append((ref_t, JOINT_STATE, t, c.serialize_reference(stamp, tau_d)))
            if flags & 2:
                out.append((cmd_t, JOINT_STATE, t, c.serialize_command(
                    c.Command(stamp, mode, u))))
        return out

    sink = BagSink(spec['path'], spec['storage'], capacity=8, expand=expand,
                   qos=lambda topic: offered)
    for topic in (state_t, ref_t, cmd_t):
        sink.register(topic, JOINT_STATE)
    return sink, (state_t, ref_t, cmd_t, mon_t)


def _close(sink, topics, info) -> dict:
    if info is not None:
        for i, topic in enumerate(topics):
            if topic is None or (i == 3 and not info['produced'][3]):
                continue
            sink.report_published(topic, 'sea_suite', info['produced'][i], True)
            if info['dropped'][i]:
                sink.count_dropped(topic, info['dropped'][i])
    summary = sink.close(timeout=600.0)
    if info is not None:
        summary['first_stamp_ns'] = info['first_stamp_ns']
        summary['last_stamp_ns'] = info['last_stamp_ns']
    else:
        summary['error'] = summary['error'] or 'the suite ended without closing the recording'
    bag_counts_path(sink.path).write_text(json.dumps(summary, indent=2))
    return summary


def writer_main(argv) -> int:
    """``python -m sea_vsic_ros.nodes.loop_recorder``: frames on stdin (O open a bag,
    R records, M a monitor message, C close it), answers on stdout (``ready``,
    ``error ...``, ``summary {...}``); at the end of stdin it closes an open bag."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)      # the suite decides when a bag ends
    # rosbags now, before the first bag is asked for, so that a spare writer
    # (runtime.spare_writer) is ready when the suite's first recording starts
    from ..runtime import bag_writer  # noqa: F401 - lazy: not in the suite's process
    stdin = sys.stdin.buffer
    sink = topics = None

    def say(line: str):
        sys.stdout.write(line + '\n')
        sys.stdout.flush()

    while True:
        head = _read_exact(stdin, _FRAME.size)
        if len(head) < _FRAME.size:
            break                                   # the suite is gone
        kind, n = _FRAME.unpack(head)
        data = _read_exact(stdin, n)
        if len(data) < n:
            # the suite died in the middle of a frame (a pipe write is atomic only up
            # to PIPE_BUF): what came before it is whole, this one is not
            break
        if kind == b'O':
            try:
                sink, topics = _open(json.loads(data))
            except Exception as exc:  # noqa: BLE001 - the suite reports it
                say(f'error {exc}')
            else:
                say('ready')
        elif kind == b'C':
            if sink is not None:
                say('summary ' + json.dumps(_close(sink, topics, json.loads(data))))
            sink = None
        elif sink is not None:
            sink.offer((kind, data), block=True)
    if sink is not None:
        _close(sink, topics, None)                  # what arrived, closed completely
    return 0


if __name__ == '__main__':
    sys.exit(writer_main(sys.argv[1:]))
