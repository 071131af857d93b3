"""THE periodic real-time loop of the suite: absolute deadlines, optional SCHED_FIFO,
overrun accounting (ROS-free).

``RealtimeLoop`` drives every periodic loop: the simulator's real-time cycle, the
composed loop's cycle (simulator or EtherCAT bridge), the standalone EtherCAT bridge's
cycle thread (``ethercat.cycle_thread.CycleThread``) and the synthetic traffic generator of
the recorder tests (``sea_experiments.traffic``).

Why a thread with absolute deadlines rather than an rclpy timer: on a loaded 2-core
machine rclpy timers at 1 kHz skip ticks and drift (docs/architecture.md section 5); a loop
that sleeps to ``t0 + k*Ts`` (time.monotonic_ns) never accumulates drift and catches
up after a late wake-up, and it measures itself.
"""

from __future__ import annotations

import os
import sys
import threading
import time
import traceback
from typing import Callable


#: GIL switch interval while a ``hold_gil`` loop runs its step [s]
HOLD_GIL_S = 0.005


class RealtimeLoop:
    """Calls ``step(k, deadline_ns)`` every ``period_ns`` on its own thread.

    Deadlines are absolute (``t0 + k*period``, monotonic clock). A late cycle runs at
    once (catch-up); if the loop falls more than ``max_backlog`` periods behind it drops
    the backlog, counts the dropped cycles in ``missed`` (overruns) and re-anchors
    (``max_backlog`` 0: never catch up, skip every deadline already past).
    Sleep is coarse ``time.sleep`` to ``spin_margin_ns`` before the deadline and then a
    short yield-spin, which gives sub-100 us wake-up error without burning a core.

    ``priority`` > 0: SCHED_FIFO for the loop thread (``rt_status`` says what it got).
    ``setup()`` runs in the loop thread (at its priority) before the first cycle;
    ``ready`` is set after it, ``setup_error`` holds what it raised (the loop then does
    not run). An exception in ``step`` ends the loop and goes to ``on_error``, unless
    ``on_step_error`` is given: then it is counted (``errors``, ``last_error``), handed
    to ``on_step_error`` and the loop goes on.

    ``hold_gil``: while ``step`` runs, the GIL switch interval is ``HOLD_GIL_S`` (a thread
    waiting for the GIL waits that long before it forces the loop to hand it over: longer
    than any step), and between steps the interval in force when the loop started (on
    waking, the loop takes the GIL from a holder within it). CPython's GIL knows no thread
    priority: without this, a Python thread of the same process (an executor serving
    parameter changes) takes the GIL from the loop several times within one step, which
    stretches a 50 us step to most of a millisecond. For the one loop of a process.
    """

    def __init__(self, period_ns: int, step: Callable[[int, int], None], *,
                 name: str = 'rt-loop', max_backlog: int = 20,
                 spin_margin_ns: int = 150_000, on_error: Callable[[BaseException], None]
                 | None = None, priority: int = 0,
                 setup: Callable[[], None] | None = None,
                 on_step_error: Callable[[BaseException], None] | None = None,
                 hold_gil: bool = False):
        self.period_ns = int(period_ns)
        self.priority = int(priority)
        self._step = step
        self._stop = threading.Event()
        self.max_backlog = max_backlog
        self.spin_margin_ns = spin_margin_ns
        self.missed = 0
        self.k = 0
        self._on_error = on_error
        self._on_step_error = on_step_error
        self._setup = setup
        self.ready = threading.Event()
        self.setup_error: BaseException | None = None
        self.rt_status = 'off'   # off | SCHED_FIFO n | failed: why
        self.errors = 0
        self.last_error = ''
        self.hold_gil = hold_gil
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self):
        self._thread.start()

    def stop(self, timeout: float = 1.0):
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def join(self, timeout: float | None = None):
        self._thread.join(timeout)

    def is_alive(self) -> bool:
        return self._thread.is_alive()

    def _set_priority(self):
        if self.priority <= 0:
            return
        try:   # pid 0 = the calling thread on Linux
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
            self.rt_status = f'SCHED_FIFO {self.priority}'
        except (OSError, AttributeError) as exc:
            self.rt_status = f'failed: {exc}'

    def _call_step(self, k: int, deadline: int):
        if self._on_step_error is None:
            self._step(k, deadline)
            return
        try:
            self._step(k, deadline)
        except Exception as exc:  # noqa: BLE001 - the loop must survive and say so
            self.errors += 1
            self.last_error = ''.join(traceback.format_exception(exc))[-800:]
            self._on_step_error(exc)

    def _run(self):
        self._set_priority()
        if self._setup is not None:
            try:
                self._setup()
            except BaseException as exc:  # noqa: BLE001 - handed to the starter
                self.setup_error = exc
                self.ready.set()
                return
        self.ready.set()
        t0 = time.monotonic_ns()
        k = 0
        hold_gil, take_gil_s = self.hold_gil, sys.getswitchinterval()
        try:
            while not self._stop.is_set():
                deadline = t0 + k * self.period_ns
                now = time.monotonic_ns()
                if now < deadline:
                    coarse = deadline - now - self.spin_margin_ns
                    if coarse > 0:
                        time.sleep(coarse * 1e-9)
                    while time.monotonic_ns() < deadline:
                        time.sleep(0)
                elif now - deadline > self.max_backlog * self.period_ns:
                    behind = (now - deadline) // self.period_ns
                    self.missed += int(behind)
                    k += int(behind)
                    deadline = t0 + k * self.period_ns
                self.k = k
                if hold_gil:
                    sys.setswitchinterval(HOLD_GIL_S)
                    try:
                        self._call_step(k, deadline)
                    finally:
                        sys.setswitchinterval(take_gil_s)
                else:
                    self._call_step(k, deadline)
                k += 1
        except BaseException as exc:  # surface it; the node decides what safe means
            if self._on_error is not None:
                self._on_error(exc)
            else:
                raise


def set_realtime_priority(priority: int, logger=None) -> int:
    """SCHED_FIFO ``priority`` for every thread of this process (DDS receive threads
    included) that does not run at that or a higher SCHED_FIFO priority already; 0 =
    leave the normal scheduler. Returns the number of threads changed.
    Needs root or CAP_SYS_NICE; a failure is logged, not fatal."""
    if priority <= 0:
        return 0
    changed = 0
    for tid in os.listdir('/proc/self/task'):
        try:   # a thread that already runs higher (a cycle thread) keeps its priority
            policy = os.sched_getscheduler(int(tid)) & ~getattr(os, 'SCHED_RESET_ON_FORK', 0)
            if policy == os.SCHED_FIFO and \
                    os.sched_getparam(int(tid)).sched_priority >= int(priority):
                continue
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(int(priority)))
            changed += 1
        except (PermissionError, ProcessLookupError, OSError) as exc:
            if logger is not None:
                logger.warning(f'rt_priority {priority}: thread {tid}: {exc}')
    return changed
