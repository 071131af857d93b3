"""Bound maps (thesis figures) and rendering fidelity."""

import numpy as np
import pytest

from sea_vsic_ros.analysis import conditions as C
from sea_vsic_ros.analysis import fidelity, impedance, impedance_from_blocks, maps, rendered
from sea_vsic_ros.config import SystemConfig

T71 = {'plant.transmission_ratio': 1.0, 'plant.inertia': 0.00052, 'plant.damping': 0.0111,
       'plant.stiffness': 252.0, 'motion_controller.kp': 10.0, 'torque_controller.kp': 10.0,
       'environment.cutoff': 400.0}
S = dict(K=252.0, J=0.00052, B=0.0111, Pt=10.0, Pm=10.0)


def t71(env_type, **kw):
    return SystemConfig.from_flat({**T71, 'environment.type': env_type, **kw})


def test_kbm_map_figs_7_1_7_2():
    """Max Mref over (Kref, Bref): 1.5e-3 at the origin (wa = 400), 1.77e-3 at Bref =
    -0.1; a lower cut-off (Fig. 7.1, wa = 100) allows more mass; matches Thm. 5.3."""
    ks = np.array([0.0, 100.0, 200.0])
    bs = np.array([-0.1, 0.0, 0.3])
    m400 = maps.kbm_map(t71('mass_spring_damper'), ks, bs)
    m100 = maps.kbm_map(t71('mass_spring_damper', **{'environment.cutoff': 100.0}), ks, bs)
    assert m400['max_mref'][1, 0] == pytest.approx(1.5e-3, rel=0.02)
    assert m400['max_mref'][0, 0] == pytest.approx(1.77e-3, rel=0.01)
    fin = np.isfinite(m400['max_mref'])
    assert np.all(m100['max_mref'][fin] > m400['max_mref'][fin])
    # NaN: no Mref is passive, e.g. Bref = -0.1 < (5.8)'s bound at Kref = 100
    assert not fin[0, 1] and C.thm_5_3(**S, wa=400.0, Kref=100.0, Bref=-0.1,
                                        Mref=0.0).conditions['5.8'] is False
    # the closed form (corrected Thm. 5.3) agrees just inside / outside each bound
    for i, b in enumerate(bs):
        for j, k in enumerate(ks):
            hi = m400['max_mref'][i, j]
            if not np.isfinite(hi):
                continue
            assert C.thm_5_3(**S, wa=400.0, Kref=k, Bref=b, Mref=hi * (1 - 1e-5)).passive
            assert not C.thm_5_3(**S, wa=400.0, Kref=k, Bref=b, Mref=hi * (1 + 1e-5) + 1e-12).passive


def test_kb_map_fig_7_6():
    """Voigt: min/max Bref equal (5.22)/(5.23); min Bvir is 0 at every Kref; the max
    passive damping grows as wa decreases."""
    ks = np.linspace(0, 240, 7)
    r400 = maps.kb_map(t71('voigt'), ks)
    r100 = maps.kb_map(t71('voigt', **{'environment.cutoff': 100.0}), ks)
    for k, lo, hi in zip(ks, r400['min_bref'], r400['max_bref']):
        cf = C.cor_5_5(**S, wa=400.0, Kref=k, Bref=0.0)
        assert lo == pytest.approx(cf.bounds['min Bref'], rel=1e-6, abs=1e-9)
        assert hi == pytest.approx(cf.bounds['max Bref'], rel=1e-6, abs=1e-9)
    np.testing.assert_allclose(r400['min_bvir'], 0.0, atol=1e-7)
    assert np.all(r100['max_bref'] > r400['max_bref'])


def test_m_width_fig_7_8_and_cor_5_6():
    r = maps.m_width(t71('mass'), [100.0, 200.0, 400.0, 800.0])
    for wa, lo, hi in zip(r['cutoff'], r['min_mref'], r['max_mref']):
        cf = C.cor_5_6(**S, wa=wa, Mref=0.0)
        assert hi == pytest.approx(cf.bounds['max Mref'], rel=1e-6)
        assert C.cor_5_6(**S, wa=wa, Mref=lo * (1 - 1e-5)).passive
        assert not C.cor_5_6(**S, wa=wa, Mref=lo * (1 + 1e-5)).passive
    assert np.all(np.diff(r['max_mref']) < 0)        # higher wa -> smaller range
    # stiff-SEA limit of (5.30): Mref >= -2 beta/(alpha wa) (the lower bound does depend
    # on wa, unlike what sec. 7.4 says about Fig. 7.8)
    stiff = maps.m_width(t71('mass', **{'plant.stiffness': 1e7}), [200.0])
    assert stiff['min_mref'][0] == pytest.approx(-2 * 10.0111 / (100 * 200), rel=1e-3)


