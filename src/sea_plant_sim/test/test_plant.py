"""PlantSimulator: exact linear integration, encoders, noise, impact, friction, drive."""

import math

import numpy as np
import pytest
import scipy.integrate

from sea_vsic_ros.config import ConfigError, SystemConfig
from sea_plant_sim.model import (Chirp, Free, Hold, Inertia, LinearEnvironment,
                                 MassSpringDamper, MotionSource, PlantOptions,
                                 PlantSimulator, Sine, Spring, SteppedSine)

CFG = SystemConfig()                      # brake pedal, output side J = 0.755, B = 16.1
J, B, K = 0.00052 * 38.1 ** 2, 0.0111 * 38.1 ** 2, 252.0


def _ode_final(env_m, env_b, env_k, tau, x0, T):
    def f(t, x):
        th_m, w_m, th_e, w_e = x
        ts = K * (th_e - th_m)
        return [w_m, (-B * w_m + tau + ts) / J, w_e, (-ts - env_b * w_e - env_k * th_e) / env_m]
    return scipy.integrate.solve_ivp(f, (0, T), x0, rtol=1e-12, atol=1e-14,
                                     method='DOP853').y[:, -1]


@pytest.mark.parametrize('substeps', [1, 7])
def test_linear_part_is_exact(substeps):
    env = MassSpringDamper(0.2, 0.5, 30.0)
    sim = PlantSimulator(CFG, PlantOptions(substeps=substeps), env,
                         initial_state=[0.0, 0.1, 0.01, 0.0])
    for _ in range(200):
        sim.step(3.0)
    want = _ode_final(0.2, 0.5, 30.0, 3.0, [0.0, 0.1, 0.01, 0.0], 0.2)
    assert np.allclose(sim.state, want, rtol=1e-9, atol=1e-12)


def test_massless_environments():
    # pure spring, massless pedal: th_e algebraic
    sim = PlantSimulator(CFG, PlantOptions(), Spring(100.0), initial_state=[0.01, 0.0])
    m = sim.measure()
    assert m.th_e == pytest.approx(K * 0.01 / (K + 100.0))
    assert m.tau_s == pytest.approx(-K * 100.0 / (K + 100.0) * 0.01)
    # free massless pedal: no spring torque
    sim = PlantSimulator(CFG, PlantOptions(), Free(), initial_state=[0.01, 0.0])
    assert sim.measure().tau_s == 0.0 and sim.model.case == 'C'
    # damper only: first-order pedal
    sim = PlantSimulator(CFG, PlantOptions(), LinearEnvironment(damping=2.0))
    assert sim.model.case == 'B'
    sim.step(1.0)
    assert sim.measure().th_e > 0


def test_motion_source_follows_trajectory_exactly():
    traj = Sine(0.02, 5.0, ramp_time=0.2)
    sim = PlantSimulator(CFG, PlantOptions(substeps=4), MotionSource(traj))
    for k in range(300):
        m = sim.step(0.0)
        assert m.th_e == pytest.approx(float(traj.position(m.t)), abs=1e-15)
    assert m.w_e == pytest.approx(float(traj.velocity(m.t)))
    # linear trajectory: FOH is exact
    class Ramp(Hold):
        def position(self, t):
            return 0.1 * np.asarray(t, dtype=float)

        def velocity(self, t):
            return np.full_like(np.asarray(t, dtype=float), 0.1)
    sim = PlantSimulator(CFG, PlantOptions(substeps=1), MotionSource(Ramp()))
    for _ in range(100):
        sim.step(0.0)
    def f(t, x):
        return [x[1], (-B * x[1] + K * (0.1 * t - x[0])) / J]
    want = scipy.integrate.solve_ivp(f, (0, 0.1), [0, 0], rtol=1e-12, atol=1e-15).y[:, -1]
    assert np.allclose(sim.state, want, rtol=1e-8, atol=1e-13)


