"""rosbag2 writing with rosbags, ROS-free: the one bag writer of the workspace.

``BagSink`` takes serialised CDR messages and writes them on a thread of its own, so a
slow disk never stalls the thread that hands them in. Two ways in, one writer:

* ``put(topic, msgtype, t_ns, data)``: one message (``sea_experiments.bag_recorder``'s
  subscription callbacks; a raw rclpy subscription delivers exactly the bytes rosbags
  writes). Unbounded: a DDS callback has nowhere to wait.
* ``offer(item, block)``: one *record* into a bounded queue (``capacity``), which the
  writer thread turns into messages with ``expand(item)`` -> [(topic, msgtype, t_ns,
  data)]: the composed loop's recorder (``nodes.loop_recorder``), whose cycle thread
  only queues its record and leaves the serialising to this thread. ``block=True``
  waits for room (lockstep: nothing is lost, the loop is held back); ``block=False``
  returns False at once when the queue is full (real time: the caller counts the loss,
  ``count_dropped``).

It counts per topic what it received and what it wrote; ``close()`` drains the queue,
stores the counts in the bag's ``custom_data`` (metadata.yaml, key
``sea_vsic.recording_counts``), closes the bag (mcap: summary + footer; sqlite3: the one
transaction is committed) and writes them to ``<bag>.counts.json``. Connections are
added lazily at a topic's first message, with the QoS profiles offered at that time.

What a SIGKILL loses (nothing can run at SIGKILL): metadata.yaml is never written, so
rosbags cannot open the bag as is. mcap: the messages in chunks already flushed (1 MiB
each) are on disk, the open chunk (up to 1 MiB, about 3,000 JointState messages), the
summary and footer are lost; an mcap reader that scans records can recover the closed
chunks. sqlite3: rosbags writes every message in one transaction committed at close,
so every message is lost. SIGINT and SIGTERM close the bag completely.

``SEA_VSIC_BAG_WRITE_DELAY_S`` (environment, seconds, default 0): the writer thread
sleeps this long before each message it writes. It imitates a slow disk or a stalled
writer (the benchmarks and tests use it to show that a real-time loop loses records,
counted, instead of time); leave it unset otherwise.
"""

from __future__ import annotations

import collections
import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, \
    QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from . import bounded_queue
from .bag_format import STORAGE_NAMES, BagError, bag_counts_path  # noqa: F401 - re-exported

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
STORAGES = dict(zip(STORAGE_NAMES, (StoragePlugin.MCAP, StoragePlugin.SQLITE3)))
#: custom_data key of the counts in metadata.yaml
COUNTS_KEY = 'sea_vsic.recording_counts'
#: the writer thread's nap when its queue is empty (it then takes everything queued)
IDLE_S = 0.002


@dataclass
class TopicCount:
    msgtype: str
    received: int = 0
    written: int = 0
    lost_reported: int = 0     # middleware message-lost events (DDS-level drops)


