"""``plant_sim``: the simulated SEA brake pedal and its environment as a ROS 2 node.

Implements the plant side of the contract (``sea_vsic_ros.nodes.contract``): publishes
``plant/state`` (and ``/clock`` in lockstep), consumes ``controller/command``, serves
``plant/enable`` (SetBool), ``plant/estop`` (Trigger) and ``plant/impact`` (Trigger), and
publishes ``/diagnostics`` at 1 Hz. The physics is ``sea_plant_sim.model``;
this node only owns timing, messages, parameters and the safety logic: one idea, the
simulator as the plant node (its supervisor is ``sea_vsic_ros.runtime.supervisor``).

Timing (``loop.mode``, docs/architecture.md section 5)
-------------------------------------------------
lockstep: state k is stamped k*Ts; the plant integrates [t_k, t_k+1) only when the
    command stamped k arrives, then publishes state k+1. State k is re-sent every
    ``lockstep.resend`` s while unanswered (answers are idempotent per stamp). No answer
    within ``lockstep.timeout`` (``lockstep.start_timeout`` for the first state) -> safe
    state (latched) and an error; the node keeps serving and re-sending, never hangs.
realtime: a dedicated thread with absolute deadlines steps the plant every Ts with the
    latest command (zero-order hold), stamps state k with the system time of its
    deadline, and runs the command watchdog.

Safety
------
Watchdog (realtime): no valid command for ``watchdog.timeout`` s, or a command stamped
more than ``watchdog.timeout`` before the current sample -> safe state (zero torque in
torque mode, zero velocity in velocity mode), latched until ``plant/enable true``.
``plant/estop`` latches the safe state the same way; ``plant/enable false`` disables.
While disabled or latched every command is ignored (counted) and the safe command is
applied. Deflection |th_e - th_m| > ``safety.max_deflection`` also latches (the
controller has its own limit). The safe state is reported in ``plant/state``
(effort[0] = applied tau_m = 0 in torque mode) and in diagnostics.
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time

import rclpy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from sea_vsic_ros import param_schema as schema
from sea_vsic_ros.config import SystemConfig
from sea_vsic_ros.nodes import contract as c
from sea_vsic_ros.nodes.clocks import steady_timer
from sea_vsic_ros.nodes.diagnostics import ERROR, OK, WARN
from sea_vsic_ros.nodes.duplicate import PLANT_NODES, DuplicateWatch, two_streams
from sea_vsic_ros.nodes.loopnode import LoopNode, duplicate_names, wait_all_acked
from sea_vsic_ros.startup import StartupError
from sea_vsic_ros.nodes.params import ParamSpec, RejectedChange, schema_specs
from sea_vsic_ros.nodes.timing import run_node
from sea_vsic_ros.nodes.trust import guard_command_input, signed_output, verified_input
from sea_vsic_ros.runtime.loop import RealtimeLoop
from sea_vsic_ros.runtime.supervisor import PlantSupervisor, supervisor_limits

from .sim_adapter import build_simulator

#: how long a finished run (exit_when_done) waits for its readers' acknowledgements [s]
FINISH_ACK_TIMEOUT_S = 10.0

#: what may change at run time (parameters.yaml: tunable)
TUNABLE = schema.tunable(c.PLANT_NODE)


def specs(cfg: SystemConfig | None = None) -> list[ParamSpec]:
    """This node's declarations (parameters.yaml); ``cfg`` gives the model's defaults."""
    return schema_specs(c.PLANT_NODE, cfg.to_flat() if cfg else None)


def build_supervisor(sim, flat, *, lock=None, log_error=None) -> PlantSupervisor:
    """The plant-side supervisor of a plant with these flat parameters."""
    cfg = SystemConfig.from_flat(flat)
    return PlantSupervisor(sim, command_mode=cfg.command_mode, period_s=cfg.loop.period,
                           **schema.model_kwargs('PlantSupervisor', flat, required=True),
                           lock=lock, log_error=log_error)


class PlantSimNode(LoopNode):
    """``composed=True``: hosted by the composed loop (``sea_vsic_ros.nodes.composed``),
    which drives the cycle; the node then keeps its parameters, services, publishers
    and diagnostics, and has no command subscription and no loop of its own."""

    def __init__(self, composed: bool = False, **kwargs):
        super().__init__(c.PLANT_NODE, **kwargs)
        self.composed = composed
        self._setup_parameters(specs(), self._validate)
        v = self.params.values
        if v['record.path'] and not composed:
            raise StartupError(f'record.path {v["record.path"]!r}: in-process recording is '
                               'the composed suite\'s (sea_suite)', 'run bag_recorder beside '
                               'the three processes, or start the composed suite')
        self.cfg = SystemConfig.from_flat(v)
        self.mode = self.cfg.loop.mode
        self.command_mode = self.cfg.command_mode
        self.Ts = self.cfg.loop.period
        self.period_ns = c.period_ns(self.cfg.loop.rate_hz)
        self.sim = build_simulator(v)
        self.max_steps = int(v['max_steps'])

        self._lock = threading.RLock()
        self.supervisor = build_supervisor(self.sim, v, lock=self._lock,
                                           log_error=self.get_logger().error)
        self.duplicate_commands = 0
        self.commands = 0
        #: the computational delay each integration step ran with, measured: how many
        #: samples older than the step's own state k the applied command's stamp is
        #: (0: the answer to state k holds over [t_k, t_k+1)); {delay: steps}
        self.command_delays: collections.Counter = collections.Counter()
        self.impacts_pending = 0
        self.resends = 0
        self.finished = False
        self._t_start = None

        depth = v['qos_depth']
        if not composed:
            self._create_loop_node()   # loop topics on their own executor thread
        self.pub = self.loop.create_publisher(JointState, c.STATE_TOPIC, c.loop_qos(depth))
        self._clock_checked_ns, self._clock_readers = -10**18, 0
        self.clock_pub = self.loop.create_publisher(Clock, c.CLOCK_TOPIC, 10) \
            if self.mode == 'lockstep' else None
        # raw: serialized CDR in, parsed by contract.parse_command_cdr (the fast path); under
        # trust.authenticate: enforce signed out and verified in (nodes/trust.py)
        if not composed:
            self.pub = signed_output(self, self.pub, c.STATE_TOPIC)
        self._cmd_sub = None if composed else self.loop.create_subscription(
            JointState, c.COMMAND_TOPIC,
            verified_input(self, c.COMMAND_TOPIC, self._on_command),
            c.input_qos(self.mode, depth), raw=True)
        # (2 periods ahead: a real-time stamp is system time, a sender may stamp "now")
        self._cmd_gate = guard_command_input(self, 2 * self.period_ns,
                                             int(v['watchdog.timeout'] * 1e9))
        # a second plant or controller on this domain and namespace: safe state, says so
        DuplicateWatch(self, self._latch_duplicate, c.STATE_TOPIC, c.COMMAND_TOPIC, duplicate_names(PLANT_NODES),
                       duplicate_names([c.CONTROLLER_NODE]),
                       lambda: two_streams(self._cmd_gate))
        self.create_service(SetBool, c.ENABLE_SERVICE, self._on_enable)
        self.create_service(Trigger, c.ESTOP_SERVICE, self._on_estop)
        self.create_service(Trigger, c.IMPACT_SERVICE, self._on_impact)
        self.create_service(Trigger, c.START_SERVICE, self._on_start)
        self._start_requested = False
        self._setup_diagnostics(self.Ts)

        self.k = 0                       # index of the state last published
        self._state_sent_ns = None       # monotonic time state k was (first) sent
        self._last_send_ns = None
        self._last_cmd = None            # (stamp_ns, value, rx monotonic ns)
        self._state_msg = None
        self._sent_at: dict[int, int] = {}
        self._started = False
        self._connected_at = None
        self._watch_connection(self._missing)
        if composed:
            pass                         # the composed loop drives the cycle
        elif self.mode == 'lockstep':
            self._timer = steady_timer(self.loop, min(0.01, v['lockstep.resend'] / 2),
                                       self._lockstep_tick)
        else:
            self._rt = None
            self._start_timer = steady_timer(self, 0.02, self._maybe_start_realtime)
        self.get_logger().info(
            f'{self.mode} plant at {self.cfg.loop.rate_hz:g} Hz, {self.command_mode} '
            f'commands, K={self.cfg.plant.stiffness:g} n={self.cfg.plant.transmission_ratio:g}'
            f', coupling {v["coupling.type"]}, enabled={self.enabled}'
            + (' (composed)' if composed else ''))

    # the supervisor's state, under the names the node always had
    enabled = property(lambda self: self.supervisor.enabled)
    latched = property(lambda self: self.supervisor.latched)
    trips = property(lambda self: self.supervisor.trips)

    # -- parameters ---------------------------------------------------------------------
    def _validate(self, flat, changed):
        SystemConfig.from_flat(flat)
        if not hasattr(self, 'params'):
            build_simulator(flat)                # dry run at start-up
        bad = changed - set(TUNABLE)
        if hasattr(self, 'params') and bad:      # read-only ones are refused by rclpy
            raise RejectedChange(f'{sorted(bad)} cannot change at run time')
        if hasattr(self, 'params'):
            self._check_loosening(flat, changed)
            if 'record.path' in changed and flat['record.path'] and not self.composed:
                raise RejectedChange('record.path: in-process recording is the composed '
                                     "suite's (sea_suite); record with bag_recorder")

    #: the timeouts after which a dead controller's last torque leaves the pedal
    LOOSEN_ONLY_DISABLED = ('watchdog.timeout', 'lockstep.timeout')

    def _check_loosening(self, flat, changed):
        """A longer timeout keeps a dead controller's torque on the pedal longer: while
        the drive is enabled (and not latched) a timeout may only be shortened; raising
        one needs the operator step ``plant/enable false`` first."""
        old = self.params.accepted
        up = [f'{n} {old[n]:g} -> {flat[n]:g} s' for n in self.LOOSEN_ONLY_DISABLED
              if n in changed and flat[n] > old[n]]
        if up and self.enabled and not self.latched:
            raise RejectedChange(f'{", ".join(up)} refused while the drive is enabled: a '
                                 'longer timeout leaves torque on the pedal longer after its '
                                 'controller stops; disable the drive (plant/enable false) '
                                 'to raise it, or shorten it now')

    def _missing(self):
        need = self.params.values['lockstep.wait_subscribers'] if self.mode == 'lockstep' \
            else 0
        if self.composed:         # the controller and the generator read it directly
            need = max(0, need - 2)
        if self.pub.get_subscription_count() < need:
            return f'{need} subscribers of plant/state'
        if self._cmd_sub is not None and self._cmd_sub.get_publisher_count() < 1:
            return 'a publisher of controller/command'
        return None

    # -- safety -------------------------------------------------------------------------
    def _latch(self, reason: str):
        if self.supervisor.latch(reason) and self.mode == 'lockstep' \
                and self._state_msg is not None and not self.composed:
            self._mark_safe_state()

    def _latch_duplicate(self, reason: str):
        """Latch for a duplicate suite; a plant latched already (a watchdog trip the
        duplicate caused) names the duplicate instead: enabling does not help while it
        lasts."""
        self._latch(reason)
        with self._lock:
            if self.supervisor.latched and not self.supervisor.latched.startswith('duplicate'):
                self.supervisor.latched = f'{reason} (latched first: {self.supervisor.latched})'

    def _mark_safe_state(self):
        """Lockstep: the state re-sent while latched says so (effort = applied tau_m =
        0), as in real time, not only the diagnostics."""
        with self._lock:
            s = self._state_msg[0]
            if s.tau_m != 0.0:
                self._state_msg = (s, c.serialize_state(dataclasses.replace(s, tau_m=0.0)))

    def _on_enable(self, req, res):
        with self._lock:
            if req.data:
                res.message = self.supervisor.enable()
                self._last_cmd = None            # re-arm the watchdog on the next command
                cycle = getattr(self, 'cycle', None)
                if cycle is not None:
                    cycle.enabled()
                if self.mode == 'lockstep':
                    self._state_sent_ns = time.monotonic_ns()
            else:
                self.supervisor.disable()
                res.message = 'disabled: safe state'
        res.success = True
        self.get_logger().info(f'plant/enable {req.data}: {res.message}')
        return res

    def _on_estop(self, req, res):
        self._latch('estop')
        res.success = True
        # zero torque holds from the integration step after this stamp (one later if
        # that step was already running), as for plant/impact
        res.message = ('safe state latched (estop); plant/enable true to clear; '
                       f'stamp_ns={self._newest_stamp_ns()}')
        return res

    def _on_start(self, req, res):
        if self.mode != 'lockstep':
            res.success, res.message = False, 'plant/start is for lockstep mode'
        elif self._started:
            # the newest stamp: a client that does not read plant/state (an experiment
            # against the composed suite) follows sim time by asking again
            res.success = True
            res.message = f'already running; stamp_ns={self._newest_stamp_ns()}'
        else:
            self._start_requested = True
            res.success = True
            res.message = 'starting' if self.connected else \
                f'starting once connected (waiting for {self.waiting_for})'
        return res

    def _on_impact(self, req, res):
        with self._lock:   # (re-entrant) queued and stamp read in one step boundary
            self.impacts_pending += 1
            last = self._newest_stamp_ns()
        res.success = True
        # the stamp of the newest published state: the impact acts from the integration
        # step after it (one step later if that step was already running). A client
        # must take the impact time from here, not from the newest state it has itself
        # received: a subscriber's queue can run far behind a fast lockstep plant.
        res.message = f'impact queued for the next integration step; stamp_ns={last}'
        return res

    def _newest_stamp_ns(self) -> int:
        """Stamp of the newest published state (0 before the first): a plant service's
        answer carries it, so that a client knows from which step the action holds."""
        with self._lock:
            return self._state_msg[0].stamp_ns if self._state_msg is not None else 0

    # -- common step ----------------------------------------------------------------------
    def _measure(self, stamp_ns: int) -> c.PlantState:
        m = self.sim.measure()
        s = c.PlantState(stamp_ns, m.th_m, m.th_e, m.w_m, m.w_e, m.tau_m, m.tau_s)
        self.supervisor.check_deflection(m.th_m, m.th_e)
        return s

    def _integrate(self, value):
        """One integration step with the controller's command (the supervisor decides
        what is applied)."""
        self.step_plant(self.supervisor.command(value))

    def step_plant(self, applied: float):
        """One integration step with the applied command (queued impacts start here)."""
        with self._lock:
            if self.impacts_pending:
                self.impacts_pending -= 1
                v = self.params.values
                self.sim.impact(v['impact.torque'], v['impact.duration'])
            self.sim.step(applied)

    def configure_supervisor(self):
        """The supervisor's limits from the parameters in effect (cycle boundary)."""
        v = self.params.values
        self.supervisor.configure(**supervisor_limits(v))

    def _publish_state(self, s: c.PlantState):
        """Publish one state (the CDR bytes of contract.make_state: the fast path)."""
        if self._state_msg is None or self._state_msg[0] is not s:
            self._state_msg = (s, c.serialize_state(s))    # kept for lockstep re-sends
        now = time.monotonic_ns()
        if self.mode == 'realtime':
            self._sent_at[s.stamp_ns] = now
            if len(self._sent_at) > 256:
                for key in sorted(self._sent_at)[:-128]:
                    del self._sent_at[key]
        self._last_send_ns = now
        self.stats.tick(now)
        self.pub.publish(self._state_msg[1])
        if self.clock_pub is not None and self._clock_wanted(now):
            self.clock_pub.publish(Clock(clock=c.ns_to_stamp(s.stamp_ns)))

    def _clock_wanted(self, now_ns: int) -> bool:
        """Publish /clock only while somebody listens (re-asked every 0.1 s): with no
        reader the publish is ~10 % of the plant's time per lockstep step for nothing.
        A late joiner gets /clock from its next refresh on."""
        if now_ns - self._clock_checked_ns > 100_000_000:
            self._clock_checked_ns = now_ns
            self._clock_readers = self.clock_pub.get_subscription_count()
        return self._clock_readers > 0

    def _finish(self):
        self.finished = True
        dt = (time.monotonic_ns() - self._t_start) * 1e-9 if self._t_start else float('nan')
        self.get_logger().info(f'finished: {self.k} steps in {dt:.3f} s '
                               f'({self.k / dt if dt > 0 else float("nan"):.1f} steps/s)')
        if self.params.values['exit_when_done']:
            if getattr(self, '_rt', None) is not None:
                self._rt.stop(timeout=0.0)
            # a reliable writer's unacknowledged samples die with the context: an
            # observer (a recorder, a test's probe) that a busy machine left behind
            # would lose the run's last states
            if not wait_all_acked([self.pub], time.monotonic() + FINISH_ACK_TIMEOUT_S):
                self.get_logger().warning(
                    f'exiting with plant/state samples not acknowledged by every reader '
                    f'after {FINISH_ACK_TIMEOUT_S:g} s')
            rclpy.try_shutdown(context=self.context)

    # -- lockstep -----------------------------------------------------------------------
    def _lockstep_tick(self):
        self.params.take_staged()
        v = self.params.values
        now = time.monotonic_ns()
        if not self._started:
            if self.connected and self._connected_at is None:
                self._connected_at = now
            if self.connected and (self._start_requested or (
                    v['lockstep.autostart'] and
                    (now - self._connected_at) * 1e-9 >= v['lockstep.start_delay'])):
                self._started = True
                self._t_start = now
                self._state_sent_ns = now
                self._publish_state(self._measure(0))
            return
        if self.finished:
            return
        waited = (now - self._state_sent_ns) * 1e-9
        limit = v['lockstep.start_timeout'] if self.k == 0 and self.commands == 0 \
            else v['lockstep.timeout']
        if waited > limit and not self.latched:
            self._latch(f'lockstep: no command for state {self.k} (stamp '
                        f'{self.k * self.Ts:.6f} s) within {limit:g} s')
        if (now - self._last_send_ns) * 1e-9 > v['lockstep.resend']:
            self.resends += 1
            if self.latched:
                self._mark_safe_state()
            self._publish_state(self._state_msg[0])

    def _on_command(self, data: bytes):
        rx = time.monotonic_ns()
        cmd, why = c.parse_command_cdr(data, self.command_mode)
        if cmd is None:
            self.rejected_msgs(c.COMMAND_TOPIC, why)
            return
        if self._cmd_gate.refuse(cmd.stamp_ns, cmd.value, self._newest_stamp_ns()):
            return                                        # message trust (nodes/trust.py)
        if self.mode == 'realtime':
            sent = self._sent_at.get(cmd.stamp_ns)
            if sent is not None:
                self.stats.latency((rx - sent) * 1e-9)
            self._last_cmd = (cmd.stamp_ns, cmd.value, rx)
            self.commands += 1
            if self.latched or not self.enabled:
                self.supervisor.ignored()
            return
        if not self._started or self.finished:
            return
        if cmd.stamp_ns != c.step_stamp_ns(self.k, self.period_ns):
            self.duplicate_commands += 1                  # an answer to a re-sent state
            return
        self.commands += 1
        if self.latched or not self.enabled:
            self.supervisor.ignored()
        self.stats.latency((rx - self._last_send_ns) * 1e-9)
        if self.params.take_staged():                      # cycle boundary
            self.configure_supervisor()
        self.command_delays[0] += 1       # lockstep integrates only the answer to state k
        self._integrate(cmd.value)
        self.k += 1
        self._state_sent_ns = time.monotonic_ns()
        if self.max_steps and self.k >= self.max_steps:
            self._publish_state(self._measure(c.step_stamp_ns(self.k, self.period_ns)))
            self._finish()
            return
        self._publish_state(self._measure(c.step_stamp_ns(self.k, self.period_ns)))

    # -- realtime -------------------------------------------------------------------------
    def _maybe_start_realtime(self):
        if self._rt is not None:
            return
        self._start_timer.cancel()
        self._sys0 = time.time_ns()
        self._t_start = time.monotonic_ns()
        prio = int(self.params.values['rt_priority'])
        self._rt = RealtimeLoop(self.period_ns, self._rt_step, name='plant-rt',
                                on_error=self._rt_error, priority=prio + 1 if prio else 0,
                                spin_margin_ns=0 if prio else 150_000)
        self._rt.start()

    def _rt_error(self, exc):
        self.get_logger().fatal(f'real-time loop died: {exc!r}; safe state')
        self.supervisor.latch(f'real-time loop error: {exc!r}')

    def _rt_step(self, k: int, deadline_ns: int):
        if self.finished:
            return
        if self.params.take_staged():                      # cycle boundary
            self.configure_supervisor()
        now = time.monotonic_ns()
        last = self._last_cmd
        value = None
        if k > 0:
            if last is not None:
                stamp_age = (self._sys0 + (k - 1) * self.period_ns) - last[0]
                if self.supervisor.watchdog(now, last[2], stamp_age):
                    value = last[1]
                    self.command_delays[round(stamp_age / self.period_ns)] += 1
            self._integrate(value)
            self.missed = self._rt.missed
            self.stats.missed = self._rt.missed
        self.k = k
        self._publish_state(self._measure(self._sys0 + k * self.period_ns))
        if self.max_steps and k >= self.max_steps:
            self._finish()

    # -- diagnostics / shutdown -------------------------------------------------------------
    def report(self):
        values = {'mode': self.mode, 'command_mode': self.command_mode, 'step': self.k,
                  'commands': self.commands,
                  'duplicate_commands': self.duplicate_commands, 'resent_states': self.resends,
                  'finished': self.finished, 'composed': self.composed,
                  'command_delay_samples': ' '.join(
                      f'{d}:{n}' for d, n in sorted(self.command_delays.items()))}
        values.update(self.supervisor.report())
        extra = getattr(self, 'report_extra', None)     # the composed loop's own counts
        if extra is not None:
            values.update(extra())
        if self.latched:
            return ERROR, f'safe state: {self.latched}', values
        if not self.enabled:
            return WARN, 'disabled (safe state)', values
        return OK, 'running', values

    def stop_loops(self):
        if getattr(self, '_rt', None) is not None:
            self._rt.stop(timeout=0.5)
        with self._lock:
            self.sim.safe_state()

    def shutdown(self):
        if getattr(self, '_rt', None) is not None:
            self._rt.stop()
        with self._lock:
            self.sim.safe_state()
        self.get_logger().info('shutdown: safe state (zero torque / zero velocity)')
        self.write_stats()


def main(args=None):
    run_node(lambda: PlantSimNode(), args)


if __name__ == '__main__':
    main()
