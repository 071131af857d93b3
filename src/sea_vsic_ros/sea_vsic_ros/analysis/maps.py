"""Passivity maps over two or three parameters (thesis Figs. 3.7-3.8, 4.2/4.6, 7.1-7.2,
7.6, 7.8, 7.9), and the matching closed-form curves.

All maps use the exact test (vectorised, :func:`~.api.passive_values`) and the
vectorised bound search (:func:`~.api.passive_ranges`); nothing is read off a grid of
Re Z(jw).
"""

from __future__ import annotations

import numpy as np

from ..config import SystemConfig, output_side_value
from . import conditions as cf
from .api import passive_ranges, passive_values

__all__ = ['passive_map', 'bound_curve', 'kvir_eta', 'kb_map', 'kbm_map', 'm_width',
           'md_map', 'stiffness_vs_cutoff', 'closed_form_for', 'closed_form_map']


def passive_map(cfg: SystemConfig, x_name: str, xs, y_name: str, ys) -> np.ndarray:
    """Boolean map ok[i, j] = passive at (x = xs[j], y = ys[i]) (others from cfg)."""
    X, Y = np.meshgrid(np.asarray(xs, float), np.asarray(ys, float))
    if x_name == y_name:
        raise ValueError('x and y must be different parameters')
    return passive_values(cfg, **{x_name: X, y_name: Y})


def bound_curve(cfg: SystemConfig, name: str, sweep_name: str, sweep_values):
    """(lo, hi) of ``name`` at each value of ``sweep_name`` (others fixed)."""
    return passive_ranges(cfg, name, **{sweep_name: np.asarray(sweep_values, float)})


def _alpha(cfg):
    o = cfg.output_side()
    return o.motion_controller.kp * o.torque_controller.kp


def _closed_form_max(fn, sym, key, lo, hi, iters=80):
    """Largest value of sym[key] in [lo, hi] for which the closed form says passive
    (assumes the closed-form passive set is an interval starting at lo); nan if none."""
    ok = lambda x: fn(**dict(sym, **{key: x})).passive  # noqa: E731
    if not ok(lo):
        return np.nan
    if ok(hi):
        return np.inf
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def kvir_eta(cfg: SystemConfig, etas, cutoffs) -> dict:
    """Fig. 4.2/4.6: max passive Kvir vs eta for lead/lag torque control at each wa.

    Returns {'eta', 'cutoffs', 'max_kvir' (len(cutoffs), len(etas)) from the exact test,
    'closed_form_max_kvir' from Prop. 4.1 ((4.3), (4.9)/(4.10), (4.11)/(4.12)),
    'eqn_4_14' the explicit bound (4.14)}; Kvir = Kref alpha eta/(alpha eta + 1).
    """
    etas = np.asarray(etas, float)
    a = _alpha(cfg)
    out, closed, e414 = [], [], []
    sym = cf.thesis_symbols(cfg)
    for wa in cutoffs:
        c = cfg.with_values(**{'torque_controller.cutoff': float(wa)})
        lo, hi = passive_ranges(c, 'environment.stiffness',
                                **{'torque_controller.eta': etas})
        out.append(hi * a * etas / (a * etas + 1))
        row, row414 = [], []
        for eta in etas:
            s = dict(sym, eta=float(eta), wa=float(wa))
            kmax = _closed_form_max(cf.prop_4_1, s, 'Kref', 0.0, 100.0 * s['K'])
            row.append(kmax * a * eta / (a * eta + 1))
            row414.append(cf.eqn_4_14_max_kvir(**s))
        closed.append(row)
        e414.append(row414)
    return dict(eta=etas, cutoffs=np.asarray(cutoffs, float), max_kvir=np.array(out),
                closed_form_max_kvir=np.array(closed), eqn_4_14=np.array(e414))


def kb_map(cfg: SystemConfig, krefs) -> dict:
    """Fig. 7.6: min/max passive Bref (and the rendered Kvir, Bvir) at each Kref (Voigt)."""
    krefs = np.asarray(krefs, float)
    lo, hi = passive_ranges(cfg, 'environment.damping', **{'environment.stiffness': krefs})
    s = cf.thesis_symbols(cfg)
    kvir = cf.kvir_2_5(s['Pt'], s['Pm'], krefs)
    bv = lambda b: cf.bvir_5_20(s['K'], s['B'], s['Pt'], s['Pm'], krefs, b)  # noqa: E731
    return dict(kref=krefs, min_bref=lo, max_bref=hi, kvir=kvir, min_bvir=bv(lo),
                max_bvir=bv(hi))


def kbm_map(cfg: SystemConfig, krefs, brefs) -> dict:
    """Figs. 7.1-7.2: max passive Mref at each (Kref, Bref) (mass-spring-damper)."""
    K, B = np.meshgrid(np.asarray(krefs, float), np.asarray(brefs, float))
    lo, hi = passive_ranges(cfg, 'environment.mass',
                            **{'environment.stiffness': K, 'environment.damping': B})
    return dict(kref=K, bref=B, min_mref=lo, max_mref=hi)


def m_width(cfg: SystemConfig, cutoffs) -> dict:
    """Fig. 7.8: min/max passive Mref vs the VE cut-off wa (mass rendering)."""
    cutoffs = np.asarray(cutoffs, float)
    lo, hi = passive_ranges(cfg, 'environment.mass', **{'environment.cutoff': cutoffs})
    return dict(cutoff=cutoffs, min_mref=lo, max_mref=hi)


