"""``sea_suite``: the plant, the reference generator and the VSIC controller in ONE process,
one cycle thread, direct calls (the ros2_control read/update/write pattern).

The three nodes are the same classes as the separate executables, built with
``composed=True``: they keep their names (``/sea/plant_sim``, ``/sea/reference_generator``,
``/sea/vsic_controller``), parameters (descriptors, ranges, staging, passivity guard),
services (``plant/enable``, ``plant/estop``, ``plant/impact``, ``plant/start``) and
diagnostics, so ``ros2 param set``, the experiments, the bag recorder and the tests'
probe work against this process as against the three. What changes:

* the hot path is ``runtime.cycle.Cycle``: read the simulator -> ``ReferenceGeneratorNode
  .compute`` -> ``VSICControllerNode.compute`` -> ``PlantSupervisor`` -> write, on one
  thread; lockstep runs it back to back (sim time), real time with ``RealtimeLoop``
  (absolute deadlines; ``rt_priority`` of plant_sim > 0: SCHED_FIFO);
* ``plant/state``, ``reference/torque`` and ``controller/command`` are still published
  every cycle, but from a publisher thread (``Outbox``): the cycle only queues the
  record, so a slow DDS write never delays it. Real time drops (and counts) records
  when the queue is full; lockstep waits instead, and every ``qos_depth/2`` states the
  publisher thread waits until the readers have acknowledged, so no observer (probe,
  bag recorder) loses a sample however fast the cycle runs;
* one staging point for the pair: the controller's and the generator's
  ParameterManagers share one lock from validation to commit, each checks a change
  against the other's *accepted* values (the pair that will run), and the cycle takes
  both staged sets together at one boundary (non-blocking: a boundary that finds a check
  in progress applies at the next one). So under ``enforce`` a jointly non-passive pair
  is never in force, whatever the timing of the two requests;
* in-process recording (``nodes.composed_recording``, ``record.*`` parameters,
  ``record/start`` and ``record/stop``): the cycle hands each record to the bag writer's
  bounded queue too, so a bag needs no DDS reader and never paces the loop over DDS;
* the executor thread serves parameters, services and diagnostics; the guard's exact
  test runs in a worker process (``nodes.guard_worker``) and never holds the cycle's GIL.

``sea_suite --plant ethercat --ros-args ...``: the EtherCAT bridge (``ethercat_bridge``)
in place of the simulator, real time only (``nodes.composed_ethercat``); ``--plant sim``
is the default.

Which layout when: see the README ("Which suite to run").
"""

from __future__ import annotations

import collections
import os
import queue
import sys
import threading
import time

import rclpy

from . import contract as c
from .composed_recording import SuiteRecording
from .monitor_adapter import MONITOR_TOPIC
from ..runtime.cycle import Cycle, CycleRecord
from ..runtime.loop import RealtimeLoop, set_realtime_priority
from . import guard_worker
from .dds_profile import loop_profile_in_force, use_loop_profile
from .heap import freeze_for_exit
from .loopnode import wait_all_acked
from .timing import (StartupInterrupted, StopRequest, ignore_late_signals,
                     install_stop_handler, make_executor, spin_until_stopped)

#: lockstep: while another thread of the suite has work (the executor handled a callback
#: within LOCKSTEP_BUSY_NS, or the outbox publishes to readers), the cycle thread sleeps
#: LOCKSTEP_YIELD_S after every LOCKSTEP_YIELD_NS of running, so that thread gets the GIL
LOCKSTEP_YIELD_NS = 2_000_000
LOCKSTEP_YIELD_S = 2e-4
LOCKSTEP_BUSY_NS = 10_000_000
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
                from rosgraph_msgs.msg import Clock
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


class _Tee:
    """A publisher that also hands each message to ``also`` (the recorder)."""

    def __init__(self, pub, also):
        self._pub, self._also = pub, also

    def publish(self, msg):
        self._pub.publish(msg)
        self._also(msg)

    def __getattr__(self, name):
        return getattr(self._pub, name)


