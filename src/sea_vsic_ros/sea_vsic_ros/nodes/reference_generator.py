"""``reference_generator``: the virtual environment (VE) as a ROS 2 node.

Subscribes ``plant/state``, publishes ``reference/torque``: tau_d(k) = Z_d applied to the
measured end-effector angle th_e(k), stamped with the state's stamp (both timing modes
answer every state at once; the controller decides what is late).

VE parameters (Kref = environment.stiffness, Bref = environment.damping, Mref =
environment.mass, wa = environment.cutoff, G_k = environment.filter_stiffness, and
environment.type) are tunable at run time; each guarded change is reserved with the
controller, which owns the joint passivity check of the pair
(``guard_joint.JointGuard``), before it is accepted, and the accepted set is applied at
the next cycle boundary through the core's bumpless ``reconfigure`` and then confirmed
to the controller.
"""

from __future__ import annotations

import time

from . import contract as c
from .. import param_schema as schema
from ..config import SystemConfig, peer_names
from .answering import AnsweringNode
from .core_adapter import build_reference, prepare_reference
from .diagnostics import ERROR
from .params import node_specs
from .timing import run_node

#: the controller's parameters the guard needs
PEER_NAMES = peer_names(c.REFERENCE_NODE, c.CONTROLLER_NODE)
#: the VE values the passivity guard searches (parameters.yaml: tunable)
TUNABLE = schema.tunable(c.REFERENCE_NODE)
#: this node's parameters the controller's joint check needs (its PEER_NAMES)
SHARED_NAMES = peer_names(c.CONTROLLER_NODE, c.REFERENCE_NODE)
#: the names whose change the guard checks (parameters.yaml: guarded)
GUARDED = schema.guarded(c.REFERENCE_NODE)


#: this node's declarations (parameters.yaml): ``specs(cfg=None)``, ``cfg`` the defaults
specs = node_specs(c.REFERENCE_NODE)


class ReferenceGeneratorNode(AnsweringNode):
    """The VE: answers state k with tau_d(k) (``compute``); each guarded change is
    reserved with the controller first (``guard_joint.JointGuardClient``)."""

    peer_what = "the controller's gains"

    def __init__(self, composed: bool = False, **kwargs):
        super().__init__(c.REFERENCE_NODE, composed, TUNABLE, specs(), **kwargs)
        v = self.params.values
        self.core = build_reference(self.cfg, v['bumpless_time_constant'])
        peer = self._init_peer(self.cfg, v['peer_node'], PEER_NAMES, 'client',
                               share_names=SHARED_NAMES, composed=composed)
        self._setup_loop_topics(c.REFERENCE_TOPIC, 'controller')
        self._setup_diagnostics(self.cfg.loop.period)
        self._watch_connection(self._missing)
        self.references = 0
        self.get_logger().info(
            f'{self.mode} VE {self.cfg.environment.type} at {self.cfg.loop.rate_hz:g} Hz, '
            f'guard={self.cfg.passivity_guard}/{self.cfg.passivity_model}, peer {peer}')

    def _validate(self, flat: dict, changed: frozenset):
        cfg = SystemConfig.from_flat(flat)
        # the dry run; the parsed set is what the cycle boundary takes (apply)
        self._dry_run(flat, prepare_reference, cfg, flat['bumpless_time_constant'], keep=cfg)
        if not self.params_ready():
            return
        self._check_change(cfg, flat, changed, GUARDED)

    def apply(self, staged: dict, stamp_ns: int):
        v = self.params.values
        cfg = self._prebuilt_for(v) or SystemConfig.from_flat(v)
        self.core.reconfigure(cfg.environment)
        self.cfg = cfg
        self._confirm_applied()
        self._applied(staged, stamp_ns)

    def _on_new_state(self, s: c.PlantState, t_in: int):
        self._apply_staged(s.stamp_ns)            # cycle boundary
        tau_d = self.compute(s)
        if tau_d is None:
            return
        self._last_msg = c.serialize_reference(s.stamp_ns, tau_d)   # CDR fast path
        self.pub.publish(self._last_msg)
        self.stats.latency((time.monotonic_ns() - t_in) * 1e-9)

    def compute(self, s: c.PlantState) -> float | None:
        """tau_d(k) for state k (None: refused, the reason counted)."""
        if self.startup_fault:
            self.refused += 1
            self.last_refusal = self.startup_fault
            return None
        if not self._startup_checked and self.cfg.passivity_guard == 'enforce':
            self.refused += 1
            self.last_refusal = 'waiting for the controller\'s parameters (guard)'
            return None
        tau_d = self.core.step(s.th_e)
        if not (tau_d == tau_d) or tau_d in (float('inf'), float('-inf')):
            self.faults += 1
            self.refused += 1
            self.last_refusal = 'non-finite tau_d'
            return None
        self.last_stamp_ns = s.stamp_ns
        self.references += 1
        return tau_d

    def report(self):
        values = self._answer_fields({
            'mode': self.mode, 'environment': self.cfg.environment.type,
            'references': self.references, 'duplicate_states': self.duplicates,
            'refused_outputs': self.refused,
            'faults': self.faults, 'applied_parameter_sets': self.applied_changes,
            **self._guard_fields()})
        if self.startup_fault:
            return ERROR, self.startup_fault, values
        return self._passivity_status(values)


def main(args=None):
    run_node(lambda: ReferenceGeneratorNode(), args)


if __name__ == '__main__':
    main()
