"""Driving-point impedance Z(s) = tau_s / (s th_e) of SEA under VSIC, from the block diagram.

docs/architecture.md section 1 (thesis Fig. 2.2 / 3.1), output side (n = 1 equivalents):

    J s^2 th_m + B s th_m = tau_m + tau_s,   tau_s = K (th_e - th_m)
    tau_d = Z_d th_e,  w_ref = C_t (tau_s - tau_d),  tau_m = C_m (w_ref - F s th_m)

Eliminating th_m gives, with P = J s^2 + B s + C_m F s and A = C_m C_t,

    Z(s) = K (P + A Z_d) / ( s (K (A + 1) + P) ).

Every block is a polynomial ratio b/a. Multiplying through by L = a_m a_f a_t (the
controller denominators, which cancel exactly between numerator and denominator) gives

    num1 = (J s^2 + B s) L a_z + b_m b_f s a_t a_z + b_m b_t b_z a_f
    num2 = K (b_m b_t + a_m a_t) a_f + (J s^2 + B s) L + b_m b_f s a_t
    Z    = K num1 / (s a_z num2)

``num2`` is the characteristic polynomial of the closed motor loop (its roots are the
closed-loop modes with the end effector held), ``a_z`` the VE filter poles and the
explicit ``s`` the port integrator. The same code builds one point (scalars) or a whole
map (numpy arrays broadcast over the leading axes): one implementation for the CLI, the
guards, the bisections and the maps.

Parameters are the flat names of docs/architecture.md section 4 (motor-side gains); the
transmission mapping of ch. 8.1 (``SystemConfig.output_side``: Jeq = n^2 J, Beq = n^2 B,
Pm_eq = n^2 Pm, Im_eq = n^2 Im, Pt_eq = Pt/n, It_eq = It/n) is applied here, vectorised.

Thesis symbols: K = plant.stiffness, J (Jm) = plant.inertia, B (Bm) = plant.damping,
Pt = torque_controller.kp, It = torque_controller.ki, eta, wa (lead/lag pole) or wc (IR
roll-off) = torque_controller.cutoff, Pm = motion_controller.kp, Im = motion_controller.ki,
wc = velocity_filter.cutoff, Kref/Bref/Mref/wa = environment.*; alpha = Pm Pt,
beta = B + Pm.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from ..config import ENVIRONMENT_FIELDS, SystemConfig, output_side_flat
from .rational import Rational, bpolyadd, bpolymul

__all__ = ['impedance', 'impedance_from_blocks', 'impedance_coefficients', 'block_tfs',
           'numeric_values', 'NUMERIC_PARAMETERS', 'output_side_values']

#: Flat parameters that enter Z(s) (and can be swept in a map).
NUMERIC_PARAMETERS = (
    'plant.stiffness', 'plant.inertia', 'plant.damping', 'plant.transmission_ratio',
    'torque_controller.kp', 'torque_controller.ki', 'torque_controller.eta',
    'torque_controller.cutoff', 'motion_controller.kp', 'motion_controller.ki',
    'velocity_filter.cutoff', 'environment.stiffness', 'environment.damping',
    'environment.mass', 'environment.cutoff',
)

_BASE_CACHE: dict = {}


def _base_values(cfg: SystemConfig) -> dict:
    """Numeric flat values of cfg (cached per frozen config: to_flat is slow)."""
    try:
        hit = _BASE_CACHE.get(cfg)
    except TypeError:          # pragma: no cover - unhashable field values
        hit = None
    if hit is None:
        flat = cfg.to_flat()
        hit = {k: np.asarray(float(flat[k])) for k in NUMERIC_PARAMETERS}
        if len(_BASE_CACHE) > 256:
            _BASE_CACHE.clear()
        _BASE_CACHE[cfg] = hit
    return dict(hit)


def numeric_values(cfg: SystemConfig, overrides: Mapping[str, object] | None = None) -> dict:
    """Flat numeric values of ``cfg`` (motor side), with optional array overrides."""
    vals = _base_values(cfg)
    for k, v in (overrides or {}).items():
        if k not in vals:
            raise KeyError(f'{k!r} is not a numeric parameter of Z(s); '
                           f'one of {", ".join(NUMERIC_PARAMETERS)}')
        vals[k] = np.asarray(v, dtype=float)
    return vals


def output_side_values(v: Mapping[str, np.ndarray]) -> dict:
    """Transmission mapping of ch. 8.1 on (possibly array) values; result has n = 1
    (:func:`sea_vsic_ros.config.output_side_flat`, the one implementation)."""
    return output_side_flat(v)


def _stack(*cs):
    """Coefficient array (..., n) from scalars/arrays (highest power first)."""
    cs = np.broadcast_arrays(*[np.asarray(c, dtype=float) for c in cs])
    return np.stack(cs, axis=-1)


def block_tfs(cfg: SystemConfig, v: Mapping[str, np.ndarray]):
    """(b, a) of C_t, C_m, F and Z_d for the structure of ``cfg`` at output-side values v.

    C_t: p Pt | ir It wc/(s+wc) | lead_lag Pt (s+eta wa)/(s+wa) | pi Pt + It/s | i It/s.
    C_m: p Pm | pi Pm + Im/s.  F: wc/(s+wc), or 1 if the cutoff is 0.
    Z_d = Kref G_k + Bref s G + Mref s^2 G^2, G = wa/(s+wa) (G = 1 if wa = 0),
    G_k = G if environment.filter_stiffness; only the terms of environment.type count.
    The VE denominator is (s+wa)^k with k fixed by the type (2 with a mass, else 1 with a
    rolled-off damper or filtered spring), so a map over values keeps one shape.
    """
    zero, one = 0.0, 1.0
    tc = cfg.torque_controller.type
    Pt, It = v['torque_controller.kp'], v['torque_controller.ki']
    eta, wt = v['torque_controller.eta'], v['torque_controller.cutoff']
    if tc == 'p':
        ct = (_stack(Pt), _stack(one))
    elif tc == 'ir':
        ct = (_stack(It * wt), _stack(one, wt))
    elif tc == 'lead_lag':
        ct = (_stack(Pt, Pt * eta * wt), _stack(one, wt))
    elif tc == 'pi':
        ct = (_stack(Pt, It), _stack(one, zero))
    elif tc == 'i':
        ct = (_stack(It), _stack(one, zero))
    else:  # pragma: no cover - SystemConfig validates the type
        raise ValueError(f'unknown torque_controller.type {tc!r}')
    Pm, Im = v['motion_controller.kp'], v['motion_controller.ki']
    if cfg.motion_controller.type == 'p':
        cm = (_stack(Pm), _stack(one))
    else:
        cm = (_stack(Pm, Im), _stack(one, zero))
    wc = v['velocity_filter.cutoff']
    if cfg.velocity_filter.cutoff == 0.0 and not np.any(wc):
        f = (_stack(one), _stack(one))
    else:
        if np.any(wc == 0.0):
            raise ValueError('velocity_filter.cutoff: a map cannot mix 0 (no filter) and > 0')
        f = (_stack(wc), _stack(one, wc))
    # virtual environment
    env = cfg.environment
    uses = ENVIRONMENT_FIELDS[env.type]
    Kr = v['environment.stiffness'] if 'stiffness' in uses else np.zeros(())
    Br = v['environment.damping'] if 'damping' in uses else np.zeros(())
    Mr = v['environment.mass'] if 'mass' in uses else np.zeros(())
    wa = v['environment.cutoff']
    rolled = env.cutoff != 0.0 or np.any(wa != 0.0)
    if rolled and np.any(wa <= 0.0):
        raise ValueError('environment.cutoff: a map cannot mix 0 (no roll-off) and > 0')
    if not rolled:
        if 'mass' in uses and np.any(Mr != 0.0):
            raise ValueError('environment.mass needs environment.cutoff > 0 (s^2 alone is '
                             'not causal); use impedance_from_blocks for the ideal case')
        zd = (_stack(Mr, Br, Kr), _stack(one))
    else:
        if 'mass' in uses:
            k = 2
        elif 'damping' in uses or (env.filter_stiffness and 'stiffness' in uses):
            k = 1
        else:
            k = 0
        sp = _stack(one, wa)                       # s + wa
        den = _stack(one)
        for _ in range(k):
            den = bpolymul(den, sp)
        terms = []
        if 'stiffness' in uses:
            if env.filter_stiffness:               # Kref wa (s+wa)^(k-1)
                t = _stack(Kr * wa)
                for _ in range(k - 1):
                    t = bpolymul(t, sp)
            else:                                  # Kref (s+wa)^k
                t = bpolymul(_stack(Kr), den)
            terms.append(t)
        if 'damping' in uses:                      # Bref wa s (s+wa)^(k-1)
            t = _stack(Br * wa, zero)
            for _ in range(k - 1):
                t = bpolymul(t, sp)
            terms.append(t)
        if 'mass' in uses:                         # Mref wa^2 s^2
            terms.append(_stack(Mr * wa * wa, zero, zero))
        num = bpolyadd(*terms) if terms else _stack(zero)
        zd = (num, den)
    return ct, cm, f, zd


def impedance_coefficients(J, B, K, ct, cm, f, zd):
    """Batched (num, den) of Z(s) from blocks (b, a); see the module docstring."""
    bt, at = ct
    bm, am = cm
    bf, af = f
    bz, az = zd
    JsBs = _stack(J, B, np.zeros(np.shape(J)))          # J s^2 + B s
    s = np.array([1.0, 0.0])
    L = bpolymul(bpolymul(am, af), at)
    num1 = bpolyadd(bpolymul(bpolymul(JsBs, L), az),
                    bpolymul(bpolymul(bpolymul(bm, bf), s), bpolymul(at, az)),
                    bpolymul(bpolymul(bm, bt), bpolymul(bz, af)))
    num2 = bpolyadd(bpolymul(np.asarray(K)[..., None] * bpolyadd(bpolymul(bm, bt),
                                                                  bpolymul(am, at)), af),
                    bpolymul(JsBs, L),
                    bpolymul(bpolymul(bpolymul(bm, bf), s), at))
    num = np.asarray(K)[..., None] * num1
    den = bpolymul(bpolymul(s, az), num2)
    return num, den, num2


#: coefficients below this fraction of their |term| bound are exact cancellations
ROUNDOFF_TOL = 1e-12


def clean_coefficients(J, B, K, ct, cm, f, zd):
    """(num, den) with round-off residues of exact cancellations set to 0.

    The same products with every coefficient replaced by its magnitude bound the
    round-off of each coefficient; e.g. Bref = -beta/alpha makes the constant term
    K (beta + alpha Bref) wa^2 vanish exactly, which floating point leaves at ~1e-13.
    """
    num, den, _ = impedance_coefficients(J, B, K, ct, cm, f, zd)
    ab = [tuple(np.abs(np.asarray(x, dtype=float)) for x in blk) for blk in (ct, cm, f, zd)]
    bn, bd, _ = impedance_coefficients(np.abs(J), np.abs(B), np.abs(K), *ab)
    num = np.where(np.abs(num) <= ROUNDOFF_TOL * bn, 0.0, num)
    den = np.where(np.abs(den) <= ROUNDOFF_TOL * bd, 0.0, den)
    return num, den


def impedance_from_blocks(J: float, B: float, K: float, ct=(1.0, 1.0), cm=(1.0, 1.0),
                          f=(1.0, 1.0), zd=(0.0, 1.0), minimal: bool = True) -> Rational:
    """Z(s) from explicit polynomial blocks (b, a), highest power first, output side.

    ``ct`` torque controller, ``cm`` motion controller, ``f`` velocity filter, ``zd``
    virtual environment (tau_d = Z_d th_e; may be improper, e.g. ``([Bref, 0], [1])``
    for the unfiltered damper Zd = Bref s of Eqn. 5.13). Common factors are cancelled
    (exact s^k first, then coincident roots) unless ``minimal`` is False.
    """
    blocks = [tuple(np.atleast_1d(np.asarray(x, dtype=float)) for x in blk)
              for blk in (ct, cm, f, zd)]
    if not np.any(blocks[3][0]):            # Zd = 0: its filter poles cancel exactly
        blocks[3] = (np.zeros(1), np.ones(1))
    num, den = clean_coefficients(float(J), float(B), float(K), *blocks)
    z = Rational(num, den)
    return z.minreal() if minimal else z


def impedance(cfg: SystemConfig, minimal: bool = True) -> Rational:
    """Driving-point impedance Z(s) = tau_s/(s th_e) of ``cfg`` (after ``output_side()``).

    Closed form of docs/architecture.md section 1, built from the blocks of ``cfg``:
    Z = K (P + A Z_d) / (s (K (A+1) + P)), P = J s^2 + B s + C_m F s, A = C_m C_t.
    """
    v = output_side_values(numeric_values(cfg))
    ct, cm, f, zd = block_tfs(cfg, v)
    if not np.any(zd[0]):                   # Zd = 0: its filter poles cancel exactly
        zd = (np.zeros(1), np.ones(1))
    num, den = clean_coefficients(v['plant.inertia'], v['plant.damping'],
                                  v['plant.stiffness'], ct, cm, f, zd)
    z = Rational(num, den)
    return z.minreal() if minimal else z