def test_encoder_quantisation_and_noise_seed():
    opts = PlantOptions(motor_counts_per_rev=4096, end_effector_counts_per_rev=10000,
                        motor_noise_std=1e-5, end_effector_noise_std=1e-5)
    runs = []
    for seed in (1, 1, 2):
        sim = PlantSimulator(CFG, opts, Inertia(0.1), seed=seed,
                             initial_state=[0.0, 0.0, 0.05, 0.0])
        ms = [sim.step(0.5) for _ in range(100)]
        runs.append([(m.th_m, m.th_e, m.tau_s) for m in ms])
    assert runs[0] == runs[1] and runs[0] != runs[2]
    qm = 2 * math.pi / (4096 * 38.1)
    qe = 2 * math.pi / 10000
    for th_m, th_e, _ in runs[0]:
        assert abs(th_m / qm - round(th_m / qm)) < 1e-6
        assert abs(th_e / qe - round(th_e / qe)) < 1e-6


def test_impact_impulse_is_exact():
    cfg = CFG.with_values(**{'plant.damping': 0.0})
    sim = PlantSimulator(cfg, PlantOptions(substeps=3), Inertia(0.3))
    sim.impact(5.0, 0.0123)         # not aligned with sub-steps
    for _ in range(40):
        sim.step(0.0)
    th_m, w_m, th_e, w_e, _ = sim.true_outputs()
    momentum = J * w_m + 0.3 * w_e
    assert momentum == pytest.approx(5.0 * 0.0123, rel=1e-10)
    with pytest.raises(ValueError):
        sim.impact(math.nan, 0.1)


def test_safe_state_and_bad_command():
    sim = PlantSimulator(CFG, PlantOptions(), Inertia(0.1))
    sim.safe_state()
    assert sim.step(10.0).tau_m == 0.0
    sim.enable()
    assert sim.step(10.0).tau_m == 10.0
    assert sim.step(math.nan).tau_m == 0.0 and sim.rejected == 1
    sat = PlantSimulator(CFG, PlantOptions(torque_limit=2.0), Inertia(0.1))
    assert sat.step(10.0).tau_m == 2.0


def test_coulomb_friction_stiction():
    opts = PlantOptions(coulomb_friction=1.0, substeps=10)
    sim = PlantSimulator(CFG, opts, MotionSource(Hold(0.0)))
    for _ in range(50):
        sim.step(0.8)                     # below the friction level: stays at rest
    assert sim.state[1] == 0.0 and sim.state[0] == 0.0
    sim = PlantSimulator(CFG, opts, Free())
    for _ in range(5):
        sim.step(3.0)                     # breaks away, accelerates with (3 - 1)
    w = sim.state[1]
    w_nofric = PlantSimulator(CFG, PlantOptions(), Free())
    for _ in range(5):
        w_nofric.step(2.0)
    assert w == pytest.approx(w_nofric.state[1], rel=2e-2)


def test_velocity_mode_drive_tracks_reference():
    cfg = CFG.with_values(command_mode='velocity')
    sim = PlantSimulator(cfg, PlantOptions(drive_rate_hz=8000.0), Free())
    for _ in range(500):
        m = sim.step(0.2)
    pm = 0.0576 * 38.1 ** 2
    assert m.w_m == pytest.approx(pm / (B + pm) * 0.2, rel=1e-3)
    with pytest.raises(ConfigError, match='multiple'):
        PlantSimulator(cfg, PlantOptions(drive_rate_hz=2500.0), Free())
    pi = PlantSimulator(cfg, PlantOptions(drive_ki=0.5), Free())
    for _ in range(3000):
        m = pi.step(0.05)
    assert m.w_m == pytest.approx(0.05, rel=1e-3)   # integral action: no offset


@pytest.mark.parametrize('bad', [
    lambda: PlantOptions(substeps=0), lambda: PlantOptions(coulomb_friction=-1.0),
    lambda: PlantOptions(motor_noise_std=math.nan), lambda: Inertia(-1.0),
    lambda: LinearEnvironment(stiffness=math.inf),
    lambda: PlantSimulator(SystemConfig().with_values(**{'plant.inertia': -1.0})),
    lambda: PlantSimulator(CFG, initial_state=[0.0, math.nan, 0.0, 0.0],
                           environment=Inertia(1.0)),
])
def test_bad_input_raises(bad):
    with pytest.raises((ConfigError, ValueError)):
        bad()


