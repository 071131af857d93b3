"""The composed suite's publisher thread (``Outbox``): it publishes each cycle's
``plant/state``, ``reference/torque`` and ``controller/command`` off the cycle thread.

The cycle only queues its record, so a slow DDS write never delays it. Real time drops
(and counts) records when the queue is full; lockstep waits instead, and every
``qos_depth/2`` states the publisher thread waits until the readers have acknowledged,
so no observer (probe, bag recorder) loses a sample however fast the cycle runs. The
suite that feeds it is ``nodes.composed.ComposedSuite``.
"""

from __future__ import annotations

import collections
import os
import queue
import threading
import time

import rclpy
from rosgraph_msgs.msg import Clock

from . import contract as c
from ..runtime.cycle import CycleRecord
from .loopnode import wait_all_acked

#: lockstep: an acknowledgement wait longer than this is told once (a heartbeat setting)
SLOW_ACK_S = 0.5
#: lockstep: the outbox publishes on after this long without every reader's ack (a reader
#: that died stays matched until its lease ends). Longer than the Fast DDS default writer
#: heartbeat (3 s), so that a user's own profile costs speed, not samples
ACK_GIVE_UP_S = 5.0
#: lockstep, sea_vsic DDS profile (heartbeat 10 ms): the acknowledgement batch halves
#: after a wait longer than ACK_SATURATED_S and grows by ACK_BATCH_MIN after a shorter one.
#: A reader whose application is behind by its resource limit (5,000 samples) refuses new
#: samples, and every heartbeat brings back all the refused ones, so a large batch buries
#: a slow observer in retransmissions; a small one keeps them few. A wait of 3 heartbeats
#: means the reader refused, not that the heartbeat was late.
ACK_BATCH_MIN = 50
ACK_SATURATED_S = 0.03
#: on the way out the publisher thread waits at most this long for the readers' acks of
#: what it published (a reader that stopped at the same Ctrl-C never acknowledges)
ACK_ON_STOP_S = 0.3


