"""PlantSimulator with Coulomb friction against an independent ODE reference.

The simulator holds the friction torque over each sub-step (evaluated at its start,
with stiction at rest): not exact, and the error shrinks with ``sim.substeps``. The
reference integrates the same continuous model (the simulator's own ``model.A``/``Bu``:
the linear part is tested exact elsewhere) with scipy ``solve_ivp`` at tight tolerances
as a hybrid system: slip with friction -Fc sign(w_m) until w_m crosses zero (an event),
stick (w_m = 0) while |net torque| <= Fc, break away when it reaches Fc (an event).
The run has slips both ways and sticking phases (a 3 Nm sine against Fc = 1 Nm).

A bug put into both simulators (single and batch) passes the batch-vs-single
comparison; this test catches it, e.g. the sub-steps skipped (nsub forced to 1): the
10-sub-step run then has the 1-sub-step error, 10 times the bound.
"""

import math

import numpy as np
import pytest
import scipy.integrate

from sea_vsic_ros.config import SystemConfig
from sea_plant_sim.model import MassSpringDamper, PlantOptions, PlantSimulator

CFG = SystemConfig()                     # brake pedal, 1 kHz; output side J 0.755, B 16.1
FC = 1.0                                 # Coulomb friction [Nm, output side]
ENV = MassSpringDamper(0.2, 0.5, 30.0)   # pedal mass, damping, spring (case A: 4 states)
N = 600                                  # 0.6 s
TAUS = 3.0 * np.sin(2 * np.pi * 3.0 * np.arange(N) * CFG.loop.period)
TOL = dict(method='DOP853', rtol=1e-11, atol=1e-14)


def coulomb_reference(model, fc, taus, ts, x0):
    """States at the sample instants (len(taus) + 1 rows); tau held over each period."""
    A, b = model.A, model.Bu[:, 0]
    K, B = model.K, model.B

    def net(y, tau):                     # torque on the motor apart from friction
        return tau + K * (y[2] - y[0]) - B * y[1]

    x = np.array(x0, float)
    s = float(np.sign(x[1]))             # +1/-1 slipping that way, 0 at rest
    out = [x.copy()]
    stick_time = 0.0
    slip_dirs = set()
    for tau in taus:
        t = 0.0
        while t < ts:
            if s == 0.0:
                n = net(x, tau)
                s = 0.0 if abs(n) <= fc else math.copysign(1.0, n)
            if s == 0.0:                 # stuck: the motor holds, the pedal moves
                def f(_, y, tau=tau):
                    d = A @ y + b * (tau - net(y, tau))
                    d[0] = d[1] = 0.0
                    return d
                events = [lambda _, y, tau=tau: net(y, tau) - fc,
                          lambda _, y, tau=tau: net(y, tau) + fc]
            else:
                def f(_, y, tau=tau, s=s):
                    return A @ y + b * (tau - s * fc)
                ev = lambda _, y: y[1]   # noqa: E731
                ev.direction = -s        # the velocity returning to zero
                events = [ev]
            for ev in events:
                ev.terminal = True
            r = scipy.integrate.solve_ivp(f, (t, ts), x, events=events, **TOL)
            x = r.y[:, -1].copy()
            t_end = r.t[-1] if r.status == 1 else ts
            if s == 0.0:
                stick_time += t_end - t
            else:
                slip_dirs.add(s)
            t = t_end
            if r.status == 1:
                if s == 0.0:             # break-away in the direction of the net torque
                    s = math.copysign(1.0, net(x, tau))
                else:                    # came to rest: stick or slip again, decided above
                    x[1] = 0.0
                    s = 0.0
        out.append(x.copy())
    return np.array(out), stick_time, slip_dirs


def simulate(nsub):
    sim = PlantSimulator(CFG, PlantOptions(substeps=nsub, coulomb_friction=FC), ENV)
    xs = [sim.state]
    for tau in TAUS:
        sim.step(float(tau))
        xs.append(sim.state)
    return sim, np.array(xs)


@pytest.fixture(scope='module')
def reference():
    sim, _ = simulate(1)
    ref, stick_time, slip_dirs = coulomb_reference(sim.model, FC, TAUS, CFG.loop.period,
                                                   np.zeros(4))
    # not vacuous: the run sticks and slips both ways
    assert stick_time > 0.02 and slip_dirs == {1.0, -1.0}, (stick_time, slip_dirs)
    return ref


def relative_errors(xs, ref):
    """Max |sim - ref| of th_m and w_m over the run, relative to their range."""
    err = np.max(np.abs(xs - ref), axis=0)
    span = np.ptp(ref, axis=0)
    return err[0] / span[0], err[1] / span[1]


# bounds: measured 1.9e-3 / 1.2e-2 at 1 sub-step, 5.3e-4 / 1.3e-3 at 10, 2.4e-7 / 6e-8 at
# 100 (a deterministic computation, no timing in it)
@pytest.mark.parametrize('nsub,th_bound,w_bound', [(1, 5e-3, 3e-2), (10, 1e-3, 3e-3),
                                                   (100, 1e-6, 1e-6)])
def test_friction_run_matches_the_ode_reference(reference, nsub, th_bound, w_bound):
    sim, xs = simulate(nsub)
    e_th, e_w = relative_errors(xs, reference)
    assert e_th < th_bound and e_w < w_bound, (nsub, e_th, e_w)
    if nsub > 1:          # and it beats one sub-step: the sub-steps are really taken
        e_th1, e_w1 = relative_errors(simulate(1)[1], reference)
        assert e_w < 0.5 * e_w1, (e_w, e_w1)
