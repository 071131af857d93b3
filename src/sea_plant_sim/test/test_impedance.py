"""Simulated closed-loop impedance vs the analysis library (and independent references).

Ideal sinusoidal motion source on the pedal, tau_s read at the samples, sine/cosine fit
after the transient. High rate: 20 kHz (Table 7.1 with n = 1 needs > ~13 kHz for a stable
sampled motion loop; at 20 kHz the sampled loop is within 3e-5 of the continuous one
over 0.1-30 rad/s). 1 kHz: brake-pedal parameters against the sampled-loop prediction.
"""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from reference_models import continuous_impedance, fit_impedance, sampled_impedance  # noqa: E402

from sea_vsic_ros.config import SystemConfig  # noqa: E402
from sea_plant_sim.model import BatchSimulator, MotionSource, PlantOptions, Sine  # noqa: E402

analysis = pytest.importorskip('sea_vsic_ros.analysis')

TABLE_7_1 = {'plant.transmission_ratio': 1.0, 'plant.inertia': 0.00052,
             'plant.damping': 0.0111, 'plant.stiffness': 252.0,
             'torque_controller.kp': 10.0, 'motion_controller.kp': 10.0}
BRAKE_PEDAL = {'plant.transmission_ratio': 38.1, 'plant.inertia': 0.00052,
               'plant.damping': 0.0111, 'plant.stiffness': 252.0,
               'torque_controller.kp': 10.0, 'motion_controller.kp': 0.0576}


def structures(pset):
    # Table 7.1's motion loop (Pm/J ~ 19,000 rad/s) is unstable with a 50 rad/s velocity
    # filter even in continuous time, so IR-P uses wc = 1000 rad/s there.
    wc = 1000.0 if pset == 't71' else 50.0
    return {
        'P-P spring': {'torque_controller.type': 'p', 'environment.type': 'spring',
                       'environment.stiffness': 100.0},
        'IR-P filtered': {'torque_controller.type': 'ir', 'torque_controller.ki': 10.0,
                          'torque_controller.cutoff': 50.0, 'velocity_filter.cutoff': wc,
                          'environment.type': 'spring', 'environment.stiffness': 100.0},
        'lead/lag spring': {'torque_controller.type': 'lead_lag', 'torque_controller.eta': 0.5,
                            'torque_controller.cutoff': 200.0, 'environment.type': 'spring',
                            'environment.stiffness': 100.0},
        'filtered MSD': {'environment.type': 'mass_spring_damper',
                         'environment.stiffness': 100.0, 'environment.damping': 1.0,
                         'environment.mass': 0.01, 'environment.cutoff': 400.0},
    }


W = np.array([0.1, 1.0, 10.0, 30.0])


def simulate(cfgs, t_settle=0.6, t_window=0.4, amplitude=0.01):
    """Fitted Z for every (cfg, w) pair: returns list of complex (len(cfgs) * len(W))."""
    rate = cfgs[0].loop.rate_hz
    pts, envs = [], []
    for c in cfgs:
        for w in W:
            pts.append(c)
            envs.append(MotionSource(Sine(amplitude, float(w))))
    # sub-steps so that the FOH of the motion source is exact to ~1e-7 (5 kHz internal)
    sim = BatchSimulator(pts, options=PlantOptions(substeps=max(1, int(5000 // rate))),
                         environments=envs)
    every = max(1, int(rate // 2000))
    n = int(round((t_settle + t_window) * rate))
    rec = sim.run(n, record=('th_e', 'tau_s'), every=every)
    t = np.arange(rec['tau_s'].shape[1]) * every / rate
    sel = t >= t_settle
    out = []
    for i, c in enumerate(pts):
        w = W[i % len(W)]
        out.append(fit_impedance(t[sel], rec['th_e'][i, sel], rec['tau_s'][i, sel], w,
                                 offset=False))
    return np.array(out).reshape(len(cfgs), len(W))


def _assert_close(z, ref, what, mag_tol=0.02, deg_tol=2.0):
    ratio = z / ref
    mag = np.abs(np.abs(ratio) - 1)
    ph = np.abs(np.degrees(np.angle(ratio)))
    assert np.all(mag < mag_tol) and np.all(ph < deg_tol), \
        f'{what}: |Z| error {mag.max():.3g}, phase error {ph.max():.3g} deg'
    return mag.max(), ph.max()


@pytest.mark.slow
def test_high_rate_matches_continuous_Z():
    names, cfgs = [], []
    for pset, base in (('t71', TABLE_7_1), ('pedal', BRAKE_PEDAL)):
        for name, vals in structures(pset).items():
            names.append(f'{pset} {name}')
            cfgs.append(SystemConfig().with_values(**base, **vals, **{'loop.rate_hz': 20000.0}))
    Z = simulate(cfgs)
    for name, c, z in zip(names, cfgs, Z):
        za = analysis.impedance(c).freqresp(W)
        _assert_close(z, za, f'{name} vs analysis Z(jw)')
        # independent reference: python-control closed form (docs/architecture.md section 1)
        _assert_close(z, continuous_impedance(c, W), f'{name} vs python-control', 1e-3, 0.05)


def test_1khz_matches_sampled_prediction():
    names, cfgs = [], []
    for name, vals in structures('pedal').items():
        names.append(name)
        cfgs.append(SystemConfig().with_values(**BRAKE_PEDAL, **vals))
    # n = 1 with Pm = 0.2, Pt = 0.3: a loop slow enough to be stable at 1 kHz whose
    # sampled impedance visibly differs from the continuous one (1.3 deg at 30 rad/s)
    slow = SystemConfig().with_values(**{**TABLE_7_1, **structures('t71')['P-P spring'],
                                         'motion_controller.kp': 0.2,
                                         'torque_controller.kp': 0.3})
    names.append('n=1 Pm=0.2 Pt=0.3 P-P spring')
    cfgs.append(slow)
    Z = simulate(cfgs, t_settle=1.5, t_window=2.0)
    for name, c, z in zip(names, cfgs, Z):
        zs = analysis.sampled_impedance_freqresp(c, W, c.loop.period, 0)
        _assert_close(z, zs, f'{name} vs analysis sampled Z1', 1e-3, 0.05)
        _assert_close(z, sampled_impedance(c, W), f'{name} vs own sampled reference',
                      2e-4, 0.02)
    # the simulation resolves the sampling effect: far closer to the sampled prediction
    # than the sampled prediction is to the continuous Z
    zc = continuous_impedance(slow, W)
    zs = sampled_impedance(slow, W)
    off_cont = np.max(np.abs(np.degrees(np.angle(Z[-1] / zc))))
    off_samp = np.max(np.abs(np.degrees(np.angle(Z[-1] / zs))))
    assert off_cont > 1.0 and off_samp < 0.01 * off_cont


def test_table_7_1_at_1khz_is_rejected():
    from sea_vsic_ros.core import DiscretisationError
    cfg = SystemConfig().with_values(**TABLE_7_1, **structures('t71')['P-P spring'])
    with pytest.raises(DiscretisationError, match='sampled loop unstable'):
        BatchSimulator([cfg], environments=[MotionSource(Sine(0.01, 1.0))])
