"""Passivity guard and peer-parameter tracking (docs/architecture.md section 4).

The combined closed loop depends on the controller's parameters (C_t, C_m, F, plant)
AND the reference generator's (Z_d). Each of the two nodes therefore tracks the other's
parameters: a GetParameters call when the peer appears, then the standard
``/parameter_events`` stream. The guard evaluates the analysis library's exact
(necessary-and-sufficient) test on the combined ``SystemConfig`` -- continuous by default,
with ``passivity_model: sampled`` also the sampled loop that runs (``loop.rate_hz``, the
layout's computational delay) against the declared ``passivity_dissipation``.

No passivity math lives here: ``sea_vsic_ros.analysis`` owns it.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any, Callable, Iterable

from rcl_interfaces.msg import ParameterEvent, ParameterType, SetParametersResult
from rcl_interfaces.srv import GetParameters, SetParametersAtomically
from rclpy.qos import qos_profile_parameter_events

from ..config import ConfigError, SystemConfig
from . import guard_worker
from .params import RejectedChange


def parameter_value(pv) -> Any:
    """rcl_interfaces/ParameterValue -> Python value (None if not set)."""
    t = pv.type
    if t == ParameterType.PARAMETER_DOUBLE:
        return pv.double_value
    if t == ParameterType.PARAMETER_INTEGER:
        return pv.integer_value
    if t == ParameterType.PARAMETER_BOOL:
        return pv.bool_value
    if t == ParameterType.PARAMETER_STRING:
        return pv.string_value
    return None


class PeerParameters:
    """The peer node's values of ``names``, always from the peer's own GetParameters answer.

    ``values`` is None until the first complete answer. A ``/parameter_events`` message
    naming the peer and one of ``names`` is only a hint that the values may have changed:
    it makes this ask the peer again, and the values change only when the peer answers.
    Anyone can publish on ``/parameter_events``, so a forged event must not move the
    guard's view of the peer. ``on_change`` is called (on the executor) whenever an answer
    brings values different from the last ones.

    A request without an answer after ``request_timeout_s`` is withdrawn and sent again:
    DDS can lose a service reply when the server's reply writer has not yet matched the
    client's reply reader (ros2/ros2#1253), and a lost reply would otherwise leave the
    node waiting for its peer for ever. GetParameters is idempotent, so a late answer to
    a withdrawn request is harmless (rclpy drops it).
    """

    def __init__(self, node, peer_fqn: str, names: Iterable[str],
                 on_change: Callable[[dict], None] | None = None, retry_s: float = 0.2,
                 request_timeout_s: float = 1.0):
        self._node = node
        self.peer = peer_fqn
        self.names = tuple(names)
        self.values: dict[str, Any] | None = None
        self.requests = 0            # GetParameters requests sent
        self.unanswered = 0          # of them withdrawn after request_timeout_s
        self.events = 0              # /parameter_events hints about the peer
        self.request_timeout_s = float(request_timeout_s)
        self._on_change = on_change
        self._stale = True           # ask (again): no answer yet, or a hint came since
        self._events_at_send = 0
        self._future = None
        self._sent_at = 0.0
        self._client = node.create_client(GetParameters, f'{peer_fqn}/get_parameters')
        self._sub = node.create_subscription(ParameterEvent, '/parameter_events',
                                             self._on_event, qos_profile_parameter_events)
        from .clocks import steady_timer   # must run before /clock moves
        self._timer = steady_timer(node, retry_s, self._poll)

    @property
    def known(self) -> bool:
        return self.values is not None

    def status(self) -> str:
        """Where the start-up query stands, for the 'waiting for ...' log line."""
        if self.values is not None:
            return 'known'
        if self.requests == 0:
            return f'{self._client.srv_name} not discovered yet'
        if self.unanswered:
            return (f'{self.unanswered} of {self.requests} requests to '
                    f'{self._client.srv_name} unanswered, re-sent')
        return f'asked {self._client.srv_name}'

    def _poll(self):
        if not self._stale:
            self._timer.cancel()
            return
        if self._future is not None and not self._future.done():
            if time.monotonic() - self._sent_at < self.request_timeout_s:
                return
            self._client.remove_pending_request(self._future)
            self._future = None
            self.unanswered += 1
            self._node.get_logger().warning(
                f'no answer from {self._client.srv_name} in {self.request_timeout_s:g} s '
                f'(request {self.requests}); asking again')
        if not self._client.service_is_ready():
            return
        self._events_at_send = self.events
        self._future = self._client.call_async(GetParameters.Request(names=list(self.names)))
        self._sent_at = time.monotonic()
        self.requests += 1
        self._future.add_done_callback(self._on_response)

    def _on_response(self, future):
        try:
            res = future.result()
        except Exception:  # pragma: no cover - retried by the timer
            return
        if res is None or len(res.values) != len(self.names):
            return
        values = {n: parameter_value(v) for n, v in zip(self.names, res.values)}
        if any(v is None for v in values.values()):
            return  # peer not fully declared yet; retry
        self._future = None
        if self.events == self._events_at_send:
            self._stale = False          # nothing hinted at a change since we asked
            self._timer.cancel()
        changed = values != self.values
        self.values = values
        if changed and self._on_change:
            self._on_change(dict(values))

    def _on_event(self, msg: ParameterEvent):
        if msg.node != self.peer:
            return
        if not any(p.name in self.names for p in
                   list(msg.new_parameters) + list(msg.changed_parameters)):
            return
        self.events += 1
        if not self._stale:
            self._stale = True
            self._timer.reset()


def _analysis():
    from .. import analysis  # the issue-3 library
    return analysis


def _fmt(x) -> str:
    if x is None or (isinstance(x, float) and math.isinf(x)):
        return 'unbounded'
    return f'{x:.6g}'


def fmt_inward(x, toward: str) -> str:
    """``x`` to 6 significant digits, rounded toward the inside of a passive range:
    ``toward='down'`` for an upper bound, ``'up'`` for a lower one. Rounding to nearest
    can step outside (an upper bound 263.48293 printed 263.483 is itself non-passive);
    the printed value must be one an operator can set."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return 'unbounded'
    x = float(x)
    if x == 0.0:
        return '0'
    text = f'{x:.6g}'
    v = float(text)
    if (toward == 'down' and v <= x) or (toward == 'up' and v >= x):
        return text
    step = 10.0 ** (math.floor(math.log10(abs(x))) - 5)
    v = (math.floor(x / step) if toward == 'down' else math.ceil(x / step)) * step
    for _ in range(3):          # the product can land a hair outside: step once more
        text = f'{v:.6g}'
        if (toward == 'down' and float(text) <= x) or (toward == 'up' and float(text) >= x):
            return text
        v += -step if toward == 'down' else step
    return text