class Outbox:
    """The publisher thread: publishes each cycle's state, tau_d and command."""

    def __init__(self, plant, ref, ctrl, lockstep: bool, depth: int, priority: int = 0,
                 adaptive_acks: bool = False):
        self.plant, self.ref, self.ctrl = plant, ref, ctrl
        self.priority = priority
        self._logs: collections.deque = collections.deque(maxlen=1000)
        self.lockstep = lockstep
        self.q: queue.Queue = queue.Queue(maxsize=max(2, depth // 2))
        #: lockstep: samples published between two waits for the readers' acks, at most
        #: half the writers' keep-last history (adaptive_acks: see ACK_BATCH_MIN)
        self.ack_batch_max = max(1, depth // 2)
        self.ack_every = self.ack_batch_max
        self.adaptive_acks = adaptive_acks
        self.dropped = 0            # real time: records not published (queue full)
        self.published = 0
        self.publish_s = 0.0        # time spent publishing (measured)
        self._stop = threading.Event()
        self._stop_by = None        # monotonic s: no acknowledgement wait beyond it
        self._readers_checked = -10**18
        self._readers = [True, True, True]
        #: no topic has a reader (and /clock none): the cycle does not even queue its
        #: record (queueing and taking it cost the cycle ~15 % of a lockstep step)
        self.idle = False
        self.unread = 0             # records nobody would have read (not queued)
        self.ack_wait_s_max = 0.0   # lockstep: longest wait for the readers' acks
        self._slow_acks_told = False
        self._thread = threading.Thread(target=self._run, name='outbox', daemon=True)

    def start(self):
        self._thread.start()

    def refresh_readers(self, now_ns: int | None = None):
        """Ask the topics for readers now. A sample nobody reads is not published
        (serializing and writing it costs ~50 us): keep-last volatile topics give a late
        joiner nothing older anyway. Re-asked every 0.1 s (as /clock), and by the drivers
        right before their first cycle, so that an observer that matched before
        plant/start gets every sample."""
        now = time.monotonic_ns() if now_ns is None else now_ns
        self._readers_checked = now
        self._readers = [p.pub.get_subscription_count() > 0
                         for p in (self.plant, self.ref, self.ctrl)]
        clock = False
        if self.plant.clock_pub is not None:
            self.plant._clock_checked_ns = -10**18        # ask now, too
            clock = self.plant._clock_wanted(now)
        self.idle = not (any(self._readers) or clock)

    def put(self, rec: CycleRecord):
        if self.idle:
            self.unread += 1
            return
        if self.lockstep:
            while not self._stop.is_set():
                try:
                    self.q.put(rec, timeout=0.1)
                    return
                except queue.Full:
                    continue
        else:
            try:
                self.q.put_nowait(rec)
            except queue.Full:
                self.dropped += 1

    def log(self, log_fn, message: str):
        """Log from this thread, not the cycle's: an rclpy log call holds the GIL for
        milliseconds (console + /rosout)."""
        self._logs.append((log_fn, message))

    def _flush_logs(self):
        while self._logs:
            fn, message = self._logs.popleft()
            # rclpy binds each call site of a logger to one severity (a second severity
            # from the same line raises ValueError), so each has a line of its own
            severity = getattr(fn, '__name__', '')
            if severity == 'info':
                fn(message)
            elif severity in ('warning', 'warn'):
                fn(message)
            elif severity == 'error':
                fn(message)
            elif severity == 'fatal':
                fn(message)
            else:
                fn(message)     # debug

    def stop(self, timeout=1.0):
        self._stop_by = time.monotonic() + ACK_ON_STOP_S
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def drain(self, timeout=2.0):
        """Wait until every queued record is published and acknowledged by the readers
        (lockstep end): the process may shut its context down right after, and a reliable
        writer's unacknowledged samples die with it."""
        t_end = time.monotonic() + timeout
        while (self.q.unfinished_tasks and self._thread.is_alive()
               and time.monotonic() < t_end):
            time.sleep(0.005)
        self._wait_acked(t_end)

    def _wait_acked(self, t_end: float) -> bool:
        """Until every reader of the three loop topics has acknowledged every sample,
        ``t_end`` (monotonic s) or a stop (lockstep: at its deadline); the cycle thread
        runs on meanwhile (``loopnode.wait_all_acked``)."""
        return wait_all_acked(
            [self.plant.pub, self.ref.pub, self.ctrl.pub], t_end,
            lambda now: self._stop.is_set() and (
                not self.lockstep or self._stop_by is None or now >= self._stop_by))

    def _run(self):
        if self.priority:
            # below the cycle, above normal threads: this thread holds the GIL inside
            # rclpy's publish, and a normal-priority holder preempted by other processes
            # stalls the cycle for milliseconds (priority inversion on the GIL)
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
            except OSError:
                pass
        mode = self.ctrl.command_mode
        since_ack = 0
        while not self._stop.is_set():
            if self._logs:
                self._flush_logs()
            try:
                rec = self.q.get(timeout=0.1)
            except queue.Empty:
                if time.monotonic_ns() - self._readers_checked > 100_000_000:
                    if not rclpy.ok(context=self.plant.context):
                        return                  # shut down under us: the run is over
                    self.refresh_readers()
                continue
            try:
                self._publish(rec, mode)
            finally:
                self.q.task_done()
            since_ack += 1
            if self.lockstep and since_ack >= self.ack_every:
                since_ack = 0
                # keep-last writers drop their oldest unacknowledged sample when the
                # history is full: let the readers catch up before this thread publishes
                # more (the cycle meanwhile fills the queue, then waits on it)
                t0 = time.monotonic()
                acked = self._wait_acked(t0 + ACK_GIVE_UP_S)
                self._note_ack_wait(time.monotonic() - t0, acked)

    def _note_ack_wait(self, waited_s: float, acked: bool):
        self.ack_wait_s_max = max(self.ack_wait_s_max, waited_s)
        if self.adaptive_acks:
            lo = min(ACK_BATCH_MIN, self.ack_batch_max)
            if waited_s > ACK_SATURATED_S:
                self.ack_every = max(lo, self.ack_every // 2)
            else:
                self.ack_every = min(self.ack_batch_max, self.ack_every + lo)
        if (waited_s > SLOW_ACK_S or not acked) and not self._slow_acks_told:
            self._slow_acks_told = True
            self.log(self.plant.get_logger().warning,
                     f'lockstep: the loop topics\' readers took {waited_s:.2f} s to '
                     f'acknowledge{"" if acked else " (published on without them)"}; the '
                     f'loop waits for them every {self.ack_every} states. Either an observer '
                     'is slow (it paces the loop), or, with a Fast DDS profiles file of your '
                     'own, the writers\' <heartbeatPeriod> is long: sea_vsic_ros/'
                     'fastdds_loop.xml sets 10 ms (Fast DDS default 3 s)')

    def _publish(self, rec: CycleRecord, mode: str):
        t0 = time.monotonic_ns()
        try:
            if t0 - self._readers_checked > 100_000_000:
                self.refresh_readers(t0)
            to_state, to_ref, to_cmd = self._readers
            if to_state:
                self.plant.pub.publish(c.serialize_state(rec.sample))
            if self.plant.clock_pub is not None and self.plant._clock_wanted(t0):
                self.plant.clock_pub.publish(Clock(clock=c.ns_to_stamp(rec.stamp_ns)))
            if rec.tau_d is not None and to_ref:
                self.ref.pub.publish(c.serialize_reference(rec.stamp_ns, rec.tau_d))
            if rec.command is not None and to_cmd:
                self.ctrl.pub.publish(c.serialize_command(
                    c.Command(rec.stamp_ns, mode, rec.command)))
        except Exception:          # context shut down under us: the run is over
            if not rclpy.ok(context=self.plant.context):
                self._stop.set()
                return
            raise
        self.publish_s += (time.monotonic_ns() - t0) * 1e-9
        self.published += 1
