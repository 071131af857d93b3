"""Coupled stability in simulation vs the N&S passivity bounds (brake-pedal parameters).

Each sweep takes one parameter to 0.9 ... 1.1 times its analytical bound and couples the
pedal to the most destabilizing environments, inertias of 9 log-spaced magnitudes
(3e-4 ... 0.3 kg m^2; for SEA inertias are the worst case, thesis ch. 3.2; springs cannot
destabilize these ports because the series spring K makes them spring-like at high
frequency, see test_springs_are_the_weaker_set_for_mass_rendering). An impact excites the
coupled system; a point is unstable when the late peak |tau_s| exceeds the peak a
third of the run earlier. The simulated boundary must lie between 0.98 and 1.02 times
the bound (within 3 %). Sample rate 20 kHz (the continuous bounds).

Bounds (output side, alpha = Pm Pt, beta = B + Pm; the analysis library's exact test
and the thesis's closed forms must agree):
  Prop 3.1  P-P spring, filtered velocity:  Kref <= K (alpha + 1)/alpha
  Prop 4.1  lead (eta = 0.5) spring:        (4.4) at equality, solved for Kref
  Cor 5.4   damper Bref s wa/(s+wa):        Bref <= K beta (alpha+1)/(alpha wa (beta + J wa))
  Cor 5.6   mass Mref (s wa/(s+wa))^2:      Mref <= K beta (alpha+1)/(alpha wa^2 (beta + 2 J wa))
wa = 5 rad/s for Cor 5.4/5.6: with wa = 200 the bound is set at high frequency
(Re Z < 0 only above ~1.5e3 rad/s, |Re Z|/|Z| ~ 1e-6 at 1.02 x bound), where the growth
rate is far too small to observe in seconds and a 20 kHz loop is no longer continuous.
"""

import numpy as np
import pytest

from sea_vsic_ros.config import SystemConfig
from sea_plant_sim.model import BatchSimulator, Inertia, Spring

analysis = pytest.importorskip('sea_vsic_ros.analysis')

RATE = 20000.0
FACTORS = np.array([0.9, 0.95, 0.98, 1.02, 1.05, 1.1])
INERTIAS = np.logspace(-3.5, -0.5, 9)

CASES = {
    'Prop 3.1': ({'torque_controller.type': 'p', 'velocity_filter.cutoff': 100.0,
                  'environment.type': 'spring', 'environment.stiffness': 200.0},
                 'environment.stiffness'),
    'Prop 4.1': ({'torque_controller.type': 'lead_lag', 'torque_controller.eta': 0.5,
                  'torque_controller.cutoff': 200.0, 'environment.type': 'spring',
                  'environment.stiffness': 200.0}, 'environment.stiffness'),
    'Cor 5.4': ({'environment.type': 'damper', 'environment.damping': 10.0,
                 'environment.cutoff': 5.0}, 'environment.damping'),
    'Cor 5.6': ({'environment.type': 'mass', 'environment.mass': 1.0,
                 'environment.cutoff': 5.0}, 'environment.mass'),
}


def thesis_bound(name, cfg):
    o = cfg.output_side()
    K, J = o.plant.stiffness, o.plant.inertia
    a = o.motion_controller.kp * o.torque_controller.kp
    b = o.plant.damping + o.motion_controller.kp
    if name == 'Prop 3.1':
        return K * (a + 1) / a
    if name == 'Prop 4.1':
        eta, wa = o.torque_controller.eta, o.torque_controller.cutoff
        c = (eta - 1) * J * a * wa
        return K * (b * (a + 1) - c) / (b * a - c)
    wa = o.environment.cutoff
    if name == 'Cor 5.4':
        return K * b * (a + 1) / (a * wa * (b + J * wa))
    return K * b * (a + 1) / (a * wa ** 2 * (b + 2 * J * wa))


