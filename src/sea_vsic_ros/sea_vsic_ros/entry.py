"""The node executables' entry points (``setup.py`` console_scripts): quiet from the
first instant.

A terminal's Ctrl-C reaches every process of the launch at once, also one still
importing rclpy, numpy and scipy (seconds on a loaded box) before its ``main`` has
installed the stop handler (``nodes.timing.install_stop_handler``); Python's default
SIGINT handler would print a KeyboardInterrupt traceback from the middle of an import.
Here SIGINT and SIGTERM end the process with exit code 0 until ``main`` takes over:
nothing has been started yet, so there is nothing to stop.

And the exit code is the one ``main`` gave, every time. Once ``main`` has returned (its
orderly stop done: the plant's safe state, the bag closed, the context shut down), the
process waits for its non-daemon threads, flushes stdout and stderr, and ends with
``os._exit``, without the interpreter's finalization. CPython 3.11 ends a daemon thread
that asks for the GIL during finalization with ``pthread_exit``; a thread that was
waiting in rclpy's C++ (an executor's ``wait``, GIL released) then unwinds through a
``noexcept`` frame and the process aborts ("terminate called without an active
exception", exit code -6). Under load this hit 1 of 15 SIGTERMs of the reference
generator, whose loop executor had not yet left its wait. Nothing the finalization
would do matters once the node has stopped.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import threading
import traceback

# the standard library only (and params_yaml for a params file): nothing slow yet
from .runtime import guard_worker, spare_writer
from .runtime.launcher_watch import watch_launcher


def _nothing_started_yet(signum, frame):
    raise SystemExit(0)


def _exit_code(code) -> int:
    """``sys.exit``'s conventions: None is 0, an int is itself, anything else is
    printed to stderr and is 1."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code & 0xFF
    print(code, file=sys.stderr)
    return 1


def _end_process(code: int) -> None:
    # a guard worker started before ``main`` (``sea_suite``) ends on every path, also when
    # ``main`` returned before its own ``finally`` stops it; its pool's thread is one of
    # the non-daemon threads joined below
    guard_worker.shutdown()
    me = threading.current_thread()
    for t in threading.enumerate():
        # what the finalization would have waited for (the exit deadline armed by the
        # node's stop bounds a thread that never ends)
        if t is not me and not t.daemon and t.is_alive():
            t.join()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    os._exit(code)


def _run(module: str, func: str = 'main', prepare=None):
    signal.signal(signal.SIGINT, _nothing_started_yet)
    signal.signal(signal.SIGTERM, _nothing_started_yet)
    watch_launcher()        # started by Bringup: end with the process that started it
    try:
        if prepare is not None:
            prepare()
        code = _exit_code(getattr(importlib.import_module(module), func)())
    except SystemExit as exc:
        code = _exit_code(exc.code)
    except BaseException:  # noqa: BLE001 - printed as the interpreter would, then exit 1
        traceback.print_exc()
        code = 1
    _end_process(code)


def _start_helper_processes():
    """The composed suite's two helper processes, each a Python of its own that imports
    for about a second (the guard's worker scipy, the bag writer rosbags), start first:
    beside this process's own imports, not after them (``--help`` starts neither)."""
    if any(a in ('-h', '--help') for a in sys.argv[1:]):
        return
    guard_worker.prestart()
    spare_writer.start_if_recording(sys.argv)


def sea_suite():
    return _run('sea_vsic_ros.nodes.sea_suite', prepare=_start_helper_processes)


def vsic_controller():
    return _run('sea_vsic_ros.nodes.vsic_controller')


def reference_generator():
    return _run('sea_vsic_ros.nodes.reference_generator')


def ethercat_bridge():
    return _run('sea_vsic_ros.nodes.ethercat_bridge')


def plant_sim():
    return _run('sea_plant_sim.plant_sim_node')


def bag_recorder():
    return _run('sea_experiments.bag_recorder')
