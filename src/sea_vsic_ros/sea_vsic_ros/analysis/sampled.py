"""Passivity of the SAMPLED VSIC loop: continuous plant, discrete controller, ZOH.

Model (output side, n = 1 equivalents; the discrete blocks are exactly those of
:mod:`sea_vsic_ros.core.discrete`, i.e. the coefficients the controller runs):

    plant (continuous):  J th_m'' + B th_m' = tau_m(t) + K (th_e(t) - th_m(t))
    sampling at t_k = k Ts:   th_e[k], th_m[k]
    controller (discrete):    tau_s[k] = K (th_e[k] - th_m[k]),  tau_d = Z_d(z) th_e,
                              w_ref = C_t(z) (tau_s - tau_d),  w_hat = V(z) th_m
                              (V = F(s) s discretised: filtered backward/Tustin velocity),
                              u[k] = C_m(z) (w_ref - w_hat)
    actuation:                tau_m(t) = u[k - d] on [t_k, t_k+1)  (ZOH, d = 0 or 1
                              samples of computational delay)

Derivation of the fundamental-harmonic impedance. Drive the port with the continuous
sinusoid th_e(t) = e^{jwt}; write z = e^{jwTs}. In periodic steady state every sampled
sequence is proportional to z^k, so let th_m[k] = Tm z^k and u[k - d] = Ua z^k. A ZOH
sequence Ua z^k has the spectrum Ua H0(jw_m)/Ts at the frequencies w_m = w + 2 pi m/Ts,
H0(jW) = (1 - e^{-jW Ts})/(jW). With G(s) = 1/(J s^2 + B s + K) (the motor against the
spring, th_e held),

    th_m(t) = K G(jw) e^{jwt} + Ua sum_m G(jw_m) H0(jw_m)/Ts e^{jw_m t}.

Sampling it (e^{jw_m t_k} = z^k for every m) gives Tm = K G(jw) + Ua Gd(z), where the
aliasing sum sum_m G(jw_m) H0(jw_m)/Ts is exactly the ZOH pulse transfer function Gd(z)
of G (computed in state space by :func:`sea_vsic_ros.core.plant_model.plant_zoh`, the
plant model the simulator and the controller use: Ad = e^{A Ts},
Bd = int_0^Ts e^{A t} dt b). The
controller gives Ua = z^-d [Ce(z) + Q(z) Tm] with Ce = C_m C_t (K - Z_d) and
Q = -C_m (C_t K + V); hence

    Ua = z^-d (Ce + Q K G(jw)) / (1 - z^-d Q(z) Gd(z)).

The spring torque's component at the driving frequency (the only one that exchanges
average power with a sinusoidal port velocity) is tau_s,1 = K (1 - K G(jw) -
G(jw) H0(jw)/Ts Ua), and the fundamental-harmonic impedance is

    Z1(jw) = tau_s,1 / (jw th_e) = K (1 - G(jw) (K + Ua H0(jw)/Ts)) / (jw).

As Ts -> 0 (z -> 1 + jwTs, H0/Ts -> 1, discrete blocks -> continuous ones) this tends to
the continuous Z(jw) of :mod:`.model`; the tests check that limit and check Z1 against a
time-domain simulation of the hybrid loop.

Passivity test ("sampled" model). (a) The discrete closed loop u -> plant(ZOH) ->
th_m[k] -> controller must be asymptotically stable: the roots of the characteristic
polynomial a_Q d_G - z^-d b_Q n_G (in z^-1) must lie strictly inside the unit circle
(exact, polynomial roots). (b) Re Z1(jw) >= 0: the average power absorbed from every
sinusoidal port motion must be nonnegative. Z1 mixes w with e^{jwTs}, so (b) is not a
polynomial condition; it is checked on a dense logarithmic grid (Ts-aware: 40 points
per decade plus 400 points per Nyquist band up to 10 Nyquist bands, then log to 10^3
Nyquist) with local refinement of every grid minimum. (b) is necessary for passivity
of the sampled-data port, not sufficient: a multi-sine port motion exchanges power
through aliased components. :func:`harmonic_shortage` is the harmonic (lifted) test
over aliases -M..M that sees them.

Declared dissipation b: the port coupled to an environment that dissipates at least b
(Re Z_env >= b) is judged by Re Z1 + b >= 0; the shortage of passivity -min Re Z1
[Nms/rad] is the least such b.

Margin (sampled): ``min_w Re(Z1 + b) / |Z1 + b|`` (cos of the worst phase, in [-1, 1])
when stable; ``-(max |z_i| - 1)/max|z_i|`` for an unstable discrete loop.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import SystemConfig
from ..core import discrete
from ..core.plant_model import plant_zoh
from .passivity import PassivityResult

__all__ = ['SampledLoop', 'sampled_impedance_freqresp', 'check_passivity_sampled', 'plant_zoh',
           'discrete_loop_poles', 'sampled_frequency_grid', 'LAYOUT_DELAY_SAMPLES',
           'layout_delay']

#: computational delay d [samples] between the sample th[k] and the first period its
#: command acts on, per layout (measured by test/test_layout_delay.py, docs/
#: passivity_analysis.md "Delay of each layout"):
#:
#: * ``composed``: ``sea_suite`` with the simulator -- one cycle reads sample k, computes
#:   and steps the plant over [t_k, t_k+1) with the command: d = 0;
#: * ``suite``: the three processes -- the plant integrates [t_k, t_k+1) with the command
#:   answering state k (lockstep waits for it; real time uses it when it arrived before
#:   the next tick, else the older one): d = 0 on time. Measured over DDS at 1 kHz
#:   (plant_sim's ``command_delay_samples``): lockstep 100 % at 0; real time on the
#:   shared 2-core machine 98.9-99.5 % at 0, 0.4-0.8 % at 1, 0.06-0.28 % at 2-3 (a
#:   late answer: a time-varying delay the constant-delay model does not cover);
#: * ``ethercat``: the bridge (composed or its own node) -- the exchange of cycle k
#:   carries the image written after sample k-1, so the drive applies the command of
#:   sample k from the frame of cycle k+1 on: d = 1;
#: * ``any``: a controller that cannot tell which plant answers it (its own process):
#:   the largest of them.
LAYOUT_DELAY_SAMPLES = {'composed': 0, 'suite': 0, 'ethercat': 1}
LAYOUT_DELAY_SAMPLES['any'] = max(LAYOUT_DELAY_SAMPLES.values())


def layout_delay(layout: str) -> int:
    """The computational delay [samples] of ``layout`` (:data:`LAYOUT_DELAY_SAMPLES`)."""
    try:
        return LAYOUT_DELAY_SAMPLES[layout]
    except KeyError:
        raise ValueError(f'unknown layout {layout!r}; one of '
                         f'{", ".join(LAYOUT_DELAY_SAMPLES)}') from None


def _tf_eval(tf: discrete.DiscreteTF, zi):
    return np.polyval(np.asarray(tf.b)[::-1], zi) / np.polyval(np.asarray(tf.a)[::-1], zi)


def _loop_parts(cfg: SystemConfig, sample_period: float):
    out = cfg.output_side()
    blocks = discrete.controller_blocks(cfg, sample_period)
    return out, blocks


class SampledLoop:
    """Precomputed sampled-loop model of ``cfg`` at Ts with d samples of delay.

    ``freqresp(w)`` is Z1(jw) of the module docstring; building it once makes the dense
    grid and the refinement cheap.
    """

    def __init__(self, cfg: SystemConfig, sample_period: float, delay_samples: int = 0):
        if isinstance(delay_samples, bool) or not isinstance(delay_samples, (int, np.integer)) \
                or delay_samples < 0:
            raise ValueError(f'delay_samples must be a nonnegative int, got {delay_samples!r}')
        out, blk = _loop_parts(cfg, sample_period)
        self.J, self.B, self.K = out.plant.inertia, out.plant.damping, out.plant.stiffness
        self.Ts = float(sample_period)
        self.d = int(delay_samples)
        self.blocks = blk
        _, _, (self.bz, self.az) = plant_zoh(self.J, self.B, self.K, self.Ts)
        self._tfs = [(np.asarray(t.b)[::-1], np.asarray(t.a)[::-1])
                     for t in (blk.torque, blk.motion, blk.velocity, blk.environment)]

    def alias_terms(self, w, aliases: int = 0):
        """For base frequencies ``w`` and the aliases w_n = w + 2 pi n/Ts, n = -M..M:
        (s_n = j w_n, G(s_n), H0(s_n)/Ts, Ua_n), each of shape (len(w), 2M+1), with
        Ua_n = z^-d (Ce + Q K G(s_n)) / (1 - z^-d Q Gd) (module docstring); z = e^{jwTs}
        is the same for every alias, so Ce, Q and Gd are too."""
        J, B, K, Ts = self.J, self.B, self.K, self.Ts
        w = np.atleast_1d(np.asarray(w, dtype=float))
        wn = w[:, None] + 2.0 * np.pi * np.arange(-aliases, aliases + 1)[None, :] / Ts
        s = 1j * wn
        zi = np.exp(-1j * w * Ts)[:, None]
        G = 1.0 / (J * s * s + B * s + K)
        Gd = np.polyval(self.bz[::-1], zi) / np.polyval(self.az[::-1], zi)
        Ct, Cm, V, Zd = (np.polyval(b, zi) / np.polyval(a, zi) for b, a in self._tfs)
        Ce = Cm * Ct * (K - Zd)
        Q = -Cm * (Ct * K + V)
        zd = zi ** self.d
        Ua = zd * (Ce + Q * K * G) / (1.0 - zd * Q * Gd)
        with np.errstate(invalid='ignore', divide='ignore'):
            H0 = np.where(wn == 0, 1.0, (1.0 - zi) / np.where(wn == 0, 1.0, s * Ts))
        return s, G, H0, Ua

    def freqresp(self, w) -> np.ndarray:
        """Z1(jw) = K (1 - G(jw) (K + Ua H0(jw)/Ts)) / (jw) (module docstring)."""
        shape = np.shape(w)
        s, G, H0, Ua = self.alias_terms(np.ravel(w), 0)
        return (self.K * (1.0 - G * (self.K + Ua * H0)) / s)[:, 0].reshape(shape)


def sampled_impedance_freqresp(cfg: SystemConfig, w, sample_period: float,
                               delay_samples: int = 0) -> np.ndarray:
    """Fundamental-harmonic impedance Z1(jw) of the sampled loop (module docstring).

    ``w`` rad/s (array), ``sample_period`` Ts [s], ``delay_samples`` d (0 or 1: a
    one-sample computational delay between the sample and the torque it produces).
    Uses the discrete blocks of :func:`sea_vsic_ros.core.discrete.controller_blocks`.
    """
    return SampledLoop(cfg, sample_period, delay_samples).freqresp(w)


def discrete_loop_poles(cfg: SystemConfig, sample_period: float,
                        delay_samples: int = 0, loop: 'SampledLoop | None' = None) -> np.ndarray:
    """Poles (z) of the discrete closed loop u -> ZOH plant -> th_m[k] -> controller."""
    if loop is None:
        loop = SampledLoop(cfg, sample_period, delay_samples)
    blk, bz, az, K = loop.blocks, loop.bz, loop.az, loop.K
    # Q = -C_m (C_t K + V) as (b, a) in z^-1
    ct_k = discrete.DiscreteTF(tuple(K * c for c in blk.torque.b), blk.torque.a)
    inner_b = discrete.polyadd(discrete.polymul(ct_k.b, blk.velocity.a),
                               discrete.polymul(blk.velocity.b, ct_k.a))
    inner_a = discrete.polymul(ct_k.a, blk.velocity.a)
    qb = tuple(-c for c in discrete.polymul(blk.motion.b, inner_b))
    qa = discrete.polymul(blk.motion.a, inner_a)
    lhs = discrete.polymul(qa, tuple(az))
    rhs = (0.0,) * delay_samples + discrete.polymul(qb, tuple(bz))
    char = np.array(discrete.polyadd(lhs, tuple(-c for c in rhs)))
    char = np.trim_zeros(char, 'b')
    if len(char) <= 1:
        return np.array([])
    return np.roots(char)


def sampled_frequency_grid(sample_period: float, w_min: float = 1e-2) -> np.ndarray:
    """The frequency grid of the sampled Re Z1 test (module docstring)."""
    wn = np.pi / sample_period
    low = np.geomspace(w_min, wn, int(40 * np.log10(wn / w_min)) + 2)
    bands = np.linspace(wn * 1e-3, 10 * wn, 4000)
    high = np.geomspace(10 * wn, 1e3 * wn, 120)
    g = np.unique(np.concatenate((low, bands, high)))
    # avoid exact multiples of the sample rate (removable 0/0 of integrators)
    return g * (1.0 + 1e-9)


def _refined_minimum(f, w, value, count: int = 8, rounds: int = 3, points: int = 65):
    """(w*, min) of ``f(ws)`` (vectorised over frequencies) near the ``count`` lowest
    local minima of ``value`` (= ``f`` on the grid ``w``): a grid minimum can sit between
    two grid points, so each is refined by ``rounds`` rounds of ``points`` log-spaced
    points."""
    i = int(np.argmin(value))
    best_w, best = float(w[i]), float(value[i])
    loc = np.flatnonzero((value[1:-1] <= value[:-2]) & (value[1:-1] <= value[2:])) + 1
    for j in loc[np.argsort(value[loc])][:count]:
        lo, hi = w[max(j - 1, 0)], w[min(j + 1, len(w) - 1)]
        for _ in range(rounds):
            ws = np.geomspace(lo, hi, points)
            vv = f(ws)
            k = int(np.argmin(vv))
            if vv[k] < best:
                best, best_w = float(vv[k]), float(ws[k])
            lo, hi = ws[max(k - 1, 0)], ws[min(k + 1, points - 1)]
    return best_w, best


def _ratio(z):
    return z.real / np.abs(z)


def check_passivity_sampled(cfg: SystemConfig, sample_period: float | None = None,
                            delay_samples: int = 0, want_margin: bool = True,
                            dissipation: float = 0.0) -> PassivityResult:
    """Passivity verdict of the sampled loop coupled to a declared damper b.

    (a) exact discrete stability; (b) Re Z1(jw) + b >= 0 on the dense grid with
    refinement, b = ``dissipation`` [Nms/rad, output side]: the port Z1 in parallel
    with any environment that dissipates at least b (Re Z_env >= b) absorbs the power of
    every sinusoidal motion. b = 0 is the strict test Re Z1 >= 0.

    ``shortage`` = max(0, -min_w Re Z1) [Nms/rad], the least b that makes (b) hold,
    always reported for a stable loop (None for an unstable one: no damper b restores
    stability of the loop itself). ``margin``: min (Re Z1 + b)/|Z1 + b| (the cos of the
    worst phase of the damped port) when stable, ``-(max|z| - 1)/max|z|`` when not.
    """
    Ts = cfg.loop.period if sample_period is None else float(sample_period)
    b = float(dissipation)
    if not (math.isfinite(b) and b >= 0):
        raise ValueError(f'dissipation must be a finite value >= 0 Nms/rad, got {dissipation!r}')
    res = PassivityResult(True, None, 1.0, model='sampled')
    res.dissipation = b
    res.details = dict(sample_period=Ts, delay_samples=delay_samples, dissipation=b)
    try:
        loop = SampledLoop(cfg, Ts, delay_samples)
        poles = discrete_loop_poles(cfg, Ts, delay_samples, loop=loop)
    except discrete.DiscretisationError as exc:
        res.passive, res.violated, res.margin = False, f'not discretisable: {exc}', -1.0
        return res
    res.poles = poles
    rmax = float(np.max(np.abs(poles))) if poles.size else 0.0
    res.details['max_pole_radius'] = rmax
    if rmax >= 1.0 - 1e-12:
        p = poles[np.argmax(np.abs(poles))]
        res.passive = False
        res.violated = (f'discrete closed loop unstable: pole at z={complex(p):.4g} '
                        f'(|z| = {rmax:.6g} >= 1)')
        res.margin = -(rmax - 1.0) / rmax if rmax > 1 else -1e-12
        return res
    w = sampled_frequency_grid(Ts)
    z = loop.freqresp(w)
    res.details['grid_points'] = int(w.size)
    # the shortage: min Re Z1 itself (physical units), refined
    ws, min_re = _refined_minimum(lambda ws: loop.freqresp(ws).real, w, z.real,
                                  count=8 if want_margin else 2)
    res.shortage = max(0.0, -min_re)
    res.shortage_frequency = ws if min_re < 0 else None
    # the verdict and margin on the damped port Z1 + b
    zb = z + b
    ratio = _ratio(zb)
    if want_margin or ratio.min() >= -1e-12:
        worst_w, worst = _refined_minimum(lambda ws: _ratio(loop.freqresp(ws) + b), w,
                                          ratio, count=8 if want_margin else 3)
    else:
        i = int(np.argmin(ratio))
        worst_w, worst = float(w[i]), float(ratio[i])
    if min_re + b < 0:      # the refined shortage decides when the ratio's minimum moved
        worst = min(worst, (min_re + b) / abs(complex(loop.freqresp(np.array([ws]))[0]) + b))
    if worst < -1e-12:
        res.passive = False
        res.worst_frequency = float(worst_w)
        declared = f' > declared dissipation {b:.6g} Nms/rad' if b > 0 else ''
        res.violated = (f'Re Z1(jw) + b >= 0 fails near w={worst_w:.4g} rad/s: sampled '
                        f'shortage of passivity {res.shortage:.6g} Nms/rad{declared} '
                        f'(Ts={Ts:g} s, delay {delay_samples})' if b > 0 else
                        f'Re Z(jw) >= 0 fails near w={worst_w:.4g} rad/s (sampled '
                        f'shortage {res.shortage:.6g} Nms/rad, Ts={Ts:g} s, delay '
                        f'{delay_samples})')
        neg = ratio < -1e-12
        idx = np.flatnonzero(neg)
        if idx.size:
            splits = np.flatnonzero(np.diff(idx) > 1)
            starts = np.concatenate(([idx[0]], idx[splits + 1]))
            ends = np.concatenate((idx[splits], [idx[-1]]))
            res.negative_bands = [(float(w[a]), float(w[b_])) for a, b_ in zip(starts, ends)]
        res.margin = float(worst)
        return res
    res.margin = float(max(worst, 0.0))
    return res


# -- beyond the fundamental harmonic: the harmonic (lifted) test -------------------------

def harmonic_impedance(loop: SampledLoop, w, aliases: int) -> np.ndarray:
    """Harmonic impedance matrices Z(w)[m, n], m, n = -M..M (M = ``aliases``).

    A port motion with velocity components v_n at the aliases w_n = w + 2 pi n/Ts of one
    base frequency w produces spring-torque components tau_m at every w_m (the ZOH
    output is a sequence: it feeds every alias back). From the module docstring's
    derivation with th_e(t) = e^{j w_n t} (the samples of all aliases coincide: z^k,
    z = e^{jwTs}): Ua_n = z^-d (Ce + Q K G(jw_n)) / (1 - z^-d Q Gd) and

        Z[m, n] = (K (1 - K G(jw_n)) delta_mn - K G(jw_m) H0(jw_m)/Ts Ua_n) / (j w_n),

    diagonal plus rank one; Z[n, n](w) = Z1(w_n) (the fundamental-harmonic impedance).
    Returns an array of shape (len(w), 2M+1, 2M+1) (rows m, columns n, index m + M).
    """
    K = loop.K
    s, G, H0, Ua = loop.alias_terms(w, aliases)
    # Z[m, n]: the ZOH term of output alias m (rows) driven by input alias n (columns)
    Z = -(K * G * H0)[:, :, None] * (Ua / s)[:, None, :]
    idx = np.arange(2 * aliases + 1)
    Z[:, idx, idx] += K * (1.0 - K * G) / s
    return Z


def harmonic_grid(sample_period: float, w_min: float = 1e-2) -> np.ndarray:
    """Base frequencies (0, pi/Ts] of the harmonic test: the fundamental grid's part
    below Nyquist (the aliases cover the rest)."""
    g = sampled_frequency_grid(sample_period, w_min)
    return g[g <= np.pi / sample_period]


def harmonic_shortage(cfg: SystemConfig, sample_period: float | None = None,
                      delay_samples: int = 0, aliases: int = 16,
                      loop: SampledLoop | None = None) -> tuple[float, float]:
    """(shortage, w*) of the harmonic test: ``max(0, -min_w lambda_min(He(w)))`` with
    He = (Z + Z^H)/2 the Hermitian part of :func:`harmonic_impedance` over aliases
    -M..M, w in (0, pi/Ts] (refined around the grid minimum).

    A multi-sine port velocity v (components v_n at w_n) exchanges average power
    v^H He v, so the sampled-data port in parallel with a damper b (b I added to every
    Z) is passive iff He + b I >= 0 at every w; its shortage is the least such b. With
    M = 0 it is the fundamental test below Nyquist; as M grows it includes the
    fundamental test at every alias (the diagonal) and converges (the aliases' entries
    decay as 1/w_m^2 and faster). The discrete loop must be stable (not checked here).
    """
    Ts = cfg.loop.period if sample_period is None else float(sample_period)
    loop = loop or SampledLoop(cfg, Ts, delay_samples)

    def lam(ws):
        Z = harmonic_impedance(loop, ws, aliases)
        return np.linalg.eigvalsh(0.5 * (Z + np.conj(np.swapaxes(Z, 1, 2))))[:, 0]

    w = harmonic_grid(Ts)
    v = lam(w)
    best_w, best = _refined_minimum(lam, w, v, count=4, points=33)
    return max(0.0, -best), best_w


