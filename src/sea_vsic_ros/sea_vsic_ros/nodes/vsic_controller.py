"""``vsic_controller``: the VSIC loop as a ROS 2 node (thin shell over the core).

Subscribes ``plant/state`` and ``reference/torque``, publishes ``controller/command``
(docs/architecture.md section 3). Every state is answered with one command stamped with the
state's stamp:

* lockstep: the command for state k is computed once state k AND tau_d(k) are both in;
* realtime: each state is answered at once with the freshest tau_d (normally tau_d(k-1):
  both nodes receive state k at the same time); a tau_d older than one period is counted
  as *late*, gaps in the tau_d stamps as *lost*, and a tau_d older than
  ``input_timeout`` is *stale*: the controller then refuses to output (the plant's
  watchdog takes the safe state).

The controller refuses to output while its inputs are stale, when the core flags a fault
(non-finite result), or when the start-up configuration is non-passive under
``passivity_guard: enforce``, or after a joint fault (a non-passive pair seen in force).
Parameter changes are validated (model rules, limits, and the joint passivity check this
node owns: against every VE set the reference generator may have in force) and applied
together at the next cycle boundary through the core's bumpless ``reconfigure``. The
reference input passes the stamp rules of ``trust.StampGate``.

Thesis symbols: Pt = torque_controller.kp, It = torque_controller.ki, eta, wa/wc =
torque_controller.cutoff, Pm/Im = motion_controller.kp/ki, wc = velocity_filter.cutoff.
"""

from __future__ import annotations

import math
import time

from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from . import contract as c, monitor_adapter as mon
from .. import param_schema as schema
from ..config import SystemConfig, peer_names
from ..runtime import guard_worker
from ..runtime.guard_decision import combined_config
from .answering import AnsweringNode
from .core_adapter import (STRUCTURAL_CHANGE_BETWEEN_CYCLES, build_controller, controller_limits,
                           prepare_controller)
from .diagnostics import ERROR, WARN
from .params import RejectedChange, node_specs
from .timing import run_node
from .trust import PublisherWatch, StampGate

#: the gains the passivity guard searches (parameters.yaml: tunable)
TUNABLE = schema.tunable(c.CONTROLLER_NODE)
#: the names whose change the guard checks (parameters.yaml: guarded)
GUARDED = schema.guarded(c.CONTROLLER_NODE)
#: names whose change is a structural change of the controller: the guarded choices it
#: takes at run time (the controller types)
STRUCTURAL = tuple(n for n in GUARDED if schema.entry(n).choices
                   and not schema.entry(n).read_only_for(c.CONTROLLER_NODE))
#: the reference generator's parameters the joint check needs, and its tunable ones
PEER_NAMES = peer_names(c.CONTROLLER_NODE, c.REFERENCE_NODE)
PEER_TUNABLE = schema.tunable(c.REFERENCE_NODE)


#: this node's declarations (parameters.yaml): ``specs(cfg=None)``, ``cfg`` the defaults
specs = node_specs(c.CONTROLLER_NODE)


