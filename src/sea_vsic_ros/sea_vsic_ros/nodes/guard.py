"""Passivity guard and peer-parameter tracking (ARCHITECTURE.md section 4).

The combined closed loop depends on the controller's parameters (C_t, C_m, F, plant)
AND the reference generator's (Z_d). Each of the two nodes therefore tracks the other's
parameters: a GetParameters call when the peer appears, then the standard
``/parameter_events`` stream. The guard evaluates the analysis library's exact
(necessary-and-sufficient) test on the combined ``SystemConfig`` -- continuous by default,
the sampled loop at ``loop.rate_hz`` with ``passivity_model: sampled``.

No passivity math lives here: ``sea_vsic_ros.analysis`` owns it.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Iterable

from rcl_interfaces.msg import ParameterEvent, ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.qos import qos_profile_parameter_events

from ..config import ConfigError, SystemConfig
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
    """The peer node's values of ``names``: GetParameters once, then /parameter_events.

    ``values`` is None until the first complete GetParameters answer. ``on_change`` is
    called (on the executor) whenever a tracked value changes.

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
        self.request_timeout_s = float(request_timeout_s)
        self._on_change = on_change
        self._pending_events: dict[str, Any] = {}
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
        if self.values is not None:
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
        values.update(self._pending_events)  # events seen meanwhile are newer
        self.values = values
        self._timer.cancel()
        if self._on_change:
            self._on_change(dict(values))

    def _on_event(self, msg: ParameterEvent):
        if msg.node != self.peer:
            return
        changed = {}
        for p in list(msg.new_parameters) + list(msg.changed_parameters):
            if p.name in self.names:
                changed[p.name] = parameter_value(p.value)
        if not changed:
            return
        if self.values is None:
            self._pending_events.update(changed)
            return
        self.values.update(changed)
        if self._on_change:
            self._on_change(dict(self.values))


def _analysis():
    from .. import analysis  # the issue-3 library
    return analysis


def _fmt(x) -> str:
    if x is None or (isinstance(x, float) and math.isinf(x)):
        return 'unbounded'
    return f'{x:.6g}'


class PassivityGuard:
    """``check(flat, changed)`` raises RejectedChange under ``enforce`` for a change that
    makes the combined loop non-passive; ``verdict`` holds the last evaluation.

    The reason names the violated bound and the passive range of the first changed
    tunable parameter, e.g. ``passivity guard (continuous): environment.stiffness=900
    violates <bound>; largest passive value of environment.stiffness is 410.2 (passive
    range [0, 410.2] with the other parameters fixed)``.
    """

    def __init__(self, tunable: Iterable[str]):
        self.tunable = tuple(tunable)
        self.verdict: dict[str, Any] = {'passive': None, 'violated': None, 'margin': None,
                                        'model': None}

    def evaluate(self, cfg: SystemConfig):
        res = _analysis().check_passivity(cfg, model=cfg.passivity_model)
        self.verdict = {'passive': bool(res.passive), 'violated': res.violated,
                        'margin': float(res.margin), 'model': cfg.passivity_model}
        return res

    def check(self, cfg: SystemConfig, changed: Iterable[str], logger=None):
        """Evaluate ``cfg``; raise RejectedChange if enforced and not passive."""
        mode = cfg.passivity_guard
        if mode == 'off':
            self.verdict = {'passive': None, 'violated': None, 'margin': None,
                            'model': cfg.passivity_model}
            return
        try:
            res = self.evaluate(cfg)
        except Exception as exc:        # the analysis could not decide: never guess
            reason = (f'passivity guard ({cfg.passivity_model} model): the check failed: '
                      f'{type(exc).__name__}: {exc}')
            if mode == 'enforce':
                raise RejectedChange(reason) from exc
            if logger is not None:
                logger.warning(f'passivity_guard=warn, accepted anyway: {reason}')
            return
        if res.passive:
            return
        reason = self.reason(cfg, changed, res)
        if mode == 'enforce':
            raise RejectedChange(reason)
        if logger is not None:
            logger.warning(f'passivity_guard=warn, accepted anyway: {reason}')

    def reason(self, cfg: SystemConfig, changed: Iterable[str], res) -> str:
        flat = cfg.to_flat()
        head = (f'passivity guard ({cfg.passivity_model} model): the coupled loop would be '
                f'non-passive, violated bound: {res.violated} (margin {_fmt(res.margin)})')
        for name in changed:
            if name not in self.tunable:
                continue
            value = flat.get(name)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                continue
            try:
                lo, hi = _analysis().passive_range(cfg, name, model=cfg.passivity_model)
            except Exception as exc:  # structure without a searchable range
                return f'{head}; {name}={_fmt(value)} (no passive range: {exc})'
            side = ''
            if hi is not None and value > hi:
                side = f'; largest passive value of {name} is {_fmt(hi)}'
            elif lo is not None and value < lo:
                side = f'; smallest passive value of {name} is {_fmt(lo)}'
            return (f'{head}; {name}={_fmt(value)}{side} (passive range '
                    f'[{_fmt(lo)}, {_fmt(hi)}] with the other parameters fixed)')
        return head


