"""Coupled-stability classifier and boundary extraction on synthetic responses."""

import math

import numpy as np
import pytest

from sea_experiments.analysis.fitting import AnalysisError
from sea_experiments.analysis.stability import (StabilityCriterion, boundary_error,
                                                classify_response, combine_environments,
                                                extract_boundaries)

T = np.arange(0, 3.0, 1e-3)
CRIT = StabilityCriterion(window=0.2, skip=0.05, noise_floor=1e-3, min_decay_rate=0.5)


def response(sigma, amp=1.0, w=60.0, t_imp=0.5, offset=0.2):
    x = np.full_like(T, offset)
    m = T >= t_imp
    x[m] += amp * np.exp(sigma * (T[m] - t_imp)) * np.sin(w * (T[m] - t_imp))
    return x


def test_decaying_oscillation_is_stable():
    v = classify_response(T, response(-3.0), 0.5, CRIT)
    assert v.stable and v.reason in ('decaying', 'settled')
    if v.reason == 'decaying':
        assert v.decay_rate == pytest.approx(-3.0, rel=0.1)


def test_growing_and_persistent_chatter_are_unstable():
    g = classify_response(T, response(+1.5, amp=0.01), 0.5, CRIT)
    assert not g.stable and g.reason == 'growing'
    assert g.decay_rate == pytest.approx(1.5, rel=0.1)
    p = classify_response(T, response(0.0, amp=0.3), 0.5, CRIT)
    assert not p.stable and p.reason == 'persistent'
    # a saturated limit cycle (square-ish chatter) persists too
    sq = np.where(T >= 0.5, 0.2 * np.sign(np.sin(150 * T)), 0.0)
    assert not classify_response(T, sq, 0.5, CRIT).stable


def test_single_spike_does_not_flip_a_decaying_response():
    x = response(-4.0)
    x[int(2.5 / 1e-3)] += 5.0          # one wild sample late in the record
    assert classify_response(T, x, 0.5, CRIT).stable


def test_fast_settling_and_divergence():
    assert classify_response(T, response(-40.0), 0.5, CRIT).reason == 'settled'
    x = response(0.5)
    x[-10:] = np.nan
    assert classify_response(T, x, 0.5, CRIT).reason == 'diverged'
    assert classify_response(T, response(-3.0), 0.5, CRIT, aborted=True).reason == 'aborted'
    lim = StabilityCriterion(limit=0.5)
    assert classify_response(T, response(-3.0), 0.5, lim).reason == 'diverged'


def test_too_short_record_is_an_error():
    with pytest.raises(AnalysisError, match='windows after the impact'):
        classify_response(T, response(-1.0), 2.5, CRIT)


def test_combine_environments_any_unstable_wins():
    s = classify_response(T, response(-3.0), 0.5, CRIT)
    u = classify_response(T, response(1.0, amp=0.01), 0.5, CRIT)
    assert combine_environments([s, u, s]) is u
    assert combine_environments([s, s]).stable


def test_boundary_extraction_and_error_on_known_bound():
    x = np.linspace(0.0, 2.0, 9)
    y = np.linspace(0.0, 300.0, 61)           # spacing 5
    upper = lambda xi: 100.0 + 60.0 * xi
    lower = lambda xi: 20.0 + 5.0 * xi
    stable = np.array([[lower(xi) < yj < upper(xi) for yj in y] for xi in x])
    bounds = extract_boundaries(x, y, stable)
    for b, xi in zip(bounds, x):
        assert abs(b.upper - upper(xi)) <= 2.5 + 1e-9
        assert abs(b.lower - lower(xi)) <= 2.5 + 1e-9
    err = boundary_error(bounds, lambda xi: (lower(xi), upper(xi)), 'upper')
    assert err.mean_error_pct < 2.5
    assert all(e <= r + 1e-9 for e, r in zip(err.error_pct, err.resolution_pct))
    # against a 10 % wrong theory the error shows up
    bad = boundary_error(bounds, lambda xi: (lower(xi), 1.1 * upper(xi)), 'upper')
    assert bad.mean_error_pct > 7
    # a column that is stable to the top of the grid has no upper boundary (censored)
    stable[0, :] = True
    assert extract_boundaries(x, y, stable)[0].upper is None


def test_boundary_grid_shape_checked():
    with pytest.raises(AnalysisError):
        extract_boundaries([0, 1], [0, 1, 2], np.ones((3, 2), bool))
