"""The trajectories' closed forms against an independent reference (scipy.signal.chirp)
and their float fast paths against their array paths."""

import math

import numpy as np
import pytest
import scipy.signal

from sea_plant_sim.model.trajectories import Chirp, Sine


@pytest.mark.parametrize('method', ['linear', 'logarithmic'])
@pytest.mark.parametrize('w0,w1', [(1.0, 100.0), (200.0, 3.0), (20.0, 20.0)])
def test_chirp_phase_is_scipys(method, w0, w1):
    ch = Chirp(amplitude=0.05, omega_start=w0, omega_end=w1, duration=25.0, method=method,
               ramp_time=0.0)
    t = np.linspace(0.0, 25.0, 50_001)
    hz0, hz1 = w0 / (2 * math.pi), w1 / (2 * math.pi)
    s = scipy.signal.chirp(t, hz0, 25.0, hz1, method=method, phi=-90.0)
    c = scipy.signal.chirp(t, hz0, 25.0, hz1, method=method, phi=0.0)
    mine_s, mine_c, _ = ch._phase_freq(t)
    # the phase reaches ~1e3 rad: double rounding of the two forms differs by ~1e-13 rad
    np.testing.assert_allclose(mine_s, s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mine_c, c, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ch.position(t), 0.05 * s, rtol=0, atol=1e-10)


@pytest.mark.parametrize('traj', [
    Chirp(amplitude=0.05, omega_start=2.0, omega_end=300.0, duration=10.0, ramp_time=1.0),
    Chirp(amplitude=0.02, omega_start=5.0, omega_end=50.0, duration=4.0, method='linear',
          ramp_time=0.5),
    Sine(amplitude=0.03, frequency=12.0, phase=0.3, offset=0.01, ramp_time=0.4),
], ids=['log-chirp', 'linear-chirp', 'sine'])
def test_a_float_time_takes_the_same_values_as_an_array(traj):
    # before the start, both ramps, the middle, the end and after it
    t = np.concatenate([[-0.5, 0.0], np.linspace(0.0, 10.5, 2_101), [4.0, 10.0, 11.0]])
    pos, vel = traj.position(t), traj.velocity(t)
    for i, ti in enumerate(t):
        assert isinstance(traj.position(float(ti)), float)
        assert traj.position(float(ti)) == pytest.approx(pos[i], abs=1e-12), ti
        assert traj.velocity(float(ti)) == pytest.approx(vel[i], abs=1e-9), ti


def test_the_chirp_velocity_is_the_derivative_of_its_position():
    ch = Chirp(amplitude=0.05, omega_start=2.0, omega_end=60.0, duration=6.0, ramp_time=1.0)
    t = np.linspace(0.0, 6.0, 600_001)
    num = np.gradient(ch.position(t), t)
    np.testing.assert_allclose(ch.velocity(t)[1:-1], num[1:-1], rtol=0, atol=2e-5)



@pytest.mark.parametrize('traj', [
    Chirp(amplitude=0.05, omega_start=2.0, omega_end=300.0, duration=10.0, ramp_time=1.0),
    Chirp(amplitude=0.02, omega_start=300.0, omega_end=2.0, duration=10.0, ramp_time=0.0),
    Chirp(amplitude=0.02, omega_start=5.0, omega_end=50.0, duration=4.0, method='linear',
          ramp_time=0.5),
    Chirp(amplitude=0.02, omega_start=7.0, omega_end=7.0, duration=4.0, ramp_time=0.5),
    Sine(amplitude=0.03, frequency=12.0, phase=0.3, offset=0.01, ramp_time=0.4),
], ids=['log-chirp', 'log-chirp-down-no-ramp', 'linear-chirp', 'flat-chirp', 'sine'])
def test_the_sub_step_grid_takes_the_array_paths_values(traj):
    """The simulator's per-period grid (nsub + 1 sub-step boundaries) through every
    region: before the start, the ramps, the middle (the log chirp's power-table path),
    the end and after it."""
    h, n = 1e-3 / 10, 11
    for k in range(-20, 10_600, 7):
        t0 = k * 1e-3
        want = traj.position(t0 + h * np.arange(n))
        got = traj.position_grid(t0, h, n)
        assert got.shape == (n,)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13, err_msg=f't0 {t0}')
