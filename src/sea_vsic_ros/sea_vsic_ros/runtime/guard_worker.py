"""The passivity guard's exact test in a worker process (ROS-free: the worker loads
no rclpy and no message package).

The exact test of a parameter change takes 10-150 ms of Python numerics. Run in the
node's own process, it holds the GIL beside the loop thread and delays cycles (30
guarded changes in 0.23 s added 18 late periods at 1 kHz). ``PassivityGuard.check``
therefore sends the decision here: one worker process (spawned on first use, reused),
and the calling thread (the executor serving ``set_parameters``) waits on a pipe
without the GIL while the cycle thread runs on.

The controller's and the generator's dry-run builds of a candidate set (discretisation
and sampled-stability check, milliseconds of numpy that hold the GIL) run there too
(``call``).

The worker runs the same ``PassivityGuard`` code in-process (``evaluate`` + ``reason``),
so the verdict and the reason are exactly the node's; ``guard_decision`` hands
``decide`` the module-level function to run there, so this module needs nothing of the
guard. The worker exits when its parent dies (a SIGKILL of the node leaves no orphan).
It ignores SIGINT: a terminal's Ctrl-C goes to the whole process group, and the node
owns the shutdown -- it stops the worker itself (``shutdown``, bounded in time) on every
exit path of its entry point. A worker that died is replaced once per call; if that
fails too the exception propagates and the guard refuses the change (under ``enforce``
it never guesses).

``SEA_VSIC_GUARD_WORKER=0`` in the environment runs the check in-process (the offline
tools, the worker itself).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from multiprocessing import resource_tracker

ENV = 'SEA_VSIC_GUARD_WORKER'

_lock = threading.Lock()
_pool = None
stats = {'checks': 0, 'seconds': 0.0, 'pid': None}


def enabled() -> bool:
    return os.environ.get(ENV, '1') not in ('0', 'false', 'off')


def _children_at_normal_priority():
    """Processes this thread starts run at SCHED_OTHER (SCHED_RESET_ON_FORK): a worker
    spawned from a SCHED_FIFO thread (``rt_priority`` puts every thread of a node at
    FIFO) would otherwise start Python and import scipy at real-time priority, ahead of
    the loops of every process on the machine."""
    try:
        policy = os.sched_getscheduler(0)
        if policy & os.SCHED_RESET_ON_FORK:
            return
        if policy in (os.SCHED_FIFO, os.SCHED_RR):
            os.sched_setscheduler(0, policy | os.SCHED_RESET_ON_FORK, os.sched_getparam(0))
    except (AttributeError, OSError):
        pass


@contextmanager
def _sigint_blocked_in_children():
    """SIGINT blocked in this thread while it spawns the worker: the child inherits the
    mask through exec, so a Ctrl-C during its start-up (before ``_init`` ignores SIGINT)
    stays pending and is then discarded, not a KeyboardInterrupt traceback. (The
    standard library's resource tracker starts the same way.) A process-directed SIGINT
    meanwhile goes to another thread of this process; Python still handles it on the
    main thread."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _init(parent_pid: int):
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # (drops a pending one, too)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    os.environ[ENV] = '0'          # the worker decides in-process
    try:                           # and never at real-time priority (see above)
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError:
        pass

    def watch():
        while True:
            if os.getppid() != parent_pid:
                os._exit(0)
            time.sleep(0.2)
    threading.Thread(target=watch, daemon=True).start()
    # the analysis library (scipy, about a second) loads in the worker only, here at
    # its start, so that the first check pays no import (lazy in the node's process)
    from .. import analysis  # noqa: F401


def _executor():
    global _pool
    _children_at_normal_priority()      # the pool spawns its worker from this thread
    with _lock:
        if _pool is None:
            _pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=1, mp_context=multiprocessing.get_context('spawn'),
                initializer=_init, initargs=(os.getpid(),))
        return _pool


def _submit(func, *args):
    # the resource tracker first: starting it unblocks SIGINT in the calling thread
    # (multiprocessing.resource_tracker.ensure_running), which would undo the block
    resource_tracker.ensure_running()
    with _sigint_blocked_in_children():      # the pool spawns its worker in submit
        return _executor().submit(func, *args)


def _reset(timeout: float = 0.0):
    """Drop the pool and end its worker (within about ``timeout`` s, at least 50 ms).
    concurrent.futures joins the worker at interpreter exit without a time-out, so the
    worker must be gone before: a check (or a stuck one) never holds the exit."""
    global _pool
    with _lock:
        pool, _pool = _pool, None
    if pool is None:
        return
    procs = list((getattr(pool, '_processes', None) or {}).values())
    manager = getattr(pool, '_executor_manager_thread', None)
    pool.shutdown(wait=False, cancel_futures=True)
    t_end = time.monotonic() + timeout
    for p in procs:
        # the worker holds no state: SIGTERM (default action, no Python teardown of its
        # numpy/scipy) ends it at once, whatever it computes; SIGKILL if that fails
        p.terminate()
        p.join(max(0.05, t_end - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(0.5)
    if manager is not None and manager.is_alive():
        manager.join(max(0.05, t_end - time.monotonic()))


def _run(func, args, timeout: float):
    """``func(*args)`` in the worker process; a worker that died is replaced once."""
    for attempt in (0, 1):
        try:
            return _submit(func, *args).result(timeout)
        except BrokenProcessPool:
            _reset()
            if attempt:
                raise


def decide(func, *args, timeout: float = 60.0):
    """A guard check in the worker process, counted in ``stats``: ``func(*args)`` (a
    module-level function, ``guard_decision`` gives it) returns ``(answer, pid,
    seconds)``; this returns the answer."""
    answer, pid, seconds = _run(func, args, timeout)
    stats['checks'] += 1
    stats['seconds'] += seconds
    stats['pid'] = pid
    return answer


def call(func, *args, local: bool = False, timeout: float = 60.0):
    """``func(*args)`` (a module-level function) in the worker process; here when the
    worker is off or ``local`` (start-up, before any loop runs). Exceptions propagate."""
    if local or not enabled():
        return func(*args)
    return _run(func, args, timeout)


def prestart():
    """Spawn the worker now (in the background), so the first check does not wait."""
    if enabled():
        return _submit(int, 0)
    return None


def shutdown(timeout: float = 0.5):
    """Stop the worker process within about ``timeout`` s (the entry points call it on
    their way out, after the nodes stopped asking)."""
    _reset(timeout)
