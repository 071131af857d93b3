"""Frequency-response estimation from recorded excitation data (thesis ch. 3.3, 4.5, 8.3).

ROS-free. The experiment drives the end effector with an ideal motion source (a chirp
or stepped sines in th_e) and records the spring torque tau_s. The driving-point
impedance Z(jw) = tau_s / (s th_e) = tau_s / w_e is estimated per frequency window by
linear least squares on the excitation's own phase phi(t):

    x(t) ~= a sin(phi(t)) + b cos(phi(t)) + c0 + c1 (t - t_mid)

for x = tau_s and x = th_e on the same window. The complex amplitude X = a + j b is
the phasor of x relative to sin(phi): x = Re{X e^{j phi}} is not used; instead
x = |X| sin(phi + angle(X)) with angle(X) = atan2(b, a). With W = j w(t_mid) Theta
(the derivative of a sinusoid of frequency w), Z = T / (j w Theta). The offset and
drift terms absorb a slowly moving equilibrium. Fitting on phi(t) instead of a fixed
frequency keeps the estimate exact for a slow chirp whose frequency changes inside
the window (the quasi-steady-state assumption of a chirp measurement).

Fit quality: the coefficient of determination R^2 of each sine fit; the point's
quality is min(R^2_torque, R^2_position). A nonlinear or noisy response (chatter,
saturation, a non-steady transient) lowers R^2 well below 1.

Thesis symbols: tau_s = tau_SEA (spring torque, K (th_e - th_m)); th_e, w_e = w_end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np


class AnalysisError(ValueError):
    """Recorded data that cannot support the requested analysis."""


# -- sine fitting --------------------------------------------------------------------

@dataclass(frozen=True)
class SineFit:
    """x(t) ~= amplitude sin(phi(t) + phase) + offset + drift (t - t_mid)."""

    amplitude: float
    phase: float          # rad, relative to the excitation phase phi(t)
    offset: float
    drift: float
    r2: float             # coefficient of determination of the fit
    n_samples: int

    @property
    def phasor(self) -> complex:
        """Complex amplitude: amplitude * exp(j phase)."""
        return self.amplitude * complex(math.cos(self.phase), math.sin(self.phase))


def _as_1d(name: str, x) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise AnalysisError(f'{name}: expected a 1-D array, got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise AnalysisError(f'{name}: contains NaN or inf ({int(np.sum(~np.isfinite(arr)))} '
                            'samples); drop them before fitting')
    return arr


def fit_sine(t, x, phi, *, drift: bool = True) -> SineFit:
    """Least-squares fit of x(t) to a sinusoid of the given phase trajectory phi(t).

    ``phi`` is the excitation phase at each sample (w t for a fixed-frequency sine).
    Returns amplitude, phase relative to phi, offset, drift and R^2.
    """
    t = _as_1d('t', t)
    x = _as_1d('x', x)
    phi = _as_1d('phi', phi)
    if not (len(t) == len(x) == len(phi)):
        raise AnalysisError(f'fit_sine: t, x, phi lengths differ ({len(t)}, {len(x)}, {len(phi)})')
    n_par = 4 if drift else 3
    if len(t) < 2 * n_par:
        raise AnalysisError(f'fit_sine: {len(t)} samples are too few for {n_par} parameters')
    if float(np.ptp(phi)) < math.pi:
        raise AnalysisError('fit_sine: the window spans less than half a cycle of the '
                            'excitation; lengthen the window')
    t_mid = 0.5 * (t[0] + t[-1])
    cols = [np.sin(phi), np.cos(phi), np.ones_like(t)]
    if drift:
        cols.append(t - t_mid)
    basis = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    resid = x - basis @ coef
    ss_res = float(resid @ resid)
    centred = x - x.mean()
    ss_tot = float(centred @ centred)
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0.0 else (1.0 if ss_res == 0.0 else 0.0)
    a, b = float(coef[0]), float(coef[1])
    return SineFit(amplitude=math.hypot(a, b), phase=math.atan2(b, a), offset=float(coef[2]),
                   drift=float(coef[3]) if drift else 0.0, r2=r2, n_samples=len(t))


# -- excitation phase laws -----------------------------------------------------------

@dataclass(frozen=True)
class ExcitationWindow:
    """A stretch of samples that is analysed as one frequency point."""

    start: float        # s
    stop: float         # s
    omega: float        # rad/s, excitation frequency at the window centre


@dataclass(frozen=True)
class PhaseLaw:
    """Excitation phase phi(t) and instantaneous frequency w(t) = dphi/dt (rad, rad/s)."""

    phase: Callable[[np.ndarray], np.ndarray]
    omega: Callable[[np.ndarray], np.ndarray]


def sine_phase_law(omega: float, t0: float = 0.0) -> PhaseLaw:
    return PhaseLaw(phase=lambda t: omega * (np.asarray(t, float) - t0),
                    omega=lambda t: np.full_like(np.asarray(t, float), omega))


def chirp_phase_law(omega_start: float, omega_end: float, duration: float, *,
                    method: str = 'logarithmic', t0: float = 0.0) -> PhaseLaw:
    """Phase of a chirp sweeping omega_start -> omega_end (rad/s) in ``duration`` s.

    linear: w(t) = w0 + (w1 - w0) tau / T; logarithmic: w(t) = w0 (w1/w0)^(tau/T),
    tau = t - t0 (the frequency laws of scipy.signal.chirp, in rad/s). After the sweep
    the frequency stays at w1.
    """
    if omega_start <= 0 or omega_end <= 0 or duration <= 0:
        raise AnalysisError('chirp: frequencies and duration must be > 0')
    w0, w1, T = float(omega_start), float(omega_end), float(duration)
    if method == 'linear':
        k = (w1 - w0) / T

        def phase(t):
            tau = np.clip(np.asarray(t, float) - t0, 0.0, None)
            inside = np.minimum(tau, T)
            return w0 * inside + 0.5 * k * inside ** 2 + w1 * (tau - inside)

        def omega(t):
            tau = np.clip(np.asarray(t, float) - t0, 0.0, T)
            return w0 + k * tau
    elif method == 'logarithmic':
        if w0 == w1:
            return sine_phase_law(w0, t0)
        r = math.log(w1 / w0) / T

        def phase(t):
            tau = np.clip(np.asarray(t, float) - t0, 0.0, None)
            inside = np.minimum(tau, T)
            return w0 / r * np.expm1(r * inside) + w1 * (tau - inside)

        def omega(t):
            tau = np.clip(np.asarray(t, float) - t0, 0.0, T)
            return w0 * np.exp(r * tau)
    else:
        raise AnalysisError(f"chirp: method must be 'linear' or 'logarithmic', got {method!r}")
    return PhaseLaw(phase=phase, omega=omega)


def stepped_sine_windows(step_starts: Sequence[float], step_durations: Sequence[float],
                         omegas: Sequence[float], *, settle_periods: float = 2.0,
                         settle_time: float = 0.0, min_periods: float = 2.0
                         ) -> list[ExcitationWindow]:
    """Analysis windows of a stepped sine: one per step, transient discarded.

    The first ``max(settle_time, settle_periods * 2pi/w)`` seconds of each step are
    dropped (the transient after the frequency change); the remainder is trimmed to a
    whole number of periods (at least ``min_periods``) ending at the step's end.
    """
    if not (len(step_starts) == len(step_durations) == len(omegas)):
        raise AnalysisError('stepped_sine_windows: starts, durations and omegas differ in length')
    windows = []
    for start, dur, w in zip(step_starts, step_durations, omegas):
        if w <= 0 or dur <= 0:
            raise AnalysisError(f'stepped_sine_windows: step at {start} s has w={w}, T={dur}')
        period = 2 * math.pi / w
        settle = max(settle_time, settle_periods * period)
        usable = dur - settle
        n_periods = math.floor(usable / period + 1e-9)
        if n_periods < min_periods:
            raise AnalysisError(
                f'stepped sine step at w={w:g} rad/s: {dur:g} s leaves {usable:.3g} s after '
                f'the {settle:.3g} s transient, fewer than {min_periods:g} periods '
                f'({min_periods * period:.3g} s); lengthen the step')
        stop = start + dur
        windows.append(ExcitationWindow(start=stop - n_periods * period, stop=stop, omega=w))
    return windows


def chirp_windows(law: PhaseLaw, t_start: float, t_stop: float, *, cycles_per_window: float = 3.0,
                  settle_time: float = 0.0, min_window: float = 0.0) -> list[ExcitationWindow]:
    """Consecutive analysis windows along a chirp, each spanning ``cycles_per_window``
    cycles of the excitation phase (and at least ``min_window`` seconds).

    The first ``settle_time`` seconds after ``t_start`` (start-up transient) are
    discarded. The window frequency is w at the window's phase midpoint.
    """
    if t_stop <= t_start + settle_time:
        raise AnalysisError('chirp_windows: nothing left after the settling time')
    dense = np.linspace(t_start + settle_time, t_stop, 20001)
    phi = np.asarray(law.phase(dense), float)
    if np.any(np.diff(phi) <= 0):
        raise AnalysisError('chirp_windows: the excitation phase must increase monotonically')
    step = 2 * math.pi * cycles_per_window
    windows = []
    i0 = 0
    while True:
        target = phi[i0] + step
        i1 = int(np.searchsorted(phi, target))
        if i1 >= len(dense):
            break
        while i1 < len(dense) - 1 and dense[i1] - dense[i0] < min_window:
            i1 += 1
        if dense[i1] - dense[i0] < min_window:
            break
        mid_phi = 0.5 * (phi[i0] + phi[i1])
        i_mid = int(np.searchsorted(phi, mid_phi))
        omega = float(law.omega(np.array([dense[i_mid]]))[0])
        windows.append(ExcitationWindow(start=float(dense[i0]), stop=float(dense[i1]), omega=omega))
        i0 = i1
    if not windows:
        raise AnalysisError('chirp_windows: the record is shorter than one window')
    return windows


# -- impedance estimation ------------------------------------------------------------

@dataclass(frozen=True)
class ImpedancePoint:
    """Z(jw) = tau_s / w_e at one excitation frequency."""

    omega: float                 # rad/s
    value: complex               # Nms/rad
    r2_torque: float
    r2_position: float
    n_samples: int
    window: tuple[float, float]

    @property
    def magnitude(self) -> float:
        return abs(self.value)

    @property
    def phase_deg(self) -> float:
        return math.degrees(math.atan2(self.value.imag, self.value.real))

    @property
    def quality(self) -> float:
        """min(R^2 of the torque fit, R^2 of the position fit)."""
        return min(self.r2_torque, self.r2_position)


def estimate_impedance(t, tau_s, theta_e, law: PhaseLaw,
                       windows: Sequence[ExcitationWindow]) -> list[ImpedancePoint]:
    """Z(jw_k) = T_k / (j w_k Theta_k) per window, from sine fits of tau_s and th_e."""
    t = _as_1d('t', t)
    tau_s = _as_1d('tau_s', tau_s)
    theta_e = _as_1d('theta_e', theta_e)
    if not (len(t) == len(tau_s) == len(theta_e)):
        raise AnalysisError('estimate_impedance: t, tau_s, theta_e lengths differ')
    if np.any(np.diff(t) <= 0):
        raise AnalysisError('estimate_impedance: time stamps must increase strictly')
    points = []
    for win in windows:
        sel = (t >= win.start) & (t <= win.stop)
        if np.count_nonzero(sel) < 16:
            raise AnalysisError(f'window [{win.start:.3f}, {win.stop:.3f}] s holds '
                                f'{np.count_nonzero(sel)} samples; need >= 16')
        ts = t[sel]
        phi = np.asarray(law.phase(ts), float)
        fit_tau = fit_sine(ts, tau_s[sel], phi)
        fit_th = fit_sine(ts, theta_e[sel], phi)
        if fit_th.amplitude <= 0.0:
            raise AnalysisError(f'window at w={win.omega:g}: the end effector did not move')
        # Frequency at the window's sample-centre: the derivative of sin(phi) is w(t) cos(phi).
        w_mid = float(np.asarray(law.omega(np.array([0.5 * (ts[0] + ts[-1])])), float)[0])
        z = fit_tau.phasor / (1j * w_mid * fit_th.phasor)
        points.append(ImpedancePoint(omega=w_mid, value=complex(z), r2_torque=fit_tau.r2,
                                     r2_position=fit_th.r2, n_samples=int(np.count_nonzero(sel)),
                                     window=(win.start, win.stop)))
    return points


# -- error figures -------------------------------------------------------------------

@dataclass(frozen=True)
class BodeError:
    """Per-point and average errors of a measured Bode diagram against a model."""

    magnitude_error_pct: np.ndarray   # 100 |(|Zm| - |Z|)| / |Z|
    phase_error_deg: np.ndarray       # wrapped angle(Zm) - angle(Z)
    mean_magnitude_error_pct: float
    max_magnitude_error_pct: float
    mean_abs_phase_error_deg: float
    max_abs_phase_error_deg: float


def bode_error(measured: Sequence[complex], model: Sequence[complex]) -> BodeError:
    """Average magnitude error in percent (as thesis ch. 3.3/4.5/8.3) and phase error."""
    zm = np.asarray(measured, complex)
    z = np.asarray(model, complex)
    if zm.shape != z.shape or zm.size == 0:
        raise AnalysisError('bode_error: need equally many (>0) measured and model points')
    if np.any(np.abs(z) == 0):
        raise AnalysisError('bode_error: model magnitude is zero at some frequency')
    mag = 100.0 * np.abs(np.abs(zm) - np.abs(z)) / np.abs(z)
    dph = np.degrees(np.angle(zm / z))
    return BodeError(magnitude_error_pct=mag, phase_error_deg=dph,
                     mean_magnitude_error_pct=float(np.mean(mag)),
                     max_magnitude_error_pct=float(np.max(mag)),
                     mean_abs_phase_error_deg=float(np.mean(np.abs(dph))),
                     max_abs_phase_error_deg=float(np.max(np.abs(dph))))


def nrmse(reference, measured) -> float:
    """Normalised RMS error of torque tracking (tau_d vs tau_s), in percent.

    NRMSE = 100 * RMS(measured - reference) / (max(reference) - min(reference)),
    the range normalisation customary for the thesis's tracking figures (ch. 3.3).
    """
    ref = _as_1d('reference', reference)
    mea = _as_1d('measured', measured)
    if ref.shape != mea.shape or ref.size == 0:
        raise AnalysisError('nrmse: reference and measured differ in length or are empty')
    span = float(np.ptp(ref))
    if span == 0.0:
        raise AnalysisError('nrmse: the reference is constant; range normalisation undefined')
    return 100.0 * float(np.sqrt(np.mean((mea - ref) ** 2))) / span
