"""The passivity-guard half of the controller and reference-generator nodes
(docs/architecture.md section 5): the ``GuardedNode`` mixin.

It ties together what the guard needs in a node: the decision
(``runtime.guard_decision.PassivityGuard``), the peer's parameters
(``guard_peers``), and the joint guarantee of the pair (``guard_joint``).
"""

from __future__ import annotations

from typing import Iterable

from ..config import SystemConfig
from ..runtime.guard_decision import RejectedChange, combined_config
from .diagnostics import OK, WARN
from .guard_joint import JointGuard, JointGuardClient, LocalJoint
from .guard_peers import LocalPeer, PeerParameters


class GuardedNode:
    """The passivity-guard half of the controller and reference-generator nodes (mixin).

    Each of the two nodes owns part of the coupled loop's parameters. The joint check is
    the controller's (``JointGuard``, role ``owner``); the reference generator reserves
    each guarded change with it before accepting it and confirms each applied set
    (``JointGuardClient``, role ``client``). Both also read the other's values from the
    other's GetParameters answers (``PeerParameters``) for the start-up check (under
    ``enforce`` a non-passive or uncheckable start refuses to output: ``startup_fault``)
    and the warning when a peer change makes the loop non-passive. The node sets
    ``self.params`` (``_setup_parameters``) and ``self.guard = PassivityGuard(tunable)``
    before calling ``_init_peer`` (``answering.AnsweringNode`` does).
    """

    #: how messages name the peer, e.g. "the reference generator's VE parameters"
    peer_what = "the peer's parameters"

    def params_ready(self) -> bool:
        return hasattr(self, 'params')

    def _init_peer(self, cfg: SystemConfig, peer_node: str, peer_names: Iterable[str],
                   role: str, peer_tunable: Iterable[str] = (),
                   share_names: Iterable[str] = (), composed: bool = False) -> str:
        """Start tracking the peer; returns its fully qualified name. ``role`` is 'owner'
        (``peer_tunable``: the peer's tunable names, for reasons) or 'client'
        (``share_names``: this node's names the owner checks). ``composed``: the peer
        lives in this process, ``attach_local_peer`` follows, and the joint check is the
        composed loop's single staging point (``LocalJoint``), not the protocol."""
        self.startup_fault = ''
        self._startup_checked = cfg.passivity_guard == 'off'
        if not peer_node.startswith('/'):
            peer_node = f'{self.get_namespace().rstrip("/")}/{peer_node}'
        self.share_names = tuple(share_names)
        self._peer_names = tuple(peer_names)
        if composed:
            self.joint = LocalJoint(self)
            self.peer = None
            return peer_node
        if role == 'owner':
            self.joint = JointGuard(self, peer_tunable)
        else:
            self.joint = JointGuardClient(self, peer_node)
            self.joint.confirm(self.joint.start_seq, self._shared(self.params.values),
                               cfg.passivity_guard)
        self.peer = PeerParameters(self, peer_node, peer_names, self._on_peer_change)
        return peer_node

    def _shared(self, flat: dict) -> dict:
        return {n: flat[n] for n in self.share_names}

    def attach_local_peer(self, peer_node):
        """Composed loop: the peer node is in this process; its values are read from its
        ParameterManager (accepted = what runs from the next shared cycle boundary), and
        the start-up check runs now."""
        self.peer = LocalPeer(peer_node, self._peer_names)
        self._on_peer_change(self.peer.values)

    def _peer_missing(self) -> str | None:
        """For the connection watch: what the guard still waits for (None = nothing)."""
        if self._startup_checked:
            return None
        status = self.peer.status() if self.peer is not None else 'peer not attached'
        return f'{self.peer_what} (passivity guard; {status})'

    def _check_change(self, cfg: SystemConfig, flat: dict, changed: frozenset,
                      guarded: Iterable[str]):
        """Raise RejectedChange if a change of ``guarded`` names is not allowed."""
        if not (changed & set(guarded)):
            return
        if isinstance(self.joint, LocalJoint):
            self._check_local(flat, changed)
            return
        if isinstance(self.joint, JointGuard):
            self.joint.check_own(cfg, flat, changed, self.peer_what)
            return
        mode = cfg.passivity_guard
        granted, reason, seq = self.joint.reserve(self._shared(flat), mode)
        if granted is None:
            reason = (f'passivity guard: the joint check is the controller\'s '
                      f'({self.joint.owner}) and it did not answer ({reason})')
            if mode == 'enforce':
                raise RejectedChange(reason + '; nothing changed')
            self.get_logger().warning(f'passivity_guard={mode}, accepted anyway: {reason}')
            return
        if not granted:
            raise RejectedChange(reason)
        self.params.tag = seq           # the accepted set is the one reserved as ``seq``

    def _check_local(self, flat: dict, changed: frozenset):
        """Composed loop: check ``flat`` with the peer's accepted set, under the strictest
        of the two nodes' modes (the caller holds the shared ``joint_lock``)."""
        mode = self.joint.mode(flat)
        if mode == 'off':
            return
        if getattr(self, 'peer', None) is None or not self.peer.known:
            if mode == 'enforce':
                raise RejectedChange(f'passivity guard: {self.peer_what} are not known yet, '
                                     'cannot check the change')
            return
        self.guard.check(combined_config(dict(flat, passivity_guard=mode), self.peer.values),
                         sorted(changed), self.get_logger())

    def _confirm_applied(self):
        """At a cycle boundary, after applying a staged set (client role)."""
        if isinstance(getattr(self, 'joint', None), JointGuardClient):
            v = self.params.values
            self.joint.confirm(self.params.applied_tag or self.joint.start_seq,
                               self._shared(v), v['passivity_guard'])

    def _on_peer_change(self, peer_values: dict):
        if isinstance(getattr(self, 'joint', None), JointGuard):
            self.joint.observe(peer_values)
        cfg = combined_config(self.params.accepted, peer_values)
        if cfg.passivity_guard == 'off':
            self._startup_checked = True
            return
        try:
            res = self.guard.evaluate(cfg)
        except Exception as exc:
            self.get_logger().error(f'passivity evaluation failed: {exc}')
            if not self._startup_checked and cfg.passivity_guard == 'enforce':
                self._startup_checked = True
                self.startup_fault = (f'start-up passivity check failed ({exc}); refusing '
                                      f'to output under passivity_guard=enforce')
            return
        if not self._startup_checked:
            self._startup_checked = True
            if not res.passive and cfg.passivity_guard == 'enforce':
                self.startup_fault = (f'start-up configuration is non-passive with '
                                      f'{self.peer_what} ({res.violated}; '
                                      f'{self.guard.shortage_text(cfg, res)}); refusing to '
                                      f'output under passivity_guard=enforce')
                self.get_logger().error(self.startup_fault)
        elif not res.passive:
            self.get_logger().warning(f'peer change made the loop non-passive: '
                                      f'{res.violated}')

    # -- diagnostics ----------------------------------------------------------------------
    def _guard_fields(self) -> dict:
        """The guard's entries of ``report``: mode, model, the last verdict, and whether
        the peer's parameters are known."""
        g = self.guard.verdict
        return {'passivity_guard': self.cfg.passivity_guard,
                'passivity_model': self.cfg.passivity_model,
                'passive': g['passive'], 'violated_bound': g['violated'],
                'passivity_margin': g['margin'],
                'passivity_shortage_nms_per_rad': g['shortage'],
                'passivity_dissipation': self.cfg.passivity_dissipation,
                'passivity_delay_samples': self.guard.delay_samples,
                'peer_parameters_known': bool(self.peer and self.peer.known)}

    def _passivity_status(self, values: dict) -> tuple[int, str, dict]:
        """The end of ``report``, nothing worse found: a warning if the last verdict was
        non-passive, else running."""
        g = self.guard.verdict
        if g['passive'] is False:
            return WARN, f'non-passive: {g["violated"]}', values
        return OK, 'running', values