class PassivityGuard:
    """``check(flat, changed)`` raises RejectedChange under ``enforce`` for a change that
    makes the combined loop non-passive; ``verdict`` holds the last evaluation.

    ``layout`` names the loop that runs (``analysis.sampled.LAYOUT_DELAY_SAMPLES``:
    composed, suite, ethercat, or any when this process cannot tell its plant): the
    sampled model judges the loop at ``loop.rate_hz`` with that layout's computational
    delay. Every verdict and reason carries the sampled shortage of passivity
    ``-min Re Z1`` [Nms/rad] next to the margin, and the declared
    ``passivity_dissipation`` it is compared with.

    The reason names the violated bound and the passive range of the first changed
    tunable parameter, e.g. ``passivity guard (continuous): environment.stiffness=900
    violates <bound>; largest passive value of environment.stiffness is 410.2 (passive
    range [0, 410.2] with the other parameters fixed)``.
    """

    def __init__(self, tunable: Iterable[str], layout: str = 'any'):
        self.tunable = tuple(tunable)
        self.layout = layout
        self.delay_samples = _analysis().layout_delay(layout)
        self.verdict: dict[str, Any] = {'passive': None, 'violated': None, 'margin': None,
                                        'model': None, 'shortage': None,
                                        'dissipation': None, 'delay_samples': None}

    def set_layout(self, layout: str):
        """The layout that runs (the composed hosts know theirs; before the first check)."""
        self.delay_samples = _analysis().layout_delay(layout)
        self.layout = layout

    def exact(self, cfg: SystemConfig):
        """The exact test of ``cfg`` (nothing recorded), with the sampled shortage."""
        return _analysis().check_passivity(cfg, model=cfg.passivity_model,
                                           delay_samples=self.delay_samples,
                                           with_shortage=True)

    def _verdict_of(self, cfg: SystemConfig, res) -> dict:
        return {'passive': bool(res.passive), 'violated': res.violated,
                'margin': float(res.margin), 'model': cfg.passivity_model,
                'shortage': None if res.shortage is None else float(res.shortage),
                'dissipation': float(cfg.passivity_dissipation),
                'delay_samples': self.delay_samples}

    def record(self, cfg: SystemConfig, res):
        self.verdict = self._verdict_of(cfg, res)

    def evaluate(self, cfg: SystemConfig):
        res = self.exact(cfg)
        self.verdict = self._verdict_of(cfg, res)
        return res

    def check(self, cfg: SystemConfig, changed: Iterable[str], logger=None):
        """Evaluate ``cfg``; raise RejectedChange if enforced and not passive."""
        mode = cfg.passivity_guard
        if mode == 'off':
            self.verdict = dict(self.verdict, passive=None, violated=None, margin=None,
                                model=cfg.passivity_model, shortage=None)
            return
        try:
            passive, reason = self._decide(cfg, changed)
        except Exception as exc:        # the analysis could not decide: never guess
            reason = (f'passivity guard ({self.describe(cfg)}): the check failed: '
                      f'{type(exc).__name__}: {exc}')
            if mode == 'enforce':
                raise RejectedChange(reason) from exc
            if logger is not None:
                logger.warning(f'passivity_guard=warn, accepted anyway: {reason}')
            return
        if passive:
            return
        if mode == 'enforce':
            raise RejectedChange(reason)
        if logger is not None:
            logger.warning(f'passivity_guard=warn, accepted anyway: {reason}')

    def _decide(self, cfg: SystemConfig, changed: Iterable[str]) -> tuple[bool, str | None]:
        """(passive, reason if not): in the guard worker process (``guard_worker``), so
        the 10-150 ms exact test never holds the loop's GIL; in this process when the
        worker is off (``SEA_VSIC_GUARD_WORKER=0``, and inside the worker)."""
        if guard_worker.enabled():
            self.verdict, passive, reason = guard_worker.decide(cfg, changed, self.tunable,
                                                                self.layout)
            return passive, reason
        res = self.evaluate(cfg)
        return bool(res.passive), (None if res.passive else self.reason(cfg, changed, res))

    def describe(self, cfg: SystemConfig) -> str:
        """The model a reason names, e.g. ``sampled model, 1000 Hz, delay 1 (any)``."""
        if cfg.passivity_model == 'continuous':
            return 'continuous model'
        return (f'sampled model, {cfg.loop.rate_hz:g} Hz, delay {self.delay_samples} '
                f'({self.layout})')

    def shortage_text(self, cfg: SystemConfig, res) -> str:
        """The sampled shortage of passivity and the declared dissipation, in Nms/rad."""
        short = ('undefined: the discrete loop is unstable or not discretisable'
                 if res.shortage is None else f'{res.shortage:.4g} Nms/rad')
        return (f'sampled shortage of passivity {short} at {cfg.loop.rate_hz:g} Hz, delay '
                f'{self.delay_samples}; declared dissipation '
                f'{cfg.passivity_dissipation:.4g} Nms/rad')

    def reason(self, cfg: SystemConfig, changed: Iterable[str], res) -> str:
        """The violated bound, and the passive range of the changed parameter that moved
        the loop out of passivity: of the changed names that are tunable here AND enter
        Z(s) for this structure (``environment.damping`` does not, for a spring), the
        first whose value lies outside its passive range with the others fixed. Bounds
        are printed rounded inward (``fmt_inward``), so the printed value is passive."""
        flat = cfg.to_flat()
        head = (f'passivity guard ({self.describe(cfg)}): the coupled loop would be '
                f'non-passive, violated bound: {res.violated} (margin {_fmt(res.margin)}; '
                f'{self.shortage_text(cfg, res)})')
        try:
            in_z = set(_analysis().tunable_parameters(cfg))
        except Exception:  # noqa: BLE001 - a structure the library cannot list
            in_z = set(self.tunable)
        fallback = None
        for name in changed:
            if name not in self.tunable or name not in in_z:
                continue
            value = flat.get(name)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                continue
            try:
                lo, hi = _analysis().passive_range(cfg, name, model=cfg.passivity_model,
                                                   delay_samples=self.delay_samples)
            except Exception as exc:  # structure without a searchable range
                fallback = fallback or f'{head}; {name}={_fmt(value)} (no passive range: {exc})'
                continue
            side = ''
            if hi is not None and value > hi:
                side = f'; largest passive value of {name} is {fmt_inward(hi, "down")}'
            elif lo is not None and value < lo:
                side = f'; smallest passive value of {name} is {fmt_inward(lo, "up")}'
            text = (f'{head}; {name}={_fmt(value)}{side} (passive range '
                    f'[{fmt_inward(lo, "up")}, {fmt_inward(hi, "down")}] with the other '
                    'parameters fixed)')
            if side:
                return text
            fallback = fallback or text
        return fallback or head