def qos_from_rclpy(profile) -> Qos:
    """rclpy QoSProfile -> rosbags Qos (enum values coincide with rmw's)."""
    def t(d):
        ns = int(d.nanoseconds)
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=t(profile.deadline), lifespan=t(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=t(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


class BagSink:
    """Thread-backed rosbag2 writer of serialised messages with received/written counts."""

    def __init__(self, path: str | Path, storage: str = 'mcap', *, version: int = 9,
                 capacity: int = 0,
                 expand: Callable[[object], Iterable[tuple]] | None = None,
                 qos: Callable[[str], Sequence[Qos]] | None = None):
        if storage not in STORAGES:
            raise BagError(f"storage must be one of {list(STORAGES)}, got {storage!r}")
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path} exists; rosbag2 bags are written to a new directory')
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.storage = storage
        self._version = version
        self.capacity = int(capacity)
        self._expand = expand
        self._offered_qos = qos
        self._writer = None          # opened, used and closed on the writer thread only
        self._opened = threading.Event()
        self._connections: dict[str, object] = {}
        self.counts: dict[str, TopicCount] = {}
        self.published: dict[str, dict[str, tuple[int, bool]]] = {}   # topic -> node -> (n, final)
        #: records ``offer`` could not queue, per topic (real time, queue full)
        self.dropped_full: collections.Counter = collections.Counter()
        self._messages: collections.deque = collections.deque()    # put(): messages
        self._records: collections.deque = collections.deque()     # offer(): records
        self._lock = threading.Lock()
        self._closed = False
        self._closing = False
        self.error: BaseException | None = None
        self.write_delay_s = float(os.environ.get('SEA_VSIC_BAG_WRITE_DELAY_S', '0') or 0)
        self._thread = threading.Thread(target=self._run, name='bag_writer', daemon=True)
        self._thread.start()
        self._opened.wait(10.0)
        if self.error is not None:
            raise BagError(f'cannot open bag {self.path}: {self.error}') from self.error

    def register(self, topic: str, msgtype: str):
        with self._lock:
            self.counts.setdefault(topic, TopicCount(msgtype))

    def put(self, topic: str, msgtype: str, timestamp_ns: int, data: bytes,
            qos: Callable[[], Sequence[Qos]] | Sequence[Qos] = ()):
        """Queue one serialised message (called from subscription callbacks)."""
        if self._closed:
            return
        self._count_received(topic, msgtype)
        self._messages.append((topic, msgtype, timestamp_ns, data, qos))

    def offer(self, item, block: bool) -> bool:
        """Queue one record for ``expand`` (bounded by ``capacity``). Full: wait for room
        (``block``) or return False at once. Never blocks when not ``block``: one
        ``len`` and one ``append`` of a deque, no lock."""
        if self._closed:
            return False
        return bounded_queue.offer(self._records, item, self.capacity, block, self._thread,
                                   lambda: self._closing)

    def count_dropped(self, topic: str, n: int = 1):
        """``n`` records of ``topic`` were not queued (counted by the one producer)."""
        self.dropped_full[topic] += n

    def report_lost(self, topic: str, n: int):
        with self._lock:
            if topic in self.counts:
                self.counts[topic].lost_reported += int(n)

    def _count_received(self, topic: str, msgtype: str):
        with self._lock:
            c = self.counts.get(topic)
            if c is None:
                c = self.counts[topic] = TopicCount(msgtype)
            c.received += 1

    def _run(self):
        # sqlite3 connections are bound to the thread that created them: the writer is
        # opened, written and closed here.
        try:
            self._writer = Writer(self.path, version=self._version,
                                  storage_plugin=STORAGES[self.storage])
            self._writer.open()
        except Exception as exc:  # noqa: BLE001
            self.error = exc
            self._opened.set()
            return
        self._opened.set()
        messages, records = self._messages, self._records
        while True:
            if not messages and not records:
                if self._closing:
                    break
                time.sleep(IDLE_S)
                continue
            while messages:
                self._write(*messages.popleft())
            while records:
                try:
                    expanded = self._expand(records[0])
                except Exception as exc:  # noqa: BLE001 - recorded; the bag still closes
                    self.error = self.error or exc
                    expanded = ()
                for topic, msgtype, ts, data in expanded:
                    self._count_received(topic, msgtype)
                    self._write(topic, msgtype, ts, data, ())
                records.popleft()       # after writing: a blocked producer waits for it
        try:
            self._writer.set_custom_data(COUNTS_KEY, json.dumps(self.summary()['topics']))
            self._writer.close()
        except Exception as exc:  # noqa: BLE001
            self.error = exc

    def _write(self, topic, msgtype, ts, data, qos):
        if self.write_delay_s:
            time.sleep(self.write_delay_s)
        try:
            conn = self._connections.get(topic)
            if conn is None:
                if not qos and self._offered_qos is not None:
                    qos = self._offered_qos(topic)
                profiles = list(qos() if callable(qos) else qos)
                conn = self._writer.add_connection(topic, msgtype, typestore=TYPESTORE,
                                                   offered_qos_profiles=profiles)
                self._connections[topic] = conn
            self._writer.write(conn, ts, data)
            with self._lock:
                self.counts[topic].written += 1
        except Exception as exc:  # noqa: BLE001 - recorded and re-raised at close
            self.error = exc

    def pending(self) -> int:
        return len(self._messages) + len(self._records)

    def report_published(self, topic: str, publisher: str, count: int, final: bool):
        """What ``publisher`` says it sent on ``topic`` so far (its diagnostics'
        ``published``; ``final`` once it stopped): the recorder's counts are compared with
        it, so a sample the recorder never received shows as missing."""
        with self._lock:
            self.published.setdefault(topic, {})[publisher] = (int(count), bool(final))

    def summary(self) -> dict:
        with self._lock:
            topics = {t: {'type': c.msgtype, 'received': c.received, 'written': c.written,
                          'lost_reported_by_middleware': c.lost_reported}
                      for t, c in self.counts.items()}
            for t, pubs in self.published.items():
                if t not in topics:
                    continue
                sent = sum(n for n, _ in pubs.values())
                topics[t].update(published=sent, publishers_final=all(
                    f for _, f in pubs.values()), missing=max(0, sent - topics[t]['received']))
            for t, n in self.dropped_full.items():
                if t in topics:
                    topics[t]['dropped_queue_full'] = n
        return {'path': str(self.path), 'storage': self.storage, 'topics': topics,
                'received': sum(v['received'] for v in topics.values()),
                'written': sum(v['written'] for v in topics.values()),
                'dropped': sum(v['received'] - v['written'] for v in topics.values()),
                # sent by a publisher (its own count) but never received by the recorder
                'missing': sum(v.get('missing', 0) for v in topics.values()),
                # never queued: the bounded queue was full (a real-time producer)
                'dropped_queue_full': sum(self.dropped_full.values()),
                'error': None if self.error is None else repr(self.error)}

    def close(self, timeout: float = 30.0) -> dict:
        """Drain, store counts in custom_data, close the bag. Idempotent."""
        if self._closed:
            return self.summary()
        self._closing = True
        self._thread.join(timeout)
        self._closed = True
        if self._thread.is_alive():
            raise BagError(f'bag writer did not drain within {timeout} s')
        summary = self.summary()
        bag_counts_path(self.path).write_text(json.dumps(summary, indent=2))
        return summary
