"""Whether a thread of this process has Python work now: the composed lockstep cycle
(a thread that never blocks) shares the GIL only while some other thread needs it.

A thread that never blocks keeps the GIL until the interpreter's switch interval (5 ms)
forces it out, so every time another thread gives the GIL back (any blocking call: a pipe
read, an rcl wait) it waits up to 5 ms to get it again. A parameter request that hands
the GIL back a hundred times while it runs (its exact test in the guard worker, its log
lines, its answer) then takes half a second. ``GilDemand`` tells the cycle when to step
aside: during a callback that declared itself (``working``) and for a short while after
any executor work (``mark``).
"""

from __future__ import annotations

import contextlib
import threading
import time

__all__ = ['GilDemand']


class GilDemand:
    """Open work of other threads: ``working()`` around a callback, ``mark()`` after one."""

    def __init__(self):
        self._lock = threading.Lock()
        self._open = 0
        self._last_ns = -10**18

    def mark(self) -> None:
        """Work was just done (e.g. an executor ``spin_once`` that handled a callback)."""
        self._last_ns = time.monotonic_ns()

    @contextlib.contextmanager
    def working(self):
        """The calling thread has work until the block ends."""
        with self._lock:
            self._open += 1
        try:
            yield
        finally:
            with self._lock:
                self._open -= 1
            self._last_ns = time.monotonic_ns()

    def wanted(self, now_ns: int, within_ns: int) -> bool:
        """A thread works now, or did within ``within_ns`` of ``now_ns``."""
        return self._open > 0 or now_ns - self._last_ns < within_ns