class ComposedSuite:
    """Builds the three nodes (``context`` default) and drives their one cycle."""

    #: the layout whose computational delay the guard's sampled model uses
    #: (``analysis.sampled.LAYOUT_DELAY_SAMPLES``)
    LAYOUT = 'composed'

    def __init__(self, plant_factory=None):
        from .plants import plant_node_class     # the plant package registers its node
        from .reference_generator import ReferenceGeneratorNode
        from .vsic_controller import VSICControllerNode
        self.plant = (plant_factory or plant_node_class('sim'))(composed=True)
        self.ref = ReferenceGeneratorNode(composed=True)
        self.ctrl = VSICControllerNode(composed=True)
        self.nodes = (self.plant, self.ref, self.ctrl)
        for node in (self.ref, self.ctrl):       # this process knows its plant
            node.guard.set_layout(self.LAYOUT)
        #: monotonic ns of the executor's last callback (``executor_worked``)
        self.executor_worked_ns = -10**18
        self.joint_lock = threading.Lock()
        self.ref.params.joint_lock = self.joint_lock
        self.ctrl.params.joint_lock = self.joint_lock
        self.ref.attach_local_peer(self.ctrl)
        self.ctrl.attach_local_peer(self.ref)
        self.ref.direct_consumers = 1       # the controller
        self.ctrl.direct_consumers = 1      # the plant
        self.plant.direct_consumers = 2
        p = self.plant
        self.mode = p.mode
        self.period_ns = p.period_ns
        v = p.params.values
        self.priority = int(v['rt_priority'])
        self.outbox = Outbox(p, self.ref, self.ctrl, self.mode == 'lockstep',
                             int(v['qos_depth']), self.priority,
                             adaptive_acks=loop_profile_in_force())
        for node in (self.ref, self.ctrl):
            node.log_applied = lambda m, log=node.get_logger().info: self.outbox.log(log, m)
        p.supervisor._log_error = lambda m, log=p.get_logger().error: self.outbox.log(log, m)
        self.cycle = Cycle(p.sim, self._reference, self._controller, p.supervisor,
                           realtime=self.mode == 'realtime', boundary=self._boundary,
                           step_plant=p.step_plant, read=self._read,
                           hold=self.mode == 'lockstep')
        p.cycle = self.cycle
        self.boundaries_deferred = 0     # a boundary that met a guard check in progress
        self.apply_ms_max = 0.0          # longest cycle-boundary apply of a change set
        self._stop = threading.Event()
        self._thread = None
        self._rt = None
        self._sys0 = 0
        p.report_extra = self._report
        from . import guard_worker
        warm = guard_worker.prestart()   # the first guarded change does not wait for it
        self.recording = SuiteRecording(self, MONITOR_TOPIC)
        self.ctrl._monitor_pub = _Tee(self.ctrl._monitor_pub, self.recording.record_monitor)
        for node in (self.ref, self.ctrl):
            node.also_missing = lambda: None if warm is None or warm.done() else \
                'the guard worker process (starting)'

    # -- the cycle's parts ----------------------------------------------------------------
    def _read(self, stamp_ns: int) -> c.PlantState:
        p = self.plant
        m = p.sim.measure()
        s = c.PlantState(stamp_ns, m.th_m, m.th_e, m.w_m, m.w_e, m.tau_m, m.tau_s)
        with p._lock:                      # plant/impact and plant/estop answer with it
            p._state_msg = (s, None)
        t = time.monotonic_ns()
        for node in self.nodes:
            node.stats.tick(t)
        return s

    def _reference(self, s):
        return self.ref.compute(s)

    def _controller(self, s, tau_d):
        return self.ctrl.compute(s, tau_d)

    def _boundary(self, k: int, stamp_ns: int):
        p = self.plant
        if p.params.take_staged():
            p.configure_supervisor()
        # the pair: both staged sets together, never one without the other
        if not self.joint_lock.acquire(blocking=False):
            self.boundaries_deferred += 1
            return
        try:
            sr = self.ref.params.take_staged()
            sc = self.ctrl.params.take_staged()
        finally:
            self.joint_lock.release()
        if sr or sc:
            t0 = time.monotonic_ns()
            if sr:
                self.ref.apply(sr, stamp_ns)
            if sc:
                self.ctrl.apply(sc, stamp_ns)
            self.apply_ms_max = max(self.apply_ms_max, (time.monotonic_ns() - t0) * 1e-6)

    def _record(self, rec: CycleRecord):
        lat = (rec.t_command_ns - rec.t_read_ns) * 1e-9
        if rec.command is not None:
            self.ctrl.stats.latency(lat)
            self.plant.stats.latency(lat)
        if rec.tau_d is not None:
            self.ref.stats.latency(lat)
        self.plant.commands += rec.command is not None
        self.plant.k = rec.k
        self._emit(rec)

    def _emit(self, rec: CycleRecord):
        self.recording.record(rec)
        self.outbox.put(rec)

    def _report(self) -> dict:
        o = self.outbox
        return {'unpublished_records': o.dropped, 'published_records': o.published,
                'unread_records': o.unread,
                'ack_wait_ms_max': 1e3 * o.ack_wait_s_max, 'ack_batch': o.ack_every,
                'publish_ms_mean': 1e3 * o.publish_s / o.published if o.published else 0.0,
                'boundaries_deferred': self.boundaries_deferred,
                'apply_ms_max': self.apply_ms_max, **self.recording.report()}

    # -- drivers ------------------------------------------------------------------------
    def start(self):
        self.outbox.start()
        if self.mode == 'lockstep':
            self._thread = threading.Thread(target=self._run_lockstep, name='cycle',
                                            daemon=True)
            self._thread.start()
        else:
            self._thread = threading.Thread(target=self._start_realtime, name='rt-start',
                                            daemon=True)
            self._thread.start()

    def executor_worked(self):
        """The executor handled a callback (``spin_until_stopped``'s ``on_work``)."""
        self.executor_worked_ns = time.monotonic_ns()

    def _ready(self) -> bool:
        return all(n.connected for n in self.nodes)

    def _run_lockstep(self):
        p = self.plant
        v = p.params.values
        connected_at = None
        while not self._stop.is_set():       # start: as the plant node's lockstep start
            if self._ready():
                now = time.monotonic_ns()
                connected_at = connected_at or now
                if p._start_requested or (v['lockstep.autostart'] and (
                        now - connected_at) * 1e-9 >= v['lockstep.start_delay']):
                    break
            time.sleep(0.005)
        if self._stop.is_set():
            return
        self.outbox.refresh_readers()
        p._started = True
        p._t_start = time.monotonic_ns()
        k = 0
        held_since = None      # no command for state k since (monotonic ns)
        # A lockstep cycle never blocks, so it would keep the GIL for ~98 % of the time:
        # the executor thread (parameter services, the guard worker's answers) then waits
        # one switch interval for every GIL hand-back and a guarded change took seconds.
        # A short sleep every LOCKSTEP_YIELD_NS gives the other threads the GIL, but only
        # while one of them has work: each sleep costs ~0.26 ms (timer slack, wake-up),
        # about a fifth of an unobserved run whose executor is idle.
        yield_at = time.monotonic_ns() + LOCKSTEP_YIELD_NS
        outbox = self.outbox
        try:
            while not self._stop.is_set():
                now = time.monotonic_ns()
                if now >= yield_at:
                    if not outbox.idle or now - self.executor_worked_ns < LOCKSTEP_BUSY_NS:
                        time.sleep(LOCKSTEP_YIELD_S)
                    yield_at = time.monotonic_ns() + LOCKSTEP_YIELD_NS
                rec = self.cycle.step(k, c.step_stamp_ns(k, self.period_ns))
                if rec.applied is None:
                    # refused: state k waits for its command as in the three-process
                    # plant (published once), and times out into the latched safe state
                    now = time.monotonic_ns()
                    if held_since is None:
                        held_since = now
                        self._record(rec)
                    limit = v['lockstep.start_timeout'] if k == 0 and p.commands == 0 \
                        else v['lockstep.timeout']
                    if (now - held_since) * 1e-9 > limit and not p.latched:
                        p.supervisor.latch(f'lockstep: no command for state {k} (stamp '
                                           f'{k * p.Ts:.6f} s) within {limit:g} s')
                    time.sleep(0.001)
                    continue
                self._record(rec)       # (after a hold: state k again, as a re-send)
                held_since = None
                k += 1
                if p.max_steps and k >= p.max_steps:
                    s = self._read(c.step_stamp_ns(k, self.period_ns))
                    self._emit(CycleRecord(k, s.stamp_ns, s, None, None, 0.0, 0, 0))
                    self.outbox.drain(timeout=30.0)
                    p.k = k
                    p._finish()
                    return
        except BaseException as exc:
            self._error(exc)

    def _start_realtime(self):
        while not self._stop.is_set() and not self._ready():
            time.sleep(0.005)
        if self._stop.is_set():
            return
        p = self.plant
        prio = int(p.params.values['rt_priority'])
        self.outbox.refresh_readers()
        self._sys0 = time.time_ns()
        p._sys0 = self._sys0
        p._t_start = time.monotonic_ns()
        p._started = True

        def step(k, deadline_ns):
            rec = self.cycle.step(k, self._sys0 + k * self.period_ns)
            self._record(rec)
            p.stats.missed = self._rt.missed
            if p.max_steps and k >= p.max_steps:
                p._finish()
                self._rt.stop(timeout=0.0)

        self._rt = RealtimeLoop(self.period_ns, step, name='cycle-rt', on_error=self._error,
                                priority=prio + 1 if prio else 0,
                                spin_margin_ns=0 if prio else 150_000, hold_gil=True)
        self._rt.start()

    def _error(self, exc):
        self.plant.get_logger().fatal(f'composed cycle died: {exc!r}; safe state')
        self.plant.supervisor.latch(f'cycle error: {exc!r}')

    def stop(self):
        """Stop the cycle first (the plant takes its safe state), then the publisher."""
        self._stop.set()
        if self._rt is not None:
            self._rt.stop(timeout=0.5)
        if self._thread is not None and self._thread.is_alive() and \
                threading.current_thread() is not self._thread:
            self._thread.join(1.0)
        with self.plant._lock:
            self.plant.sim.safe_state()
        self.outbox.stop()
        self.recording.close()


