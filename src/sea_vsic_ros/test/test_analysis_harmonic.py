"""The harmonic (lifted) test of the sampled-data port. Its matrices
are checked against a hybrid time-domain simulation (an input at one alias, the output
read at another), its shortage converges as the number of aliases M grows, and for the
shipped pedal set it confirms the fundamental-harmonic verdict under the declared
dissipation."""

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from sea_vsic_ros.analysis.sampled import (SampledLoop, check_passivity_sampled,
                                           harmonic_impedance, harmonic_shortage)
from sea_vsic_ros.config import SystemConfig
from sea_vsic_ros.params_yaml import load_params_yaml

sys.path.insert(0, str(Path(__file__).parent))
from test_analysis_sampled import simulate_hybrid  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))))
PEDAL = SystemConfig.from_flat(load_params_yaml(os.path.join(ROOT, 'config',
                                                             'brake_pedal.yaml')))
TS = 1e-3


@pytest.mark.parametrize('n,m,d', [(0, 1, 0), (0, -1, 1), (1, 0, 0)])
def test_harmonic_matrix_matches_hybrid_simulation(n, m, d):
    """An input at alias n produces the predicted torque at alias m (off the diagonal:
    what the fundamental-harmonic test cannot see)."""
    w = 700.0                                  # base, below Nyquist (pi/Ts = 3142 rad/s)
    M = 1
    Z = harmonic_impedance(SampledLoop(PEDAL, TS, d), np.array([w]), M)[0]
    w_n, w_m = w + 2 * np.pi * n / TS, w + 2 * np.pi * m / TS
    pred = Z[m + M, n + M]
    if w_m < 0:               # the real input's torque at -w_m is the conjugate line
        sim = np.conj(simulate_hybrid(PEDAL, w_n, -w_m, TS, d))
    else:
        sim = simulate_hybrid(PEDAL, w_n, w_m, TS, d)
    assert abs(sim - pred) < 5e-3 * abs(pred), (sim, pred)


def test_the_diagonal_is_the_fundamental_impedance_at_each_alias():
    loop = SampledLoop(PEDAL, TS, 1)
    w = np.array([120.0, 900.0, 3000.0])
    Z = harmonic_impedance(loop, w, 3)
    for k, n in enumerate(range(-3, 4)):
        np.testing.assert_allclose(Z[:, k, k], loop.freqresp(w + 2 * np.pi * n / TS),
                                   rtol=1e-12)


MS = (0, 1, 2, 4, 8, 16, 32)


@pytest.mark.parametrize('kref', [0.0, 100.0, 200.0])
@pytest.mark.parametrize('d', [0, 1])
def test_harmonic_shortage_converges_and_confirms_the_shipped_verdict(kref, d):
    cfg = PEDAL.with_values(**{'environment.stiffness': kref})
    fund = check_passivity_sampled(cfg, TS, d)
    sh = [harmonic_shortage(cfg, TS, d, M)[0] for M in MS]
    # M = 0 is the fundamental test below Nyquist (where its minimum lies)
    assert sh[0] == pytest.approx(fund.shortage, rel=1e-3)
    # more aliases, more ways to exchange power: nondecreasing, steps shrinking ~1/M
    assert all(b >= a - 1e-12 for a, b in zip(sh, sh[1:]))
    steps = np.diff(sh[3:])                        # 4->8, 8->16, 16->32
    assert steps[-1] < 0.7 * steps[-2] < 0.7 ** 2 * steps[-3] * 1.2
    limit = 2 * sh[-1] - sh[-2]                    # Richardson, first order in 1/M
    assert limit - sh[-1] < 0.01 * sh[-1]
    # the fundamental harmonic under-reports the shortage (by <= 30 % here), and the
    # lifted test agrees with its verdicts: non-passive at b = 0, admitted at b = 0.1
    assert fund.shortage <= limit < 1.3 * fund.shortage
    assert limit > 0 and limit < PEDAL.passivity_dissipation
