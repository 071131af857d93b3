"""The block-diagram builder reproduces every impedance the thesis prints.

For each printed case (Eqns. 2.1, 3.1, 3.3, 4.2, 5.1, 5.5-5.6, 5.13, 5.15, 5.17, 5.21,
5.24, 5.27-5.28, 5.31, B1/B2 after 5.34, M1/M2 before Thm. 5.8) the coefficients built
from SystemConfig (or explicit blocks where the config cannot express the ideal,
non-causal VE) equal the printed ones, for random positive parameters. Where the print
has a typo the test says so and checks the corrected coefficient (and that the printed
one is different).
"""

import numpy as np
import pytest

from sea_vsic_ros.analysis import impedance, impedance_from_blocks
from sea_vsic_ros.config import SystemConfig

RNG = np.random.default_rng(20261213)


def _params(n=6):
    out = []
    for _ in range(n):
        lu = lambda a, b: float(np.exp(RNG.uniform(np.log(a), np.log(b))))  # noqa: E731
        out.append(dict(K=lu(50, 1000), J=lu(1e-4, 1e-2), B=lu(1e-3, 1.0), Pt=lu(0.5, 50),
                        Pm=lu(0.05, 20), It=lu(0.5, 50), wc=lu(20, 2000), wa=lu(20, 2000),
                        eta=lu(0.2, 3), Kref=lu(1, 300), Bref=lu(0.01, 1),
                        Mref=lu(1e-4, 1e-2)))
    return out


CASES = _params()


def cfg_of(p, **extra):
    flat = {'plant.stiffness': p['K'], 'plant.inertia': p['J'], 'plant.damping': p['B'],
            'plant.transmission_ratio': 1.0, 'torque_controller.kp': p['Pt'],
            'motion_controller.kp': p['Pm']}
    flat.update(extra)
    return SystemConfig.from_flat(flat)


def assert_same(z, num, den, J):
    z = z.normalized(J)
    num = np.trim_zeros(np.asarray(num, float), 'f')
    den = np.asarray(den, float)
    c = J / den[0]
    num, den = num * c, den * c
    assert z.den.shape == den.shape, (z.den, den)
    assert z.num.shape == num.shape, (z.num, num)
    np.testing.assert_allclose(z.den, den, rtol=1e-11, atol=0)
    np.testing.assert_allclose(z.num, num, rtol=1e-11, atol=0)


@pytest.mark.parametrize('p', CASES)
def test_eqn_2_1_pp_spring(p):
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Kr = p['J'], p['K'], p['Kref']
    z = impedance(cfg_of(p, **{'environment.type': 'spring', 'environment.stiffness': Kr}))
    assert_same(z, [J * K, K * b, K * Kr * a], [J, b, K * (a + 1), 0], J)


@pytest.mark.parametrize('p', CASES)
def test_eqn_3_1_pp_filtered_velocity(p):
    z_, s_ = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, B, Kd, wc = p['J'], p['K'], p['B'], p['Kref'], p['wc']
    z = impedance(cfg_of(p, **{'environment.type': 'spring', 'environment.stiffness': Kd,
                               'velocity_filter.cutoff': wc}))
    assert_same(z, [J * K, K * (B + J * wc), K * (Kd * z_ + s_ * wc), K * Kd * z_ * wc],
                [J, B + J * wc, s_ * wc + K * (z_ + 1), K * wc * (z_ + 1), 0], J)


@pytest.mark.parametrize('p', CASES)
def test_eqn_3_3_ir_p_filtered_velocity(p):
    a, b = p['Pm'] * p['It'], p['B'] + p['Pm']
    J, K, B, Kd, wc = p['J'], p['K'], p['B'], p['Kref'], p['wc']
    z = impedance(cfg_of(p, **{'torque_controller.type': 'ir', 'torque_controller.ki': p['It'],
                               'torque_controller.cutoff': wc, 'velocity_filter.cutoff': wc,
                               'environment.type': 'spring', 'environment.stiffness': Kd}))
    assert_same(z, [J * K, (B + J * wc) * K, K * b * wc, K * Kd * a * wc],
                [J, B + J * wc, K + b * wc, (1 + a) * K * wc, 0], J)


