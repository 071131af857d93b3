#!/usr/bin/env python3
"""Benchmark: record 1 kHz plant/state + reference/torque + controller/command for 60 s.

    source env.sh && python benchmarks/bench_bag.py [--seconds 60] [--storage mcap]

Starts the bag_recorder and the synthetic traffic publisher as processes (own ROS
domain, LOCALHOST discovery), stops the recorder with SIGINT after the publisher ends,
reads the bag back with rosbags and prints received / written / in-bag counts per topic,
the drops, and the recorder's CPU time.
"""

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'src' / 'sea_experiments'))
from sea_experiments.bag import read_bag  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--seconds', type=float, default=60.0)
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--storage', default='mcap', choices=['mcap', 'sqlite3'])
    ap.add_argument('--domain', type=int, default=77)
    args = ap.parse_args()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(args.domain), PYTHONUNBUFFERED='1')
    count = int(args.seconds * args.rate)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'bag'
        rec = subprocess.Popen([sys.executable, '-m', 'sea_experiments.bag_recorder', '--ros-args',
                                '-p', f'output:={out}', '-p', f'storage:={args.storage}'],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for _ in range(20):
            if rec.stdout.readline().startswith('bag_recorder: recording'):
                break
        t0 = time.monotonic()
        pub = subprocess.run([sys.executable, '-m', 'sea_experiments.traffic', '--rate',
                              str(args.rate), '--count', str(count), '--timeout', '30'],
                             env=env, capture_output=True, text=True)
        published = next(json.loads(l.split(': ', 1)[1]) for l in pub.stdout.splitlines()
                         if l.startswith('traffic published'))
        time.sleep(1.0)
        rec.send_signal(signal.SIGINT)
        rec_out, _ = rec.communicate(timeout=60)
        cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
        summary = next(json.loads(l.split(': ', 1)[1]) for l in rec_out.splitlines()
                       if l.startswith('bag_recorder summary'))
        bag = read_bag(out, deserialize=False)
        print(f'published {count} cycles x 3 topics at {args.rate:g} Hz in '
              f'{published["elapsed_s"]:.1f} s (late cycles {published["late_cycles"]})')
        for t in ('/sea/plant/state', '/sea/reference/torque', '/sea/controller/command'):
            c = summary['topics'][t]
            print(f'{t:28s} published {count:6d} received {c["received"]:6d} written '
                  f'{c["written"]:6d} in bag {bag.counts.get(t, 0):6d} '
                  f'lost (middleware) {c["lost_reported_by_middleware"]}')
        missing = sum(count - summary['topics'][t]['received']
                      for t in ('/sea/plant/state', '/sea/reference/torque',
                                '/sea/controller/command'))
        print(f'dropped by recorder: {summary["dropped"]}; not received: {missing}; '
              f'child CPU {cpu.ru_utime + cpu.ru_stime:.1f} s over '
              f'{time.monotonic() - t0:.1f} s wall')
        return 0 if missing == 0 and summary['dropped'] == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