def combined_config(own: dict, peer: dict | None) -> SystemConfig:
    """SystemConfig of this node's flat values plus the peer's (peer wins for its names)."""
    flat = dict(own)
    if peer:
        flat.update(peer)
    try:
        return SystemConfig.from_flat(flat)
    except ConfigError:
        raise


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
    from rclpy.parameter import Parameter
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
        from rcl_interfaces.srv import SetParametersAtomically as SPA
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
        from .trust import MessageAuth
        self._auth = MessageAuth.of(node)             # trust.authenticate (None: off)
        self.unauthenticated = 0
        self._srv = [node.create_service(SPA, f'~/{RESERVE_SERVICE}', self._on_reserve),
                     node.create_service(SPA, f'~/{CONFIRM_SERVICE}', self._on_confirm)]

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
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        self.owner = owner_fqn
        self._node = Node(f'_{node.get_name()}_guard', namespace=node.get_namespace(),
                          context=node.context, start_parameter_services=False,
                          use_global_arguments=False)
        self._reserve = self._node.create_client(SetParametersAtomically,
                                                 f'{owner_fqn}/{RESERVE_SERVICE}')
        self._confirm = self._node.create_client(SetParametersAtomically,
                                                 f'{owner_fqn}/{CONFIRM_SERVICE}')
        from .trust import MessageAuth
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
        from rclpy.executors import ExternalShutdownException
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
        from .clients import call_service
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


class LocalPeer:
    """The peer of the composed loop: its accepted values, read directly (no DDS)."""

    known = True

    def __init__(self, node, names: Iterable[str]):
        self._node = node
        self.names = tuple(names)
        self.peer = node.get_fully_qualified_name()

    @property
    def values(self) -> dict[str, Any]:
        acc = self._node.params.accepted
        return {n: acc[n] for n in self.names}

    def status(self) -> str:
        return 'in this process'

    @property
    def mode(self) -> str | None:
        """The peer's own passivity_guard (the strictest of the two modes rules)."""
        return self._node.params.accepted.get('passivity_guard')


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
    before calling ``_init_peer``.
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
