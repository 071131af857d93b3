"""Loop statistics and the 1 Hz ``/diagnostics`` publisher (ARCHITECTURE.md section 3)."""

from __future__ import annotations

import collections
import threading
import time
from typing import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .contract import DIAGNOSTICS_TOPIC

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


class LoopStats:
    """What a loop measures about itself: period, jitter, late cycles, latency.

    ``tick()`` at the start of each cycle (monotonic clock); ``latency(ns)`` for an
    input-to-output time. Keeps the last ``window`` samples for percentiles and running
    totals since start.
    """

    def __init__(self, nominal_period_s: float, window: int = 5000, late_factor: float = 1.5):
        self.nominal = float(nominal_period_s)
        self.late_factor = late_factor
        self.periods = collections.deque(maxlen=window)
        self.latencies = collections.deque(maxlen=window)
        self.cycles = 0
        self.late = 0
        self.missed = 0
        self._last = None
        self._lock = threading.Lock()

    def tick(self, now_ns: int | None = None):
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        with self._lock:
            self.cycles += 1
            if self._last is not None:
                dt = (now_ns - self._last) * 1e-9
                self.periods.append(dt)
                if dt > self.late_factor * self.nominal:
                    self.late += 1
            self._last = now_ns

    def latency(self, seconds: float):
        with self._lock:
            self.latencies.append(seconds)

    def summary(self) -> dict[str, float]:
        with self._lock:
            p = np.asarray(self.periods, float)
            lat = np.asarray(self.latencies, float)
            out = {'cycles': self.cycles, 'late_cycles': self.late,
                   'missed_cycles': self.missed}
        if p.size:
            out.update(rate_hz=1.0 / p.mean(), period_p50_ms=1e3 * np.percentile(p, 50),
                       period_p99_ms=1e3 * np.percentile(p, 99), period_max_ms=1e3 * p.max(),
                       jitter_ms=1e3 * p.std())
        if lat.size:
            out.update(latency_p50_ms=1e3 * np.percentile(lat, 50),
                       latency_p99_ms=1e3 * np.percentile(lat, 99))
        return out


def _fmt(v) -> str:
    if isinstance(v, float):
        return f'{v:.6g}'
    return str(v)


class DiagnosticsPublisher:
    """Publishes one DiagnosticStatus for the node on /diagnostics at ``rate_hz``.

    ``report()`` returns ``(level, message, {key: value})``; it is called from a timer on
    the node's executor.
    """

    def __init__(self, node, report: Callable[[], tuple[int, str, dict]],
                 hardware_id: str = 'sea_vsic', rate_hz: float = 1.0):
        self._node = node
        self._report = report
        self._hardware_id = hardware_id
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._name = f'{node.get_namespace().rstrip("/")}/{node.get_name()}'
        from .clocks import steady_timer
        self._timer = steady_timer(node, 1.0 / rate_hz, self.publish)

    def publish(self):
        level, message, values = self._report()
        status = DiagnosticStatus(level=bytes([level]) if isinstance(level, int) else level,
                                  name=self._name, message=message,
                                  hardware_id=self._hardware_id)
        status.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [status]
        self._pub.publish(msg)
