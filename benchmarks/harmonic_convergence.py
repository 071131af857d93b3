"""The harmonic (lifted) test's shortage against the number of aliases M, and its time
per check: brake pedal P-P spring at 1 kHz, Kref 0/100/200, delay 0
and 1 (docs/passivity_analysis.md prints this table).

    python benchmarks/harmonic_convergence.py
"""

import os
import time

from sea_vsic_ros.analysis.sampled import check_passivity_sampled, harmonic_shortage
from sea_vsic_ros.config import SystemConfig
from sea_vsic_ros.params_yaml import load_params_yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MS = (1, 2, 4, 8, 16, 32)


def main():
    base = SystemConfig.from_flat(load_params_yaml(os.path.join(ROOT, 'config',
                                                                'brake_pedal.yaml')))
    ts = base.loop.period
    print('| Kref, d | fundamental | ' + ' | '.join(f'M = {m}' for m in MS)
          + ' | limit (2 S32 - S16) |')
    print('|---' * (len(MS) + 3) + '|')
    times = {m: [] for m in MS}
    for kref in (0.0, 100.0, 200.0):
        cfg = base.with_values(**{'environment.stiffness': kref})
        for d in (0, 1):
            fund = check_passivity_sampled(cfg, ts, d).shortage
            sh = []
            for m in MS:
                t0 = time.perf_counter()
                sh.append(harmonic_shortage(cfg, ts, d, m)[0])
                times[m].append(time.perf_counter() - t0)
            print(f'| {kref:g}, {d} | {fund:.5g} | ' + ' | '.join(f'{x:.5g}' for x in sh)
                  + f' | {2 * sh[-1] - sh[-2]:.5g} |')
    print('time per check: ' + ', '.join(f'M = {m}: {1e3 * min(t):.0f} ms'
                                         for m, t in times.items()))


if __name__ == '__main__':
    main()
