#!/usr/bin/env python3
"""Imitate a noisy VM host: take the CPU away from everything else, in bursts.

On each core a SCHED_FIFO 80 process (above every thread of the project) spins for
``--busy`` ms, then sleeps about ``--period - --busy`` ms (x0.5-1.5 at random), and every
``--stall-every`` s (x0.5-1.5) spins for ``--stall`` ms at once: what host CPU steal looks
like from inside the VM, which SCHED_FIFO inside the VM cannot prevent (the EtherCAT
tests are the ones it stresses most: cycle rate, working-counter misses, DDS stalls).

Used to check the margins of the timing tests (root; the kernel's RT throttling leaves
5 % of each second to the rest)::

    sudo python scripts/host_steal.py --seconds 900 &                 # 30 % + 30 ms stalls
    scripts/test.sh                                                   # all passed
    sudo python scripts/host_steal.py --busy 5 --stall 60 --stall-every 1.5 --seconds 300 &
    python -m pytest test/test_ethercat_integration.py test/test_ethercat_ros_loop.py
"""

from __future__ import annotations

import argparse
import os
import random
import time


def spin(seconds: float) -> None:
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        pass


def steal(cpu: int, busy: float, period: float, stall: float, stall_every: float,
          seconds: float) -> None:
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80))
    rng = random.Random(cpu)
    t_end = time.monotonic() + seconds
    next_stall = time.monotonic() + rng.uniform(0, stall_every)
    while time.monotonic() < t_end:
        now = time.monotonic()
        if stall > 0 and now > next_stall:
            spin(stall)
            next_stall = now + stall_every * rng.uniform(0.5, 1.5)
        else:
            spin(busy)
        time.sleep(max(0.0, period - busy) * rng.uniform(0.5, 1.5))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--busy', type=float, default=3.0, help='burst length [ms]')
    ap.add_argument('--period', type=float, default=10.0, help='mean burst period [ms]')
    ap.add_argument('--stall', type=float, default=30.0, help='long stall [ms], 0 = none')
    ap.add_argument('--stall-every', type=float, default=2.0, help='mean stall period [s]')
    ap.add_argument('--seconds', type=float, default=300.0)
    a = ap.parse_args(argv)
    pids = []
    for cpu in sorted(os.sched_getaffinity(0)):
        pid = os.fork()
        if pid == 0:
            try:
                steal(cpu, a.busy / 1e3, a.period / 1e3, a.stall / 1e3, a.stall_every,
                      a.seconds)
            finally:
                os._exit(0)
        pids.append(pid)
    try:
        for pid in pids:
            os.waitpid(pid, 0)
    except KeyboardInterrupt:
        for pid in pids:
            os.kill(pid, 9)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
