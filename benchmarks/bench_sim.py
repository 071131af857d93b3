#!/usr/bin/env python3
"""Benchmark of the plant simulator: single-point steps/s and batch point-steps/s.

    python benchmarks/bench_sim.py [--points 1000] [--steps 2000]

Single point: PlantSimulator.step alone (torque mode: fast path, 10 sub-steps with
Coulomb friction, and a motion source whose 10 FOH sub-steps are one composed map), and the full ClosedLoop (plant + VE + VSIC step). Batch: BatchSimulator
closed loop over --points parameter points (inertia environments, spring rendering with a
filtered velocity). Target: >= 5 million point-steps/s at 1000 points.
"""

import argparse
import time

import numpy as np

from sea_vsic_ros.config import SystemConfig
from sea_plant_sim.model import (BatchSimulator, Inertia, MotionSource, PlantOptions,
                                 PlantSimulator, Sine)
from sea_plant_sim.model.closed_loop import ClosedLoop


def best_rate(fn, n, repeats=5):
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(n)
        best = max(best, n / (time.perf_counter() - t0))
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--points', type=int, default=1000)
    ap.add_argument('--steps', type=int, default=2000)
    args = ap.parse_args()
    cfg = SystemConfig().with_values(**{'environment.type': 'spring',
                                        'environment.stiffness': 100.0,
                                        'velocity_filter.cutoff': 50.0})
    for label, opts in (('plant step, exact one-period map', PlantOptions()),
                        ('plant step, 10 sub-steps + friction',
                         PlantOptions(coulomb_friction=0.2))):
        sim = PlantSimulator(cfg, opts, Inertia(0.1))
        rate = best_rate(lambda n: [sim.step(0.1) for _ in range(n)], args.steps)
        print(f'single point {label:38s} {rate:12,.0f} steps/s')
    sim = PlantSimulator(cfg, PlantOptions(), MotionSource(Sine(0.02, 12.566, ramp_time=0.1)))
    rate = best_rate(lambda n: [sim.step(0.1) for _ in range(n)], args.steps)
    print(f'single point {"plant step, motion source (sine)":38s} {rate:12,.0f} steps/s')
    cl = ClosedLoop(cfg, environment=Inertia(0.1))
    rate = best_rate(lambda n: [cl.step() for _ in range(n)], args.steps)
    print(f'single point {"closed loop (plant + VE + VSIC)":38s} {rate:12,.0f} steps/s')

    N = args.points
    cfgs = [cfg.with_values(**{'environment.stiffness': float(k)})
            for k in np.linspace(50.0, 250.0, N)]
    envs = [Inertia(float(m)) for m in np.logspace(-3, 0, N)]
    t0 = time.perf_counter()
    batch = BatchSimulator(cfgs, environments=envs, initial_states=[0, 0, 0.01, 0])
    build = time.perf_counter() - t0

    def run(n):
        for _ in range(n):
            batch.step()
    rate = best_rate(run, args.steps // 4, repeats=3)
    print(f'batch {N} points: build {build:.2f} s, {rate:,.0f} closed-loop steps/s = '
          f'{rate * N / 1e6:.2f} million point-steps/s')


if __name__ == '__main__':
    main()
