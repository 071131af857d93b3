"""Linear SEA plant model (output side) and its exact ZOH / FOH discretisation.

The one implementation of the plant's A matrix, of the matrix exponential and of the
ZOH/FOH pulse transfer functions. The controller's configuration-time stability check
(below), the plant simulator (``sea_plant_sim.model``: :func:`motor_matrices`,
:func:`zoh`, :func:`foh`), the passivity monitor's regressor filter and the sampled
passivity analysis (``analysis.sampled``: :func:`plant_zoh`) all use it:

    J dw_m/dt = -B w_m + tau_m + K (th_e - th_m),   dth_m/dt = w_m

(thesis Fig. 2.2 / 3.1, the SEA plant of the block diagram of ch. 2, all at the
pedal/output side: th_m = motor angle / n, J = n^2 J_motor, B = n^2 B_motor,
tau_m = n * motor torque; the mapping of ch. 8.1, ``SystemConfig.output_side()``).
"""

from __future__ import annotations

import math

import numpy as np

from ..config import SystemConfig
from .discrete import DiscretisationError, controller_blocks, polyadd, polymul

__all__ = ['expm', 'motor_matrices', 'zoh', 'foh', 'plant_zoh', 'plant_zoh_tf', 'clamped_loop_poles',
           'clamped_velocity_loop_poles',
           'check_sampled_stability']


def motor_matrices(J: float, B: float, K: float):
    """Continuous plant dynamics (thesis Fig. 2.2: J s^2 th_m + B s th_m = tau_m + tau_s,
    tau_s = K (th_e - th_m)) in state space x = [th_m, w_m], u = [tau_m, th_e]:
    ``(A, Bu)``. Every model of the motor against the spring is built from this."""
    A = np.array([[0.0, 1.0], [-K / J, -B / J]])
    Bu = np.array([[0.0, 0.0], [1.0 / J, K / J]])
    return A, Bu


def expm(M) -> np.ndarray:
    """Matrix exponential of one (n, n) or a stack (N, n, n) of small real matrices.

    Scaling and squaring with a degree-18 Taylor polynomial (||M / 2^s||_1 <= 1/4, so
    the truncation error is below 1e-24 relative), evaluated with numpy einsum: no
    LAPACK/BLAS threads (scipy's expm with threaded OpenBLAS is 10-15x slower on a
    loaded 2-core machine), and every slice of a stack is bit-identical to the
    unbatched call (the scaling is chosen per matrix). Agrees with scipy.linalg.expm
    to ~1e-15 relative (tested).
    """
    M = np.asarray(M, dtype=float)
    single = M.ndim == 2
    X = M[None] if single else M
    N, n, _ = X.shape
    norm = np.abs(X).sum(axis=1).max(axis=1)
    with np.errstate(divide='ignore'):
        s = np.where(norm > 0.25, np.ceil(np.log2(np.maximum(norm, 1e-300) / 0.25)), 0.0)
    s = s.astype(np.int64)
    Xs = X / (2.0 ** s)[:, None, None]
    eye = np.broadcast_to(np.eye(n), X.shape)
    E = eye.copy()
    for k in range(18, 0, -1):
        E = eye + np.einsum('nij,njk->nik', Xs, E) / k
    for j in range(int(s.max()) if N else 0):
        sq = np.einsum('nij,njk->nik', E, E)
        E = np.where((j < s)[:, None, None], sq, E)
    return E[0] if single else E


def _stacks(A, B):
    """(A (N, n, n), B (N, n, m), whether the call was batched) from one matrix pair or a
    stack of them."""
    A = np.asarray(A, dtype=float)
    batched = A.ndim == 3
    if not batched:
        A = A[None]
    B = np.asarray(B, dtype=float).reshape(A.shape[0], A.shape[1], -1)
    return A, B, batched


def zoh(A, B, h: float):
    """Exact discretisation for inputs held constant over h: (Phi, Gamma).

    ``A`` (n, n) and ``B`` (n, m), or stacks (N, n, n) / (N, n, m) (one batched expm;
    each slice is bit-identical to the unbatched call)."""
    A, B, batched = _stacks(A, B)
    N, n, m = B.shape
    M = np.zeros((N, n + m, n + m))
    M[:, :n, :n] = A * h
    M[:, :n, n:] = B * h
    E = expm(M)
    Phi, Gam = E[:, :n, :n], E[:, :n, n:]
    return (Phi, Gam) if batched else (Phi[0], Gam[0])


