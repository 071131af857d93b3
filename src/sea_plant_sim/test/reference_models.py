"""Independent references for the simulator tests (not used by the package itself).

* ``continuous_impedance``: docs/architecture.md section 1 closed form
  ``Z = K (P + A Z_d) / (s (K (A + 1) + P))``, P = J s^2 + B s + C_m F s, A = C_m C_t,
  built from python-control transfer functions of the thesis blocks (output side).
* ``sampled_impedance``: exact sampled-data steady state of the discrete controller
  (``core.discrete`` coefficients) + ZOH command + continuous plant driven by a continuous
  sinusoidal motion source th_e = e^{jwt}; tau_s is read at the samples:
      x_{k+1} = Phi x_k + G1 tau_k + G2(w) e^{jwkT},  G2(w) = int_0^T e^{A(T-s)} b2 e^{jws} ds
      tau_k = C_m C_t (K - Z_d) th_e[k] - C_m (C_t K + V) th_m[k]
  solved for x_k = X e^{jwkT};  Z = K (1 - X_0) / (j w).
* ``fit_impedance``: least-squares sine/cosine(/offset) fit of sampled signals.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import control

from sea_vsic_ros.config import SystemConfig
from sea_vsic_ros.core.discrete import controller_blocks


def _blocks_continuous(cfg: SystemConfig):
    o = cfg.output_side()
    s = control.tf('s')
    tc = o.torque_controller
    if tc.type == 'p':
        Ct = control.tf([tc.kp], [1])
    elif tc.type == 'ir':
        Ct = tc.ki * tc.cutoff / (s + tc.cutoff)
    elif tc.type == 'lead_lag':
        Ct = tc.kp * (s + tc.eta * tc.cutoff) / (s + tc.cutoff)
    elif tc.type == 'pi':
        Ct = tc.kp + tc.ki / s
    else:
        Ct = tc.ki / s
    mc = o.motion_controller
    Cm = control.tf([mc.kp], [1]) if mc.type == 'p' else mc.kp + mc.ki / s
    wc = o.velocity_filter.cutoff
    F = control.tf([1], [1]) if wc == 0 else wc / (s + wc)
    e = o.environment.effective()
    if e.cutoff > 0:
        G = e.cutoff / (s + e.cutoff)
        Gk = G if e.filter_stiffness else control.tf([1], [1])
        Zd = e.stiffness * Gk + e.damping * s * G + e.mass * s * s * G * G
    else:
        Zd = e.stiffness + e.damping * s
    return Ct, Cm, F, Zd


def continuous_impedance(cfg: SystemConfig, w) -> np.ndarray:
    o = cfg.output_side()
    J, B, K = o.plant.inertia, o.plant.damping, o.plant.stiffness
    Ct, Cm, F, Zd = _blocks_continuous(cfg)
    w = np.asarray(w, dtype=float)
    s = 1j * w
    ev = lambda sys: np.asarray(sys(s)).reshape(-1)  # noqa: E731
    ct, cm, f, zd = ev(Ct), ev(Cm), ev(F), ev(Zd)
    P = J * s ** 2 + B * s + cm * f * s
    A = cm * ct
    return K * (P + A * zd) / (s * (K * (A + 1) + P))


def sampled_impedance(cfg: SystemConfig, w, Ts: float | None = None) -> np.ndarray:
    o = cfg.output_side()
    J, B, K = o.plant.inertia, o.plant.damping, o.plant.stiffness
    blocks = controller_blocks(cfg, Ts)
    T = blocks.sample_period
    A = np.array([[0.0, 1.0], [-K / J, -B / J]])
    b1 = np.array([0.0, 1.0 / J])
    b2 = np.array([0.0, K / J])
    M = np.zeros((3, 3))
    M[:2, :2] = A * T
    M[:2, 2] = b1 * T
    E = scipy.linalg.expm(M)
    Phi, G1 = E[:2, :2], E[:2, 2]
    out = []
    for wi in np.atleast_1d(np.asarray(w, dtype=float)):
        Mc = np.zeros((3, 3), dtype=complex)
        Mc[:2, :2] = A * T
        Mc[:2, 2] = b2 * T
        Mc[2, 2] = 1j * wi * T
        G2 = scipy.linalg.expm(Mc)[:2, 2]
        z = np.exp(1j * wi * T)
        ev = lambda tf: complex(tf.freqresp([wi], T)[0])  # noqa: E731
        ct, cm, v, zd = ev(blocks.torque), ev(blocks.motion), ev(blocks.velocity), \
            ev(blocks.environment)
        alpha = cm * ct * (K - zd)
        beta = cm * (ct * K + v)
        Mx = z * np.eye(2) - Phi + beta * np.outer(G1, [1.0, 0.0])
        X = np.linalg.solve(Mx, alpha * G1 + G2)
        out.append(K * (1.0 - X[0]) / (1j * wi))
    return np.array(out)


def fit_impedance(t, th_e, tau_s, w, offset=True):
    """Complex Z = T/(j w Theta) from least-squares fits of sin/cos (+ offset)."""
    t = np.asarray(t)
    cols = [np.sin(w * t), np.cos(w * t)] + ([np.ones_like(t)] if offset else [])
    R = np.stack(cols, axis=1)
    ce = np.linalg.lstsq(R, th_e, rcond=None)[0]
    cs = np.linalg.lstsq(R, tau_s, rcond=None)[0]
    # a sin + b cos = Re{(b - j a) e^{jwt}}
    Th = ce[1] - 1j * ce[0]
    Tq = cs[1] - 1j * cs[0]
    return Tq / (1j * w * Th)


def _z_tf(tf, Ts):
    """DiscreteTF in z^-1 -> python-control TF in z."""
    n = max(len(tf.b), len(tf.a))
    b = list(tf.b) + [0.0] * (n - len(tf.b))
    a = list(tf.a) + [0.0] * (n - len(tf.a))
    return control.tf(b, a, Ts)


def sampled_coupled_poles(cfg: SystemConfig, inertia: float, Ts: float | None = None):
    """Discrete closed-loop poles of the sampled VSIC loop coupled to a pure inertia at the
    pedal (exact ZOH of motor + spring + inertia; controller = core.discrete blocks)."""
    o = cfg.output_side()
    J, B, K = o.plant.inertia, o.plant.damping, o.plant.stiffness
    blocks = controller_blocks(cfg, Ts)
    T = blocks.sample_period
    M = float(inertia)
    A = np.array([[0, 1, 0, 0], [-K / J, -B / J, K / J, 0], [0, 0, 0, 1], [K / M, 0, -K / M, 0]])
    Bm = np.array([[0.0], [1 / J], [0.0], [0.0]])
    Mx = np.zeros((5, 5))
    Mx[:4, :4] = A * T
    Mx[:4, 4:] = Bm * T
    E = scipy.linalg.expm(Mx)
    Ap, Bp = E[:4, :4], E[:4, 4:]
    Cp = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    ct, cm, v, zd = (_z_tf(t, T) for t in (blocks.torque, blocks.motion, blocks.velocity,
                                           blocks.environment))
    parts = [control.ss(-cm * (ct * K + v)),     # th_m -> tau_m
             control.ss(cm * ct * (K - zd))]     # th_e -> tau_m
    n1, n2 = parts[0].nstates, parts[1].nstates
    Ac = scipy.linalg.block_diag(parts[0].A, parts[1].A)
    Bc = np.zeros((n1 + n2, 2))
    Bc[:n1, 0:1] = parts[0].B
    Bc[n1:, 1:2] = parts[1].B
    Cc = np.hstack([parts[0].C, parts[1].C])
    Dc = np.hstack([parts[0].D, parts[1].D])
    Acl = np.block([[Ap + Bp @ Dc @ Cp, Bp @ Cc], [Bc @ Cp, Ac]])
    return np.linalg.eigvals(Acl)