def md_map(cfg: SystemConfig, brefs) -> dict:
    """Fig. 7.9: min/max passive Mref at each Bref (mass-damper)."""
    brefs = np.asarray(brefs, float)
    lo, hi = passive_ranges(cfg, 'environment.mass', **{'environment.damping': brefs})
    return dict(bref=brefs, min_mref=lo, max_mref=hi)


def stiffness_vs_cutoff(cfg: SystemConfig, cutoffs, same_cutoff: bool = True) -> dict:
    """Figs. 3.7-3.8: passive Kvir range vs the velocity-filter cut-off wc.

    With ``same_cutoff`` and an IR torque controller the IR roll-off follows wc too
    (the structure of Prop. 3.2)."""
    cutoffs = np.asarray(cutoffs, float)
    sweep = {'velocity_filter.cutoff': cutoffs}
    if same_cutoff and cfg.torque_controller.type == 'ir':
        sweep['torque_controller.cutoff'] = cutoffs
    lo, hi = passive_ranges(cfg, 'environment.stiffness', **sweep)
    o = cfg.output_side()
    gain = o.torque_controller.ki if cfg.torque_controller.type == 'ir' \
        else o.torque_controller.kp
    a = o.motion_controller.kp * gain
    return dict(cutoff=cutoffs, min_kvir=lo * a / (a + 1), max_kvir=hi * a / (a + 1),
                min_kref=lo, max_kref=hi)


# -- closed-form overlays -----------------------------------------------------------------

def closed_form_for(cfg: SystemConfig):
    """(name, function) of the thesis closed form that covers the structure of cfg, or
    None. The function takes thesis symbols (:func:`~.conditions.thesis_symbols`)."""
    tc, mc = cfg.torque_controller.type, cfg.motion_controller.type
    env = cfg.environment
    wc = cfg.velocity_filter.cutoff
    rolled = env.cutoff > 0
    if mc != 'p':
        return None
    if tc == 'p' and wc == 0:
        table = {
            'spring': ('Thm. 5.1', cf.thm_5_1) if (rolled and env.filter_stiffness)
            else ('Eqns. 2.2-2.3', cf.eqn_2_2_2_3),
            'damper': ('Cor. 5.4', cf.cor_5_4) if rolled else ('Eqn. 5.14', cf.eqn_5_14),
            'voigt': ('Cor. 5.5', cf.cor_5_5) if rolled else ('Eqns. 5.18-5.19',
                                                              cf.eqn_5_18_5_19),
            'mass': ('Cor. 5.6', cf.cor_5_6),
            'mass_damper': ('Cor. 5.7', cf.cor_5_7),
            'mass_spring_damper': ('Thm. 5.3', cf.thm_5_3),
        }
        if env.type == 'voigt' and env.filter_stiffness:
            return None
        if env.type == 'mass_spring_damper' and env.filter_stiffness:
            return None
        return table.get(env.type)
    if env.type != 'spring' or (rolled and env.filter_stiffness):
        if not (tc == 'i' and env.type == 'mass'):
            return None
    if tc == 'p' and wc > 0:
        return ('Prop. 3.1', lambda **s: cf.prop_3_1(**s))
    if tc == 'ir' and wc > 0 and cfg.torque_controller.cutoff == wc:
        return ('Prop. 3.2', lambda **s: cf.prop_3_2(**s))
    if tc == 'lead_lag' and wc == 0:
        return ('Prop. 4.1', lambda **s: cf.prop_4_1(**dict(s, wa=s['wt'])))
    if tc == 'i' and env.type == 'mass' and wc == 0:
        return ('Thm. 5.8 (sufficient)', cf.thm_5_8)
    return None


_SYMBOL_OF = {
    'plant.stiffness': 'K', 'plant.inertia': 'J', 'plant.damping': 'B',
    'torque_controller.kp': 'Pt', 'torque_controller.ki': 'It', 'torque_controller.eta': 'eta',
    'torque_controller.cutoff': 'wt', 'motion_controller.kp': 'Pm',
    'velocity_filter.cutoff': 'wc', 'environment.stiffness': 'Kref',
    'environment.damping': 'Bref', 'environment.mass': 'Mref', 'environment.cutoff': 'wa',
}


def closed_form_map(cfg: SystemConfig, x_name: str, xs, y_name: str, ys):
    """(name, bool map) of the applicable closed form on the same grid, or None.

    Output-side mapping: the map values are motor-side flat parameters; they are mapped
    with the transmission ratio by :func:`~sea_vsic_ros.config.output_side_value`
    (ch. 8.1), the mapping ``SystemConfig.output_side`` uses."""
    found = closed_form_for(cfg)
    if found is None or x_name not in _SYMBOL_OF or y_name not in _SYMBOL_OF:
        return None
    name, fn = found
    base = cf.thesis_symbols(cfg)
    n = cfg.plant.transmission_ratio
    out = np.zeros((len(ys), len(xs)), bool)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            s = dict(base)
            s[_SYMBOL_OF[x_name]] = output_side_value(x_name, x, n)
            s[_SYMBOL_OF[y_name]] = output_side_value(y_name, y, n)
            if name == 'Prop. 3.2' and 'velocity_filter.cutoff' in (x_name, y_name):
                s['wt'] = s['wc']
            try:
                out[i, j] = fn(**s).passive
            except (ZeroDivisionError, ValueError, OverflowError):
                out[i, j] = False
    return name, out
