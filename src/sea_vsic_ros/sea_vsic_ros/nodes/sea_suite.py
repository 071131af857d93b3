"""The ``sea_suite`` executable's entry point: ``--plant sim|ethercat``, the stop handler,
the context, the executor and the orderly stop of the composed suite.

What the process runs is ``nodes.composed.ComposedSuite`` (the simulator as the plant)
or ``nodes.composed_ethercat.EthercatSuite`` (the EtherCAT bridge); ``sea_suite --help``
prints ``nodes.composed``'s description. Kept apart from both suites so that the
EtherCAT suite, which derives from the composed one, and the entry point, which builds
either, import each other in one direction only.
"""

from __future__ import annotations

import sys

import rclpy

from . import composed
from ..runtime import guard_worker
from .cli_help import exit_if_help
from .composed_ethercat import EthercatSuite
from .dds_profile import use_loop_profile
from .heap import freeze_for_exit, freeze_startup_heap
from .timing import (StartupInterrupted, StopRequest, ignore_late_signals,
                     install_stop_handler, make_executor, spin_until_stopped)
from ..runtime.loop import set_realtime_priority
from ..startup import StartupError
from ..startup import exit_on_startup_error   # one line + exit 2, not a traceback

PLANTS = ('sim', 'ethercat')


def plant_choice(args) -> str:
    """``--plant sim|ethercat`` (before ``--ros-args``; default sim): the simulator
    (plant_sim) or the EtherCAT bridge (ethercat_bridge, ``nodes.composed_ethercat``)."""
    own = list(args[1:])
    if '--ros-args' in own:
        own = own[:own.index('--ros-args')]
    plant = 'sim'
    for i, a in enumerate(own):
        if a == '--plant':
            plant = own[i + 1] if i + 1 < len(own) else ''
        elif a.startswith('--plant='):
            plant = a.split('=', 1)[1]
    if plant not in PLANTS:
        raise StartupError(f'sea_suite --plant: expected one of {list(PLANTS)}, got '
                           f'{plant!r}', 'sea_suite --plant ethercat --ros-args ... for '
                           'the pedal, --plant sim (default) for the simulator')
    return plant


def main(args=None):
    """Entry point: as ``run_node`` for the three nodes of one process."""
    if args is None:
        args = sys.argv
    # --help answers before anything starts, with the suite's description
    exit_if_help(composed.__name__, args)
    stop = StopRequest(starting=True)
    install_stop_handler(stop)         # before anything slow (see StopRequest)
    try:
        with exit_on_startup_error():
            plant = plant_choice(args)
            dds = use_loop_profile()
            rclpy.init(args=args,
                       signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    except StartupInterrupted:
        rclpy.try_shutdown()
        return 0
    # GIL hand-over 0.1 ms (default 5 ms): the executor thread's Python (parameter
    # services) must yield to the 1 ms cycle well inside its period, not after 5 ms
    sys.setswitchinterval(0.0001)
    suite = None
    try:
        with exit_on_startup_error():
            if plant == 'ethercat':
                suite = EthercatSuite()
            else:
                suite = composed.ComposedSuite()
        if stop.is_set():
            return 0
        suite.plant.get_logger().info(dds)
        kind = suite.plant.get_parameter('executor').value
        ex = make_executor(kind)
        for node in suite.nodes:
            ex.add_node(node)
        prio = int(suite.plant.get_parameter('rt_priority').value)
        if prio:
            n = set_realtime_priority(prio, suite.plant.get_logger())
            suite.plant.get_logger().info(f'SCHED_FIFO {prio} on {n} threads')
        freeze_startup_heap()          # no full collection of start-up objects at run time
        suite.start()
        if prio:
            # threads started since (publisher thread, guard worker pipes) run at prio
            # too: any thread that holds the GIL must not be preempted by normal load
            suite.plant.create_timer(1.0, lambda: set_realtime_priority(prio))
        stop.starting = False
        spin_until_stopped(ex, stop, on_work=suite.executor_worked)
    except StartupInterrupted:
        pass                           # stopped while starting: the finally below
    finally:
        # every exit path: the cycle stops (the plant takes its safe state), then the
        # publisher thread, each node's shutdown, the guard worker, the context
        stop.set()
        try:
            if suite is not None:
                suite.stop()
                for node in suite.nodes:
                    try:
                        node.shutdown()
                    finally:
                        node.destroy_node()
        finally:
            guard_worker.shutdown()
            rclpy.try_shutdown()
            freeze_for_exit()
            ignore_late_signals()
    return 0


if __name__ == '__main__':
    sys.exit(main())