def growth_ratio(sim, seconds):
    sim.impact(1.0, 0.005)
    n = int(seconds * RATE)
    rec = sim.run(n, record=('tau_s',), every=10)
    ts = rec['tau_s']
    L = ts.shape[1]
    early = np.abs(ts[:, L // 3:L // 2]).max(axis=1)
    late = np.abs(ts[:, -L // 6:]).max(axis=1)
    return np.where(sim.diverged, np.inf, late / early)


def test_thesis_bounds_equal_analysis_bounds():
    for name, (vals, param) in CASES.items():
        cfg = SystemConfig().with_values(**vals)
        hi = analysis.passive_range(cfg, param)[1]
        assert hi == pytest.approx(thesis_bound(name, cfg), rel=1e-6), name


@pytest.mark.slow
def test_simulated_boundary_within_3_percent():
    cfgs, envs, bounds = [], [], {}
    for name, (vals, param) in CASES.items():
        cfg = SystemConfig().with_values(**vals, **{'loop.rate_hz': RATE})
        bounds[name] = analysis.passive_range(cfg, param)[1]
        for f in FACTORS:
            for m in INERTIAS:
                cfgs.append(cfg.with_values(**{param: float(f * bounds[name])}))
                envs.append(Inertia(float(m)))
    ratio = growth_ratio(BatchSimulator(cfgs, environments=envs), 3.0)
    ratio = ratio.reshape(len(CASES), len(FACTORS), len(INERTIAS))
    for i, name in enumerate(CASES):
        unstable = ratio[i].max(axis=1) > 1.0
        stable_f = FACTORS[~unstable]
        unstable_f = FACTORS[unstable]
        assert stable_f.size and unstable_f.size, f'{name}: no crossing {ratio[i].max(axis=1)}'
        last_stable, first_unstable = stable_f.max(), unstable_f.min()
        assert last_stable < first_unstable, f'{name}: not monotonic {unstable}'
        boundary = 0.5 * (last_stable + first_unstable)
        assert abs(boundary - 1.0) <= 0.03, \
            f'{name}: simulated boundary {boundary:.3f} x analytical bound {bounds[name]:.4g}'
        assert last_stable >= 0.98 and first_unstable <= 1.02, name


def test_springs_are_the_weaker_set_for_mass_rendering():
    """Cor 5.6 with ideal springs (massless pedal): 1.1 x bound stays stable for 10 ...
    1e5 Nm/rad (the port is spring-like where Re Z < 0, so only inertias catch the 2 %
    violations above); a gross violation (2 x bound) is caught by the softest spring."""
    vals, param = CASES['Cor 5.6']
    cfg = SystemConfig().with_values(**vals, **{'loop.rate_hz': 5000.0})
    hi = analysis.passive_range(cfg, param)[1]
    springs = np.logspace(1, 5, 9)
    ratios = {}
    for f in (1.1, 2.0):
        sim = BatchSimulator([cfg.with_values(**{param: f * hi})] * len(springs),
                             environments=[Spring(float(k)) for k in springs])
        sim.impact(1.0, 0.005)
        ts = np.abs(sim.run(10000, record=('tau_s',))['tau_s'])
        ratios[f] = ts[:, -1000:].max(axis=1) / ts[:, 2000:3000].max(axis=1)
    assert np.all(ratios[1.1] < 1.0), ratios[1.1]
    assert ratios[2.0][0] > 1.0, ratios[2.0]


# -- sampled loop at 1 kHz -------------------------------------------------------------

SAMPLED_INERTIAS = np.logspace(-2, 0, 5)
SAMPLED_FACTORS = np.array([0.94, 0.97, 0.99, 1.01, 1.03, 1.06])


def _sampled_bound(cfg, param, hi, inertias):
    """Smallest value of ``param`` at which the exact discrete closed loop (ZOH plant +
    inertia, core.discrete controller) coupled to one of ``inertias`` has a pole outside
    the unit circle (bisection on the largest pole magnitude, rigid-body z = 1 excluded)."""
    import os
    import sys
    sys.path.insert(0, os.path.dirname(__file__))
    from reference_models import sampled_coupled_poles

    def rho(f, m):
        p = sampled_coupled_poles(cfg.with_values(**{param: f * hi}), m)
        p = p[np.abs(p - 1) > 1e-9]
        return np.max(np.abs(p)) - 1.0
    best = np.inf
    for m in inertias:
        lo, up = 0.5, 1.6
        if not (rho(lo, m) < 0 < rho(up, m)):
            continue
        while up - lo > 1e-3:
            mid = 0.5 * (lo + up)
            lo, up = (mid, up) if rho(mid, m) < 0 else (lo, mid)
        best = min(best, up)
    return best * hi


@pytest.mark.slow
def test_sampled_1khz_boundary_within_3_percent():
    """At 1 kHz the analysis library's sampled model finds no passive value (Re Z1 < 0 at
    high frequency for every value), so the sampled reference is the exact discrete
    coupled-loop stability bound for inertias 0.01 ... 1 kg m^2; it moves from the
    continuous bound by -0.15 % (Prop 3.1) to +2.7 % (Prop 4.1)."""
    rate = 1000.0
    cfgs, envs, bounds = [], [], {}
    for name, (vals, param) in CASES.items():
        cfg = SystemConfig().with_values(**vals, **{'loop.rate_hz': rate})
        hi = analysis.passive_range(cfg, param)[1]
        bounds[name] = _sampled_bound(cfg, param, hi, SAMPLED_INERTIAS)
        assert np.isfinite(bounds[name])
        for f in SAMPLED_FACTORS:
            for m in SAMPLED_INERTIAS:
                cfgs.append(cfg.with_values(**{param: float(f * bounds[name])}))
                envs.append(Inertia(float(m)))
    sim = BatchSimulator(cfgs, environments=envs)
    sim.impact(1.0, 0.005)
    ts = np.abs(sim.run(20000, record=('tau_s',))['tau_s'])
    L = ts.shape[1]
    ratio = ts[:, -L // 6:].max(axis=1) / ts[:, L // 3:L // 2].max(axis=1)
    ratio = np.where(sim.diverged, np.inf, ratio).reshape(len(CASES), len(SAMPLED_FACTORS), -1)
    for i, name in enumerate(CASES):
        unstable = ratio[i].max(axis=1) > 1.0
        assert unstable.any() and not unstable.all(), f'{name}: {ratio[i].max(axis=1)}'
        last_stable = SAMPLED_FACTORS[~unstable].max()
        first_unstable = SAMPLED_FACTORS[unstable].min()
        assert last_stable < first_unstable, f'{name}: not monotonic {unstable}'
        assert abs(0.5 * (last_stable + first_unstable) - 1.0) <= 0.03, name


def test_sampled_1khz_light_inertia_unstable_below_the_bound():
    """Sampling, not the VE, destabilizes light inertias: P-P spring at half the
    continuous bound against 1e-4 kg m^2 grows at 1 kHz, in simulation and in the exact
    discrete loop. At 20 kHz the same point is still (barely) unstable in the exact
    discrete loop, with a growth rate per second ~25x smaller: the sampled loop is not
    passive at high frequency at any rate (the analysis library's sampled model agrees)."""
    import os
    import sys
    sys.path.insert(0, os.path.dirname(__file__))
    from reference_models import sampled_coupled_poles
    vals, param = CASES['Prop 3.1']
    growth = {}
    for rate in (1000.0, 20000.0):
        cfg = SystemConfig().with_values(**vals, **{'loop.rate_hz': rate})
        cfg = cfg.with_values(**{param: 0.5 * analysis.passive_range(cfg, param)[1]})
        rho = np.max(np.abs(sampled_coupled_poles(cfg, 1e-4)))
        growth[rate] = np.log(rho) * rate        # 1/s
        if rate == 1000.0:
            sim = BatchSimulator([cfg], environments=[Inertia(1e-4)])
            sim.impact(0.1, 0.002)
            ts = np.abs(sim.run(6000, record=('tau_s',))['tau_s'][0])
            measured = np.log(ts[-1000:].max() / ts[2000:3000].max()) / 3.0
            assert measured == pytest.approx(growth[rate], rel=0.1), (measured, growth)
    assert growth[1000.0] > 0 and 0 < growth[20000.0] < growth[1000.0] / 10, growth
