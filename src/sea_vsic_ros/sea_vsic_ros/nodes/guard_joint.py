"""The joint guarantee of the controller + reference-generator pair: every pair of
parameter sets that can be in force at a cycle was found passive before either half
of it could land.

Over DDS it is a protocol between the two nodes: the controller owns the joint check
(``JointGuard``, services ``passivity_guard/reserve`` and ``passivity_guard/confirm``),
the reference generator reserves each guarded change with it and confirms each applied
set (``JointGuardClient``). In the composed loop it holds by construction
(``LocalJoint``). The decision itself is ``runtime.guard_decision``'s.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Iterable

from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..config import ConfigError, SystemConfig
from ..runtime.guard_decision import PassivityGuard, RejectedChange, combined_config
from .clients import call_service
from .guard_peers import parameter_value
from .trust import MessageAuth

#: the joint-check services the controller offers its peer (SetParametersAtomically)
RESERVE_SERVICE = 'passivity_guard/reserve'
CONFIRM_SERVICE = 'passivity_guard/confirm'
#: request entries that are not the peer's values: its sequence number and guard mode,
#: and its MAC under trust.authenticate: enforce (``trust.MessageAuth.request_mac``)
SEQ, MODE, MAC = 'joint.seq', 'passivity_guard', 'joint.mac'
_STRICTNESS = {'off': 0, 'warn': 1, 'enforce': 2}


def strictest(*modes) -> str:
    """The strictest of the guard modes given (None = not known, ignored)."""
    known = [m for m in modes if m in _STRICTNESS]
    return max(known, key=_STRICTNESS.__getitem__) if known else 'enforce'


def _frozen(values: dict) -> tuple:
    return tuple(sorted(values.items()))


def _request(values: dict, seq: int, mode: str, auth=None, service: str = ''):
    params = [Parameter(n, value=v).to_parameter_msg() for n, v in sorted(values.items())]
    params.append(Parameter(SEQ, value=int(seq)).to_parameter_msg())
    params.append(Parameter(MODE, value=str(mode)).to_parameter_msg())
    if auth is not None:
        mac = auth.request_mac(service, values, int(seq), str(mode))
        params.append(Parameter(MAC, value=mac).to_parameter_msg())
    return SetParametersAtomically.Request(parameters=params)


def _unpack(request, auth=None, service: str = '') -> tuple[dict, int, str | None]:
    """(values, seq, mode) of a request; under message authentication (``auth``) a
    request without this session's MAC gives values None (to drop, counted)."""
    values = {p.name: parameter_value(p.value) for p in request.parameters}
    seq = values.pop(SEQ, None)
    mode = values.pop(MODE, None)
    mac = values.pop(MAC, None)
    seq = int(seq) if isinstance(seq, int) else None
    if auth is not None and not auth.request_ok(service, values, seq, mode, mac):
        return None, seq, mode
    return values, seq, mode


