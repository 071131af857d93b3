"""Timing helpers of the node executables: the executor choice, spinning until a stop,
clean shutdown on SIGINT/SIGTERM, and the node entry point ``run_node``.

The periodic loop itself (``RealtimeLoop``) and the SCHED_FIFO helper are ROS-free and
live in ``runtime.loop``.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from typing import Callable

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor

from ..runtime.loop import set_realtime_priority
from ..startup import exit_on_startup_error   # one line + exit 2, not a traceback
from ..runtime import guard_worker
from .cli_help import exit_if_help
from .dds_profile import use_loop_profile
from .heap import freeze_for_exit, freeze_startup_heap

EXECUTORS = ('events', 'single')


def make_executor(kind: str, context=None):
    """'events': rclpy.experimental.EventsExecutor; 'single': SingleThreadedExecutor."""
    if kind == 'events':
        return EventsExecutor(context=context)
    if kind == 'single':
        return SingleThreadedExecutor(context=context)
    raise ValueError(f'executor: expected one of {EXECUTORS}, got {kind!r}')


#: spin_until_stopped: a spin_once that returned this much before its timeout handled work
_SPIN_TIMEOUT_S = 0.1
_SPIN_WORKED_S = 0.09


def spin_until_stopped(ex, stop, on_work=None) -> None:
    """Spin ``ex`` until ``stop`` is set or the context shuts down (SIGINT/SIGTERM).
    ``on_work()`` is called after each ``spin_once`` that handled a callback (one that
    returned before its timeout)."""
    try:
        # spin_once in a loop: EventsExecutor.spin() of these Jazzy wheels never fires
        # timers and ignores shutdown (spin_once works)
        while rclpy.ok() and not stop.is_set():
            try:
                t0 = time.monotonic()
                ex.spin_once(timeout_sec=_SPIN_TIMEOUT_S)
                if on_work is not None and time.monotonic() - t0 < _SPIN_WORKED_S:
                    on_work()
            except Exception:
                # A callback that raced the signal handler's shutdown sees an invalid
                # context: that is the requested stop, not a failure.
                if stop.is_set() or not rclpy.ok():
                    break
                raise
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


#: after the first SIGINT/SIGTERM the process has this long to exit in order; then the
#: kernel ends it (SIGALRM, default action). Below ros2 launch's 5 s before it escalates
#: to SIGTERM, so a stop that hangs anywhere (a C call holding the GIL included) still
#: ends without the launcher's escalation.
STOP_DEADLINE_S = 4


class StartupInterrupted(BaseException):
    """Raised by the stop handler while the process is still ``starting``: nothing has
    been driven yet, so the start-up (seconds of node construction on a loaded box) is
    abandoned at once instead of finished first. A BaseException, so that no ``except
    Exception`` of the construction code swallows it."""


class StopRequest:
    """The stop flag a signal handler sets: a plain attribute. ``threading.Event.set``
    takes the event's lock, which the interrupted main thread may be holding (inside
    its own ``set``/``wait``): the handler would wait for itself. ``signum``: the first
    signal received (None: none). ``starting``: the entry point is still building its
    nodes (the handler then raises ``StartupInterrupted``, once); it clears it right
    before it spins."""

    def __init__(self, starting: bool = False):
        self._set = False
        self.signum = None
        self.starting = starting

    def set(self):
        self._set = True

    def is_set(self) -> bool:
        return self._set


def install_stop_handler(stop: StopRequest, deadline_s: float | None = STOP_DEADLINE_S
                         ) -> None:
    """SIGINT / SIGTERM: set ``stop`` and, at the first signal, arm the exit deadline
    (``deadline_s``; None: none), nothing else. The entry point's spin loop sees
    ``stop`` within one ``spin_once`` and shuts down in order on its own thread.

    A Python signal handler runs on the main thread between two bytecodes of whatever
    that thread was doing, possibly inside ``rclpy.ok()`` with the context's lock held
    (a plain ``threading.Lock``). A handler that shut rclpy down there (or took any
    lock) deadlocked, and every later signal's handler with it, SIGTERM's too; so this
    one takes no lock and calls into nothing (while ``stop.starting`` it raises
    ``StartupInterrupted`` instead, which unwinds the construction). The deadline is an
    ``alarm(2)`` with SIGALRM at its default action: the kernel ends the process
    whatever its threads hold."""
    def _handler(signum, frame):
        if stop.signum is None:
            stop.signum = signum
            if deadline_s and signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, None):
                signal.alarm(max(1, int(round(deadline_s))))
        stop.set()
        if stop.starting:
            stop.starting = False
            raise StartupInterrupted()

    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)


def ignore_late_signals(deadline_s: float | None = STOP_DEADLINE_S) -> None:
    """The last step of an entry point: SIGINT/SIGTERM ignored from here on, and the
    exit deadline armed if no signal armed it. Python's finalization puts a signal with
    a Python handler back to its default action, so a second SIGINT (``ros2 launch``
    forwards one when it runs non-interactively) landing in those last milliseconds
    killed the process (exit code -2) after its orderly stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if deadline_s and signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, None):
        left = signal.alarm(0)              # an armed deadline stays as it was
        signal.alarm(left or max(1, int(round(deadline_s))))


