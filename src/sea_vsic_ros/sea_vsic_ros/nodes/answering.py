"""``AnsweringNode``: the shared base of the controller and the reference generator.

They are the two nodes of the guarded pair (``guard.GuardedNode``), and each answers
every plant state with one message stamped with the state's stamp. What they share
is here, once: their start (the guard, then the parameters, the model and the timing
mode), the loop output and the state input, the connection watch, the dry run of a
candidate parameter set and its swap at the cycle boundary, the same answer again to
a re-sent state, and their common diagnostics entries.
"""

from __future__ import annotations

import time
from typing import Callable, Iterable

from sensor_msgs.msg import JointState

from ..config import SystemConfig
from ..runtime import guard_worker
from ..runtime.guard_decision import PassivityGuard
from . import contract as c
from .guard import GuardedNode
from .loopnode import LoopNode
from .trust import signed_output, verified_input


class AnsweringNode(GuardedNode, LoopNode):
    """Base of the two nodes that answer each plant state. A subclass implements
    ``_validate``, ``_on_new_state`` and ``apply``, and calls ``_setup_loop_topics``
    after ``_init_peer``."""

    def __init__(self, name: str, composed: bool, tunable: Iterable[str], specs, **kwargs):
        """Node ``name``; ``composed=True``: hosted by the composed loop, which calls its
        ``compute`` each cycle (no loop node, no loop topic inputs; see
        ``nodes.composed``). Then the guard (``tunable``: the names whose passive range a
        reason names), the parameters (``specs``, checked by ``_validate``), the model
        ``cfg``, the timing ``mode`` and the answer counts."""
        super().__init__(name, **kwargs)
        self.composed = composed
        self.guard = PassivityGuard(tunable)
        self.peer = None
        self.refused = 0
        self.faults = 0
        self.duplicates = 0                # re-sent states, answered again
        self.last_stamp_ns = None          # of the state last answered
        self._last_msg = None              # that answer
        self.applied_changes = 0
        self.last_applied_stamp_ns = None
        self.last_refusal = ''
        self._setup_parameters(specs, self._validate)
        self.cfg = SystemConfig.from_flat(self.params.values)
        self.mode = self.cfg.loop.mode

    def _setup_loop_topics(self, output: str, reader: str):
        """The loop output ``pub`` on topic ``output`` (``reader``: the node that reads
        it) and, outside the composed loop, the state input ``_state_sub``, both on the
        hidden loop node (its own executor thread); under trust.authenticate: enforce
        the output is signed (nodes/trust.py)."""
        self._output = (output, reader)
        if not self.composed:
            self._create_loop_node()
        self.pub = self.loop.create_publisher(JointState, output,
                                              c.loop_qos(self.params.values['qos_depth']))
        self._state_sub = None
        if not self.composed:
            self.pub = signed_output(self, self.pub, output)
            self._state_sub = self._loop_input(c.STATE_TOPIC, self._on_state)

    def _loop_input(self, topic: str, callback: Callable[[bytes], None]):
        """A raw loop subscription: serialized CDR in, parsed by ``contract.parse_*_cdr``
        (the fast path); under trust.authenticate: enforce verified (nodes/trust.py)."""
        return self.loop.create_subscription(
            JointState, topic, verified_input(self, topic, callback),
            c.input_qos(self.mode, self.params.values['qos_depth']), raw=True)

    # -- the connection watch -------------------------------------------------------------
    def _missing(self) -> str | None:
        """For the connection watch (``_watch_connection``): what the node still waits
        for (None: nothing): a reader of its output, a writer of each input, the guard's
        view of the peer."""
        if self.composed:             # the composed loop calls the nodes directly
            return self._peer_missing() or getattr(self, 'also_missing', lambda: None)()
        if self.pub.get_subscription_count() < 1:
            return 'a subscriber of %s (%s)' % self._output
        if self._state_sub.get_publisher_count() < 1:
            return f'a publisher of {c.STATE_TOPIC}'
        return self._inputs_missing() or self._peer_missing()

    def _inputs_missing(self) -> str | None:
        """A further loop input without a writer (the subclass's), or None."""
        return None

    # -- parameter changes ----------------------------------------------------------------
    def _dry_run(self, flat: dict, build, *args, keep=None):
        """The dry run of candidate set ``flat``: ``build(*args)`` (a module-level
        function; milliseconds of numpy that would hold this process's GIL) in the guard
        worker at run time, here at start-up, before any loop runs. Its result (or
        ``keep``) is kept for the cycle boundary (``_prebuilt_for``), which then only
        swaps: building there would take milliseconds of a 1 ms cycle."""
        built = guard_worker.call(build, *args, local=not self.params_ready())
        kept = built if keep is None else keep
        self._prebuilt = [(dict(flat), kept)] + getattr(self, '_prebuilt', [])[:3]
        return built

    def _prebuilt_for(self, values: dict):
        """What the dry run of ``values`` kept (None: not among the last four)."""
        return next((b for f, b in getattr(self, '_prebuilt', []) if f == values), None)

    def _apply_staged(self, stamp_ns: int):
        """The cycle boundary: the change set accepted since the last one goes into
        force."""
        staged = self.params.take_staged()
        if staged:
            self.apply(staged, stamp_ns)

    def apply(self, staged: dict, stamp_ns: int):
        """Put an accepted change set in force at this cycle boundary (then
        ``_applied``)."""
        raise NotImplementedError

    def _applied(self, staged: dict, stamp_ns: int):
        """``staged`` is in force from the cycle of ``stamp_ns``: counted, and logged
        (through ``log_applied`` when the composed suite gives one)."""
        self.applied_changes += 1
        self.last_applied_stamp_ns = stamp_ns
        getattr(self, 'log_applied', self.get_logger().info)(
            f'applied at the cycle of stamp {stamp_ns * 1e-9:.9f} s: {staged}')

    # -- the loop ---------------------------------------------------------------------------
    def _on_state(self, data: bytes):
        """A raw ``plant/state`` message: a new state goes to ``_on_new_state``; a state
        answered already (lockstep re-sends one) gets the same answer again; a message
        that is not a state is counted as rejected."""
        t_in = time.monotonic_ns()
        s, why = c.parse_state_cdr(data)
        if s is None:
            self.rejected_msgs(c.STATE_TOPIC, why)
            return
        if s.stamp_ns == self.last_stamp_ns:      # a re-sent state: same answer again
            self.duplicates += 1
            if self._last_msg is not None:
                self.pub.publish(self._last_msg)
            return
        self.stats.tick(t_in)
        self._on_new_state(s, t_in)

    def _on_new_state(self, s: c.PlantState, t_in: int):
        raise NotImplementedError

    # -- diagnostics ------------------------------------------------------------------------
    def _answer_fields(self, values: dict) -> dict:
        """``values`` of ``report`` with the last refusal and the last applied change."""
        if self.last_refusal:
            values['last_refusal'] = self.last_refusal
        if self.last_applied_stamp_ns is not None:
            values['last_change_applied_at_stamp_ns'] = self.last_applied_stamp_ns
        return values