def test_md_map_fig_7_9():
    """Mass-damper at wa = 200: the upper Mref bound rises with K, the lower bound
    barely moves (within 10 % here)."""
    bs = np.array([-0.1, 0.0, 0.2])
    base = t71('mass_damper', **{'environment.cutoff': 200.0})
    r = {K: maps.md_map(base.with_values(**{'plant.stiffness': K}), bs) for K in (100, 252, 500)}
    assert np.all(r[500]['max_mref'] > r[252]['max_mref'])
    assert np.all(r[252]['max_mref'] > r[100]['max_mref'])
    np.testing.assert_allclose(r[500]['min_mref'], r[100]['min_mref'], rtol=0.1)


def test_kvir_eta_fig_4_2():
    """Lead/lag (brake pedal, Pt = 10): max Kvir peaks at K for eta = 1, decreases both
    ways; the exact bound equals Prop. 4.1's closed form; (4.14) rules for lag."""
    cfg = SystemConfig.from_flat({'environment.type': 'spring', 'torque_controller.type':
                                  'lead_lag', 'torque_controller.kp': 10.0,
                                  'torque_controller.cutoff': 50.0})
    etas = np.array([0.5, 0.8, 1.0, 1.2, 2.0])
    r = maps.kvir_eta(cfg, etas, [25.0, 100.0])
    K = 252.0
    np.testing.assert_allclose(r['max_kvir'][:, 2], K, rtol=1e-6)
    assert np.all(r['max_kvir'] <= K * (1 + 1e-7))
    np.testing.assert_allclose(r['max_kvir'], r['closed_form_max_kvir'], rtol=1e-5)
    np.testing.assert_allclose(r['max_kvir'][:, 3:], r['eqn_4_14'][:, 3:], rtol=1e-5)


def test_stiffness_vs_cutoff_figs_3_7_3_8():
    """IR-P with filtered velocity (Table 3.1): the Kvir range is Prop. 3.2 (b)."""
    cfg = SystemConfig.from_flat({'plant.stiffness': 250.0, 'plant.inertia': 0.0005,
                                  'plant.damping': 1.0, 'plant.transmission_ratio': 1.0,
                                  'torque_controller.type': 'ir', 'torque_controller.ki': 3.0,
                                  'torque_controller.cutoff': 100.0, 'motion_controller.kp': 20.0,
                                  'velocity_filter.cutoff': 100.0, 'environment.type': 'spring',
                                  'environment.stiffness': 200.0})
    wcs = np.array([50.0, 100.0, 200.0, 400.0])
    r = maps.stiffness_vs_cutoff(cfg, wcs)
    for wc, lo, hi in zip(wcs, r['min_kvir'], r['max_kvir']):
        b = C.prop_3_2(K=250.0, J=0.0005, B=1.0, It=3.0, Pm=20.0, wc=wc, Kref=200.0).bounds
        assert lo == pytest.approx(b['min Kvir'], rel=1e-6)
        assert hi == pytest.approx(b['max Kvir'], rel=1e-6)


def test_prop_3_2_optimum_removes_the_lower_bound():
    """1/(alpha wc) = J/B makes the lower Kvir bound of Prop. 3.2 zero."""
    J, B, Pm, It = 0.0005, 1.0, 20.0, 3.0
    wc = C.prop_3_2_optimum_cutoff(J=J, B=B, Pm=Pm, It=It)
    assert 1 / (Pm * It * wc) == pytest.approx(J / B)
    b = C.prop_3_2(K=250.0, J=J, B=B, It=It, Pm=Pm, wc=wc, Kref=1.0).bounds
    assert b['min Kvir'] == pytest.approx(0.0, abs=1e-9)
    cfg = SystemConfig.from_flat({'plant.stiffness': 250.0, 'plant.inertia': J,
                                  'plant.damping': B, 'plant.transmission_ratio': 1.0,
                                  'torque_controller.type': 'ir', 'torque_controller.ki': It,
                                  'torque_controller.cutoff': wc, 'motion_controller.kp': Pm,
                                  'velocity_filter.cutoff': wc, 'environment.type': 'spring',
                                  'environment.stiffness': 1.0})
    lo, _ = maps.passive_ranges(cfg, 'environment.stiffness')
    assert float(lo) == pytest.approx(0.0, abs=1e-6)


