"""Shared skeleton of the loop nodes (controller, reference generator, plant, bridge).

``LoopNode`` is an rclpy Node with: the ParameterManager, message-rejection counters,
LoopStats, the 1 Hz diagnostics publisher, and the common read-only parameters
``executor`` and ``qos_depth``. Subclasses implement ``report()`` entries and the loop.
"""

from __future__ import annotations

import collections
from typing import Callable

from rclpy.node import Node

from .diagnostics import DiagnosticsPublisher, LoopStats, OK, WARN, ERROR
from .params import ParamSpec, ParameterManager
from .timing import EXECUTORS


def common_specs(executor: str = 'events') -> list[ParamSpec]:
    return [
        ParamSpec('executor', executor, 'string', 'rclpy executor: events = '
                  'rclpy.experimental.EventsExecutor, single = SingleThreadedExecutor',
                  choices=EXECUTORS, read_only=True),
        ParamSpec('qos_depth', 100, 'int', 'history depth of the loop topics (reliable, '
                  'keep-last)', lo=1, hi=100000, read_only=True),
    ]


class RejectCounter:
    """Counts dropped messages per topic and reason (shown in diagnostics)."""

    def __init__(self):
        self.total = 0
        self.by_reason: collections.Counter = collections.Counter()
        self.last = ''

    def __call__(self, topic: str, reason: str):
        self.total += 1
        self.by_reason[f'{topic}: {reason}'] += 1
        self.last = f'{topic}: {reason}'


class LoopNode(Node):
    """Base of the loop nodes. Subclasses call ``_setup_parameters`` first thing."""

    def _setup_parameters(self, specs, validate):
        self.params = ParameterManager(self, specs, validate)
        self.rejected_msgs = RejectCounter()

    def _setup_diagnostics(self, nominal_period_s: float):
        self.stats = LoopStats(nominal_period_s)
        self.diagnostics = DiagnosticsPublisher(self, self._diagnostics_report)

    # subclasses extend
    def report(self) -> tuple[int, str, dict]:
        return OK, 'ok', {}

    def _diagnostics_report(self):
        level, message, values = self.report()
        out = dict(self.stats.summary())
        out['rejected_messages'] = self.rejected_msgs.total
        if self.rejected_msgs.last:
            out['last_rejected_message'] = self.rejected_msgs.last
        out['rejected_parameter_changes'] = self.params.rejected
        if self.params.last_rejection:
            out['last_parameter_rejection'] = self.params.last_rejection
        out.update(values)
        if self.rejected_msgs.total and level == OK:
            level, message = WARN, f'{message}; {self.rejected_msgs.total} messages rejected'
        return level, message, out

    def _watch_connection(self, missing: Callable[[], str | None], period: float = 0.05):
        """Log ``connected: ...`` once ``missing()`` returns None (the bring-up helper
        waits for that line); until then ``self.connected`` is False."""
        self.connected = False

        def poll():
            what = missing()
            if what is None:
                self.connected = True
                self.get_logger().info(f'connected: {self.get_fully_qualified_name()} sees '
                                       'its peers')
                self._connection_timer.cancel()
            else:
                if what != self.waiting_for:
                    self.get_logger().info(f'waiting for {what}')
                self.waiting_for = what

        self.waiting_for = 'start'
        self._connection_timer = self.create_timer(period, poll)

    def shutdown(self):
        """Called once before destroy_node (SIGINT/SIGTERM)."""


__all__ = ['LoopNode', 'common_specs', 'RejectCounter', 'OK', 'WARN', 'ERROR']