def combined_config(own: dict, peer: dict | None) -> SystemConfig:
    """SystemConfig of this node's flat values plus the peer's (peer wins for its names)."""
    flat = dict(own)
    if peer:
        flat.update(peer)
    try:
        return SystemConfig.from_flat(flat)
    except ConfigError:
        raise


class GuardedNode:
    """The passivity-guard half of the controller and reference-generator nodes (mixin).

    Each of the two nodes owns part of the coupled loop's parameters and tracks the other
    part on its peer (``peer_node``). This holds what both do with that: the start-up
    check once the peer's values are known (under ``enforce`` a non-passive or uncheckable
    start refuses to output: ``startup_fault``), the check of a parameter change against
    the peer's current values, and the warning when a peer change makes the loop
    non-passive. The node sets ``self.params`` (``_setup_parameters``) and
    ``self.guard = PassivityGuard(tunable)`` before calling ``_init_peer``.
    """

    #: how messages name the peer, e.g. "the reference generator's VE parameters"
    peer_what = "the peer's parameters"

    def params_ready(self) -> bool:
        return hasattr(self, 'params')

    def _init_peer(self, cfg: SystemConfig, peer_node: str, peer_names: Iterable[str]) -> str:
        """Start tracking the peer; returns its fully qualified name."""
        self.startup_fault = ''
        self._startup_checked = cfg.passivity_guard == 'off'
        if not peer_node.startswith('/'):
            peer_node = f'{self.get_namespace().rstrip("/")}/{peer_node}'
        self.peer = PeerParameters(self, peer_node, peer_names, self._on_peer_change)
        return peer_node

    def _peer_missing(self) -> str | None:
        """For the connection watch: what the guard still waits for (None = nothing)."""
        if self._startup_checked:
            return None
        return f'{self.peer_what} (passivity guard; {self.peer.status()})'

    def _check_change(self, cfg: SystemConfig, flat: dict, changed: frozenset,
                      guarded: Iterable[str]):
        """Raise RejectedChange if a change of ``guarded`` names is not allowed."""
        if cfg.passivity_guard == 'off' or not (changed & set(guarded)):
            return
        if getattr(self, 'peer', None) is None or not self.peer.known:
            if cfg.passivity_guard == 'enforce':
                raise RejectedChange(f'passivity guard: {self.peer_what} are not known yet, '
                                     'cannot check the change')
            return
        self.guard.check(combined_config(flat, self.peer.values), sorted(changed),
                         self.get_logger())

    def _on_peer_change(self, peer_values: dict):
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
                                      f'{self.peer_what} ({res.violated}); refusing to '
                                      f'output under passivity_guard=enforce')
                self.get_logger().error(self.startup_fault)
        elif not res.passive:
            self.get_logger().warning(f'peer change made the loop non-passive: '
                                      f'{res.violated}')