def foh(A, B, h: float):
    """Exact discretisation for inputs linear over h:
    x[k+1] = Phi x[k] + G0 u[k] + G1 u[k+1]  (G1 = int_0^h e^{A s} (h - s)/h ds B).
    Unbatched or batched like :func:`zoh`."""
    A, B, batched = _stacks(A, B)
    N, n, m = B.shape
    M = np.zeros((N, n + 2 * m, n + 2 * m))
    M[:, :n, :n] = A * h
    M[:, :n, n:n + m] = B * h
    M[:, n:n + m, n + m:] = np.eye(m)
    E = expm(M)
    Phi = E[:, :n, :n]
    Gam1 = E[:, :n, n:n + m]          # int_0^h e^{A s} ds B
    Gam2 = E[:, :n, n + m:]           # int_0^h e^{A s} (h - s)/h ds B
    G0, G1 = Gam1 - Gam2, Gam2
    return (Phi, G0, G1) if batched else (Phi[0], G0[0], G1[0])


def plant_zoh(J: float, B: float, K: float, Ts: float):
    """ZOH discretisation of the clamped plant th_m = tau_m / (J s^2 + B s + K) (thesis
    Fig. 2.2 with th_e = 0): ``(Ad, Bd, (b, a))`` with Ad = e^{A Ts},
    Bd = int_0^Ts e^{A t} dt b in state space x = [th_m, w_m], and its pulse transfer
    function C (zI - Ad)^-1 Bd, C = [1, 0], as (b, a) in powers of z^-1:
    adj(zI - Ad) = [[z - a22, a12], [a21, z - a11]], so b = (0, Bd0, a12 Bd1 - a22 Bd0)
    and a = (1, -tr Ad, det Ad)."""
    A, Bu = motor_matrices(J, B, K)
    Ad, G = zoh(A, Bu[:, :1], Ts)
    Bd = G[:, 0]
    b = np.array([0.0, Bd[0], Ad[0, 1] * Bd[1] - Ad[1, 1] * Bd[0]])
    a = np.array([1.0, -(Ad[0, 0] + Ad[1, 1]), Ad[0, 0] * Ad[1, 1] - Ad[0, 1] * Ad[1, 0]])
    return Ad, Bd, (b, a)


def plant_zoh_tf(J: float, B: float, K: float, Ts: float):
    """th_m/tau_m of the clamped plant under ZOH as a (b, a) tuple pair in z^-1: the
    pulse transfer function of :func:`plant_zoh`."""
    _, _, (b, a) = plant_zoh(J, B, K, Ts)
    return tuple(float(x) for x in b), tuple(float(x) for x in a)


def clamped_loop_poles(cfg: SystemConfig, Ts: float | None = None) -> np.ndarray:
    """Poles of the sampled torque-mode loop with the pedal clamped (th_e = 0).

    Plant th_m/tau_m = 1/(J s^2 + B s + K) discretised by ZOH (the command is held over
    the period, measured at the next sample, no extra delay); controller
    ``tau_m = -C_m (K C_t + F s) th_m`` from :func:`controller_blocks`.
    """
    out = cfg.output_side()
    p = out.plant
    blocks = controller_blocks(cfg, Ts)
    n_p, d_p = plant_zoh_tf(p.inertia, p.damping, p.stiffness, blocks.sample_period)
    ct, cm, v = blocks.torque, blocks.motion, blocks.velocity
    n_c = polymul(cm.b, polyadd(tuple(p.stiffness * x for x in polymul(ct.b, v.a)),
                                polymul(v.b, ct.a)))
    d_c = polymul(cm.a, polymul(ct.a, v.a))
    char = polyadd(polymul(d_p, d_c), polymul(n_p, n_c))
    char = np.trim_zeros(np.asarray(char, dtype=float), 'b')
    if char.size <= 1:
        return np.zeros(0)
    return np.roots(char)