class VSICControllerNode(AnsweringNode):
    """The VSIC loop: answers state k with the command of state k and tau_d (``compute``;
    lockstep: tau_d(k), realtime: the freshest). It owns the joint passivity check of
    the pair (``guard_joint.JointGuard``) and the run-time monitor's topic and reset
    service."""

    peer_what = "the reference generator's VE parameters"

    def __init__(self, composed: bool = False, **kwargs):
        super().__init__(c.CONTROLLER_NODE, composed, TUNABLE, specs(), **kwargs)
        v = self.params.values
        self.command_mode = self.cfg.command_mode
        self.period_ns = c.period_ns(self.cfg.loop.rate_hz)
        self.core = mon.wrap_controller(build_controller(self.cfg, controller_limits(v)), v)
        peer = self._init_peer(self.cfg, v['peer_node'], PEER_NAMES, 'owner',
                               peer_tunable=PEER_TUNABLE, composed=composed)
        self._setup_loop_topics(c.COMMAND_TOPIC, 'plant')
        if not composed:
            self._ref_sub = self._loop_input(c.REFERENCE_TOPIC, self._on_reference)
        self._setup_monitor(v['qos_depth'])
        self._newest_state_ns: int | None = None
        self._last_ref_rx = 0
        if not composed:
            # message trust: stamp rules on the reference stream, and who publishes it
            # (lockstep: tau_d(k) may come just before state k; realtime: within the input
            # timeout either way; lockstep needs no age bound, an old stamp is never asked
            # for). The composed loop has no such topic input: the reference is a call.
            two = 2 * self.period_ns
            timeout_ns = max(two, int(v['input_timeout'] * 1e9))
            self._ref_gate = StampGate(c.REFERENCE_TOPIC,
                                       timeout_ns if self.mode == 'realtime' else two,
                                       timeout_ns if self.mode == 'realtime' else None,
                                       self.rejected_msgs)
            PublisherWatch(self, {c.REFERENCE_TOPIC: (peer.rsplit('/', 1)[-1],),
                                  c.STATE_TOPIC: (c.PLANT_NODE, 'ethercat_bridge')})
        self._setup_diagnostics(self.cfg.loop.period)
        self._watch_connection(self._missing)
        self._refs: dict[int, float] = {}
        self._pending_state: c.PlantState | None = None
        self._last_ref: tuple[int, float] | None = None
        self.late_refs = 0
        self.lost_refs = 0
        self.stale = 0
        self.saturated = 0
        self.commands = 0
        # the extremes of the tau_d [Nm] the commands were computed with: what the loop
        # was asked to render at worst (an operator's check of the VE; a forged reference
        # that got in shows here, whatever the machine's load does to saturation counts)
        self.tau_d_min = math.inf
        self.tau_d_max = -math.inf
        self.get_logger().info(
            f'{self.mode} {self.command_mode}-mode VSIC: C_t={self.cfg.torque_controller.type} '
            f'C_m={self.cfg.motion_controller.type} at {self.cfg.loop.rate_hz:g} Hz, '
            f'guard={self.cfg.passivity_guard}/{self.cfg.passivity_model}, peer {peer}')

    # -- parameters ---------------------------------------------------------------------
    def _validate(self, flat: dict, changed: frozenset):
        cfg = SystemConfig.from_flat(flat)            # model rules (ConfigError)
        # the dry run: discretisation checks; apply swaps in what it built
        self._dry_run(flat, prepare_controller, cfg, controller_limits(flat))
        mon.monitor_params(flat)                      # monitor settings (ConfigError)
        if not self.params_ready():
            return                                    # start-up: checked once peer is known
        if changed & set(STRUCTURAL) and not self._structural_allowed():
            raise RejectedChange('structural change refused: ' + ', '.join(
                sorted(changed & set(STRUCTURAL))) + ' can only be changed by a restart')
        self._check_change(cfg, flat, changed, GUARDED)

    def _structural_allowed(self) -> bool:
        return STRUCTURAL_CHANGE_BETWEEN_CYCLES

    def _inputs_missing(self) -> str | None:
        if self._ref_sub.get_publisher_count() < 1:
            return f'a publisher of {c.REFERENCE_TOPIC}'
        return None

    def apply(self, staged: dict, stamp_ns: int):
        v = self.params.values
        built = self._prebuilt_for(v)
        if built is not None:
            cfg = built[0]
            self.core.reconfigure(cfg, built[2], built=built)
        else:
            cfg = SystemConfig.from_flat(v)
            self.core.reconfigure(cfg, controller_limits(v))
        if mon.MONITOR_NAMES.intersection(staged):
            self.core.monitor.reconfigure(mon.monitor_params(v))
            self._monitor_decimation = v['passivity_observer.publish_decimation']
        self.cfg = cfg
        if self.joint.mode(v) == 'enforce':     # a pair an earlier check found non-passive
            bad = self.joint.cached_non_passive(v)
            if bad is not None:
                self.joint.trip(f'the set applied at stamp {stamp_ns} is non-passive with '
                                f'a set the reference generator may have in force ({bad})')
        self._applied(staged, stamp_ns)

    # -- loop ---------------------------------------------------------------------------
    def _on_reference(self, data: bytes):
        ref, why = c.parse_reference_cdr(data)
        if ref is None:
            self.rejected_msgs(c.REFERENCE_TOPIC, why)
            return
        stamp, tau_d = ref
        if self._ref_gate.refuse(stamp, tau_d, self._newest_state_ns):
            return                                 # counted in rejected_messages
        if self._last_ref is not None and stamp > self._last_ref[0] + 1.5 * self.period_ns:
            self.lost_refs += int(round((stamp - self._last_ref[0]) / self.period_ns)) - 1
        if self._last_ref is None or stamp >= self._last_ref[0]:
            self._last_ref = ref
            self._last_ref_rx = time.monotonic_ns()
        if self.mode == 'lockstep':
            if self.last_stamp_ns is not None and stamp <= self.last_stamp_ns:
                return                            # answer to a re-sent state: done already
            self._refs.setdefault(stamp, tau_d)      # the first answer for a stamp counts
            s = self._pending_state
            if s is not None and s.stamp_ns == stamp:
                self._pending_state = None
                del self._refs[stamp]
                self._answer(s, tau_d)
            if len(self._refs) > 64:
                for k in sorted(self._refs)[:-32]:
                    del self._refs[k]

    def _on_new_state(self, s: c.PlantState, t_in: int):
        if self._newest_state_ns is None or s.stamp_ns > self._newest_state_ns:
            self._newest_state_ns = s.stamp_ns
        if self.mode == 'lockstep':
            tau_d = self._refs.pop(s.stamp_ns, None)
            if tau_d is None:
                if self._pending_state is not None and \
                        self._pending_state.stamp_ns != s.stamp_ns:   # never got its tau_d
                    self.lost_refs += 1
                self._pending_state = s
                return
            self._answer(s, tau_d, t_in)
            return
        # realtime: freshest tau_d
        if self._last_ref is None:
            self._refuse('no reference received yet')
            return
        ref_stamp, tau_d = self._last_ref
        timeout = self.params.values['input_timeout']
        if ref_stamp > s.stamp_ns + self._ref_gate.ahead_ns:   # admitted before any state
            self._last_ref = None
            self.rejected_msgs(c.REFERENCE_TOPIC, 'stamp after the plant state it should '
                                                  'answer (from the future)')
            self._refuse('reference from the future dropped')
            return
        if ref_stamp < s.stamp_ns - self.period_ns:   # tau_d(k-1) is the normal case
            self.late_refs += 1
            if (s.stamp_ns - ref_stamp) * 1e-9 > timeout:
                self.stale += 1
                self._refuse(f'reference stale by {(s.stamp_ns - ref_stamp) * 1e-6:.3f} ms')
                return
        # staleness by arrival time too: a stamp that looks fresh but came long ago (the
        # generator stopped; or the stamp was not the generator's) does not count
        if (t_in - self._last_ref_rx) * 1e-9 > timeout + self.period_ns * 1e-9:
            self.stale += 1
            self._refuse(f'reference received {(t_in - self._last_ref_rx) * 1e-6:.3f} ms ago')
            return
        self._answer(s, tau_d, t_in)

    def _refuse(self, why: str):
        self.refused += 1
        self.last_refusal = why

    def _answer(self, s: c.PlantState, tau_d: float, t_in: int | None = None):
        self._apply_staged(s.stamp_ns)                    # cycle boundary
        command = self.compute(s, tau_d)
        if command is None:
            return
        self._last_msg = c.serialize_command(                 # CDR fast path
            c.Command(s.stamp_ns, self.command_mode, command))
        self.pub.publish(self._last_msg)
        if t_in is not None:
            self.stats.latency((time.monotonic_ns() - t_in) * 1e-9)

    def compute(self, s: c.PlantState, tau_d: float) -> float | None:
        """The command for state k (None: refused, the reason counted)."""
        if self.startup_fault:
            self._refuse(self.startup_fault)
            return None
        if self.joint.fault:
            self._refuse(self.joint.fault)
            return None
        if not self._startup_checked and self.cfg.passivity_guard == 'enforce':
            self._refuse('waiting for the reference generator\'s parameters (guard)')
            return None
        out = self.core.step(s.th_m, s.th_e, tau_d)
        if self.core.monitor.active:
            self._monitor_cycle(s.stamp_ns)
        if out.fault:
            self.faults += 1
            self._refuse(f'core fault: {out.fault}')
            return None
        if out.saturated:
            self.saturated += 1
        if tau_d < self.tau_d_min:
            self.tau_d_min = tau_d
        if tau_d > self.tau_d_max:
            self.tau_d_max = tau_d
        self.commands += 1
        self.last_stamp_ns = s.stamp_ns
        return out.command

    # -- run-time monitor (core.monitor) ----------------------------------------------
    def _setup_monitor(self, depth: int):
        self._monitor_pub = self.loop.create_publisher(JointState, mon.MONITOR_TOPIC,
                                                       c.loop_qos(depth))
        self._monitor_decimation = self.params.values['passivity_observer.publish_decimation']
        self._monitor_published_k = -1
        self._monitor_reset = False
        self._monitor_events = 0
        self._monitor_event_stamp_ns = None
        self._monitor_pred = mon.predicted(None)
        self._monitor_pred_key = None
        self.create_service(Trigger, mon.RESET_SERVICE, self._on_monitor_reset)

    def _on_monitor_reset(self, request, response):
        self._monitor_reset = True           # applied by the loop at the next cycle
        response.success = True
        response.message = 'observer energy back to passivity_observer.initial_energy ' \
                           'and the passivity controller\'s floor to 0 ' \
                           'at the next cycle; oscillation latch cleared'
        return response

    def _monitor_cycle(self, stamp_ns: int):
        m = self.core.monitor
        if self._monitor_reset:
            self._monitor_reset = False
            m.reset()                        # never clears the core's own latch
        ev = m.observer.events
        if ev != self._monitor_events:
            self._monitor_events = ev
            self._monitor_event_stamp_ns = stamp_ns
        if m.k % self._monitor_decimation == 0 and m.k != self._monitor_published_k:
            # once per observed sample: a cycle that observed nothing (a refused,
            # non-finite sample) does not publish the same sample again
            self._monitor_published_k = m.k
            self._monitor_pub.publish(
                mon.monitor_message(stamp_ns, m.snapshot(), self._monitor_pred))

    def _update_prediction(self):
        # analysis.rendered of the parameters in force, off the loop thread (diagnostics)
        peer = self.peer.values if self.peer is not None and self.peer.known else None
        key = (tuple(sorted(self.params.values.items(), key=lambda kv: kv[0])),
               None if peer is None else tuple(sorted(peer.items())))
        if key != self._monitor_pred_key:
            self._monitor_pred_key = key
            self._monitor_pred = mon.predicted(
                None if peer is None else combined_config(self.params.values, peer))

    def report(self):
        values = {
            'mode': self.mode, 'command_mode': self.command_mode,
            'torque_controller': self.cfg.torque_controller.type,
            'motion_controller': self.cfg.motion_controller.type,
            'commands': self.commands, 'duplicate_states': self.duplicates,
            'refused_outputs': self.refused,
            'stale_inputs': self.stale, 'late_references': self.late_refs,
            'lost_references': self.lost_refs, 'core_faults': self.faults,
            'saturated_cycles': self.saturated, 'applied_parameter_sets': self.applied_changes,
            **self._guard_fields(),
        }
        if self.commands:
            values['reference_torque_min'] = self.tau_d_min
            values['reference_torque_max'] = self.tau_d_max
        m = self.core.monitor
        if m.active:
            self._update_prediction()
        values.update(mon.diagnostics(m, self._monitor_pred, self._monitor_event_stamp_ns))
        values.update(self.joint.report())
        values['guard_worker_checks'] = guard_worker.stats['checks']
        values['guard_worker_ms_total'] = 1e3 * guard_worker.stats['seconds']
        if guard_worker.stats['pid'] is not None:
            values['guard_worker_pid'] = guard_worker.stats['pid']
        self._answer_fields(values)
        if self.startup_fault:
            return ERROR, self.startup_fault, values
        if self.joint.fault:
            return ERROR, self.joint.fault, values
        if m.latched:
            return ERROR, m.latched, values
        if self.stale or self.lost_refs or self.faults:
            return WARN, 'stale/lost references or faults', values
        if m.active and (m.oscillation.alarm or m.observer.energy < 0.0):
            return WARN, ('oscillation detected' if m.oscillation.alarm else
                          'energy generated at the human port (observer E < 0)'), values
        return self._passivity_status(values)


def main(args=None):
    run_node(lambda: VSICControllerNode(), args)


if __name__ == '__main__':
    main()
