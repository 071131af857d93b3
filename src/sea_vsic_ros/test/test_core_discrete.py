"""core.discrete: every block against python-control / scipy.signal discretisations."""

import math

import control
import numpy as np
import pytest
import scipy.signal

from sea_vsic_ros.config import EnvironmentParams, SystemConfig
from sea_vsic_ros.core import DiscreteFilter, discrete as d
from sea_vsic_ros.core.discrete import DiscretisationError

TS = 1e-3


def _tustin(num, den, Ts, prewarp=None):
    sysd = control.sample_system(control.tf(num, den), Ts, method='tustin',
                                 prewarp_frequency=prewarp)
    b = np.asarray(sysd.num[0][0], float)
    a = np.asarray(sysd.den[0][0], float)
    b = np.concatenate([np.zeros(len(a) - len(b)), b])   # z-powers -> z^-1 powers
    return b / a[0], a / a[0]


def _same(tf, ref_b, ref_a):
    assert np.allclose(tf.b, ref_b, rtol=1e-10, atol=1e-12)
    assert np.allclose(tf.a, ref_a, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize('wc', [10.0, 200.0, 2000.0])
def test_low_pass_is_prewarped_tustin(wc):
    _same(d.low_pass(wc, TS), *_tustin([wc], [1, wc], TS, prewarp=wc))
    # corner exact: |H| = 1/sqrt(2) at wc, DC gain 1
    assert abs(d.low_pass(wc, TS).freqresp([wc], TS)[0]) == pytest.approx(2 ** -0.5, rel=1e-12)
    assert d.low_pass(wc, TS).dcgain() == pytest.approx(1.0, rel=1e-12)


def test_lead_lag_and_ir_are_prewarped_tustin():
    _same(d.lead_lag(10.0, 0.5, 200.0, TS), *_tustin([10.0, 10.0 * 0.5 * 200], [1, 200], TS, 200.0))
    _same(d.lead_lag(3.0, 2.0, 50.0, TS), *_tustin([3.0, 3.0 * 2 * 50], [1, 50], TS, 50.0))
    _same(d.integral_rolloff(4.0, 50.0, TS), *_tustin([4.0 * 50], [1, 50], TS, 50.0))


def test_pi_and_i_are_tustin():
    _same(d.proportional_integral(2.0, 30.0, TS), *_tustin([2.0, 30.0], [1, 0], TS))
    _same(d.integral(30.0, TS), *_tustin([30.0], [1, 0], TS))
    assert d.proportional(4.0) == d.DiscreteTF((4.0,), (1.0,))


def test_velocity_estimates():
    bd = d.velocity_estimate(0.0, TS)
    assert bd.b == (1 / TS, -1 / TS) and bd.a == (1.0,)
    v = d.velocity_estimate(100.0, TS)
    # a ramp gives exactly its slope in steady state
    t = np.arange(2000) * TS
    y = scipy.signal.lfilter(v.b, v.a, 3.0 * t)
    assert y[-1] == pytest.approx(3.0, rel=1e-9)
    # = backward difference times a unit-DC one-pole filter with the prewarped pole
    lp_pole = d.low_pass(100.0, TS).a
    assert v.a == pytest.approx(lp_pole, rel=1e-12)
    # low-frequency response -> j w
    assert v.freqresp([1.0], TS)[0] == pytest.approx(1j * 100 / (1j + 100), rel=1e-5)


def test_environment_terms():
    wa = 400.0
    env = EnvironmentParams(type='mass_spring_damper', stiffness=100.0, damping=2.0,
                            mass=0.01, cutoff=wa, filter_stiffness=True)
    z = d.environment_impedance(env, TS)
    # Kref G term alone is exactly the prewarped Tustin G
    kterm = d.environment_impedance(EnvironmentParams(type='spring', stiffness=100.0,
                                                      cutoff=wa, filter_stiffness=True), TS)
    gb, ga = _tustin([100.0 * wa], [1, wa], TS, wa)
    w = np.array([0.5, 5.0, 50.0])
    assert np.allclose(kterm.freqresp(w, TS),
                       scipy.signal.freqz(gb, ga, w * TS)[1], rtol=1e-10)
    # damper term = prewarped Tustin of Bref s G times tan(x)/x
    dterm = d.environment_impedance(EnvironmentParams(type='damper', damping=2.0,
                                                      cutoff=wa), TS)
    db, da = _tustin([2.0 * wa, 0], [1, wa], TS, wa)
    x = wa * TS / 2
    assert np.allclose(dterm.freqresp(w, TS),
                       math.tan(x) / x * scipy.signal.freqz(db, da, w * TS)[1], rtol=1e-10)
    # low frequency -> continuous Z_d whose roll-off pole is wa tan(x)/x (the price of
    # prewarping: the corner is exact, the low-frequency lag 1.3 % shorter at 400 rad/s, 1 kHz)
    s = 1j * 0.5
    wa_eq = wa * math.tan(x) / x
    G = wa_eq / (s + wa_eq)
    assert z.freqresp([0.5], TS)[0] == pytest.approx(100 * G + 2 * s * G + 0.01 * s * s * G * G,
                                                     rel=1e-6)
    # no roll-off: backward difference damper
    zb = d.environment_impedance(EnvironmentParams(type='voigt', stiffness=5.0, damping=1.0), TS)
    assert zb.b == pytest.approx((5.0 + 1.0 / TS, -1.0 / TS)) and zb.a == (1.0,)
    assert d.environment_impedance(EnvironmentParams(type='null'), TS).dcgain() == 0.0


def test_filter_matches_lfilter():
    rng = np.random.default_rng(3)
    u = rng.standard_normal(500)
    for tf in (d.lead_lag(10.0, 0.5, 200.0, TS), d.proportional_integral(2, 30, TS),
               d.environment_impedance(EnvironmentParams(type='mass_spring_damper',
                                                         stiffness=100, damping=1,
                                                         mass=0.01, cutoff=400), TS),
               d.velocity_estimate(50.0, TS)):
        f = DiscreteFilter(tf)
        y = np.array([f.step(v) for v in u])
        assert np.max(np.abs(y - scipy.signal.lfilter(tf.b, tf.a, u))) < 1e-12 * max(
            1.0, np.max(np.abs(y)))


def test_controller_blocks_use_output_side_gains():
    cfg = SystemConfig()          # brake pedal, n = 38.1
    blk = d.controller_blocks(cfg)
    n = 38.1
    assert blk.torque.b[0] == pytest.approx(10.0 / n)
    assert blk.motion.b[0] == pytest.approx(0.0576 * n * n)
    assert blk.sample_period == pytest.approx(1e-3)


@pytest.mark.parametrize('call', [
    lambda: d.low_pass(4000.0, TS),                 # above Nyquist (3141 rad/s)
    lambda: d.lead_lag(1.0, 0.5, 3141.6, TS),
    lambda: d.low_pass(float('nan'), TS),
    lambda: d.proportional(float('nan')),
    lambda: d.proportional_integral(1.0, float('inf'), TS),
    lambda: d.low_pass(10.0, 0.0),
    lambda: d.low_pass(10.0, -1e-3),
    lambda: d.integral_rolloff(1.0, 0.0, TS),
])
def test_bad_discretisations_raise(call):
    with pytest.raises(DiscretisationError):
        call()
