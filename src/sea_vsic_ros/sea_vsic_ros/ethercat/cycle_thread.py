"""The standalone EtherCAT bridge's cycle thread: ``EthercatBridge.step()`` on the one
real-time loop driver (``runtime.loop.RealtimeLoop``). ROS-free. The composed loop drives
the bridge itself (``nodes.composed_ethercat``).
"""

from __future__ import annotations

from typing import Callable

from ..runtime.loop import RealtimeLoop
from .bridge import EthercatBridge, PlantSample


class CycleThread(RealtimeLoop):
    """Runs ``bridge.step()`` at the configured rate: the one real-time loop driver
    (``runtime.loop.RealtimeLoop``: absolute deadlines, optional SCHED_FIFO, overrun
    accounting). A backlog is dropped, not caught up (``max_backlog`` 0): a burst of
    back-to-back exchanges would only send old commands. An exception in a cycle is
    counted and trips the safe state; the cycle goes on (the bus must keep cycling for
    the slave's watchdog not to fault the drive)."""

    def __init__(self, bridge: EthercatBridge, on_sample: Callable[[PlantSample], None],
                 *, rt_priority: int = 0, bring_up: bool = False):
        self.bridge = bridge
        self.on_sample = on_sample
        super().__init__(int(round(1e9 / bridge.p.rate_hz)), self._cycle,
                         name='ethercat-cycle', max_backlog=0, spin_margin_ns=0,
                         priority=rt_priority, on_step_error=self._cycle_error,
                         # bring-up in this thread (at its priority): from OP on, the
                         # slave's process-data watchdog wants the cycle to follow
                         setup=bridge.bring_up if bring_up else None)

    overruns = property(lambda self: self.missed)

    def _cycle(self, k: int, deadline_ns: int) -> None:
        sample = self.bridge.step()
        if sample is not None:
            self.on_sample(sample)

    def _cycle_error(self, exc: BaseException) -> None:
        self.bridge.log(f'cycle exception: {self.last_error}')
        self.bridge.trip(f'cycle_exception: {exc!r}')
