"""How long a guarded parameter change takes to be answered, composed vs three processes,
side by side in one run: the fuzz test's simultaneous pairs (a controller change and a
reference-generator change sent at the same instant, each passive against the other's
old value, jointly non-passive, so one is refused with its passive range), each followed
by the reset of the accepted side, on a lockstep suite that keeps stepping.

    python benchmarks/bench_param_latency.py [--pairs 15] [--rounds 3]

Prints ms per pair (send to both answers, plus the reset) per layout and round.
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'test'))

import test_guard_fuzz as F  # noqa: E402
from nodes_support import Probe  # noqa: E402
from sea_experiments.runs.domains import acquire_domain  # noqa: E402
from sea_vsic_ros.bringup import Bringup  # noqa: E402


def run(layout: str, pairs: list, log_dir: str) -> float:
    probe = Probe(record=())
    try:
        with Bringup(F.FILES, overrides=F.overrides('lockstep'), env=dict(os.environ),
                     log_dir=log_dir, layout=layout) as b:
            b.wait_connected(timeout=60)
            probe.wait_diagnostics(F.CTRL, lambda d: d.get('peer_parameters_known') == 'true',
                                   30)
            s = F.Sender(probe)
            t0 = time.perf_counter()
            for c1, e1 in pairs:
                got = s.send({F.CTRL: c1, F.REF: e1})
                for node in sorted(got, key=lambda k: not got[k]):
                    if got[node]:
                        s.send({node: F.C0 if node == F.CTRL else F.E0})
            return (time.perf_counter() - t0) / len(pairs)
    finally:
        probe.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--pairs', type=int, default=15)
    ap.add_argument('--rounds', type=int, default=3)
    a = ap.parse_args(argv)
    domain, lock = acquire_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    rng = random.Random(5)
    got = {'composed': [], 'separate': []}
    for r in range(a.rounds):
        for layout in got:
            pairs = [F.simultaneous_pair(rng, F.delay_of(layout)) for _ in range(a.pairs)]
            ms = 1e3 * run(layout, pairs, f'/tmp/bench_param_latency/{layout}_{r}')
            got[layout].append(ms)
            print(f'round {r + 1} {layout:9s}: {ms:6.0f} ms per pair (load '
                  f'{os.getloadavg()[0]:.1f})', flush=True)
    for layout, v in got.items():
        print(f'{layout:9s}: median {statistics.median(v):.0f} ms per pair, '
              f'max {max(v):.0f} ms ({a.rounds} rounds of {a.pairs})')
    lock.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