def test_effective_impedance_and_bode():
    cfg = t71('spring', **{'environment.stiffness': 200.0})
    w = np.logspace(-1, 4, 100)
    eff = fidelity.effective_impedance(cfg, w)
    kvir = C.kvir_2_5(10.0, 10.0, 200.0)
    assert eff['stiffness'][0] == pytest.approx(kvir, rel=1e-3)     # spring at low w
    assert eff['damping'][0] == pytest.approx(rendered(cfg)['damping'], rel=1e-3)
    assert np.all(np.isnan(eff['mass']) | np.isnan(eff['stiffness']))
    b = fidelity.bode(cfg, w)
    z = impedance(cfg).freqresp(w)
    np.testing.assert_allclose(10 ** (b['magnitude_db'] / 20), np.abs(z), rtol=1e-12)
    assert b['phase_deg'][0] == pytest.approx(-90, abs=1.0)


def test_passive_physical_equivalents_equal_the_impedance():
    """Eqns. 2.5-2.12 (P-P) and Fig. 3.2 (filtered velocity): the networks of springs,
    inerters and dampers have exactly Z(s) (Eqns. 2.1 and 3.1)."""
    p = dict(K=250.0, J=0.0005, B=1.0, Pt=3.0, Pm=20.0, wc=300.0, Kref=200.0)
    w = np.logspace(-2, 6, 50)
    z = impedance_from_blocks(p['J'], p['B'], p['K'], ct=([3.0], [1]), cm=([20.0], [1]),
                              zd=([200.0], [1]))
    e = fidelity.pp_spring_equivalent(**p)
    np.testing.assert_allclose(e['network'].freqresp(w), z.freqresp(w), rtol=1e-10)
    assert e['feasible'] and e['Kvir'] + e['K2'] == pytest.approx(p['K'])   # (2.13-2.15)
    zf = impedance_from_blocks(p['J'], p['B'], p['K'], ct=([3.0], [1]), cm=([20.0], [1]),
                               f=([300.0], [1, 300.0]), zd=([200.0], [1]))
    ef = fidelity.filtered_pp_spring_equivalent(**p)
    np.testing.assert_allclose(ef['network'].freqresp(w), zf.freqresp(w), rtol=1e-10)
    # same inerter as the unfiltered P-P realisation (sec. 3.1.2)
    assert ef['inerter'] == pytest.approx(e['inerter'])
    # beyond Kvir <= K the realisation is infeasible exactly when Prop. 3.1 fails
    bad = dict(p, Kref=p['K'] * 61 / 60 * 1.01)
    assert not fidelity.filtered_pp_spring_equivalent(**bad)['feasible']
    assert not C.prop_3_1(**bad).passive


def test_eqn_6_6_zero_damping_cutoff():
    """Filtered spring: at wa of Eqn. 6.6 the low-frequency damping vanishes (sec. 7.5:
    Kref = 30 renders Kvir = 29.7 Nm/rad)."""
    cfg = t71('spring', **{'environment.stiffness': 30.0, 'environment.filter_stiffness': True})
    wa = fidelity.zero_damping_cutoff(cfg)
    r = rendered(cfg.with_values(**{'environment.cutoff': wa}))
    assert r['stiffness'] == pytest.approx(29.7, abs=0.01)
    assert r['damping'] == pytest.approx(0.0, abs=1e-12)
    assert rendered(cfg.with_values(**{'environment.cutoff': 2 * wa}))['damping'] > 0


def test_inerters_6_4_sum():
    """(6.4) B1MD + B2MD: with the series spring removed (K -> inf) the effective mass of
    the rolled-off mass-damper tends to it."""
    p = dict(S, wa=200.0, Mref=2e-3, Bref=0.1)
    v = C.inerters_6_4(**p)
    big = dict(p, K=1e9)
    assert C.mvir_mass_damper_filtered(**big) == pytest.approx(C.inerters_6_4(**big), rel=1e-6)
    assert v > C.mvir_mass_damper_filtered(**p)


def test_closed_form_maps_agree_with_exact_maps():
    for cfg, x, y, xs, ys in [
        (t71('voigt'), 'environment.stiffness', 'environment.damping',
         np.linspace(1, 300, 40), np.linspace(-0.3, 1.0, 40)),
        (t71('mass_damper'), 'environment.damping', 'environment.mass',
         np.linspace(-0.2, 1.5, 40), np.linspace(-2e-3, 2e-3, 40)),
    ]:
        exact = maps.passive_map(cfg, x, xs, y, ys)
        name, closed = maps.closed_form_map(cfg, x, xs, y, ys)
        assert np.mean(exact == closed) > 0.995, name
