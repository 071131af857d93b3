#!/usr/bin/env python3
"""Benchmark of the exact passivity test (sea_vsic_ros.analysis). Prints figures.

    source env.sh && python benchmarks/bench_passivity.py [--ispassive-points 200]

1. A 200 x 200 Kref-Bref map (Table 7.1, voigt and mass-spring-damper): points per
   second of the vectorised exact test (target: the whole map < 2 s).
2. The scalar exact test (one Rational at a time) and passive_range (guard use).
3. python-control's ``ispassive`` (KYP LMI solved by cvxopt) on a random subset of the
   same map points: time per point, the ratio to the vectorised test, and how often the
   verdicts agree. ``ispassive`` gets Z without its port pole Kvir/s (checked as
   Kvir >= 0) and frequency/gain scaled (see ``ispassive_verdict``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sea_vsic_ros.analysis import check_passivity, impedance, passive_range, passive_values
from sea_vsic_ros.config import SystemConfig

T71 = {'plant.transmission_ratio': 1.0, 'plant.inertia': 0.00052, 'plant.damping': 0.0111,
       'plant.stiffness': 252.0, 'motion_controller.kp': 10.0, 'torque_controller.kp': 10.0,
       'environment.cutoff': 400.0}


def _scaled(num, den):
    """Z(w0 s') / g: the same passivity verdict, well-conditioned coefficients (without
    this frequency/gain scaling cvxopt's LMI is infeasible for every point here)."""
    w0 = abs(den[-1] / den[0]) ** (1.0 / (len(den) - 1)) if den[-1] != 0 else 1.0
    num = num * w0 ** np.arange(len(num) - 1, -1, -1)
    den = den * w0 ** np.arange(len(den) - 1, -1, -1)
    return num * (np.max(np.abs(den)) / np.max(np.abs(num))), den


def ispassive_verdict(control, z):
    """python-control ispassive on Z: the port pole Kvir/s (lossless; passive iff Kvir >= 0)
    is split off because the KYP LMI needs a stable realisation; the rest is scaled."""
    num, den = z.num, z.den
    if den[-1] == 0.0:
        den1 = den[:-1]
        kvir = np.polyval(num, 0.0) / np.polyval(den1, 0.0)
        rest = np.polysub(num, kvir * den1)[:-1]          # (num - Kvir den1)/s
        n, d = _scaled(rest, den1)
        return bool(kvir >= 0 and control.ispassive(control.tf(n, d)))
    n, d = _scaled(num, den)
    return bool(control.ispassive(control.tf(n, d)))


def timed(fn, repeat=3):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--ispassive-points', type=int, default=200)
    ap.add_argument('--n', type=int, default=200, help='map points per axis')
    args = ap.parse_args()
    n = args.n
    K, B = np.meshgrid(np.linspace(0.0, 300.0, n), np.linspace(-0.3, 1.2, n))
    print(f'== {n} x {n} Kref-Bref map (Table 7.1, n = 1, wa = 400)')
    results = {}
    for env in ('voigt', 'mass_spring_damper'):
        cfg = SystemConfig.from_flat({**T71, 'environment.type': env,
                                      'environment.mass': 2e-4})
        passive_values(cfg, **{'environment.stiffness': K[:2, :2],
                               'environment.damping': B[:2, :2]})      # warm-up
        t, ok = timed(lambda: passive_values(cfg, **{'environment.stiffness': K,
                                                     'environment.damping': B}))
        results[env] = (cfg, ok)
        print(f'  {env:20s}: {t:.3f} s for {K.size} points = {K.size / t:,.0f} points/s, '
              f'passive fraction {ok.mean():.3f}')
    cfg, ok = results['voigt']
    rng = np.random.default_rng(0)
    idx = rng.choice(K.size, size=300, replace=False)
    pts = [cfg.with_values(**{'environment.stiffness': K.flat[i],
                              'environment.damping': B.flat[i]}) for i in idx]
    t0 = time.perf_counter()
    scal = [check_passivity(c).passive for c in pts]
    ts = (time.perf_counter() - t0) / len(pts)
    agree = np.mean(np.array(scal) == ok.flat[idx])
    print(f'== scalar check_passivity (with margin): {ts * 1e3:.3f} ms/point, '
          f'agrees with the vectorised map on {100 * agree:.1f} % of 300 points')
    pedal = SystemConfig.from_flat({'environment.type': 'spring',
                                    'environment.stiffness': 100.0,
                                    'environment.cutoff': 200.0})
    for name in ('environment.stiffness', 'torque_controller.kp'):
        passive_range(pedal, name)
        t, r = timed(lambda: passive_range(pedal, name), repeat=5)
        print(f'== passive_range(brake pedal, {name}) = {r}: {t * 1e3:.1f} ms/call')
    msd = results['mass_spring_damper'][0]
    t, r = timed(lambda: passive_range(msd, 'environment.mass'), repeat=5)
    print(f'== passive_range(Table 7.1 msd, environment.mass) = {r}: {t * 1e3:.1f} ms/call')

    # python-control ispassive (LMI)
    try:
        import control
        import cvxopt  # noqa: F401
    except ImportError as exc:
        print(f'== python-control ispassive: not available ({exc})')
        return
    m = args.ispassive_points
    sub = idx[:m]
    verdicts, times, errors = [], [], 0
    for i in sub:
        c = cfg.with_values(**{'environment.stiffness': K.flat[i],
                               'environment.damping': B.flat[i]})
        z = impedance(c)
        t0 = time.perf_counter()
        try:
            # the port pole at 0 (spring) is not strictly stable: ispassive's KYP LMI
            # handles only the proper part; remove Kvir/s (a lossless, passive term iff
            # Kvir >= 0, which we check separately) before calling it
            v = ispassive_verdict(control, z)
        except Exception:                       # noqa: BLE001 - report and continue
            v = None
            errors += 1
        times.append(time.perf_counter() - t0)
        verdicts.append(v)
    tp = float(np.mean(times))
    ref = ok.flat[sub]
    valid = np.array([v is not None for v in verdicts])
    agree = np.mean(np.array([v for v in verdicts if v is not None]) == ref[valid]) \
        if valid.any() else float('nan')
    t_map = timed(lambda: passive_values(cfg, **{'environment.stiffness': K,
                                                 'environment.damping': B}), repeat=1)[0]
    per_point_fast = t_map / K.size
    print(f'== python-control ispassive (cvxopt LMI) on {m} of the map points: '
          f'{tp * 1e3:.1f} ms/point ({errors} solver errors), verdict agreement with the '
          f'exact test {100 * agree:.1f} %')
    print(f'   ratio: ispassive {tp * 1e3:.2f} ms/point vs vectorised exact test '
          f'{per_point_fast * 1e6:.1f} us/point = {tp / per_point_fast:,.0f}x slower; '
          f'a {n} x {n} map would take ~{tp * K.size:.0f} s with ispassive')


if __name__ == '__main__':
    main()