@pytest.mark.parametrize('p', CASES)
def test_eqn_4_2_lead_lag(p):
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Kr, wa, eta = p['J'], p['K'], p['Kref'], p['wa'], p['eta']
    z = impedance(cfg_of(p, **{'torque_controller.type': 'lead_lag', 'torque_controller.eta': eta,
                               'torque_controller.cutoff': wa, 'environment.type': 'spring',
                               'environment.stiffness': Kr}))
    assert_same(z, [J * K, K * (b + J * wa), K * (Kr * a + b * wa), K * Kr * a * eta * wa],
                [J, b + J * wa, b * wa + K * (a + 1), K * wa * (a * eta + 1), 0], J)


@pytest.mark.parametrize('p', CASES)
def test_eqn_5_1_filtered_spring(p):
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Kr, wa = p['J'], p['K'], p['Kref'], p['wa']
    z = impedance(cfg_of(p, **{'environment.type': 'spring', 'environment.stiffness': Kr,
                               'environment.cutoff': wa, 'environment.filter_stiffness': True}))
    assert_same(z, [J * K, K * (b + J * wa), K * b * wa, K * Kr * a * wa],
                [J, b + J * wa, b * wa + K * (a + 1), K * wa * (a + 1), 0], J)


@pytest.mark.parametrize('p', CASES)
def test_eqns_5_5_5_6_mass_spring_damper(p):
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Kr, Br, Mr, wa = p['J'], p['K'], p['Kref'], p['Bref'], p['Mref'], p['wa']
    z = impedance(cfg_of(p, **{'environment.type': 'mass_spring_damper',
                               'environment.stiffness': Kr, 'environment.damping': Br,
                               'environment.mass': Mr, 'environment.cutoff': wa}))
    W1 = [J * K, K * (b + 2 * J * wa),
          K * ((J + Mr * a) * wa ** 2 + (2 * b + Br * a) * wa + Kr * a),
          K * wa * (2 * Kr * a + wa * (b + Br * a)), K * Kr * a * wa ** 2]
    W2 = [J, b + 2 * J * wa, wa * (2 * b + J * wa) + K * (a + 1),
          wa * (b * wa + 2 * K * (a + 1)), K * wa ** 2 * (a + 1), 0]
    assert_same(z, W1, W2, J)


@pytest.mark.parametrize('p', CASES)
def test_eqn_5_13_unfiltered_damper(p):
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Br = p['J'], p['K'], p['Bref']
    num, den = [J * K, K * (b + Br * a)], [J, b, K * (1 + a)]
    # explicit blocks (Zd = Bref s) and the config (damper without roll-off) agree
    assert_same(impedance_from_blocks(J, p['B'], K, ct=([p['Pt']], [1]), cm=([p['Pm']], [1]),
                                      zd=([Br, 0.0], [1.0])), num, den, J)
    assert_same(impedance(cfg_of(p, **{'environment.type': 'damper',
                                       'environment.damping': Br})), num, den, J)


@pytest.mark.parametrize('p', CASES)
def test_eqn_5_15_rolled_off_damper(p):
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Br, wa = p['J'], p['K'], p['Bref'], p['wa']
    z = impedance(cfg_of(p, **{'environment.type': 'damper', 'environment.damping': Br,
                               'environment.cutoff': wa}))
    assert_same(z, [J * K, K * (b + J * wa), K * wa * (b + Br * a)],
                [J, b + J * wa, b * wa + K * (a + 1), K * wa * (a + 1)], J)


@pytest.mark.parametrize('p', CASES)
def test_eqn_5_17_unfiltered_voigt(p):
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Kr, Br = p['J'], p['K'], p['Kref'], p['Bref']
    z = impedance(cfg_of(p, **{'environment.type': 'voigt', 'environment.stiffness': Kr,
                               'environment.damping': Br}))
    assert_same(z, [J * K, K * (b + Br * a), K * Kr * a], [J, b, K * (a + 1), 0], J)


