"""Sine fitting, window segmentation, impedance estimation against known systems."""

import math

import numpy as np
import pytest
from scipy import signal

from sea_experiments.analysis.fitting import (AnalysisError, bode_error, chirp_phase_law,
                                              chirp_windows, estimate_impedance, fit_sine,
                                              nrmse, sine_phase_law, stepped_sine_windows)

# Known torque/position transfer function tau_s / th_e = (Kv + Bv s) * wr/(s + wr),
# i.e. Z(s) = tau_s / (s th_e) = (Kv + Bv s) wr / (s (s + wr)).
KV, BV, WR = 30.0, 0.8, 40.0
TAU_OVER_THETA = signal.lti([BV * WR, KV * WR], [1.0, WR])


def z_true(w):
    s = 1j * np.asarray(w, float)
    return (KV + BV * s) * WR / (s * (s + WR))


def simulate(t, theta):
    _, tau, _ = signal.lsim(TAU_OVER_THETA, theta, t)
    return tau


def test_fit_sine_recovers_amplitude_phase_offset_drift():
    t = np.arange(0, 4, 1e-3)
    w = 3.7
    x = 2.5 * np.sin(w * t + 0.6) + 0.3 + 0.05 * (t - 2.0)
    fit = fit_sine(t, x, w * t)
    assert fit.amplitude == pytest.approx(2.5, rel=1e-9)
    assert fit.phase == pytest.approx(0.6, abs=1e-9)
    t_mid = 0.5 * (t[0] + t[-1])
    assert fit.offset == pytest.approx(0.3 + 0.05 * (t_mid - 2.0), abs=1e-9)
    assert fit.drift == pytest.approx(0.05, abs=1e-9)
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)


def test_fit_quality_drops_with_noise_and_rejects_bad_input():
    rng = np.random.default_rng(1)
    t = np.arange(0, 4, 1e-3)
    x = np.sin(5 * t) + rng.normal(0, 0.7, t.size)
    assert fit_sine(t, x, 5 * t).r2 < 0.7
    with pytest.raises(AnalysisError, match='NaN'):
        fit_sine(t, np.where(t > 1, np.nan, x), 5 * t)
    with pytest.raises(AnalysisError, match='half a cycle'):
        fit_sine(t[:100], x[:100], 5 * t[:100])


def test_stepped_sine_matches_known_transfer_function():
    omegas = [0.3, 1.0, 3.0, 6.28, 15.5]
    dt = 1e-3
    starts, durs, pieces_t, pieces_th = [], [], [], []
    t0, phase0 = 0.0, 0.0
    for w in omegas:
        dur = 6 * 2 * math.pi / w
        n = int(round(dur / dt))
        tt = t0 + np.arange(n) * dt
        pieces_t.append(tt)
        pieces_th.append(0.05 * np.sin(w * (tt - t0)))
        starts.append(t0)
        durs.append(n * dt)
        t0 += n * dt
    t = np.concatenate(pieces_t)
    theta = np.concatenate(pieces_th)
    tau = simulate(t, theta)
    windows = stepped_sine_windows(starts, durs, omegas, settle_periods=2.0, settle_time=0.3)

    # piecewise phase law: w (t - step start)
    def phase(tt):
        tt = np.asarray(tt, float)
        out = np.empty_like(tt)
        for s, d, w in zip(starts, durs, omegas):
            m = (tt >= s) & (tt < s + d + 1e-12)
            out[m] = w * (tt[m] - s)
        return out

    def omega(tt):
        tt = np.asarray(tt, float)
        out = np.empty_like(tt)
        for s, d, w in zip(starts, durs, omegas):
            out[(tt >= s) & (tt < s + d + 1e-12)] = w
        return out

    from sea_experiments.analysis.fitting import PhaseLaw
    pts = estimate_impedance(t, tau, theta, PhaseLaw(phase, omega), windows)
    err = bode_error([p.value for p in pts], z_true([p.omega for p in pts]))
    assert err.max_magnitude_error_pct < 0.5
    assert err.max_abs_phase_error_deg < 0.5
    assert all(p.quality > 0.999 for p in pts)
    # A different model must not match: the estimate really depends on the data.
    wrong = bode_error([p.value for p in pts], 1.1 * z_true([p.omega for p in pts]))
    assert wrong.mean_magnitude_error_pct > 5


def test_chirp_matches_known_transfer_function():
    dt = 1e-3
    T = 120.0
    law = chirp_phase_law(0.1, 15.5, T, method='logarithmic', t0=0.0)
    t = np.arange(0, T, dt)
    theta = 0.05 * np.sin(law.phase(t))
    tau = simulate(t, theta)
    windows = chirp_windows(law, 0.0, T, cycles_per_window=2.0, settle_time=2.0)
    pts = estimate_impedance(t, tau, theta, law, windows)
    ws = np.array([p.omega for p in pts])
    assert ws.min() < 0.5 and ws.max() > 10
    err = bode_error([p.value for p in pts], z_true(ws))
    assert err.mean_magnitude_error_pct < 1.0
    assert err.max_abs_phase_error_deg < 3.0


def test_linear_chirp_law_frequency_is_phase_derivative():
    law = chirp_phase_law(1.0, 11.0, 10.0, method='linear', t0=2.0)
    t = np.linspace(2.0, 12.0, 100001)
    num = np.gradient(law.phase(t), t)
    assert np.allclose(num[1:-1], law.omega(t)[1:-1], rtol=1e-6)
    with pytest.raises(AnalysisError):
        chirp_phase_law(1.0, 2.0, 1.0, method='cubic')


def test_short_step_is_rejected_with_reason():
    with pytest.raises(AnalysisError, match='lengthen the step'):
        stepped_sine_windows([0.0], [3.0], [1.0], settle_periods=2.0)


def test_nrmse_known_value():
    t = np.linspace(0, 1, 1001)
    ref = np.sin(2 * math.pi * t)           # range 2
    mea = ref + 0.02                        # RMS error 0.02
    assert nrmse(ref, mea) == pytest.approx(1.0, rel=1e-6)
    with pytest.raises(AnalysisError):
        nrmse(np.ones(10), np.ones(10))
