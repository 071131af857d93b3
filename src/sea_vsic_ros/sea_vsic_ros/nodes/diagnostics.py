"""Loop statistics and the 1 Hz ``/diagnostics`` publisher (docs/architecture.md section 3)."""

from __future__ import annotations

import collections
import threading
import time
from typing import Callable

import numpy as np

# (ROS messages are imported where they are used: LoopStats, the period statistics of
# the ROS-free EtherCAT bridge too, is importable without a ROS install)

def status_node(name: str) -> str:
    """The node part of a status name ``/ns/node: task``."""
    return name.split(': ', 1)[0]


#: diagnostic_msgs/DiagnosticStatus levels (its OK, WARN, ERROR, STALE constants)
OK, WARN, ERROR, STALE = b'\x00', b'\x01', b'\x02', b'\x03'


class LoopStats:
    """What a loop measures about itself: period, jitter, late cycles, latency.

    The one period-statistics class of the suite (the nodes, the composed loop and the
    EtherCAT bridge's cycle). ``tick()`` at the start of each cycle (monotonic clock, or
    the host's injected clock in ns); ``latency(s)`` for an input-to-output time;
    ``restart()`` after a gap that is not a period (bus recovery); ``reset()`` starts
    the window and the late count afresh (a benchmark after warm-up). Keeps the last
    ``window`` samples for percentiles and running totals since start.
    """

    #: samples the 1 Hz report is computed from, however long ``window`` is: a report
    #: over a whole run's samples (``stats_file`` keeps them all) held the GIL for
    #: milliseconds a second, and that alone made late periods
    RECENT = 5000

    def __init__(self, nominal_period_s: float, window: int = 5000, late_factor: float = 1.5):
        self.nominal = float(nominal_period_s)
        self.late_factor = late_factor
        self.periods = collections.deque(maxlen=window)
        self.latencies = collections.deque(maxlen=window)
        self._recent = (collections.deque(maxlen=min(window, self.RECENT)),
                        collections.deque(maxlen=min(window, self.RECENT)))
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
                self._recent[0].append(dt)
                if dt > self.late_factor * self.nominal:
                    self.late += 1
            self._last = now_ns

    def latency(self, seconds: float):
        with self._lock:
            self.latencies.append(seconds)
            self._recent[1].append(seconds)

    def restart(self):
        """The next tick starts a new period (the time since the last one is no period)."""
        with self._lock:
            self._last = None

    def reset(self):
        with self._lock:
            self.periods.clear()
            self.latencies.clear()
            for recent in self._recent:
                recent.clear()
            self.late = 0

    def summary(self, full: bool = False) -> dict[str, float]:
        """Counts since start; percentiles over the last ``RECENT`` samples (``full``:
        over all ``window`` samples kept)."""
        periods, latencies = (self.periods, self.latencies) if full else self._recent
        with self._lock:
            # only the copies under the lock (~20 us): the loop's tick() waits on it, and
            # converting 5000 samples to arrays here held it for milliseconds per report
            p, lat = list(periods), list(latencies)
            out = {'cycles': self.cycles, 'late_cycles': self.late,
                   'missed_cycles': self.missed}
        p = np.array(p, float)
        lat = np.array(lat, float)
        if p.size:
            out.update(rate_hz=1.0 / p.mean(), period_p50_ms=1e3 * np.percentile(p, 50),
                       period_p99_ms=1e3 * np.percentile(p, 99), period_max_ms=1e3 * p.max(),
                       jitter_ms=1e3 * p.std())
        if lat.size:
            out.update(latency_p50_ms=1e3 * np.percentile(lat, 50),
                       latency_p99_ms=1e3 * np.percentile(lat, 99))
        return out


def _fmt(v) -> str:
    """A diagnostics value as text: numbers plainly, booleans as ``true``/``false`` (as
    ROS parameters print them), never a Python repr."""
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return f'{v:.6g}'
    if isinstance(v, (list, tuple)):
        return ', '.join(_fmt(x) for x in v)
    return str(v)


#: LoopStats keys that mean nothing in lockstep, where a cycle takes as long as its
#: slowest peer and there is no deadline to be late for (``rate_hz`` there is the wall
#: rate of the simulation, reported as ``steps_per_s``)
REALTIME_ONLY = ('late_cycles', 'missed_cycles', 'rate_hz', 'period_p50_ms', 'period_p99_ms',
                 'period_max_ms', 'jitter_ms')


def lockstep_summary(summary: dict, rate_hz: float) -> dict:
    """LoopStats.summary() for a lockstep node: the real-time keys replaced by the wall
    rate of the simulation and its ratio to real time."""
    out = {k: v for k, v in summary.items() if k not in REALTIME_ONLY}
    if 'rate_hz' in summary:
        out['steps_per_s'] = summary['rate_hz']
        out['real_time_factor'] = summary['rate_hz'] / rate_hz
    return out


class DiagnosticsPublisher:
    """Publishes one DiagnosticStatus for the node on /diagnostics at ``rate_hz``.

    ``report()`` returns ``(level, message, {key: value})``; it is called from a timer on
    the node's executor. As diagnostic_updater does, the status is named
    ``<node>: <task>`` (the node's fully qualified name, so two suites in two namespaces
    stay apart) and ``hardware_id`` names the device the status is about.
    Values with None (not known / not evaluated) are left out.
    """

    def __init__(self, node, report: Callable[[], tuple[int, str, dict]],
                 hardware_id: str = 'sea_vsic', rate_hz: float = 1.0, task: str = 'loop'):
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        from .contract import DIAGNOSTICS_TOPIC
        # the classes once here: publish() also runs from a signal handler (final
        # report), where an import would take the import lock
        self._msgs = (DiagnosticArray, DiagnosticStatus, KeyValue)
        self._node = node
        self._report = report
        self._hardware_id = hardware_id
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._name = f'{node.get_namespace().rstrip("/")}/{node.get_name()}: {task}'
        self.published = 0
        from .clocks import steady_timer
        self._timer = steady_timer(node, 1.0 / rate_hz, self.publish)

    def publish(self):
        DiagnosticArray, DiagnosticStatus, KeyValue = self._msgs
        level, message, values = self._report()
        status = DiagnosticStatus(level=bytes([level]) if isinstance(level, int) else level,
                                  name=self._name, message=message,
                                  hardware_id=self._hardware_id)
        status.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()
                         if v is not None]
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [status]
        self._pub.publish(msg)
        self.published += 1

    def wait_for_all_acked(self, timeout) -> bool:
        return self._pub.wait_for_all_acked(timeout)