def clamped_velocity_loop_poles(cfg: SystemConfig, Ts: float | None = None) -> np.ndarray:
    """Velocity mode, pedal clamped, drive taken as an ideal velocity source (the motor
    angle advances by Ts w_ref per sample): ``(1 - z^-1) th_m = Ts z^-1 C_t (-K th_m)``,
    i.e. roots of ``a_t (1 - z^-1) + Ts K b_t z^-1``."""
    out = cfg.output_side()
    blocks = controller_blocks(cfg, Ts)
    ct, T, K = blocks.torque, blocks.sample_period, out.plant.stiffness
    char = polyadd(polymul(ct.a, (1.0, -1.0)), polymul(ct.b, (0.0, T * K)))
    char = np.trim_zeros(np.asarray(char, dtype=float), 'b')
    return np.roots(char) if char.size > 1 else np.zeros(0)


def check_sampled_stability(cfg: SystemConfig, Ts: float | None = None,
                            margin: float = 0.0) -> float:
    """Raise DiscretisationError if the clamped sampled loop has a pole with
    ``|z| >= 1 - margin``; return the largest pole magnitude. Torque mode: the full loop
    (:func:`clamped_loop_poles`); velocity mode: the torque loop around an ideal velocity
    source (:func:`clamped_velocity_loop_poles`; the drive's own loop is the drive's)."""
    if cfg.command_mode == 'velocity':
        poles = clamped_velocity_loop_poles(cfg, Ts)
        rho = float(np.max(np.abs(poles))) if poles.size else 0.0
        if not math.isfinite(rho) or rho >= 1.0 - margin:
            ts = cfg.loop.period if Ts is None else Ts
            raise DiscretisationError(
                f'sampled velocity-mode torque loop unstable at Ts = {ts:g} s (clamped '
                f'pedal, ideal velocity source): largest pole |z| = {rho:.4g}; lower '
                f'torque_controller gains or raise loop.rate_hz')
        return rho
    poles = clamped_loop_poles(cfg, Ts)
    rho = float(np.max(np.abs(poles))) if poles.size else 0.0
    if not math.isfinite(rho) or rho >= 1.0 - margin:
        ts = cfg.loop.period if Ts is None else Ts
        out = cfg.output_side()
        head = f'sampled loop unstable at Ts = {ts:g} s (clamped pedal): largest pole ' \
               f'|z| = {rho:.4g}'
        negative = _negative_gains(cfg)
        if negative:          # the cause, whatever the rate: positive feedback
            raise DiscretisationError(f'{head}; {negative} (a negative gain is positive '
                                      'feedback, unstable at any loop rate)')
        w_m = (out.plant.damping + out.motion_controller.kp) / out.plant.inertia
        nyquist = math.pi / ts
        if w_m * ts > 0.5:    # the motion-loop pole is near Nyquist: it is the cause
            raise DiscretisationError(
                f'{head}; motion-loop pole (B+Pm)/J = {w_m:.4g} rad/s vs Nyquist '
                f'{nyquist:.4g} rad/s: raise loop.rate_hz or lower motion_controller.kp')
        raise DiscretisationError(
            f'{head}; the motion-loop pole (B+Pm)/J = {w_m:.4g} rad/s is well below Nyquist '
            f'{nyquist:.4g} rad/s, so the torque loop is too fast for the rate: lower '
            f'torque_controller gains (kp = {cfg.torque_controller.kp:g}, ki = '
            f'{cfg.torque_controller.ki:g}) or raise loop.rate_hz')
    return rho


def _negative_gains(cfg: SystemConfig) -> str:
    """``name = value < 0`` for each gain below its domain (the parameters' descriptors
    refuse these; the ROS-free core states the same bound), '' if none."""
    gains = (('torque_controller.kp', cfg.torque_controller.kp),
             ('torque_controller.ki', cfg.torque_controller.ki),
             ('motion_controller.kp', cfg.motion_controller.kp),
             ('motion_controller.ki', cfg.motion_controller.ki))
    return '; '.join(f'{n} = {v:g} violates {n} >= 0' for n, v in gains if v < 0)
