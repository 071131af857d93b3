#!/usr/bin/env python3
"""Benchmark of the ROS-free control core: one VSIC step, one VE step (microseconds).

    python benchmarks/bench_core.py [--steps N]

Prints the best and median of 7 repeats (us per call) for the brake-pedal configuration
with the structures the suite runs. Target: one controller step <= 20 us.
"""

import argparse
import statistics
import time

from sea_vsic_ros.config import EnvironmentParams, SystemConfig
from sea_vsic_ros.core import ControllerLimits, ReferenceGenerator, VSICController

CASES = {
    'P-P spring': {'torque_controller.type': 'p'},
    'IR-P filtered velocity': {'torque_controller.type': 'ir', 'torque_controller.ki': 10.0,
                               'torque_controller.cutoff': 50.0,
                               'velocity_filter.cutoff': 50.0},
    'lead/lag + PI motion': {'torque_controller.type': 'lead_lag',
                             'torque_controller.eta': 0.5, 'motion_controller.type': 'pi',
                             'motion_controller.ki': 0.5},
}


def _time(fn, n, repeats=7):
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(n)
        out.append((time.perf_counter() - t0) / n * 1e6)
    return min(out), statistics.median(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--steps', type=int, default=20000)
    args = ap.parse_args()
    base = SystemConfig().with_values(**{'environment.type': 'spring',
                                         'environment.stiffness': 100.0})
    lim = ControllerLimits(torque_limit=50.0, velocity_limit=5.0)
    print(f'{"case":34s} {"best us":>9s} {"median us":>10s}')
    for name, vals in CASES.items():
        ctl = VSICController(base.with_values(**vals), lim)

        def run(n, step=ctl.step):
            for k in range(n):
                step(1e-6 * k, 2e-6 * k, 0.1)
        best, med = _time(run, args.steps)
        print(f'VSICController.step  {name:14s} {best:9.2f} {med:10.2f}')
    for env in (EnvironmentParams(type='spring', stiffness=100.0),
                EnvironmentParams(type='mass_spring_damper', stiffness=100.0, damping=1.0,
                                  mass=0.01, cutoff=400.0)):
        ref = ReferenceGenerator(env, 1e-3)

        def run(n, step=ref.step):
            for k in range(n):
                step(1e-6 * k)
        best, med = _time(run, args.steps)
        print(f'ReferenceGenerator.step {env.type:11s} {best:9.2f} {med:10.2f}')


if __name__ == '__main__':
    main()
