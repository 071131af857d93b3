"""The main job's chirp stage (``sea_vsic_demo`` stage 1/2): wall time and its breakdown.

    python benchmarks/bench_chirp_stage.py            # 3 runs, composed suite over ROS
    python benchmarks/bench_chirp_stage.py --runs 5 --keep /tmp/chirp_bench

Each run is a fresh Python process (as the main job: nothing imported beforehand but what
``demo_main`` imports before the stage) calling the real
``cli.run_excitation(DEMO_CHIRP, backend='ros')`` against the composed suite in lockstep
at 1 kHz, recording its own bag. The breakdown is taken from the stage's own calls,
timed where the experiment process waits for them:

* bring-up: ``Suite.start`` (processes, discovery, start gate);
* loop: ``Suite.wait_sim_time`` up to 25 s of sim time (+ the steps/s it implies);
* read-back: ``Suite.final_arrays`` (record/stop and the bag read back, the suite
  closing beside it), or where there is none ``BagProbe.arrays`` (record/stop, the bag
  read back, a next segment opened);
* close: ``Suite.close`` (the nodes' shutdown, the bag's last counts), however long it
  takes: it may run beside the analysis (``Suite.close_in_thread``), then it is part of
  after_read only as far as the analysis waits for it;
* after_read: everything after the read-back (close where it is waited for, analysis,
  matplotlib, summary, report) up to ``run_excitation``'s return;
* imports: the modules ``run_excitation`` loads (the ROS backend), timed before it.

total = imports + ``run_excitation``'s wall time; cpu = the CPU time (user + system) of
the run's process and every process it started (the suite, its bag writer), including
the process's own start-up: on a shared machine a steadier figure than the wall times.

Figures only; nothing is asserted. Run on a quiet machine and print ``uptime`` beside
them: the loop and the imports are CPU-bound.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

CHILD_FLAG = '--one-run'


def one_run(out: str) -> dict:
    """One chirp stage in this process; returns its timings (s)."""
    from sea_experiments import cli, report          # what demo_main has loaded by then
    from sea_experiments.experiment_spec import parse_experiment
    t_import = time.monotonic()     # run_excitation's own imports, done here to time them
    from sea_experiments.runs import excitation, suite as suite_mod  # noqa: F401
    from sea_experiments.runs import operator, params_file  # noqa: F401
    t_import = time.monotonic() - t_import

    marks: dict[str, float] = {}

    def timed(cls, name, key):
        orig = getattr(cls, name)

        def wrapper(*a, **kw):
            t = time.monotonic()
            try:
                return orig(*a, **kw)
            finally:
                marks[key] = marks.get(key, 0.0) + time.monotonic() - t
                marks[key + '_end'] = time.monotonic()
        setattr(cls, name, wrapper)

    timed(suite_mod.Suite, 'start', 'bringup')
    timed(suite_mod.Suite, 'wait_sim_time', 'loop')
    # the final read: Suite.final_arrays (record/stop, the suite closing beside the
    # read-back); where there is none, BagProbe.arrays (record/stop, read-back, next segment)
    if hasattr(suite_mod.Suite, 'final_arrays'):
        timed(suite_mod.Suite, 'final_arrays', 'readback')
    else:
        from sea_experiments.runs import bag_probe
        timed(bag_probe.BagProbe, 'arrays', 'readback')
    timed(suite_mod.Suite, 'close', 'close')
    spec = parse_experiment(cli.DEMO_CHIRP, 'sea_vsic_demo:chirp')
    env = cli._env(None)
    folder = report.run_folder(out, 'bench_chirp')
    t0 = time.monotonic()
    _, summary = cli.run_excitation(spec, out, 'ros', env, lambda msg: None, folder=folder)
    t_end = time.monotonic()
    bag = summary['bags'].get('base') or {}
    r = summary['results'][0]['error_vs_sampled_model']
    return {'total': t_import + t_end - t0, 'imports': t_import,
            'bringup': marks.get('bringup', 0.0),
            'loop': marks.get('loop', 0.0), 'readback': marks.get('readback', 0.0),
            'close': marks.get('close', 0.0),
            'after_read': t_end - marks.get('readback_end', t_end),
            'received': bag.get('received'), 'written': bag.get('written'),
            'dropped': bag.get('dropped'),
            'mean_mag_err_pct': r['mean_magnitude_error_pct'], 'folder': str(folder)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--runs', type=int, default=3)
    ap.add_argument('--keep', metavar='DIR', help='write the run folders here (default: a '
                    'temporary folder, removed afterwards)')
    ap.add_argument(CHILD_FLAG, metavar='OUT', help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one_run:
        print(json.dumps(one_run(a.one_run)), flush=True)
        return 0
    with open('/proc/loadavg') as f:
        print(f'load average before: {" ".join(f.read().split()[:3])}')
    tmp = None if a.keep else tempfile.TemporaryDirectory(prefix='bench_chirp_')
    out = a.keep or tmp.name
    cols = ('total', 'imports', 'bringup', 'loop', 'readback', 'close', 'after_read', 'cpu')
    print(f'{"run":>3} ' + ' '.join(f'{c:>14}' for c in cols) + '   steps/s  bag rx/written/dropped')
    rows = []
    for i in range(a.runs):
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        p = subprocess.run([sys.executable, os.path.abspath(__file__), CHILD_FLAG, out],
                           capture_output=True, text=True)
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime - cpu0.ru_stime
        line = p.stdout.strip().splitlines()[-1] if p.stdout.strip() else ''
        if p.returncode != 0 or not line.startswith('{'):
            print(f'{i:>3} failed (exit {p.returncode}):\n{p.stderr[-3000:]}')
            continue
        r = json.loads(line)
        r['cpu'] = cpu
        rows.append(r)
        steps = 25_000 / r['loop'] if r['loop'] > 0 else float('nan')
        print(f'{i:>3} ' + ' '.join(f'{r[c]:>12.2f} s' for c in cols) +
              f'  {steps:8.0f}  {r["received"]}/{r["written"]}/{r["dropped"]}')
    if rows:
        print('med ' + ' '.join(f'{statistics.median(r[c] for r in rows):>12.2f} s'
                                for c in cols))
    with open('/proc/loadavg') as f:
        print(f'load average after: {" ".join(f.read().split()[:3])}')
    if tmp is not None:
        tmp.cleanup()
    return 0 if len(rows) == a.runs else 1


if __name__ == '__main__':
    sys.exit(main())