def run_node(node_factory: Callable[[], object], args=None, executor: str | None = None):
    """Entry point body shared by the node executables.

    Initialises rclpy, builds the node, spins it with the executor named by the node's
    ``executor`` parameter (or ``executor``), and on SIGINT/SIGTERM calls the node's
    ``shutdown()`` (which puts a plant into its safe state) before destroying it.
    """
    exit_if_help(getattr(node_factory, '__module__', ''), args)
    stop = StopRequest(starting=True)
    install_stop_handler(stop)         # before anything slow (see StopRequest)
    try:
        use_loop_profile()             # before the first participant
        with exit_on_startup_error():
            rclpy.init(args=args,
                       signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    except StartupInterrupted:
        rclpy.try_shutdown()
        return
    node = None
    loop_thread = None
    sys.setswitchinterval(0.0005)      # GIL hand-over 0.5 ms (default 5 ms) for the loop
    try:
        with exit_on_startup_error():
            node = node_factory()
        if stop.is_set():
            return
        kind = executor or node.get_parameter('executor').value
        ex = make_executor(kind)
        ex.add_node(node)
        prio = int(node.get_parameter('rt_priority').value) \
            if node.has_parameter('rt_priority') else 0
        loop_node = getattr(node, 'loop_node', None)
        if loop_node is not None:
            loop_ex = make_executor(kind)
            loop_ex.add_node(loop_node)

            def spin_loop():
                if prio:
                    try:                   # above the parameter/diagnostics thread
                        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio + 1))
                    except OSError:
                        pass
                while rclpy.ok() and not stop.is_set():
                    try:
                        loop_ex.spin_once(timeout_sec=0.1)
                    except ExternalShutdownException:
                        break
                    except Exception as exc:
                        if not rclpy.ok():
                            break
                        node.get_logger().error(f'loop executor: {exc!r}')
                        raise

            loop_thread = threading.Thread(target=spin_loop, name='loop-executor',
                                           daemon=True)
        if prio:
            n = set_realtime_priority(prio, node.get_logger())   # the loop thread then raises its own
            node.get_logger().info(f'SCHED_FIFO {prio} on {n} threads')
        freeze_startup_heap()          # no full collection of start-up objects at run time
        if loop_node is not None:
            loop_thread.start()
        stop.starting = False
        if stop.is_set():
            return
        spin_until_stopped(ex, stop)
    except StartupInterrupted:
        pass                           # stopped while starting: the finally below
    finally:
        # every exit path (signal, an error, the context shut down by the node itself):
        # loop threads end before the context goes away, then the node's shutdown (a
        # plant's safe state), the guard worker, the context
        stop.set()
        if loop_thread is not None and loop_thread.is_alive():
            loop_thread.join(1.0)
        if node is not None:
            try:
                if hasattr(node, 'stop_loops'):
                    node.stop_loops()
                    if hasattr(node, 'final_report') and rclpy.ok(context=node.context):
                        node.final_report()   # last published counts, for the recorder
                node.shutdown()
            finally:
                if getattr(node, 'loop_node', None) is not None:
                    node.loop_node.destroy_node()
                node.destroy_node()
        guard_worker.shutdown()
        rclpy.try_shutdown()
        freeze_for_exit()
        ignore_late_signals()