PLANTS = ('sim', 'ethercat')


def plant_choice(args) -> str:
    """``--plant sim|ethercat`` (before ``--ros-args``; default sim): the simulator
    (plant_sim) or the EtherCAT bridge (ethercat_bridge, ``nodes.composed_ethercat``)."""
    from ..startup import StartupError
    own = list(args[1:])
    if '--ros-args' in own:
        own = own[:own.index('--ros-args')]
    plant = 'sim'
    for i, a in enumerate(own):
        if a == '--plant':
            plant = own[i + 1] if i + 1 < len(own) else ''
        elif a.startswith('--plant='):
            plant = a.split('=', 1)[1]
    if plant not in PLANTS:
        raise StartupError(f'sea_suite --plant: expected one of {list(PLANTS)}, got '
                           f'{plant!r}', 'sea_suite --plant ethercat --ros-args ... for '
                           'the pedal, --plant sim (default) for the simulator')
    return plant


def main(args=None):
    """Entry point: as ``run_node`` for the three nodes of one process."""
    if args is None:
        args = sys.argv
    from ..startup import exit_on_startup_error   # one line + exit 2, not a traceback
    from .cli_help import exit_if_help             # --help answers before anything starts
    exit_if_help(__name__, args)
    stop = StopRequest(starting=True)
    install_stop_handler(stop)         # before anything slow (see StopRequest)
    try:
        with exit_on_startup_error():
            plant = plant_choice(args)
            dds = use_loop_profile()
            rclpy.init(args=args,
                       signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    except StartupInterrupted:
        rclpy.try_shutdown()
        return 0
    # GIL hand-over 0.1 ms (default 5 ms): the executor thread's Python (parameter
    # services) must yield to the 1 ms cycle well inside its period, not after 5 ms
    sys.setswitchinterval(0.0001)
    suite = None
    try:
        with exit_on_startup_error():
            if plant == 'ethercat':
                from .composed_ethercat import EthercatSuite
                suite = EthercatSuite()
            else:
                suite = ComposedSuite()
        if stop.is_set():
            return 0
        suite.plant.get_logger().info(dds)
        kind = suite.plant.get_parameter('executor').value
        ex = make_executor(kind)
        for node in suite.nodes:
            ex.add_node(node)
        prio = int(suite.plant.get_parameter('rt_priority').value)
        if prio:
            n = set_realtime_priority(prio, suite.plant.get_logger())
            suite.plant.get_logger().info(f'SCHED_FIFO {prio} on {n} threads')
        from .heap import freeze_startup_heap
        freeze_startup_heap()          # no full collection of start-up objects at run time
        suite.start()
        if prio:
            # threads started since (publisher thread, guard worker pipes) run at prio
            # too: any thread that holds the GIL must not be preempted by normal load
            suite.plant.create_timer(1.0, lambda: set_realtime_priority(prio))
        stop.starting = False
        spin_until_stopped(ex, stop, on_work=suite.executor_worked)
    except StartupInterrupted:
        pass                           # stopped while starting: the finally below
    finally:
        # every exit path: the cycle stops (the plant takes its safe state), then the
        # publisher thread, each node's shutdown, the guard worker, the context
        stop.set()
        try:
            if suite is not None:
                suite.stop()
                for node in suite.nodes:
                    try:
                        node.shutdown()
                    finally:
                        node.destroy_node()
        finally:
            guard_worker.shutdown()
            rclpy.try_shutdown()
            freeze_for_exit()
            ignore_late_signals()
    return 0


if __name__ == '__main__':
    sys.exit(main())
