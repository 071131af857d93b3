"""The thesis's closed-form passivity conditions and rendered values, one function each.

Every function takes thesis symbols (output side, n = 1) as keyword arguments and returns
a :class:`ClosedForm` (``passive`` and the individual inequalities). Symbols: K spring
stiffness, J (Jm) and B (Bm) motor inertia/damping, Pt/It torque gains, Pm motion gain,
wa/wc cut-offs, eta lead/lag ratio, Kref (Kd)/Bref/Mref virtual environment;
alpha = Pm Pt (zeta in Prop. 3.1, Pm It in Prop. 3.2, gamma = It Pm in Thm. 5.8),
beta = B + Pm (sigma in Prop. 3.1, delta in Thm. 5.8).

Text extraction garbles exponents and signs. Every condition below was re-derived
symbolically (sympy, Re[N(jw) D(-jw)] of the block-diagram impedance) and compared with
the printed text. Where the printed formula is wrong the function implements the
corrected one and ``variant='printed'`` gives the formula as printed (reconstructed from
the extracted text), so that tests can record where the printed version disagrees with
the exact test. The findings (see docs/passivity_analysis.md):

* (2.6) should read Z - Kvir/s (the spring's impedance), not Z - Kvir.
* (4.8) d2 as extracted, ``Kref (K alpha - eta (K alpha wa + alpha beta wa)) + ...``, is
  dimensionally inconsistent; the derived d2 = K beta wa (alpha eta + 1) - Kref alpha
  (K (eta - 1) + beta eta wa) agrees with (4.11)/(4.12).
* (5.12): the printed F4 is the constant coefficient (F0) and vice versa; F0 carries a
  spurious leading minus; F2 should be ``Bref alpha (K (alpha+1) - wa (beta + J wa))
  + 2 beta (K (alpha+1) - Kref alpha) + Mref alpha wa (2 K (alpha+1) + beta wa)`` (the
  print has -2 beta (Kref alpha + K (alpha+1)) and Mref wa (beta + 2 K alpha (alpha+1))).
  Consequently (5.9) as printed has the wrong signs on the Kref and Bref terms, its zeta
  omits the -Kref alpha beta term of the first factor, and its square-root term lacks
  the factor 1/(K wa^2). (5.7) and (5.8) are right (but (5.7) ensures the highest, (5.8)
  the lowest coefficient, not F4/F0 as stated).
* (5.21): the last denominator term is K wa (alpha+1) s (the s is missing).
* (5.27): the s coefficient is K wa (2 beta + wa (Mref alpha + J)), not
  ``... (Mref alpha wa^2 + J)``.
* (5.30): eta contains ``(alpha + beta)`` (dimensionally inconsistent); derived:
  Mref >= -(2 K beta (alpha+1) + 2 sqrt(K beta (alpha+1) (K beta (alpha+1) - Mref alpha
  wa^2 (beta + 2 J wa))))/(alpha wa (2 K (alpha+1) + beta wa)).
* (5.37): Bref must be multiplied by alpha, and the square-root term lacks 1/(K wa^2).
* Thm. 5.8: M2's s^3 coefficient is K + wa (2 delta + J wa) (print: K + wa (delta +
  J wa)); S0 is K^2 wa^3 (gamma (Mref (wa + 2 gamma) - J wa) + delta wa) (print:
  2 Mref (wa + gamma)); (5.42) itself is right.
* Sec. 6.5 says the effective mass equals "Eqn. (5.6)": it is the unnumbered Mvir after
  (5.38) (5.6 is a denominator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..config import SystemConfig

__all__ = [
    'ClosedForm', 'thesis_symbols', 'eqn_2_2_2_3', 'prop_3_1', 'prop_3_2', 'prop_4_1',
    'eqn_4_14_max_kvir', 'thm_5_1', 'thm_5_3', 'eqn_5_14', 'cor_5_4', 'eqn_5_18_5_19',
    'cor_5_5', 'eqn_5_25', 'cor_5_6', 'eqn_5_32_5_33', 'cor_5_7', 'thm_5_8',
    'kvir_2_5', 'bvir_5_20', 'mvir_5_26', 'mvir_5_34', 'mvir_mass_damper_filtered',
    'mvir_5_44', 'inerters_6_4', 'cutoff_6_6', 'prop_3_2_optimum_cutoff',
    'prop_3_2_optimum_gain', 'CLOSED_FORMS',
]


@dataclass
class ClosedForm:
    """Verdict of one closed-form condition set (``kind``: 'N&S' or 'sufficient')."""

    name: str
    passive: bool
    conditions: dict = field(default_factory=dict)   # label -> bool
    bounds: dict = field(default_factory=dict)       # label -> value
    kind: str = 'N&S'

    def failed(self) -> list:
        return [k for k, ok in self.conditions.items() if not ok]


def _cf(name, conds, bounds=None, kind='N&S'):
    return ClosedForm(name, all(conds.values()), conds, bounds or {}, kind)


def thesis_symbols(cfg: SystemConfig) -> dict:
    """Thesis symbols of ``cfg`` at the output side (after ``output_side()``)."""
    o = cfg.output_side()
    e = o.environment.effective()
    return dict(K=o.plant.stiffness, J=o.plant.inertia, B=o.plant.damping,
                Pt=o.torque_controller.kp, It=o.torque_controller.ki,
                eta=o.torque_controller.eta, wt=o.torque_controller.cutoff,
                Pm=o.motion_controller.kp, Im=o.motion_controller.ki,
                wc=o.velocity_filter.cutoff, Kref=e.stiffness, Bref=e.damping,
                Mref=e.mass, wa=e.cutoff)


# -- Chapter 2 / 3 ------------------------------------------------------------------------

def eqn_2_2_2_3(K, J, B, Pt, Pm, Kref, **_):
    """P-P spring rendering, Zd = Kref (Eqn. 2.1): (2.2) K >= Kref a/(a+1), (2.3) >= 0."""
    a = Pm * Pt
    kvir = Kref * a / (a + 1)
    return _cf('Eqns. 2.2-2.3', {'2.2': K >= kvir, '2.3': kvir >= 0}, {'Kvir': kvir})


def prop_3_1(K, J, B, Pt, Pm, wc, Kref, **_):
    """P-P with filtered velocity wc/(s+wc) (Eqn. 3.1): Kvir = zeta/(zeta+1) Kd <= K
    (and the residue Kvir >= 0 of proof step (ii))."""
    z = Pm * Pt
    kvir = z / (z + 1) * Kref
    return _cf('Prop. 3.1', {'Kvir <= K': kvir <= K, 'residue Kvir >= 0': kvir >= 0},
               {'Kvir': kvir, 'max Kvir': K})


def prop_3_2(K, J, B, It, Pm, wc, Kref, **_):
    """IR-P (It wc/(s+wc)) with filtered velocity (same wc) (Eqn. 3.3): (a), (b)."""
    a = Pm * It
    be = B + Pm
    kvir = Kref * a / (a + 1)
    it_max = B / (J * wc * Pm) + be * (B + J * wc) / (Pm * J * K)
    lo = (a / (a + 1) - B / (J * wc * (a + 1))) * K
    hi = 1.0 / (1.0 / K + 1.0 / (be * wc))
    return _cf('Prop. 3.2', {'(a) It bound': It <= it_max, '(b) lower': lo <= kvir,
                             '(b) upper': kvir <= hi, 'residue Kvir >= 0': kvir >= 0},
               {'Kvir': kvir, 'max It': it_max, 'min Kvir': lo, 'max Kvir': hi})


def prop_3_2_optimum_cutoff(J, B, Pm, It, **_):
    """Prop. 3.2 optimum: the lower stiffness bound vanishes when J alpha wc = B, i.e.
    the controller time constant 1/(alpha wc) equals the mechanical one J/B."""
    return B / (J * Pm * It)


def prop_3_2_optimum_gain(J, B, Pm, wc, **_):
    """The It that makes 1/(alpha wc) = J/B (alpha = Pm It) for a given wc."""
    return B / (J * Pm * wc)


# -- Chapter 4 -------------------------------------------------------------------------------

def prop_4_1(K, J, B, Pt, Pm, eta, wa, Kref, **_):
    """Lead/lag torque Pt (s + eta wa)/(s + wa), P motion, spring Kref (Eqn. 4.2).

    (4.3) stability; (4.9)/(4.10) d4 >= 0 by the sign of K - Kref; (4.11)/(4.12)
    d2 >= 0 by eta vs K/(K + beta wa). ``wa`` is the compensator pole.
    """
    a = Pm * Pt
    be = B + Pm
    conds, bounds = {}, {}
    eta_stab = 1 + be * (wa * (J * wa + be) + K * (a + 1)) / (J * K * a * wa)
    conds['4.3'] = eta < eta_stab
    bounds['4.3 max eta'] = eta_stab
    num4 = be * (K * (a + 1) - Kref * a)
    if K > Kref:
        b = 1 + num4 / (J * a * wa * (K - Kref))
        conds['4.9'] = eta <= b
        bounds['4.9 max eta'] = b
    elif K < Kref:
        b = 1 - num4 / (J * a * wa * (Kref - K))
        conds['4.10'] = eta > b
        bounds['4.10 min eta'] = b
    else:
        conds['4.9 (K = Kref)'] = num4 >= 0
    den = a * (K * (eta - 1) + be * eta * wa)
    rhs = K * be * wa * (a * eta + 1) / den if den != 0 else math.inf
    if eta >= K / (K + be * wa):
        conds['4.11'] = Kref <= rhs
        bounds['4.11 max Kref'] = rhs
    else:
        conds['4.12'] = Kref > rhs
        bounds['4.12 min Kref'] = rhs
    conds['residue Kvir >= 0'] = Kref * a * eta / (a * eta + 1) >= 0
    return _cf('Prop. 4.1', conds, bounds)


def eqn_4_14_max_kvir(K, B, Pm, eta, wa, **_):
    """(4.14): Kvir <= K beta eta wa / (K (eta - 1) + beta eta wa) (when (4.11) rules)."""
    be = B + Pm
    return K * be * eta * wa / (K * (eta - 1) + be * eta * wa)


# -- Chapter 5 --------------------------------------------------------------------------------

def thm_5_1(K, J, B, Pt, Pm, wa, Kref, **_):
    """P-P, filtered spring Zd = Kref wa/(s+wa) (Eqn. 5.1): (5.2) (+ residue)."""
    a = Pm * Pt
    be = B + Pm
    hi = K * (a + 1) / a * be * wa / (K * (a + 1) + be * wa)
    return _cf('Thm. 5.1', {'5.2': Kref <= hi, 'residue Kvir >= 0': Kref * a / (a + 1) >= 0},
               {'max Kref': hi})


def _msd_coefficients(K, J, B, Pt, Pm, wa, Kref, Bref, Mref):
    """Derived X0, X1, X2 of Re Z(jw) ~ x (X0 wa^4 + X1 wa^2 x + X2 x^2) K, x = w^2."""
    a = Pm * Pt
    be = B + Pm
    X0 = K * (a + 1) * (be + Bref * a) - Kref * a * be
    X1 = (Bref * a * (K * (a + 1) - wa * (be + J * wa)) + 2 * be * (K * (a + 1) - Kref * a)
          + Mref * a * wa * (2 * K * (a + 1) + be * wa))
    X2 = K * be * (a + 1) - Kref * a * be - a * wa * (Bref * (be + J * wa)
                                                    + Mref * wa * (be + 2 * J * wa))
    return a, be, X0, X1, X2


def thm_5_3(K, J, B, Pt, Pm, wa, Kref, Bref, Mref, variant='corrected', **_):
    """P-P, Zd = Kref + Bref s G + Mref s^2 G^2, G = wa/(s+wa) (Eqns. 5.5-5.6).

    (5.7) highest coefficient >= 0, (5.8) lowest >= 0, (5.9) Lemma 2.3 middle condition,
    plus the residue Kvir >= 0. ``variant='printed'`` uses (5.9) as printed.
    """
    a, be, X0, X1, X2 = _msd_coefficients(K, J, B, Pt, Pm, wa, Kref, Bref, Mref)
    k_hi = K * (a + 1) / a - wa * (Bref * (be + J * wa) + Mref * wa * (be + 2 * J * wa)) / be
    b_lo = be * (Kref / (K * (a + 1)) - 1 / a)
    conds = {'5.7': Kref <= k_hi, '5.8': Bref >= b_lo,
             'residue Kvir >= 0': Kref * a / (a + 1) >= 0}
    dm = a * wa * (be * wa + 2 * K * (a + 1))
    if variant == 'printed':
        zeta = -K ** 3 * wa ** 4 * (a + 1) * (be + Bref * a) * (
            a * be * (Mref * wa ** 2 + Bref * wa + Kref) - K * be * (a + 1)
            + J * a * wa ** 2 * (Bref + 2 * Mref * wa))
        m_lo = (-(2 * be * (Kref * a + K * (a + 1)) - Bref * a * (K * (a + 1)
                                                                 - wa * (be + J * wa))) / dm
                - 2 * math.sqrt(max(zeta, 0.0)) / dm)
        conds['5.9'] = Mref >= m_lo
    else:
        conds['5.9'] = X1 >= -2 * math.sqrt(max(X0 * X2, 0.0))
    return _cf('Thm. 5.3' + (' (printed)' if variant == 'printed' else ''), conds,
               {'max Kref': k_hi, 'min Bref': b_lo})


def eqn_5_14(K, J, B, Pt, Pm, Bref, **_):
    """Unfiltered damper Zd = Bref s (Eqn. 5.13): -beta/alpha <= Bref <= 0."""
    a = Pm * Pt
    be = B + Pm
    return _cf('Eqn. 5.14', {'lower': -be / a <= Bref, 'upper': Bref <= 0},
               {'min Bref': -be / a, 'max Bref': 0.0})


def cor_5_4(K, J, B, Pt, Pm, wa, Bref, **_):
    """Rolled-off damper Zd = Bref s wa/(s+wa) (Eqn. 5.15): (5.16)."""
    a = Pm * Pt
    be = B + Pm
    hi = K * be * (a + 1) / (a * wa * (be + J * wa))
    return _cf('Cor. 5.4', {'5.16 lower': -be / a <= Bref, '5.16 upper': Bref <= hi},
               {'min Bref': -be / a, 'max Bref': hi})


def eqn_5_18_5_19(K, J, B, Pt, Pm, Kref, Bref, **_):
    """Unfiltered Voigt Zd = Kref + Bref s (Eqn. 5.17): (5.18), (5.19) (+ residue)."""
    a = Pm * Pt
    be = B + Pm
    lo = be * (Kref / (K * (a + 1)) - 1 / a)
    return _cf('Eqns. 5.18-5.19', {'5.18': Bref >= lo, '5.19': Bref <= 0,
                                   'residue Kvir >= 0': Kref * a / (a + 1) >= 0},
               {'min Bref': lo, 'max Bref': 0.0})


def cor_5_5(K, J, B, Pt, Pm, wa, Kref, Bref, **_):
    """Voigt with rolled-off damper Zd = Kref + Bref s wa/(s+wa) (Eqn. 5.21): (5.22-23)."""
    a = Pm * Pt
    be = B + Pm
    lo = be * (Kref / (K * (a + 1)) - 1 / a)
    hi = be * (K * (a + 1) - Kref * a) / (a * wa * (be + J * wa))
    return _cf('Cor. 5.5', {'5.22': Bref >= lo, '5.23': Bref <= hi,
                            'residue Kvir >= 0': Kref * a / (a + 1) >= 0},
               {'min Bref': lo, 'max Bref': hi})


def eqn_5_25(K, J, B, Pt, Pm, Mref, **_):
    """Unfiltered mass Zd = Mref s^2 (Eqn. 5.24): (5.25) Mref >= 0."""
    return _cf('Eqn. 5.25', {'5.25': Mref >= 0}, {'min Mref': 0.0})


def cor_5_6(K, J, B, Pt, Pm, wa, Mref, variant='corrected', **_):
    """Rolled-off mass Zd = Mref (s wa/(s+wa))^2 (Eqns. 5.27-5.28): (5.29), (5.30)."""
    a = Pm * Pt
    be = B + Pm
    hi = K * be * (a + 1) / (a * wa ** 2 * (be + 2 * J * wa))
    dm = a * wa * (2 * K * (a + 1) + be * wa)
    if variant == 'printed':
        eta = K ** 3 * be * wa ** 4 * (a + 1) * (-Mref * (a + be) * wa ** 2 + 2 * J * a * wa
                                                 + K * be * (a + 1))
        lo = -(2 * K * be * (a + 1) + 2 * math.sqrt(max(eta, 0.0))) / dm
    else:
        inner = K * be * (a + 1) * (K * be * (a + 1) - Mref * a * wa ** 2 * (be + 2 * J * wa))
        lo = -(2 * K * be * (a + 1) + 2 * math.sqrt(max(inner, 0.0))) / dm
    return _cf('Cor. 5.6' + (' (printed)' if variant == 'printed' else ''),
               {'5.29': Mref <= hi, '5.30': Mref >= lo}, {'max Mref': hi, 'min Mref': lo})


def eqn_5_32_5_33(K, J, B, Pt, Pm, Mref, Bref, **_):
    """Unfiltered mass-damper Zd = Mref s^2 + Bref s (Eqn. 5.31): (5.32), (5.33)."""
    a = Pm * Pt
    be = B + Pm
    return _cf('Eqns. 5.32-5.33', {'5.32': -be / a <= Bref, '5.33': Bref <= Mref * be / J},
               {'min Bref': -be / a, 'max Bref': Mref * be / J})


def cor_5_7(K, J, B, Pt, Pm, wa, Mref, Bref, variant='corrected', **_):
    """Rolled-off mass-damper (B1/B2 after 5.34): (5.35), (5.36), (5.37)-(5.38)."""
    a, be, X0, X1, X2 = _msd_coefficients(K, J, B, Pt, Pm, wa, 0.0, Bref, Mref)
    hi = (K * be * (a + 1) / (a * wa) - Mref * wa * (be + 2 * J * wa)) / (be + J * wa)
    conds = {'5.35': Bref <= hi, '5.36': Bref >= -be / a}
    dm = a * wa * (be * wa + 2 * K * (a + 1))
    if variant == 'printed':
        chi = -K ** 3 * wa ** 4 * (a + 1) * (be + Bref * a) * (
            Bref * (J * a * wa ** 2 + a * be * wa) + Mref * (2 * J * a * wa ** 3
                                                             + a * be * wa ** 2)
            - K * be * (a + 1))
        lo = ((Bref * (wa * (be + J * wa) - K * (a + 1)) - 2 * K * be * (a + 1)) / dm
              - 2 * math.sqrt(max(chi, 0.0)) / dm)
        conds['5.37'] = Mref >= lo
    else:
        conds['5.37'] = X1 >= -2 * math.sqrt(max(X0 * X2, 0.0))
    return _cf('Cor. 5.7' + (' (printed)' if variant == 'printed' else ''), conds,
               {'max Bref': hi, 'min Bref': -be / a})


def thm_5_8(K, J, B, It, Pm, wa, Mref, **_):
    """I-P (It/s, Pm), rolled-off mass (M1/M2): SUFFICIENT conditions (5.39)-(5.42)."""
    g = It * Pm
    d = B + Pm
    conds = {'5.39': It <= d / (J * Pm),
             '5.40': Mref >= K / wa ** 2 * (1 - d / (J * g)),
             '5.41': Mref <= 2 * K * (d - J * g) / (g * (2 * d * wa + K + J * wa ** 2)),
             '5.42': Mref >= wa * (J * g - d) / (g * (2 * g + wa))}
    return _cf('Thm. 5.8', conds, kind='sufficient')


# -- rendered values ------------------------------------------------------------------------

def kvir_2_5(Pt, Pm, Kref, **_):
    """(2.5) Kvir = Kref alpha/(alpha+1) (also 3.1, 5.1, 5.5, 5.21 cases)."""
    a = Pm * Pt
    return Kref * a / (a + 1)


def bvir_5_20(K, B, Pt, Pm, Kref, Bref, **_):
    """(5.20) Bvir = (beta + Bref alpha)/(alpha+1) - Kref alpha beta/(K (alpha+1)^2)."""
    a = Pm * Pt
    be = B + Pm
    return (be + Bref * a) / (a + 1) - Kref * a * be / (K * (a + 1) ** 2)


def mvir_5_26(K, J, B, Pt, Pm, Mref, **_):
    """(5.26) Mvir = (J + Mref alpha)/(alpha+1) - beta^2/(K (alpha+1)^2)."""
    a = Pm * Pt
    be = B + Pm
    return (J + Mref * a) / (a + 1) - be ** 2 / (K * (a + 1) ** 2)


def mvir_5_34(K, J, B, Pt, Pm, Mref, Bref, **_):
    """(5.34) Mvir = (J + Mref alpha)/(alpha+1) - (beta^2 + Bref alpha beta)/(K (alpha+1)^2)."""
    a = Pm * Pt
    be = B + Pm
    return (J + Mref * a) / (a + 1) - (be ** 2 + Bref * a * be) / (K * (a + 1) ** 2)


def mvir_mass_damper_filtered(K, J, B, Pt, Pm, wa, Mref, Bref, **_):
    """Unnumbered Mvir after (5.38): (5.34) - Bref alpha/(wa (1+alpha))."""
    a = Pm * Pt
    return mvir_5_34(K, J, B, Pt, Pm, Mref, Bref) - Bref * a / (wa * (1 + a))


def mvir_5_44(B, It, Pm, Mref, **_):
    """(5.44) I-P mass rendering: Mvir = Mref + delta/gamma."""
    return Mref + (B + Pm) / (It * Pm)


def inerters_6_4(K, J, B, Pt, Pm, wa, Mref, Bref, **_):
    """(6.4) B1MD + B2MD = (J + Mref a)/(1+a) + Bref a (beta + Bref a)/(K (1+a)^2)
    - Bref a/(wa (1+a)) (the parallel inerters of Fig. 6.1c)."""
    a = Pm * Pt
    be = B + Pm
    return (J + Mref * a) / (1 + a) + Bref * a * (be + Bref * a) / (K * (1 + a) ** 2) \
        - Bref * a / (wa * (1 + a))


def cutoff_6_6(K, B, Pt, Pm, Kref, **_):
    """(6.6) the VE cut-off wa at which a filtered spring has zero low-frequency damping:
    wa = K Kref alpha (1+alpha) / (beta (K (1+alpha) - Kref alpha))."""
    a = Pm * Pt
    be = B + Pm
    return K * Kref * a * (1 + a) / (be * (K * (1 + a) - Kref * a))


#: proposition name -> function (``ClosedForm.kind`` says N&S or sufficient)
CLOSED_FORMS = {
    'Eqns. 2.2-2.3': eqn_2_2_2_3, 'Prop. 3.1': prop_3_1, 'Prop. 3.2': prop_3_2,
    'Prop. 4.1': prop_4_1, 'Thm. 5.1': thm_5_1, 'Thm. 5.3': thm_5_3, 'Eqn. 5.14': eqn_5_14,
    'Cor. 5.4': cor_5_4, 'Eqns. 5.18-5.19': eqn_5_18_5_19, 'Cor. 5.5': cor_5_5,
    'Eqn. 5.25': eqn_5_25, 'Cor. 5.6': cor_5_6, 'Eqns. 5.32-5.33': eqn_5_32_5_33,
    'Cor. 5.7': cor_5_7, 'Thm. 5.8': thm_5_8,
}
