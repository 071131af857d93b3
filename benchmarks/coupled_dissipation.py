"""Is the declared-dissipation allowance sound and tight? Coupled
simulation of the sampled loop at its rate and delay (``BatchSimulator``, 1 kHz, d = 0
and 1) against the most destabilising environments, each with a damper b added.

For each structure the sampled model predicts the shortage S = -min Re Z1(jw) at w*; the
environment that resonates with the port there is an inertia M* = -Im Z1(jw*)/w* (a
spring w* Im Z1 when Im Z1 > 0). Inertias M* x [0.6 ... 1.6] (and 0.01 ... 100 x M*)
with damping b = f S, f =
0.8 ... 1.2, are coupled to the pedal, an impact excites them, and the growth rate of
the spring torque's envelope (log-slope over the second half of the run) says stable (<
0) or unstable (> 0). Prediction: stable for every f >= 1, and some damped environment
with f < 1 unstable. The simulated boundary f_sim is where the largest growth rate over
the inertias crosses 0 (linear interpolation between factors); the goal is |f_sim - 1|
<= 5 %. The harmonic test's shortage (M = 32) is printed beside it.

    python benchmarks/coupled_dissipation.py [--seconds 20] [--structures pp_spring,...]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from sea_plant_sim.model import BatchSimulator, MassSpringDamper
from sea_vsic_ros.analysis.sampled import (SampledLoop, check_passivity_sampled,
                                           harmonic_shortage)
from sea_vsic_ros.config import SystemConfig
from sea_vsic_ros.params_yaml import load_params_yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STRUCTURES = ('pp_spring', 'lead_spring', 'lag_spring', 'voigt')
FACTORS = np.array([0.8, 0.9, 0.95, 0.98, 0.99, 1.01, 1.02, 1.05, 1.1, 1.2])
#: inertias (or springs) around the resonant one (the boundary's family), and far from
#: it, decades both ways (checked for soundness only)
NEAR = np.geomspace(0.6, 1.6, 11)
SPREAD = np.concatenate((NEAR, [0.01, 0.1, 0.3, 3.0, 10.0, 100.0]))


def structure(name: str) -> SystemConfig:
    return SystemConfig.from_flat(load_params_yaml(
        os.path.join(ROOT, 'config', 'structures', f'{name}.yaml')))


def worst_environment(cfg: SystemConfig, d: int):
    """(S, w*, mass, stiffness) of the environment resonating with the port at w*."""
    res = check_passivity_sampled(cfg, cfg.loop.period, d)
    w = res.shortage_frequency
    z = SampledLoop(cfg, cfg.loop.period, d).freqresp(np.array([w]))[0]
    if z.imag < 0:
        return res.shortage, w, -z.imag / w, 0.0
    return res.shortage, w, 0.0, w * z.imag


def growth_rates(cfgs, envs, d: int, seconds: float) -> np.ndarray:
    """Log-slope [1/s] of the |tau_s| envelope over the run's second half, per point."""
    sim = BatchSimulator(cfgs, environments=envs, delay_samples=d)
    sim.impact(0.5, 0.002)
    n = int(seconds / sim.Ts)
    tau = sim.run(n, record=('tau_s',))['tau_s']
    win = int(round(0.05 / sim.Ts))                   # 50 ms windows (>= 15 periods)
    m = tau.shape[1] // win
    env = np.abs(tau[:, :m * win]).reshape(len(cfgs), m, win).max(axis=2)
    t = (np.arange(m) + 0.5) * win * sim.Ts
    half = t >= 0.5 * t[-1]
    y = np.log(np.maximum(env[:, half], 1e-300))
    tt = t[half] - t[half].mean()
    slope = (y - y.mean(axis=1, keepdims=True)) @ tt / (tt @ tt)
    return np.where(sim.diverged, np.inf, slope)


def boundary(factors, worst):
    """The factor where the worst finite growth rate crosses 0 (linear between
    neighbours; a diverged point has no rate to interpolate); None when it does not
    cross inside the sweep."""
    for i in range(len(factors) - 1):
        a, b = worst[i], worst[i + 1]
        if a > 0 >= b:
            return float(factors[i] + (factors[i + 1] - factors[i]) * a / (a - b))
    return None


def run(structures=STRUCTURES, delays=(0, 1), seconds: float = 20.0, verbose=True,
        factors=FACTORS):
    rows = []
    for d in delays:
        cfgs, envs, meta = [], [], []
        for name in structures:
            cfg = structure(name)
            S, w, mass, stiff = worst_environment(cfg, d)
            meta.append((name, S, w, mass, stiff, harmonic_shortage(cfg, cfg.loop.period,
                                                                    d, 32)[0]))
            for f in factors:
                for x in SPREAD:
                    cfgs.append(cfg)
                    envs.append(MassSpringDamper(mass * x, f * S, stiff * x))
        t0 = time.perf_counter()
        g = growth_rates(cfgs, envs, d, seconds).reshape(len(structures), len(factors),
                                                         len(SPREAD))
        dt = time.perf_counter() - t0
        for (name, S, w, mass, stiff, Sh), gi in zip(meta, g):
            worst = gi.max(axis=1)
            near = gi[:, :NEAR.size]
            fb = boundary(factors, np.where(np.isfinite(near), near, -np.inf).max(axis=1))
            sound = bool(np.all(worst[factors >= 1.0] < 0))
            tight = bool(np.any(worst[factors < 1.0] > 0))
            rows.append(dict(structure=name, delay=d, shortage=S, frequency=w, mass=mass,
                             stiffness=stiff, harmonic=Sh, boundary=fb, sound=sound,
                             tight=tight, worst=worst, seconds=dt))
            if verbose:
                env = (f'M* = {mass:.4g} kg m^2' if mass else f'K* = {stiff:.4g} Nm/rad')
                fbt = 'no crossing' if fb is None else f'{fb:.4f} ({100 * (fb - 1):+.1f} %)'
                print(f'| {name} | {d} | {S:.5g} near {w:.0f} rad/s | {env} | {fbt} | '
                      f'{Sh / S:.3f} | {"yes" if sound else "NO"} | '
                      f'{"yes" if tight else "NO"} |')
    return rows


def main():
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--seconds', type=float, default=20.0)
    p.add_argument('--structures', default=','.join(STRUCTURES))
    args = p.parse_args()
    print('| structure | d | predicted shortage S | worst environment | simulated boundary '
          'b/S | harmonic S (M=32)/S | stable for b >= S | unstable for some b < S |')
    print('|---|---|---|---|---|---|---|---|')
    t0 = time.perf_counter()
    run(tuple(args.structures.split(',')), seconds=args.seconds)
    print(f'({time.perf_counter() - t0:.1f} s)')


if __name__ == '__main__':
    main()