def test_trajectories():
    t = np.linspace(0, 10, 20001)
    for traj in (Chirp(0.01, 1.0, 30.0, 10.0, 'linear', 1.0),
                 Chirp(0.01, 1.0, 30.0, 10.0, 'logarithmic', 1.0),
                 Sine(0.01, 3.0, 0.3, 0.0, 0.5)):
        p, v = traj.position(t), traj.velocity(t)
        assert np.max(np.abs(np.gradient(p, t) - v)) < 2e-3 * np.max(np.abs(v))
        assert abs(p[0]) < 1e-15
    ch = Chirp(0.01, 1.0, 30.0, 10.0, 'logarithmic')
    assert ch.instantaneous_frequency(np.array([0.0, 10.0])) == pytest.approx([1.0, 30.0])
    ss = SteppedSine((1.0, 10.0), 0.01, cycles=3, ramp_cycles=1)
    segs = ss.segments()
    assert segs[0][1] == pytest.approx(4 * 2 * math.pi) and segs[1][2] == 10.0
    assert ss.position(np.array([segs[0][1] + 1e-9]))[0] == pytest.approx(0.0, abs=1e-9)


def test_velocity_mode_closed_loop_renders_Z():
    """Controller in velocity mode at 1 kHz, drive closing the motion loop at 10 kHz with
    the same Pm: the rendered impedance is the VSIC Z(jw) (here within 0.1 %)."""
    import os
    import sys
    sys.path.insert(0, os.path.dirname(__file__))
    from reference_models import continuous_impedance, fit_impedance
    from sea_plant_sim.model import ClosedLoop
    cfg = CFG.with_values(**{'environment.type': 'spring', 'environment.stiffness': 100.0,
                             'command_mode': 'velocity'})
    for w in (1.0, 10.0):
        cl = ClosedLoop(cfg, environment=MotionSource(Sine(0.01, w)),
                        options=PlantOptions(drive_rate_hz=10000.0))
        r = cl.run(2500, record=('t', 'th_e', 'tau_s'))
        sel = r['t'] >= 1.0
        z = fit_impedance(r['t'][sel], r['th_e'][sel], r['tau_s'][sel], w, offset=False)
        zc = continuous_impedance(cfg.with_values(command_mode='torque'), [w])[0]
        assert abs(abs(z / zc) - 1) < 0.01 and abs(np.degrees(np.angle(z / zc))) < 0.5


def test_unstable_drive_loop_is_rejected():
    from sea_vsic_ros.core import DiscretisationError
    cfg = CFG.with_values(command_mode='velocity')
    with pytest.raises(DiscretisationError):
        PlantSimulator(cfg, PlantOptions(drive_rate_hz=1000.0, drive_kp=5.0), Free())


def test_motion_source_period_map_equals_the_substep_loop():
    """The composed one-period map (torque held, FOH motion source over the sub-steps)
    is the sub-step loop it replaces, over a run with a varying command."""
    traj = Sine(0.02, 17.0, ramp_time=0.05)
    fast = PlantSimulator(CFG, PlantOptions(substeps=10), MotionSource(traj))
    loop = PlantSimulator(CFG, PlantOptions(substeps=10), MotionSource(traj))
    rng = np.random.default_rng(3)
    for k in range(2000):
        tau = float(rng.normal(0.0, 20.0))
        fast.step(tau)
        loop.tau_applied = tau
        loop._substeps(lambda x, j: tau)           # the general path, same step
        loop.k += 1
        loop.t = loop.k * loop.Ts
        scale = max(1e-9, float(np.max(np.abs(loop.x))))
        assert np.max(np.abs(fast.x - loop.x)) <= 1e-12 * scale, k
    assert np.max(np.abs(fast.x)) > 1e-3              # it moved
