"""Message trust on the loop topics: which stamps count, and who publishes (issue #11).

The loop inputs are answers to plant states: ``reference/torque`` and
``controller/command`` carry the stamp of the state they answer. Anyone on the DDS
domain can publish on them (the PyPI Fast DDS has no security plug-ins, see the README),
so a receiving node admits a message only if its stamp could belong to the stream:

* not from the future: at most ``ahead_ns`` after the newest plant state the receiver
  knows (one forged message stamped 1000 s ahead would otherwise be the "freshest" input
  for ever, because every genuine one after it is older);
* not too old: at most ``max_age_ns`` before that state (the watchdog / input timeout);
* not behind the stream: never older than the newest message admitted, and a second,
  different value for the newest stamp does not replace the first.

A refused message is counted (the node's ``rejected_messages``, by reason) and dropped;
it never displaces the valid stream.

``PublisherWatch`` checks who publishes each loop topic (the graph's
``get_publishers_info_by_topic``) against the configured peer and warns, once per
intruder, when another node publishes there; diagnostics list them. It cannot tell the
messages apart: the rclpy wheels' ``MessageInfo`` has no publisher GID, and the events
executor does not deliver ``MessageInfo`` at all. The stamp rules above are what keeps a
foreign publisher from taking the loop over; a forged message at the genuine stamp that
arrives first still counts once (the watch then reports the intruder).
"""

from __future__ import annotations

import collections
from typing import Callable, Iterable

from .loopnode import loop_node_name


class StampGate:
    """Admission of one loop input by stamp (see the module docstring)."""

    def __init__(self, topic: str, ahead_ns: int, max_age_ns: int | None,
                 reject: Callable[[str, str], None], ordered: bool = True):
        self.topic = topic
        self.ordered = ordered                # apply the "not behind the stream" rules
        self.ahead_ns = int(ahead_ns)
        self.max_age_ns = None if max_age_ns is None else int(max_age_ns)
        self._reject = reject                 # the node's RejectCounter
        self.refused: collections.Counter = collections.Counter()
        self.newest: tuple[int, float] | None = None     # (stamp, value) last admitted

    def refuse(self, stamp_ns: int, value: float, now_ns: int | None) -> bool:
        """True (counted, to drop) if the message must not enter the loop. ``now_ns`` is
        the stamp of the newest plant state the receiver knows (None before the first:
        then only the order rules apply)."""
        why = kind = None
        if now_ns is not None and stamp_ns > now_ns + self.ahead_ns:
            kind, why = 'future', (f'stamp {(stamp_ns - now_ns) * 1e-6:.3f} ms after the '
                                   'newest plant state (from the future)')
        elif (now_ns is not None and self.max_age_ns is not None
              and stamp_ns < now_ns - self.max_age_ns):
            kind, why = 'old', (f'stamp {(now_ns - stamp_ns) * 1e-6:.3f} ms before the '
                                f'newest plant state (> {self.max_age_ns * 1e-6:g} ms)')
        elif self.ordered and self.newest is not None and stamp_ns < self.newest[0]:
            kind, why = 'behind', 'stamp older than the newest admitted message'
        elif (self.ordered and self.newest is not None and stamp_ns == self.newest[0]
              and value != self.newest[1]):
            kind, why = 'conflict', 'a second, different value for an admitted stamp'
        if why is None:
            if now_ns is not None:        # before any state, a stamp is not known good
                self.newest = (stamp_ns, value)
            return False
        self.refused[kind] += 1
        self._reject(self.topic, why)
        return True

    def report(self) -> dict:
        return {f'refused_{self.topic.replace("/", "_")}_{k}': n
                for k, n in sorted(self.refused.items())}


class PublisherWatch:
    """Warns when a loop topic has a publisher other than the configured peer.

    ``expected`` maps a topic (relative to the node's namespace) to the node names
    allowed to publish it; a publisher matches when its node name is one of them or the
    hidden loop node of one of them (``loopnode.loop_node_name``, e.g.
    ``_reference_generator_loop``) and it is in the same namespace.
    """

    def __init__(self, node, expected: dict[str, Iterable[str]], period_s: float = 1.0):
        self._node = node
        self.expected = {t: tuple(n) for t, n in expected.items()}
        self.unexpected: dict[str, list[str]] = {}
        self._warned: set[tuple[str, str]] = set()
        self._timer = node.create_timer(period_s, self.poll)
        # LoopNode diagnostics show every watch of the node (and WARN while one reports)
        if not hasattr(node, 'publisher_watches'):
            node.publisher_watches = []
        node.publisher_watches.append(self)

    def _allowed(self, name: str, ns: str, allowed: tuple[str, ...]) -> bool:
        own_ns = self._node.get_namespace()
        return ns == own_ns and any(name in (a, loop_node_name(a)) for a in allowed)

    def poll(self):
        ns = self._node.get_namespace().rstrip('/')
        for topic, allowed in self.expected.items():
            full = topic if topic.startswith('/') else f'{ns}/{topic}'
            try:
                infos = self._node.get_publishers_info_by_topic(full)
            except Exception:  # noqa: BLE001 - graph not available while shutting down
                return
            bad = sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos
                          if not self._allowed(i.node_name, i.node_namespace, allowed)})
            if bad:
                self.unexpected[topic] = bad
                for who in bad:
                    if (topic, who) not in self._warned:
                        self._warned.add((topic, who))
                        self._node.get_logger().warning(
                            f'{full} has an unexpected publisher {who} (only '
                            f'{", ".join(allowed)} may drive it); its messages pass only '
                            'the stamp checks')
            else:
                self.unexpected.pop(topic, None)

    def report(self) -> dict:
        if not self.unexpected:
            return {}
        return {'unexpected_publishers': '; '.join(f'{t}: {", ".join(w)}'
                                                   for t, w in self.unexpected.items())}


def guard_command_input(node, ahead_ns: int, max_age_ns: int | None,
                        ordered: bool = True) -> StampGate:
    """The plant side's ``controller/command`` input (simulator and EtherCAT bridge): the
    controller is the only expected publisher; returns the stamp gate (``refuse`` with the
    newest state stamp the plant published, or its stamp clock). ``ordered=False`` leaves
    old commands to the receiver's own check (the bridge counts them as
    ``old_commands`` and its stale-command watchdog trips)."""
    from . import contract as c
    PublisherWatch(node, {c.COMMAND_TOPIC: (c.CONTROLLER_NODE,)})
    return StampGate(c.COMMAND_TOPIC, ahead_ns, max_age_ns, node.rejected_msgs, ordered)