class JointGuard:
    """The owner's half of the joint guarantee (the controller owns it).

    The loop runs with a PAIR of parameter sets: this node's (C) and the peer's (E, the
    reference generator's VE). Each node applies its own accepted set at its own cycle
    boundary, so during a change the set in force at a cycle may be the old or the new
    one. The owner therefore keeps every set that may be in force on either side:

    * its own: the applied set and the accepted (staged) one;
    * the peer's: the last set the peer *confirmed* in force (``passivity_guard/confirm``,
      sent by the peer after it applied a set at a cycle boundary; the GetParameters
      answer at start), plus every set the peer *reserved* since
      (``passivity_guard/reserve``, sent by the peer before it accepts a change).

    Every check runs here, on one executor, so the two sides' checks are serialized: a
    peer reservation is granted only if it is passive with both of this node's possible
    sets, and a change of this node only if it is passive with all the peer's possible
    sets. So every pair that can be in force at a cycle has been found passive BEFORE
    either half of it could land, whatever the order and timing of the two requests.

    The peer's values come only from the peer itself (its requests, its GetParameters
    answers), never from ``/parameter_events``. A set the peer confirms or shows without
    having reserved it (a peer on ``off`` that could not reach the owner, or one that
    does not follow the protocol) is checked as soon as it is seen; if it is non-passive
    with a set of this node under ``enforce``, ``fault`` is set and latched and the loop
    refuses to output (the plant's watchdog then takes the safe state: zero torque).

    The mode of a check is the strictest of the two nodes' ``passivity_guard``: the peer
    on ``off`` or ``warn`` cannot let a non-passive pair in while this node enforces.
    """

    def __init__(self, node, peer_tunable: Iterable[str]):
        self._node = node
        # reasons name the peer's parameter, judged at this node's layout
        self.reasons = PassivityGuard(peer_tunable, node.guard.layout)
        self.confirmed: dict | None = None
        self.confirmed_seq: int | None = None
        self.reserved: dict[int, dict] = {}
        self.observed: dict | None = None             # an unreserved set seen (GetParameters)
        self.seen: set[tuple] = set()
        self.peer_mode: str | None = None
        self.fault = ''
        self.reservations = 0
        self.refused_reservations = 0
        self.confirmations = 0
        self._verdicts: dict[tuple, tuple[bool, Any]] = {}
        self._auth = MessageAuth.of(node)             # trust.authenticate (None: off)
        self.unauthenticated = 0
        self._srv = [node.create_service(SetParametersAtomically, f'~/{RESERVE_SERVICE}',
                                         self._on_reserve),
                     node.create_service(SetParametersAtomically, f'~/{CONFIRM_SERVICE}',
                                         self._on_confirm)]

    # -- what may be in force -----------------------------------------------------------
    def own_sets(self) -> list[dict]:
        applied, accepted = self._node.params.values, self._node.params.accepted
        return [applied] if applied == accepted else [applied, accepted]

    def peer_sets(self) -> list[dict]:
        out: list[dict] = []
        for v in ([self.confirmed] + [v for s, v in sorted(self.reserved.items())]
                  + [self.observed]):
            if v is not None and v not in out:
                out.append(v)
        return out

    def mode(self, own: dict | None = None) -> str:
        own = own if own is not None else self._node.params.accepted
        return strictest(own.get('passivity_guard'), self.peer_mode)

    def verdict(self, own: dict, peer: dict):
        """(passive, result, cfg) of the pair, cached (the exact test is deterministic)."""
        cfg = combined_config(own, peer)
        key = _frozen(cfg.to_flat())
        hit = self._verdicts.get(key)
        if hit is None:
            res = self._node.guard.exact(cfg)
            hit = (bool(res.passive), res)
            if len(self._verdicts) > 4096:
                self._verdicts.clear()
            self._verdicts[key] = hit
        return hit[0], hit[1], cfg

    def _record(self, own: dict, peer: dict):
        """Diagnostics show the newest pair (this node's accepted set, the peer's newest)."""
        try:
            passive, res, cfg = self.verdict(own, peer)
        except Exception:  # noqa: BLE001 - reported by the check that used it
            return
        self._node.guard.record(cfg, res)

    def cached_non_passive(self, own: dict) -> str | None:
        """For the loop thread at a cycle boundary: a pair of ``own`` with a possible peer
        set that an earlier check found non-passive (cache look-up only, no evaluation)."""
        for peer in self.peer_sets():
            try:
                key = _frozen(combined_config(own, peer).to_flat())
            except ConfigError:
                continue
            hit = self._verdicts.get(key)
            if hit is not None and not hit[0]:
                return str(hit[1].violated)
        return None

    # -- this node's own change -----------------------------------------------------------
    def check_own(self, cfg: SystemConfig, flat: dict, changed: Iterable[str], what: str):
        """Raise RejectedChange if ``flat`` (this node's candidate) is not passive with every
        set the peer may have in force."""
        mode = self.mode(flat)
        if mode == 'off':
            return
        peers = self.peer_sets()
        if not peers:
            if mode == 'enforce':
                raise RejectedChange(f'passivity guard: {what} are not known yet, '
                                     'cannot check the change')
            return
        for peer in peers:
            try:
                passive, res, pcfg = self.verdict(flat, peer)
            except Exception as exc:
                if mode == 'enforce':
                    raise RejectedChange(f'passivity guard ({cfg.passivity_model} model): the '
                                         f'check failed: {type(exc).__name__}: {exc}') from exc
                continue
            if not passive:
                reason = self._node.guard.reason(pcfg, sorted(changed), res)
                if len(peers) > 1:
                    reason += (f' (against one of the {len(peers)} sets {what} may have '
                               'in force during its own change)')
                if mode == 'enforce':
                    raise RejectedChange(reason)
                self._node.get_logger().warning(
                    f'passivity_guard=warn, accepted anyway: {reason}')
                break
        self._record(flat, peers[-1])

    # -- the peer's requests --------------------------------------------------------------
    def _check_peer(self, values: dict, changed, mode: str) -> str | None:
        """The reason why ``values`` of the peer is not allowed with this node's possible
        sets, or None."""
        for i, own in enumerate(self.own_sets()):
            try:
                passive, res, cfg = self.verdict(own, values)
            except Exception as exc:
                return (f'passivity guard (owner {self._node.get_fully_qualified_name()}): '
                        f'the check failed: {type(exc).__name__}: {exc}')
            if not passive:
                reason = self.reasons.reason(cfg, changed, res)
                if i:
                    reason += ' (against the change the controller has accepted, not yet applied)'
                return reason
        return None

    def _changed(self, values: dict) -> list[str]:
        ref = self.peer_sets()[-1] if self.peer_sets() else {}
        return sorted(n for n in values if ref.get(n) != values[n]) or sorted(values)

    def _on_reserve(self, request, response):
        values, seq, peer_mode = _unpack(request, self._auth, RESERVE_SERVICE)
        if values is None:
            self.unauthenticated += 1
            response.result = SetParametersResult(
                successful=False, reason='unauthenticated reservation refused (no valid '
                'MAC of this session; trust.authenticate: enforce)')
            return response
        if peer_mode is not None:
            self.peer_mode = peer_mode
        mode = self.mode()
        reason = None if mode == 'off' else self._check_peer(values, self._changed(values),
                                                               mode)
        if reason is not None and mode == 'enforce':
            self.refused_reservations += 1
            response.result = SetParametersResult(successful=False, reason=reason)
            return response
        if reason is not None:
            self._node.get_logger().warning(f'passivity_guard=warn, peer change accepted '
                                            f'anyway: {reason}')
        if seq is not None:
            self.reserved[seq] = values
        self.seen.add(_frozen(values))
        self.reservations += 1
        self._record(self._node.params.accepted, values)
        response.result = SetParametersResult(successful=True, reason=reason or '')
        return response

    def _on_confirm(self, request, response):
        values, seq, peer_mode = _unpack(request, self._auth, CONFIRM_SERVICE)
        if values is None:      # not the peer's: dropped, counted (it trips nothing)
            self.unauthenticated += 1
            response.result = SetParametersResult(
                successful=False, reason='unauthenticated confirmation dropped (no valid '
                'MAC of this session; trust.authenticate: enforce)')
            return response
        response.result = SetParametersResult(successful=True)
        if seq is not None and self.confirmed_seq is not None and seq < self.confirmed_seq:
            return response          # a late duplicate of an older confirmation
        if peer_mode is not None:
            self.peer_mode = peer_mode
        # checked even when reserved: a confirmation from anyone else could have dropped
        # the reservation this set was checked under
        self._seen_in_force(values, 'confirmed in force', always=True)
        self.confirmed = values
        self.confirmed_seq = seq
        if seq is not None:
            for s in [s for s in self.reserved if s <= seq]:
                del self.reserved[s]
        self.confirmations += 1
        self._record(self._node.params.accepted, values)
        response.result = SetParametersResult(successful=True)
        return response

    def observe(self, values: dict):
        """A GetParameters answer of the peer (at start, and after a hint)."""
        if self.confirmed is None:
            self._seen_in_force(values, 'answered at start')
            self.confirmed = dict(values)
            return
        if _frozen(values) not in self.seen:
            self._seen_in_force(values, 'answered without having reserved it')
            self.observed = dict(values)

    def _seen_in_force(self, values: dict, how: str, always: bool = False):
        key = _frozen(values)
        if key in self.seen and not always:
            return
        self.seen.add(key)
        mode = self.mode()
        if mode != 'enforce' or self.fault:
            return
        reason = self._check_peer(values, sorted(values), mode)
        if reason is not None:
            self.trip(f'the peer {how} a set that is non-passive with this node\'s: {reason}')

    def trip(self, why: str):
        """Latch the joint fault: the loop refuses to output until restarted."""
        if self.fault:
            return
        self.fault = (f'joint passivity fault under passivity_guard=enforce, output stopped '
                      f'(latched; restart the suite): {why}')
        self._node.get_logger().error(self.fault)

    def report(self) -> dict:
        return {'joint_guard': 'owner', 'peer_sets_in_question': len(self.peer_sets()),
                'peer_reservations': self.reservations,
                'peer_reservations_refused': self.refused_reservations,
                'peer_confirmations': self.confirmations,
                'unauthenticated_guard_requests': self.unauthenticated,
                'joint_fault': self.fault or 'none'}


