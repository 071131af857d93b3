"""Linear SEA plant model (output side) and its exact zero-order-hold discretisation.

One implementation shared by the controller's configuration-time stability check and
the plant simulator (``sea_plant_sim.model``):

    J dw_m/dt = -B w_m + tau_m + K (th_e - th_m),   dth_m/dt = w_m

(thesis ch. 2, all at the pedal/output side: th_m = motor angle / n, J = n^2 J_motor,
B = n^2 B_motor, tau_m = n * motor torque; ``SystemConfig.output_side()``).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.signal

from ..config import SystemConfig
from .discrete import DiscretisationError, controller_blocks, polyadd, polymul

__all__ = ['motor_matrices', 'zoh', 'foh', 'clamped_loop_poles', 'check_sampled_stability']


def motor_matrices(J: float, B: float, K: float):
    """Continuous motor-side dynamics: x = [th_m, w_m], u = [tau_m, th_e]."""
    A = np.array([[0.0, 1.0], [-K / J, -B / J]])
    Bu = np.array([[0.0, 0.0], [1.0 / J, K / J]])
    return A, Bu


def zoh(A, B, h: float):
    """Exact discretisation for inputs held constant over h: (Phi, Gamma)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * h
    M[:n, n:] = B * h
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:]


def foh(A, B, h: float):
    """Exact discretisation for inputs linear over h:
    x[k+1] = Phi x[k] + G0 u[k] + G1 u[k+1] (triangle-hold integrals)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A * h
    M[:n, n:n + m] = B * h
    M[n:n + m, n + m:] = np.eye(m)
    E = scipy.linalg.expm(M)
    Phi = E[:n, :n]
    Gam1 = E[:n, n:n + m]          # int_0^h e^{A s} ds B
    Gam2 = E[:n, n + m:]           # int_0^h e^{A s} (h - s)/h ds B
    G0 = Gam1 - Gam2
    G1 = Gam2
    return Phi, G0, G1


def clamped_loop_poles(cfg: SystemConfig, Ts: float | None = None) -> np.ndarray:
    """Poles of the sampled torque-mode loop with the pedal clamped (th_e = 0).

    Plant th_m/tau_m = 1/(J s^2 + B s + K) discretised by ZOH (the command is held over
    the period, measured at the next sample, no extra delay); controller
    ``tau_m = -C_m (K C_t + F s) th_m`` from :func:`controller_blocks`.
    """
    out = cfg.output_side()
    p = out.plant
    blocks = controller_blocks(cfg, Ts)
    num, den, _ = scipy.signal.cont2discrete(([1.0], [p.inertia, p.damping, p.stiffness]),
                                             blocks.sample_period, method='zoh')
    num = np.atleast_1d(np.squeeze(num))
    n_p = tuple(num[-3:]) if num.size >= 3 else (0.0,) * (3 - num.size) + tuple(num)
    d_p = tuple(np.atleast_1d(den))
    ct, cm, v = blocks.torque, blocks.motion, blocks.velocity
    n_c = polymul(cm.b, polyadd(tuple(p.stiffness * x for x in polymul(ct.b, v.a)),
                                polymul(v.b, ct.a)))
    d_c = polymul(cm.a, polymul(ct.a, v.a))
    char = polyadd(polymul(d_p, d_c), polymul(n_p, n_c))
    char = np.trim_zeros(np.asarray(char, dtype=float), 'b')
    if char.size <= 1:
        return np.zeros(0)
    return np.roots(char)


def check_sampled_stability(cfg: SystemConfig, Ts: float | None = None,
                            margin: float = 0.0) -> float:
    """Raise DiscretisationError if the clamped sampled loop has a pole with
    ``|z| >= 1 - margin``; return the largest pole magnitude."""
    poles = clamped_loop_poles(cfg, Ts)
    rho = float(np.max(np.abs(poles))) if poles.size else 0.0
    if not math.isfinite(rho) or rho >= 1.0 - margin:
        ts = cfg.loop.period if Ts is None else Ts
        out = cfg.output_side()
        raise DiscretisationError(
            f'sampled loop unstable at Ts = {ts:g} s (clamped pedal): largest pole '
            f'|z| = {rho:.4g}; motion-loop pole (B+Pm)/J = '
            f'{(out.plant.damping + out.motion_controller.kp) / out.plant.inertia:.4g} rad/s '
            f'vs Nyquist {math.pi / ts:.4g} rad/s: raise loop.rate_hz or lower '
            f'motion_controller.kp')
    return rho
