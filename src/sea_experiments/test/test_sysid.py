"""System identification on simulated data with known parameters."""

import numpy as np
import pytest
from scipy import signal

from sea_experiments.analysis.fitting import AnalysisError
from sea_experiments.analysis.sysid import fit_closed_loop_first_order, fit_static_stiffness

J, B, PM = 0.00052, 0.0111, 0.0576
TS = 1e-3


def test_static_stiffness_least_squares():
    rng = np.random.default_rng(3)
    tau = np.linspace(-5, 5, 21)
    d = tau / 252.0 + 1e-4 + rng.normal(0, 2e-4, tau.size)
    fit = fit_static_stiffness(tau, d)
    assert fit.stiffness == pytest.approx(252.0, rel=0.03)
    assert 0.98 < fit.r2 < 1.0
    with pytest.raises(AnalysisError):
        fit_static_stiffness([1, 1, 1], [0.1, 0.1, 0.1])


@pytest.mark.parametrize('delay', [0, 1])
def test_closed_loop_first_order_recovers_J_B(delay):
    # chirp velocity reference 0.01-10 Hz (thesis ch. 8.1), held per sample (ZOH)
    t = np.arange(0, 60.0, TS)
    w_ref = 2.0 * signal.chirp(t, f0=0.01, t1=60.0, f1=10.0, method='logarithmic')
    # exact ZOH discretisation of J dw/dt + B w = Pm (w_ref[k-d] - w)
    a = (B + PM) / J
    alpha = np.exp(-a * TS)
    beta = PM / (B + PM) * (1 - alpha)
    r = np.concatenate([np.zeros(delay), w_ref])[:len(w_ref)]
    w = signal.lfilter([0.0, beta], [1.0, -alpha], r)
    rng = np.random.default_rng(4)
    w_noisy = w + rng.normal(0, 0.02, w.size)
    fit = fit_closed_loop_first_order(w_ref, w_noisy, TS, PM)
    assert fit.delay_samples == delay
    assert fit.inertia == pytest.approx(J, rel=0.02)
    assert fit.damping == pytest.approx(B, rel=0.05)
    assert fit.r2 > 0.95
