"""The composed loop on the real pedal: ``sea_suite --plant ethercat``.

The EtherCAT bridge, the reference generator and the VSIC controller in ONE process, one
cycle thread: ``read`` (one EtherCAT exchange: it sends the output image of the last
cycle, receives the inputs) -> ``ReferenceGeneratorNode.compute`` ->
``VSICControllerNode.compute`` -> ``PlantSupervisor`` (the bridge's) -> ``write`` (the
next output image). That is ``runtime.cycle.Cycle`` with the bridge as the plant, driven
by ``runtime.loop.RealtimeLoop``, the same driver as the standalone bridge's cycle thread.

The three nodes keep their names (``/sea/ethercat_bridge``, ``/sea/reference_generator``,
``/sea/vsic_controller``), parameters, services (``plant/enable``, ``plant/estop``) and
diagnostics; ``plant/state``, ``reference/torque`` and ``controller/command`` are still
published every cycle, from the publisher thread (``outbox.Outbox``). Everything else
(the pair's one staging point, the guard worker, the publisher thread) is
``composed.ComposedSuite``'s.

EtherCAT specifics: the bus is brought up in the cycle thread (at
``ethercat.rt_priority``) while the suite is built, so a bus that does not come up is a
start-up error, and from OP on the cycle follows without a gap (the slave's
process-data watchdog). A cycle without a sample (working-counter miss, bus recovery)
computes nothing: the last output image goes out again, and the bridge's own miss limit
and the command watchdog bound how long. If the process dies (SIGKILL), nothing writes
the outputs any more: the slave's SM watchdog takes the drive out of OPERATION ENABLED
within ``sm_watchdog_ms`` of the slave config (test_ethercat_composed.py measures it).
"""

from __future__ import annotations

import time

from . import contract as c
from ..runtime.loop import RealtimeLoop
from .composed import ComposedSuite
from .ethercat_bridge import EthercatBridgeNode


class EthercatSuite(ComposedSuite):
    """``ComposedSuite`` with the EtherCAT bridge node as the plant (real time only)."""

    LAYOUT = 'ethercat'

    def __init__(self, transport=None):
        super().__init__(plant_factory=lambda composed: EthercatBridgeNode(
            composed=composed, transport=transport))
        p = self.plant
        self.bridge = p.bridge
        self.no_sample = 0           # cycles without a sample (WKC miss, bus not OP)
        self._sample = None
        v = p.params.values
        self._rt = RealtimeLoop(self.period_ns, self._step, name='ethercat-cycle',
                                max_backlog=0, spin_margin_ns=0,
                                priority=int(v['ethercat.rt_priority']),
                                on_step_error=self._step_error, setup=self.bridge.bring_up,
                                hold_gil=True)
        p.loop_driver = self._rt
        self.outbox.start()
        self._rt.start()
        p.wait_bring_up(self._rt)
        p._started = True
        p._t_start = time.monotonic_ns()
        p.log_running()

    # -- the cycle --------------------------------------------------------------------------
    def _read(self, stamp_ns: int) -> c.PlantState:
        t = time.monotonic_ns()
        for node in self.nodes:
            node.stats.tick(t)
        return self._sample            # a PlantSample is a PlantState

    def _step(self, k: int, deadline_ns: int):
        s = self.bridge.read_cycle()
        if s is None:
            self.no_sample += 1
            return
        self._sample = s
        self._record(self.cycle.step(k, s.stamp_ns))

    def _step_error(self, exc: BaseException):
        self.outbox.log(self.plant.get_logger().error,
                        f'cycle exception: {self._rt.last_error}')
        self.bridge.trip(f'cycle_exception: {exc!r}')

    def _report(self) -> dict:
        out = super()._report()
        out['cycles_without_sample'] = self.no_sample
        return out

    # -- drivers ------------------------------------------------------------------------
    def start(self):
        """The cycle runs from bring-up on (see the constructor)."""

    def stop(self):
        self._stop.set()
        self.bridge.trip('node shutdown')     # the last images say "disable voltage"
        self.outbox.stop()
