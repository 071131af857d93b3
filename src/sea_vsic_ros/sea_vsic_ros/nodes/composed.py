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
  test runs in a worker process (``runtime.guard_worker``) and never holds the cycle's GIL.

``sea_suite --plant ethercat --ros-args ...``: the EtherCAT bridge (``ethercat_bridge``)
in place of the simulator, real time only (``nodes.composed_ethercat``); ``--plant sim``
is the default.

Which layout when: see the README ("Which suite to run").
"""

from __future__ import annotations

import threading
import time

from . import contract as c
from ..runtime import guard_worker
from .composed_recording import SuiteRecording
from .dds_profile import loop_profile_in_force
from .monitor_adapter import MONITOR_TOPIC
from .outbox import Outbox
from .plants import plant_node_class     # the plant package registers its node
from .reference_generator import ReferenceGeneratorNode
from .vsic_controller import VSICControllerNode
from ..runtime.cycle import Cycle, CycleRecord
from ..runtime.gil_demand import GilDemand
from ..runtime.loop import RealtimeLoop

#: lockstep: while another thread of the suite has work (a parameter request is being
#: answered, the executor handled a callback within LOCKSTEP_BUSY_NS, or the outbox
#: publishes to readers), the cycle thread sleeps LOCKSTEP_YIELD_S after every
#: LOCKSTEP_YIELD_NS of running, so that thread gets the GIL (``runtime.gil_demand``)
LOCKSTEP_YIELD_NS = 2_000_000
LOCKSTEP_YIELD_S = 2e-4
LOCKSTEP_BUSY_NS = 10_000_000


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
        self.plant = (plant_factory or plant_node_class('sim'))(composed=True)
        self.ref = ReferenceGeneratorNode(composed=True)
        self.ctrl = VSICControllerNode(composed=True)
        self.nodes = (self.plant, self.ref, self.ctrl)
        for node in (self.ref, self.ctrl):       # this process knows its plant
            node.guard.set_layout(self.LAYOUT)
        #: the work of the other threads the lockstep cycle steps aside for
        self.demand = GilDemand()
        for node in self.nodes:
            node.params.busy = self.demand.working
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
        self.demand.mark()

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
        outbox, demand = self.outbox, self.demand
        try:
            while not self._stop.is_set():
                now = time.monotonic_ns()
                if now >= yield_at:
                    if not outbox.idle or demand.wanted(now, LOCKSTEP_BUSY_NS):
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
