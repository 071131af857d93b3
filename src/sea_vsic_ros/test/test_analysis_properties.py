"""Hypothesis: the thesis's closed-form conditions vs the exact numerical test.

For every proposition the thesis calls necessary and sufficient, the closed form
(``analysis.conditions``) and the positive-real test of the block-diagram impedance
agree on random plants/gains (cases within 1e-6 relative of a boundary are skipped:
there the verdict is decided by round-off). Thm. 5.8 is only sufficient: closed-form
passive implies numerically passive. The as-printed variants of (5.9), (5.30) and (5.37)
disagree with the exact test; ``test_printed_variants_disagree`` records how often and
the first counterexample (see the finding list in ``analysis.conditions``).
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from sea_vsic_ros.analysis import conditions as C
from sea_vsic_ros.analysis.model import impedance_from_blocks
from sea_vsic_ros.analysis.passivity import positive_real

SETTINGS = settings(max_examples=200, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])


def logu(lo, hi):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0 ** e)


plant = st.fixed_dictionaries(dict(K=logu(10, 1000), J=logu(1e-4, 1e-1), B=logu(1e-3, 10),
                                   Pt=logu(0.1, 100), Pm=logu(0.01, 100)))
def fl(lo, hi):
    """Uniform fraction, away from 0 (0 is itself a boundary of several conditions)."""
    return st.floats(lo, hi).filter(lambda f: abs(f) > 1e-6)


frac = fl(-0.2, 2.0)


def G(wa):
    return ([wa], [1.0, wa])


def pp(p):
    return dict(ct=([p['Pt']], [1.0]), cm=([p['Pm']], [1.0]))


def msd_zd(p, K=0.0, B=0.0, M=0.0):
    wa = p['wa']
    num = np.polyadd(np.polyadd(np.polymul([K], [1, 2 * wa, wa * wa]),
                                np.polymul([B * wa, 0], [1, wa])), [M * wa * wa, 0, 0])
    return (num, [1, 2 * wa, wa * wa])


def scale_k(p):
    a = p['Pm'] * p['Pt']
    return p['K'] * (a + 1) / a


def scale_b(p):
    return (p['B'] + p['Pm']) / (p['Pm'] * p['Pt'])


#: name -> (build blocks, draw extra parameters, varied parameter for the boundary skip)
STRUCTURES = {
    'Eqns. 2.2-2.3': (lambda p: dict(**pp(p), zd=([p['Kref']], [1.0])),
                      lambda p, d: dict(Kref=d(frac) * scale_k(p)), 'Kref'),
    'Prop. 3.1': (lambda p: dict(**pp(p), f=G(p['wc']), zd=([p['Kref']], [1.0])),
                  lambda p, d: dict(Kref=d(fl(0, 2)) * scale_k(p),
                                    wc=d(logu(10, 1e4))), 'Kref'),
    'Prop. 3.2': (lambda p: dict(ct=([p['It'] * p['wc']], [1.0, p['wc']]), cm=([p['Pm']], [1.0]),
                                 f=G(p['wc']), zd=([p['Kref']], [1.0])),
                  lambda p, d: dict(Kref=d(fl(0, 2)) * p['K'], wc=d(logu(10, 1e4)),
                                    It=d(logu(0.01, 1e3))), 'Kref'),
    'Prop. 4.1': (lambda p: dict(ct=([p['Pt'], p['Pt'] * p['eta'] * p['wa']], [1.0, p['wa']]),
                                 cm=([p['Pm']], [1.0]), zd=([p['Kref']], [1.0])),
                  lambda p, d: dict(Kref=d(fl(0, 2)) * scale_k(p), wa=d(logu(10, 1e4)),
                                    eta=d(logu(0.01, 10))), 'Kref'),
    'Thm. 5.1': (lambda p: dict(**pp(p), zd=([p['Kref'] * p['wa']], [1.0, p['wa']])),
                 lambda p, d: dict(Kref=d(frac) * scale_k(p), wa=d(logu(10, 1e4))), 'Kref'),
    'Thm. 5.3': (lambda p: dict(**pp(p), zd=msd_zd(p, p['Kref'], p['Bref'], p['Mref'])),
                 lambda p, d: dict(Kref=d(fl(0, 1.2)) * scale_k(p),
                                   Bref=d(fl(-1.5, 3)) * scale_b(p),
                                   Mref=d(fl(-2, 3)) * p['J'] * d(st.sampled_from([1.0, 0.1])),
                                   wa=d(logu(10, 1e4))), 'Mref'),
    'Eqn. 5.14': (lambda p: dict(**pp(p), zd=([p['Bref'], 0.0], [1.0])),
                  lambda p, d: dict(Bref=d(fl(-1.5, 1)) * scale_b(p)), 'Bref'),
    'Cor. 5.4': (lambda p: dict(**pp(p), zd=([p['Bref'] * p['wa'], 0.0], [1.0, p['wa']])),
                 lambda p, d: dict(Bref=d(fl(-1.5, 3)) * scale_b(p),
                                   wa=d(logu(10, 1e4))), 'Bref'),
    'Eqns. 5.18-5.19': (lambda p: dict(**pp(p), zd=([p['Bref'], p['Kref']], [1.0])),
                        lambda p, d: dict(Kref=d(fl(0, 1.2)) * scale_k(p),
                                          Bref=d(fl(-1.5, 0.5)) * scale_b(p)), 'Bref'),
    'Cor. 5.5': (lambda p: dict(**pp(p), zd=(np.polyadd(np.polymul([p['Kref']], [1, p['wa']]),
                                                        [p['Bref'] * p['wa'], 0]),
                                             [1.0, p['wa']])),
                 lambda p, d: dict(Kref=d(fl(0, 1.2)) * scale_k(p),
                                   Bref=d(fl(-1.5, 3)) * scale_b(p),
                                   wa=d(logu(10, 1e4))), 'Bref'),
    'Eqn. 5.25': (lambda p: dict(**pp(p), zd=([p['Mref'], 0.0, 0.0], [1.0])),
                  lambda p, d: dict(Mref=d(fl(-2, 3)) * p['J']), 'Mref'),
    'Cor. 5.6': (lambda p: dict(**pp(p), zd=msd_zd(p, M=p['Mref'])),
                 lambda p, d: dict(Mref=d(fl(-2, 3)) * p['J'] * d(st.sampled_from([1.0, 0.1])),
                                   wa=d(logu(10, 1e4))), 'Mref'),
    'Eqns. 5.32-5.33': (lambda p: dict(**pp(p), zd=([p['Mref'], p['Bref'], 0.0], [1.0])),
                        lambda p, d: dict(Mref=d(fl(-2, 3)) * p['J'],
                                          Bref=d(fl(-1.5, 3)) * scale_b(p)), 'Bref'),
    'Cor. 5.7': (lambda p: dict(**pp(p), zd=msd_zd(p, B=p['Bref'], M=p['Mref'])),
                 lambda p, d: dict(Mref=d(fl(-2, 3)) * p['J'] * d(st.sampled_from([1.0, 0.1])),
                                   Bref=d(fl(-1.5, 3)) * scale_b(p),
                                   wa=d(logu(10, 1e4))), 'Mref'),
    'Thm. 5.8': (lambda p: dict(ct=([p['It']], [1.0, 0.0]), cm=([p['Pm']], [1.0]),
                                zd=msd_zd(p, M=p['Mref'])),
                 lambda p, d: dict(Mref=d(fl(-2, 3)) * p['J'] * d(st.sampled_from([1.0, 10.0])),
                                   wa=d(logu(10, 1e4)), It=d(logu(0.01, 1e3))), 'Mref'),
}


def exact(name, p):
    build = STRUCTURES[name][0]
    z = impedance_from_blocks(p['J'], p['B'], p['K'], **build(p))
    return positive_real(z, want_margin=False).passive


def closed(name, p, **kw):
    return C.CLOSED_FORMS[name](**p, **kw).passive


ENV = ('Kref', 'Bref', 'Mref', 'eta', 'It', 'wa', 'wc')


def near_boundary(name, p, var, **kw):
    """True if a 1e-6 relative change of any VE/controller value flips the closed form."""
    v = closed(name, p, **kw)
    for key in ENV:
        if key not in p:
            continue
        for f in (1 - 1e-6, 1 + 1e-6):
            q = dict(p)
            q[key] = p[key] * f
            if closed(name, q, **kw) != v:
                return True
    return False


def _property(name):
    @SETTINGS
    @given(p=plant, data=st.data())
    def check(p, data):
        p = dict(p, **STRUCTURES[name][1](p, data.draw))
        assume(not near_boundary(name, p, STRUCTURES[name][2]))
        cf = C.CLOSED_FORMS[name](**p)
        num = exact(name, p)
        if cf.kind == 'sufficient':
            assert (not cf.passive) or num, (p, cf.conditions)
        else:
            assert cf.passive == num, (p, cf.conditions)
    return check


@pytest.mark.parametrize('name', list(STRUCTURES))
def test_closed_form_agrees_with_exact_test(name):
    _property(name)()


def test_printed_variants_disagree():
    """Record: (5.9), (5.30), (5.37) as printed disagree with the exact test (typos);
    the corrected forms agree on the same cases."""
    rng = np.random.default_rng(7)
    report = {}
    for name in ('Thm. 5.3', 'Cor. 5.6', 'Cor. 5.7'):
        bad_printed, bad_corrected, first = 0, 0, None
        for _ in range(400):
            lu = lambda a, b: float(np.exp(rng.uniform(np.log(a), np.log(b))))  # noqa: E731
            p = dict(K=lu(10, 1000), J=lu(1e-4, 1e-1), B=lu(1e-3, 10), Pt=lu(0.1, 100),
                     Pm=lu(0.01, 100), wa=lu(10, 1e4))
            p.update(Kref=rng.uniform(0, 1.2) * scale_k(p) if name == 'Thm. 5.3' else 0.0,
                     Bref=rng.uniform(-1.5, 3) * scale_b(p) if name != 'Cor. 5.6' else 0.0,
                     Mref=rng.uniform(-2, 3) * p['J'] * rng.choice([1.0, 0.1]))
            if name == 'Cor. 5.6':
                p.pop('Kref'), p.pop('Bref')
            elif name == 'Cor. 5.7':
                p.pop('Kref')
            num = exact(name, p)
            if closed(name, p, variant='printed') != num:
                bad_printed += 1
                first = first or p
            if closed(name, p) != num:
                bad_corrected += 1
        report[name] = (bad_printed, bad_corrected, first)
    print('printed-variant disagreements (of 400):',
          {k: v[:2] for k, v in report.items()})
    for name, (bp, bc, first) in report.items():
        assert bc == 0, name
        assert bp > 0, f'{name}: the printed variant was expected to disagree somewhere'


def test_table_7_1_reported_values_from_closed_forms():
    """Sec. 7.1 values from the closed forms (Table 7.1, n = 1, wa = 400)."""
    p = dict(K=252.0, J=0.00052, B=0.0111, Pt=10.0, Pm=10.0, wa=400.0)
    assert C.cor_5_6(**p, Mref=0.0).bounds['max Mref'] == pytest.approx(1.527e-3, rel=1e-3)
    assert C.cor_5_4(**p, Bref=0.0).bounds['max Bref'] == pytest.approx(0.6233, rel=1e-3)
    assert C.cor_5_4(**p, Bref=0.0).bounds['min Bref'] == pytest.approx(-0.1001, rel=1e-3)
    # (5.35) at Mref = -1.3e-3: 1.154 (the thesis text says 1.18, see docs)
    assert C.cor_5_7(**p, Mref=-1.3e-3, Bref=0.6).bounds['max Bref'] == \
        pytest.approx(1.1539, rel=1e-3)