class JointGuardClient:
    """The peer's half (the reference generator): every guarded change is reserved with the
    owner before it is accepted, every applied set is confirmed to it after its cycle
    boundary. The blocking reserve call is made from the parameter callback's thread, so
    the clients live on their own hidden node (``_<name>_guard``: ``ros2 node list``
    shows only the suite's nodes) spun by their own thread."""

    def __init__(self, node, owner_fqn: str, confirm_period_s: float = 0.05):
        self.owner = owner_fqn
        self._node = Node(f'_{node.get_name()}_guard', namespace=node.get_namespace(),
                          context=node.context, start_parameter_services=False,
                          use_global_arguments=False)
        self._reserve = self._node.create_client(SetParametersAtomically,
                                                 f'{owner_fqn}/{RESERVE_SERVICE}')
        self._confirm = self._node.create_client(SetParametersAtomically,
                                                 f'{owner_fqn}/{CONFIRM_SERVICE}')
        self._auth = MessageAuth.of(node)            # signs the requests (None: off)
        self.seq = time.time_ns() // 1000            # a restarted peer's numbers are larger
        self.start_seq = self.seq
        self._pending = None                         # (seq, values, mode) to confirm
        self._inflight = None
        self._lock = threading.Lock()
        self.confirmed = 0
        self._node.create_timer(confirm_period_s, self._send_confirm)
        self._ex = SingleThreadedExecutor(context=node.context)
        self._ex.add_node(self._node)
        self._thread = threading.Thread(target=self._run, name='joint-guard', daemon=True)
        self._thread.start()

    def _run(self):
        while self._ex.context.ok():
            try:
                self._ex.spin_once(timeout_sec=0.1)
            except ExternalShutdownException:
                return
            except Exception:  # noqa: BLE001 - the context went away under us
                if not self._ex.context.ok():
                    return
                raise

    def reserve(self, values: dict, mode: str, timeout: float = 3.0):
        """(granted, reason, seq); granted is None when the owner did not answer."""
        if not self._reserve.service_is_ready():
            return None, f'{self._reserve.srv_name} is not available', None
        with self._lock:
            self.seq += 1
            seq = self.seq
        try:
            res = call_service(self._reserve, _request(values, seq, mode, self._auth,
                                                       RESERVE_SERVICE), timeout,
                               resend_after=0.5)
        except RuntimeError as exc:
            return None, str(exc), None
        return bool(res.result.successful), res.result.reason, seq

    def confirm(self, seq: int, values: dict, mode: str):
        """After a cycle boundary applied the set of ``seq``: tell the owner (sent on the
        client thread, again until answered)."""
        with self._lock:
            self._pending = (seq, dict(values), mode)

    def _send_confirm(self):
        if self._inflight is not None:
            fut, sent_at = self._inflight
            if not fut.done() and time.monotonic() - sent_at < 0.5:
                return
            if not fut.done():
                self._confirm.remove_pending_request(fut)
            self._inflight = None
        with self._lock:
            pending = self._pending
        if pending is None or not self._confirm.service_is_ready():
            return
        seq, values, mode = pending
        fut = self._confirm.call_async(_request(values, seq, mode, self._auth,
                                                CONFIRM_SERVICE))
        self._inflight = (fut, time.monotonic())

        def done(f, pending=pending):
            if f.result() is not None:
                with self._lock:
                    if self._pending is pending:
                        self._pending = None
                self.confirmed += 1
        fut.add_done_callback(done)




class LocalJoint:
    """The joint guarantee of the composed loop: met by construction, not by a protocol.

    Both nodes validate and commit under one lock (``ParameterManager.joint_lock``), each
    checks against the other's accepted set (``LocalPeer``), and the cycle takes both
    staged sets at one cycle boundary; so the pair that will run is the pair that was
    checked. This has the same face as ``JointGuard`` for the node code."""

    def __init__(self, node):
        self._node = node
        self.fault = ''

    def mode(self, own: dict | None = None) -> str:
        own = own if own is not None else self._node.params.accepted
        peer = getattr(self._node, 'peer', None)
        return strictest(own.get('passivity_guard'), getattr(peer, 'mode', None))

    def cached_non_passive(self, own: dict) -> str | None:
        return None            # the pair was checked under the shared lock before it landed

    def trip(self, why: str):
        if not self.fault:
            self.fault = (f'joint passivity fault under passivity_guard=enforce, output '
                          f'stopped (latched; restart the suite): {why}')
            self._node.get_logger().error(self.fault)

    def report(self) -> dict:
        return {'joint_guard': 'composed (one staging point)',
                'joint_fault': self.fault or 'none'}
