"""What the passivity guard knows of the peer node's parameters.

The combined closed loop depends on the controller's parameters AND the reference
generator's, so each of the two nodes tracks the other's: ``PeerParameters`` asks the
peer (GetParameters) when it appears and again after each ``/parameter_events`` hint;
``LocalPeer`` reads the peer of the composed loop directly, in this process.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Iterable

from rcl_interfaces.msg import ParameterEvent, ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.qos import qos_profile_parameter_events

from .clocks import steady_timer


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
        self._timer = steady_timer(node, retry_s, self._poll)   # runs before /clock moves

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

