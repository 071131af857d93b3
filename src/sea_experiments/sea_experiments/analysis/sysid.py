"""Plant identification (thesis ch. 3.3, 4.5.1, 8.1), ROS-free.

* Static stiffness: the actuator is locked, known torques tau_i are applied at the
  interaction port and the spring deflections d_i = th_e - th_m measured; K is the
  least-squares slope of tau = K d + c (offset c absorbs an encoder zero error),
  with R^2 of the fit. (Thesis: K = 252 Nm/rad, R^2 = 0.99.)
* Closed-loop inertia and damping: with the end effector free (tau_s ~ 0) and the
  inner motion loop tau_m = Pm (w_ref - w_m) closed, the motor velocity follows the
  first-order transfer function

      w_m / w_ref = Pm / (J s + B + Pm)

  A discrete first-order model w[k+1] = alpha w[k] + beta w_ref[k - d] (d = loop
  delay in samples) is fitted in output-error form: an ARX least-squares start, then
  nonlinear least squares on the simulated output (unbiased under measurement noise,
  unlike ARX alone); with a = -ln(alpha)/Ts (the pole
  (B+Pm)/J) and the DC gain g = beta/(1-alpha) = Pm/(B+Pm) (ZOH-exact for a
  piecewise-constant reference):  B = Pm (1/g - 1),  J = (B + Pm)/a.
  R^2 is that of the fitted model's simulated (not one-step-ahead) output against the
  measured velocity. (Thesis: J = 0.00052 kg m^2, B = 0.0111 Nms/rad, R^2 = 0.95,
  Pm = 0.0576 Nms/rad, chirp 0.01-10 Hz.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from .fitting import AnalysisError, _as_1d


def r_squared(measured, predicted) -> float:
    m = np.asarray(measured, float)
    p = np.asarray(predicted, float)
    ss_tot = float(np.sum((m - m.mean()) ** 2))
    if ss_tot == 0:
        raise AnalysisError('R^2: the measured signal is constant')
    return 1.0 - float(np.sum((m - p) ** 2)) / ss_tot


@dataclass(frozen=True)
class StiffnessFit:
    stiffness: float      # K [Nm/rad]
    offset: float         # Nm
    r2: float
    n_points: int


def fit_static_stiffness(torques, deflections) -> StiffnessFit:
    """K from applied torques [Nm] and measured spring deflections [rad] (LS line)."""
    tau = _as_1d('torques', torques)
    d = _as_1d('deflections', deflections)
    if tau.shape != d.shape or len(tau) < 3:
        raise AnalysisError('fit_static_stiffness: need >= 3 equally many torques and deflections')
    if np.ptp(d) == 0:
        raise AnalysisError('fit_static_stiffness: all deflections equal; apply different torques')
    A = np.column_stack([d, np.ones_like(d)])
    (k, c), *_ = np.linalg.lstsq(A, tau, rcond=None)
    if k <= 0:
        raise AnalysisError(f'fit_static_stiffness: fitted K = {k:g} <= 0 (sign convention?)')
    return StiffnessFit(float(k), float(c), r_squared(tau, A @ np.array([k, c])), len(tau))


@dataclass(frozen=True)
class MotionLoopFit:
    inertia: float          # J [kg m^2] (same side as Pm)
    damping: float          # B [Nms/rad]
    pole: float             # (B + Pm)/J [rad/s]
    dc_gain: float          # Pm/(B + Pm)
    r2: float               # simulated-output R^2
    delay_samples: int


def fit_closed_loop_first_order(w_ref, w_m, sample_time: float, motion_kp: float, *,
                                delay_samples: int | None = None,
                                max_delay: int = 3) -> MotionLoopFit:
    """J and B from a closed-loop velocity response under the P motion controller Pm.

    ``delay_samples`` is the loop's input delay; None picks the best of 0..max_delay
    by simulated-output R^2.
    """
    r = _as_1d('w_ref', w_ref)
    y = _as_1d('w_m', w_m)
    if r.shape != y.shape or len(r) < 50:
        raise AnalysisError('fit_closed_loop_first_order: need >= 50 equally long samples')
    if not (sample_time > 0 and motion_kp > 0):
        raise AnalysisError('fit_closed_loop_first_order: sample_time and motion_kp must be > 0')
    delays = [delay_samples] if delay_samples is not None else range(max_delay + 1)
    best = None
    for d in delays:
        n0 = d
        yk1 = y[n0 + 1:]
        X = np.column_stack([y[n0:-1], r[:len(r) - 1 - d]])
        (alpha, beta), *_ = np.linalg.lstsq(X, yk1, rcond=None)
        if not (0 < alpha < 1):
            continue
        rd = np.concatenate([np.zeros(d), r])[:len(r)]

        def simulate(p, rd=rd):
            return signal.lfilter([0.0, p[1]], [1.0, -p[0]], rd)

        sol = optimize.least_squares(lambda p: simulate(p) - y, x0=[alpha, beta],
                                     bounds=([1e-9, -np.inf], [1 - 1e-12, np.inf]),
                                     x_scale='jac')
        alpha, beta = sol.x
        r2 = r_squared(y, simulate(sol.x))
        if best is None or r2 > best[0]:
            best = (r2, d, float(alpha), float(beta))
    if best is None:
        raise AnalysisError('fit_closed_loop_first_order: no stable first-order model fits '
                            '(is the excitation rich enough and the loop closed?)')
    r2, d, alpha, beta = best
    pole = -math.log(alpha) / sample_time
    gain = beta / (1.0 - alpha)
    if not (0 < gain < 1):
        raise AnalysisError(f'fit_closed_loop_first_order: DC gain {gain:g} outside (0, 1); '
                            'B = Pm (1/g - 1) would be negative or infinite')
    damping = motion_kp * (1.0 / gain - 1.0)
    inertia = (damping + motion_kp) / pole
    return MotionLoopFit(inertia, damping, pole, gain, r2, d)
