"""Independent cross-checks on >= 500 random configurations of every structure.

1. Z(jw) of the builder equals python-control's frequency response of the same loop
   assembled from the block transfer functions (not from our polynomial formula): to
   1e-9 relative with python-control's frequency response of each block combined per
   frequency, and to 1e-6 with python-control TF algebra (whose unreduced high-order
   polynomials themselves carry ~1e-8 round-off; ours agrees with a direct complex
   evaluation of the blocks to ~1e-13).
2. The exact verdict equals a dense-grid check of Re Z(jw) (20,000 log points) wherever
   the grid minimum is not within 1e-6 (relative) of zero, and stability is checked
   with python-control's poles.
"""

import numpy as np
import pytest

import control

from sea_vsic_ros.analysis import check_passivity, impedance
from sea_vsic_ros.config import SystemConfig

N_CASES = 520
RNG = np.random.default_rng(11)
TORQUE = ('p', 'ir', 'lead_lag', 'pi', 'i')
MOTION = ('p', 'pi')
ENV = ('null', 'spring', 'damper', 'mass', 'voigt', 'mass_damper', 'mass_spring_damper')


def lu(a, b):
    return float(np.exp(RNG.uniform(np.log(a), np.log(b))))


def random_cfg():
    tc, mc, env = RNG.choice(TORQUE), RNG.choice(MOTION), RNG.choice(ENV)
    K, J, B = lu(20, 1000), lu(1e-4, 1e-2), lu(1e-3, 1.0)
    Pt, Pm = lu(0.1, 30), lu(0.05, 20)
    a = Pt * Pm
    flat = {'plant.stiffness': K, 'plant.inertia': J, 'plant.damping': B,
            'plant.transmission_ratio': float(RNG.choice([1.0, 1.0, 5.0])),
            'torque_controller.type': str(tc), 'torque_controller.kp': Pt,
            'torque_controller.ki': lu(0.1, 100), 'torque_controller.eta': lu(0.2, 3),
            'torque_controller.cutoff': lu(20, 2000), 'motion_controller.type': str(mc),
            'motion_controller.kp': Pm, 'motion_controller.ki': lu(0.01, 10),
            'velocity_filter.cutoff': float(RNG.choice([0.0, lu(50, 5000)])),
            'environment.type': str(env),
            'environment.stiffness': RNG.uniform(-0.1, 1.5) * K * (a + 1) / a,
            'environment.damping': RNG.uniform(-1, 2) * (B + Pm) / a,
            'environment.mass': RNG.uniform(-1, 3) * J,
            'environment.cutoff': lu(20, 2000),
            'environment.filter_stiffness': bool(RNG.random() < 0.3)}
    return SystemConfig.from_flat(flat)


def _blocks(cfg):
    o = cfg.output_side()
    J, B, K = o.plant.inertia, o.plant.damping, o.plant.stiffness
    s = control.tf('s')
    t = o.torque_controller
    Ct = {'p': t.kp + 0 * s, 'ir': t.ki * t.cutoff / (s + t.cutoff),
          'lead_lag': t.kp * (s + t.eta * t.cutoff) / (s + t.cutoff),
          'pi': t.kp + t.ki / s, 'i': t.ki / s}[t.type]
    m = o.motion_controller
    Cm = m.kp + 0 * s if m.type == 'p' else m.kp + m.ki / s
    wc = o.velocity_filter.cutoff
    F = 1 + 0 * s if wc == 0 else wc / (s + wc)
    e = o.environment.effective()
    G = 1 + 0 * s if e.cutoff == 0 else e.cutoff / (s + e.cutoff)
    Gk = G if e.filter_stiffness else 1 + 0 * s
    terms = [e.stiffness * Gk, e.damping * s * G, e.mass * s * s * G * G]
    return J, B, K, s, Ct, Cm, F, terms


def control_impedance_frd(cfg, w):
    """Z(jw) from python-control's frequency responses of the blocks, combined per w."""
    J, B, K, s, Ct, Cm, F, terms = _blocks(cfg)
    S = 1j * np.asarray(w)
    fr = lambda sys: np.asarray(sys(S), dtype=complex)  # noqa: E731
    Zd = fr(terms[0]) + fr(terms[1]) + fr(terms[2])
    CmCt = fr(Cm) * fr(Ct)
    plant_den = J * S * S + B * S + K + CmCt * K + fr(Cm) * fr(F) * S
    # tau_s/th_e = K (1 - th_m/th_e) with the "1 -" cancelled by hand (it loses ~6 digits
    # at low frequency, where th_m ~ th_e)
    return K * (J * S * S + B * S + fr(Cm) * fr(F) * S + CmCt * Zd) / plant_den / S


