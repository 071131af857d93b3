"""The stop handler and the guard worker on the way out, without ROS (real processes,
real signals).

* a SIGINT that lands while the main thread holds a lock (as inside ``rclpy.ok()``)
  only sets the flag: the program sees it and exits 0;
* a process whose orderly stop hangs is ended by the kernel at the deadline (SIGALRM);
* a SIGINT while the process is still ``starting`` abandons the start-up;
* the guard worker ignores SIGINT (a terminal's Ctrl-C reaches it with the group), and
  ``guard_worker.shutdown`` ends it, bounded in time.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

PRELUDE = textwrap.dedent('''
    import sys, threading, time
    from sea_vsic_ros.nodes import timing
    stop = timing.StopRequest(starting={starting})
    timing.install_stop_handler(stop, deadline_s={deadline})
    print('READY', flush=True)
''')


def _start(body: str, starting=False, deadline=4):
    code = PRELUDE.format(starting=starting, deadline=deadline) + textwrap.dedent(body)
    p = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    assert p.stdout.readline().strip() == 'READY'
    return p


def test_a_signal_inside_a_locked_section_only_sets_the_flag():
    # the main thread is (nearly always) inside `with lock:` when the signal lands, as
    # the spin loop is inside rclpy.ok(); a handler that took the lock would hang
    p = _start('''
        lock = threading.Lock()
        while True:
            with lock:
                if stop.is_set():
                    break
                sum(range(20000))
        with lock:
            print('stopped by', stop.signum, flush=True)
    ''')
    time.sleep(0.3)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=10)
    assert p.returncode == 0 and f'stopped by {int(signal.SIGINT)}' in out, out
    assert time.monotonic() - t0 < 2.0
    assert 'Traceback' not in out


def test_a_stop_that_hangs_is_ended_by_the_kernel_at_the_deadline():
    p = _start('''
        lock = threading.Lock()
        lock.acquire()
        while True:
            time.sleep(0.05)
            if stop.is_set():
                lock.acquire()        # the orderly stop hangs
    ''', deadline=1)
    t0 = time.monotonic()
    p.send_signal(signal.SIGTERM)
    p.communicate(timeout=10)
    took = time.monotonic() - t0
    assert p.returncode == -signal.SIGALRM
    assert 0.9 < took < 3.0, took


def test_a_signal_while_starting_abandons_the_start_up():
    p = _start('''
        try:
            time.sleep(30)            # building the nodes
            print('built', flush=True)
        except timing.StartupInterrupted:
            print('abandoned', stop.starting, flush=True)
    ''', starting=True)
    time.sleep(0.2)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=10)
    assert p.returncode == 0 and 'abandoned False' in out, out
    assert time.monotonic() - t0 < 2.0


def test_the_guard_worker_ignores_sigint_and_shutdown_ends_it():
    from sea_vsic_ros.runtime import guard_worker
    if not guard_worker.enabled():
        pytest.skip('guard worker disabled in this environment')
    try:
        assert guard_worker.call(os.getpid, timeout=120) != os.getpid()
        pid = guard_worker.call(os.getpid)
        os.kill(pid, signal.SIGINT)
        time.sleep(0.3)
        assert guard_worker.call(os.getpid) == pid          # still there, same worker
    finally:
        t0 = time.monotonic()
        guard_worker.shutdown(0.5)
        took = time.monotonic() - t0
    assert took < 1.5, took
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