@pytest.mark.parametrize('p', CASES)
def test_eqn_5_21_rolled_off_voigt(p):
    """Print: last denominator term 'K wa (alpha+1)' — it is K wa (alpha+1) s (typo)."""
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Kr, Br, wa = p['J'], p['K'], p['Kref'], p['Bref'], p['wa']
    z = impedance(cfg_of(p, **{'environment.type': 'voigt', 'environment.stiffness': Kr,
                               'environment.damping': Br, 'environment.cutoff': wa}))
    num = [J * K, K * (b + J * wa), K * (b * wa + a * (Kr + Br * wa)), K * wa * Kr * a]
    assert_same(z, num, [J, b + J * wa, b * wa + K * (a + 1), K * wa * (a + 1), 0], J)
    assert len(z.den) == 5   # the printed quartic without the trailing s would have 4+1 terms


@pytest.mark.parametrize('p', CASES)
def test_eqn_5_24_unfiltered_mass(p):
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Mr = p['J'], p['K'], p['Mref']
    z = impedance_from_blocks(J, p['B'], K, ct=([p['Pt']], [1]), cm=([p['Pm']], [1]),
                              zd=([Mr, 0.0, 0.0], [1.0]))
    assert_same(z, [J * K + K * Mr * a, K * b], [J, b, K + K * a], J)


@pytest.mark.parametrize('p', CASES)
def test_eqns_5_27_5_28_rolled_off_mass(p):
    """Print (5.27): s coefficient K wa (2 beta + wa (Mref alpha wa^2 + J)); the wa^2 is a
    typo (dimensionally inconsistent): it is K wa (2 beta + wa (Mref alpha + J))."""
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Mr, wa = p['J'], p['K'], p['Mref'], p['wa']
    z = impedance(cfg_of(p, **{'environment.type': 'mass', 'environment.mass': Mr,
                               'environment.cutoff': wa}))
    N1 = [J * K, K * (b + 2 * J * wa), K * wa * (2 * b + wa * (Mr * a + J)), K * b * wa ** 2]
    N2 = [J, b + 2 * J * wa, J * wa ** 2 + 2 * b * wa + K * (a + 1),
          b * wa ** 2 + 2 * wa * K * (a + 1), K * wa ** 2 * (a + 1)]
    assert_same(z, N1, N2, J)
    printed = K * wa * (2 * b + wa * (Mr * a * wa ** 2 + J))
    assert not np.isclose(z.normalized(J).num[2], printed, rtol=1e-6)


@pytest.mark.parametrize('p', CASES)
def test_eqn_5_31_unfiltered_mass_damper(p):
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Mr, Br = p['J'], p['K'], p['Mref'], p['Bref']
    z = impedance_from_blocks(J, p['B'], K, ct=([p['Pt']], [1]), cm=([p['Pm']], [1]),
                              zd=([Mr, Br, 0.0], [1.0]))
    assert_same(z, [K * (J + Mr * a), K * (b + Br * a)], [J, b, K * (1 + a)], J)


@pytest.mark.parametrize('p', CASES)
def test_b1_b2_rolled_off_mass_damper(p):
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    J, K, Mr, Br, wa = p['J'], p['K'], p['Mref'], p['Bref'], p['wa']
    z = impedance(cfg_of(p, **{'environment.type': 'mass_damper', 'environment.mass': Mr,
                               'environment.damping': Br, 'environment.cutoff': wa}))
    B1 = [J * K, K * b + 2 * J * K * wa,
          2 * K * b * wa + J * K * wa ** 2 + K * Mr * a * wa ** 2 + Br * K * a * wa,
          K * b * wa ** 2 + Br * K * a * wa ** 2]
    B2 = [J, b + 2 * J * wa, J * wa ** 2 + 2 * b * wa + K + K * a,
          2 * K * wa + b * wa ** 2 + 2 * K * a * wa, K * wa ** 2 + K * a * wa ** 2]
    assert_same(z, B1, B2, J)