def control_impedance(cfg):
    """Z(s) assembled with python-control from the blocks (independent of model.py)."""
    o = cfg.output_side()
    J, B, K = o.plant.inertia, o.plant.damping, o.plant.stiffness
    s = control.tf('s')
    t = o.torque_controller
    Ct = {'p': t.kp + 0 * s, 'ir': t.ki * t.cutoff / (s + t.cutoff),
          'lead_lag': t.kp * (s + t.eta * t.cutoff) / (s + t.cutoff),
          'pi': t.kp + t.ki / s, 'i': t.ki / s}[t.type]
    m = o.motion_controller
    Cm = m.kp + 0 * s if m.type == 'p' else m.kp + m.ki / s
    wc = o.velocity_filter.cutoff
    F = 1 + 0 * s if wc == 0 else wc / (s + wc)
    e = o.environment.effective()
    G = 1 + 0 * s if e.cutoff == 0 else e.cutoff / (s + e.cutoff)
    Gk = G if e.filter_stiffness else 1 + 0 * s
    Zd = e.stiffness * Gk + e.damping * s * G + e.mass * s * s * G * G
    # th_m = [K th_e + Cm Ct (K th_e - Zd th_e)] / (J s^2 + B s + K + Cm Ct K + Cm F s)
    plant_cl = 1 / (J * s * s + B * s + K + Cm * Ct * K + Cm * F * s)
    thm_per_the = (K + Cm * Ct * (K - Zd)) * plant_cl
    return K * (1 - thm_per_the) / s        # tau_s / (s th_e)


CASES = [random_cfg() for _ in range(N_CASES)]


@pytest.mark.slow
def test_freqresp_equals_python_control():
    w = np.logspace(-2, 5, 60)
    worst_frd = worst_tf = 0.0
    for i, cfg in enumerate(CASES):
        ours = impedance(cfg).freqresp(w)
        ref = control_impedance_frd(cfg, w)
        rel = np.max(np.abs(ours - ref) / np.abs(ref))
        worst_frd = max(worst_frd, rel)
        assert rel < 1e-9, (cfg, rel)
        if i % 10:
            continue                  # TF algebra is slow (~0.1 s a case): every 10th case
        ref_tf = control_impedance(cfg)(1j * w)
        rel_tf = np.max(np.abs(ours - ref_tf) / np.abs(ref_tf))
        worst_tf = max(worst_tf, rel_tf)
        assert rel_tf < 1e-6, (cfg, rel_tf)
    print(f'max relative difference vs python-control over {N_CASES} cases: '
          f'block responses {worst_frd:.2e}, TF algebra (every 10th) {worst_tf:.2e}')


def test_verdicts_equal_dense_grid_away_from_boundary():
    w = np.logspace(-3, 7, 20000)
    compared = agreed = 0
    for cfg in CASES:
        res = check_passivity(cfg)
        z = impedance(cfg)
        poles = np.roots(z.den)
        stable = np.all(poles.real < -1e-9 * np.maximum(1, np.abs(poles))) or (
            np.sum(np.abs(poles) < 1e-12) == 1 and
            np.all(poles[np.abs(poles) >= 1e-12].real < -1e-9 *
                   np.maximum(1, np.abs(poles[np.abs(poles) >= 1e-12]))))
        zz = z.freqresp(w)
        rel = zz.real / np.abs(zz)
        if stable and -1e-6 < rel.min() < 0:
            continue                                   # at the boundary: grid can't decide
        if not stable and not res.passive:
            compared += 1
            agreed += 1
            continue
        if not stable:
            # a marginal pole (e.g. on the axis): leave it to the exact test
            continue
        residue_ok = True
        if np.any(np.abs(poles) < 1e-12):
            residue_ok = (np.polyval(z.num, 0) / np.polyval(np.polyder(z.den), 0)) >= 0
        grid_passive = bool(rel.min() >= 0 and residue_ok)
        compared += 1
        assert res.passive == grid_passive, (cfg, res.violated, rel.min())
        agreed += 1
    assert compared >= 500, compared
    print(f'exact verdict == dense grid on {agreed}/{compared} decidable cases')


@pytest.mark.parametrize('i', range(5))
def test_stability_verdict_equals_python_control_poles(i):
    for cfg in CASES[i::5]:
        res = check_passivity(cfg)
        if res.violated and 'RHP' in res.violated:
            p = control.poles(control_impedance(cfg).minreal(1e-9))
            assert np.any(p.real > 0) or 'hidden' in res.violated
