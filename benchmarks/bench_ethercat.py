#!/usr/bin/env python3
"""EtherCAT timing over the virtual link: pysoem master + bridge vs the soft slave.

Creates a private network namespace with a veth pair (root; no frame leaves it),
runs the bridge cycle at 1 kHz with the drive enabled for --seconds (default 60) and
prints: achieved rate, period p50/p99/max, late cycles (> 1.5 ms), overruns,
working-counter misses, process-data round trip p50/p99.

    sudo python benchmarks/bench_ethercat.py                 # normal scheduling
    sudo python benchmarks/bench_ethercat.py --rt-priority 40  # SCHED_FIFO cycle + slave
"""

import argparse
import json
import subprocess
import sys

from sea_vsic_ros.ethercat.soft_slave.netns import in_netns, virtual_segment, why_unavailable


def run(seconds: float, rt_priority: int) -> dict:
    with virtual_segment('sv_bench') as ns:
        argv = [sys.executable, '-m', 'sea_vsic_ros.ethercat.soft_slave.scenarios', 'bench',
                '--seconds', str(seconds), '--rt-priority', str(rt_priority)]
        r = subprocess.run(in_netns(ns, argv), capture_output=True, text=True,
                           timeout=seconds + 60)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith('RESULT ')]
    if r.returncode or not line:
        raise SystemExit(f'benchmark failed:\n{r.stdout}\n{r.stderr}')
    return json.loads(line[-1][7:])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=60.0)
    ap.add_argument('--rt-priority', type=int, default=0)
    args = ap.parse_args()
    reason = why_unavailable()
    if reason:
        print(f'bench_ethercat: cannot run: {reason}', file=sys.stderr)
        return 2
    res = run(args.seconds, args.rt_priority)
    print(f'EtherCAT over veth, {res["seconds"]:.0f} s at 1 kHz, scheduling: '
          f'{res["cycle_thread"]} (slave rt priority {res["rt_priority"]})')
    print(f'  cycles              {res["cycles"]}')
    print(f'  achieved rate       {res["achieved_rate_hz"]:.1f} Hz')
    print(f'  period p50/p99/max  {res["period_p50_ms"]:.3f} / {res["period_p99_ms"]:.3f} / '
          f'{res["period_max_ms"]:.3f} ms')
    print(f'  late (>1.5 ms)      {res["period_late"]}   overruns (skipped deadlines) '
          f'{res["overruns"]}')
    print(f'  WKC misses          {res["wkc_misses"]}')
    print(f'  round trip p50/p99  {res["exchange_p50_ms"]:.3f} / {res["exchange_p99_ms"]:.3f} ms')
    print(f'  safe state at end   {res["latched"]} {res["trip_reason"]}')
    print('JSON ' + json.dumps(res))
    return 0


if __name__ == '__main__':
    sys.exit(main())