@pytest.mark.parametrize('p', CASES)
def test_m1_m2_integral_torque_mass(p):
    """Print M2: s^3 coefficient K + wa (delta + J wa); it is K + wa (2 delta + J wa)."""
    g, d = p['It'] * p['Pm'], p['B'] + p['Pm']
    J, K, Mr, wa = p['J'], p['K'], p['Mref'], p['wa']
    z = impedance(cfg_of(p, **{'torque_controller.type': 'i', 'torque_controller.ki': p['It'],
                               'environment.type': 'mass', 'environment.mass': Mr,
                               'environment.cutoff': wa}))
    M1 = [J * K, K * (d + 2 * J * wa), K * wa * (2 * d + J * wa), K * wa ** 2 * (d + Mr * g), 0]
    M2 = [J, d + 2 * J * wa, K + wa * (2 * d + J * wa), K * (g + 2 * wa) + d * wa ** 2,
          K * (wa ** 2 + 2 * g * wa), K * g * wa ** 2]
    assert_same(z, M1, M2, J)
    assert not np.isclose(z.normalized(J).den[2], K + wa * (d + J * wa), rtol=1e-6)


@pytest.mark.parametrize('p', CASES[:3])
def test_transmission_ratio_mapping(p):
    """Motor-side gains with n: Z equals the n = 1 system with Jeq = n^2 J, Beq = n^2 B,
    Pm_eq = n^2 Pm, Pt_eq = Pt/n (ch. 8.1)."""
    n = 38.1
    motor = cfg_of(p, **{'plant.transmission_ratio': n, 'environment.type': 'voigt',
                         'environment.stiffness': p['Kref'], 'environment.damping': p['Bref'],
                         'environment.cutoff': p['wa']})
    manual = cfg_of(dict(p, J=n * n * p['J'], B=n * n * p['B'], Pm=n * n * p['Pm'],
                         Pt=p['Pt'] / n), **{'environment.type': 'voigt',
                                              'environment.stiffness': p['Kref'],
                                              'environment.damping': p['Bref'],
                                              'environment.cutoff': p['wa']})
    w = np.logspace(-1, 5, 50)
    np.testing.assert_allclose(impedance(motor).freqresp(w), impedance(manual).freqresp(w),
                               rtol=1e-12)


def test_null_environment_cancels_filter_and_pole_at_zero():
    """Zd = 0 with a mass-damper structure: (s+wa)^2 and s cancel exactly -> the plain
    closed motor loop K (J s + beta)/(J s^2 + beta s + K (alpha+1)) (Eqn. 5.13, Bref 0)."""
    p = CASES[0]
    z = impedance(cfg_of(p, **{'environment.type': 'mass_damper', 'environment.cutoff': 300.0}))
    a, b = p['Pm'] * p['Pt'], p['B'] + p['Pm']
    assert_same(z, [p['J'] * p['K'], p['K'] * b], [p['J'], b, p['K'] * (1 + a)], p['J'])


def test_pi_controllers_build_and_match_closed_form():
    """PI torque and PI motion loops against the section-1 closed form evaluated directly."""
    p = CASES[1]
    cfg = cfg_of(p, **{'torque_controller.type': 'pi', 'torque_controller.ki': 7.0,
                       'motion_controller.type': 'pi', 'motion_controller.ki': 3.0,
                       'velocity_filter.cutoff': 500.0, 'environment.type': 'voigt',
                       'environment.stiffness': 50.0, 'environment.damping': 0.1,
                       'environment.cutoff': 200.0})
    s = 1j * np.logspace(-1, 4, 40)
    Ct = p['Pt'] + 7.0 / s
    Cm = p['Pm'] + 3.0 / s
    F = 500.0 / (s + 500.0)
    Zd = 50.0 + 0.1 * s * 200.0 / (s + 200.0)
    P = p['J'] * s ** 2 + p['B'] * s + Cm * F * s
    A = Cm * Ct
    direct = p['K'] * (P + A * Zd) / (s * (p['K'] * (A + 1) + P))
    np.testing.assert_allclose(impedance(cfg).freqresp(s.imag), direct, rtol=1e-10)
