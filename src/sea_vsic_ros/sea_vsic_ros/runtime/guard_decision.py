"""The passivity guard's decision, ROS-free: is a parameter set passive, and if not, why.

The combined closed loop depends on the controller's parameters (C_t, C_m, F, plant)
AND the reference generator's (Z_d). ``PassivityGuard`` evaluates the analysis
library's exact (necessary-and-sufficient) test on the combined ``SystemConfig``
(``combined_config``) -- continuous by default, with ``passivity_model: sampled`` also
the sampled loop that runs (``loop.rate_hz``, the layout's computational delay) against
the declared ``passivity_dissipation`` -- and words the reason of a refusal
(``RejectedChange``). The nodes' side (tracking the peer's parameters, the joint
protocol between the two nodes, the node mixin) is in ``nodes/guard*.py``; the
decision runs in the guard's worker process (``guard_worker``) as it runs here.

No passivity math lives here: ``sea_vsic_ros.analysis`` owns it.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any, Iterable

from ..config import SystemConfig
from . import guard_worker


class RejectedChange(Exception):
    """Raised by a validate hook (the guard's decision is one); its message is the
    rejection reason sent to the caller. Here, below the nodes, so that the decision
    raises it without ROS; the nodes take it from ``nodes.params``."""


def _analysis():
    # the analysis library loads scipy (about a second): a node imports this module
    # long before its first check, and the worker loads the library at its start (lazy)
    from .. import analysis
    return analysis


def _fmt(x) -> str:
    if x is None or (isinstance(x, float) and math.isinf(x)):
        return 'unbounded'
    return f'{x:.6g}'


def fmt_inward(x, toward: str) -> str:
    """``x`` to 6 significant digits, rounded toward the inside of a passive range:
    ``toward='down'`` for an upper bound, ``'up'`` for a lower one. Rounding to nearest
    can step outside (an upper bound 263.48293 printed 263.483 is itself non-passive);
    the printed value must be one an operator can set."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return 'unbounded'
    x = float(x)
    if x == 0.0:
        return '0'
    text = f'{x:.6g}'
    v = float(text)
    if (toward == 'down' and v <= x) or (toward == 'up' and v >= x):
        return text
    step = 10.0 ** (math.floor(math.log10(abs(x))) - 5)
    v = (math.floor(x / step) if toward == 'down' else math.ceil(x / step)) * step
    for _ in range(3):          # the product can land a hair outside: step once more
        text = f'{v:.6g}'
        if (toward == 'down' and float(text) <= x) or (toward == 'up' and float(text) >= x):
            return text
        v += -step if toward == 'down' else step
    return text




class PassivityGuard:
    """``check(flat, changed)`` raises RejectedChange under ``enforce`` for a change that
    makes the combined loop non-passive; ``verdict`` holds the last evaluation.

    ``layout`` names the loop that runs (``analysis.sampled.LAYOUT_DELAY_SAMPLES``:
    composed, suite, ethercat, or any when this process cannot tell its plant): the
    sampled model judges the loop at ``loop.rate_hz`` with that layout's computational
    delay. Every verdict and reason carries the sampled shortage of passivity
    ``-min Re Z1`` [Nms/rad] next to the margin, and the declared
    ``passivity_dissipation`` it is compared with.

    The reason names the violated bound and the passive range of the first changed
    tunable parameter, e.g. ``passivity guard (continuous): environment.stiffness=900
    violates <bound>; largest passive value of environment.stiffness is 410.2 (passive
    range [0, 410.2] with the other parameters fixed)``.
    """

    def __init__(self, tunable: Iterable[str], layout: str = 'any'):
        self.tunable = tuple(tunable)
        self.layout = layout
        self.delay_samples = _analysis().layout_delay(layout)
        self.verdict: dict[str, Any] = {'passive': None, 'violated': None, 'margin': None,
                                        'model': None, 'shortage': None,
                                        'dissipation': None, 'delay_samples': None}

    def set_layout(self, layout: str):
        """The layout that runs (the composed hosts know theirs; before the first check)."""
        self.delay_samples = _analysis().layout_delay(layout)
        self.layout = layout

    def exact(self, cfg: SystemConfig):
        """The exact test of ``cfg`` (nothing recorded), with the sampled shortage."""
        return _analysis().check_passivity(cfg, model=cfg.passivity_model,
                                           delay_samples=self.delay_samples,
                                           with_shortage=True)

    def _verdict_of(self, cfg: SystemConfig, res) -> dict:
        return {'passive': bool(res.passive), 'violated': res.violated,
                'margin': float(res.margin), 'model': cfg.passivity_model,
                'shortage': None if res.shortage is None else float(res.shortage),
                'dissipation': float(cfg.passivity_dissipation),
                'delay_samples': self.delay_samples}

    def record(self, cfg: SystemConfig, res):
        self.verdict = self._verdict_of(cfg, res)

    def evaluate(self, cfg: SystemConfig):
        res = self.exact(cfg)
        self.verdict = self._verdict_of(cfg, res)
        return res

    def check(self, cfg: SystemConfig, changed: Iterable[str], logger=None):
        """Evaluate ``cfg``; raise RejectedChange if enforced and not passive."""
        mode = cfg.passivity_guard
        if mode == 'off':
            self.verdict = dict(self.verdict, passive=None, violated=None, margin=None,
                                model=cfg.passivity_model, shortage=None)
            return
        try:
            passive, reason = self._decide(cfg, changed)
        except Exception as exc:        # the analysis could not decide: never guess
            reason = (f'passivity guard ({self.describe(cfg)}): the check failed: '
                      f'{type(exc).__name__}: {exc}')
            if mode == 'enforce':
                raise RejectedChange(reason) from exc
            if logger is not None:
                logger.warning(f'passivity_guard=warn, accepted anyway: {reason}')
            return
        if passive:
            return
        if mode == 'enforce':
            raise RejectedChange(reason)
        if logger is not None:
            logger.warning(f'passivity_guard=warn, accepted anyway: {reason}')

    def _decide(self, cfg: SystemConfig, changed: Iterable[str]) -> tuple[bool, str | None]:
        """(passive, reason if not): in the guard worker process (``guard_worker``), so
        the 10-150 ms exact test never holds the loop's GIL; in this process when the
        worker is off (``SEA_VSIC_GUARD_WORKER=0``, and inside the worker)."""
        if guard_worker.enabled():
            self.verdict, passive, reason = guard_worker.decide(
                _decide_in_worker, cfg.to_flat(), list(changed), tuple(self.tunable),
                self.layout)
            return passive, reason
        res = self.evaluate(cfg)
        return bool(res.passive), (None if res.passive else self.reason(cfg, changed, res))

    def describe(self, cfg: SystemConfig) -> str:
        """The model a reason names, e.g. ``sampled model, 1000 Hz, delay 1 (any)``."""
        if cfg.passivity_model == 'continuous':
            return 'continuous model'
        return (f'sampled model, {cfg.loop.rate_hz:g} Hz, delay {self.delay_samples} '
                f'({self.layout})')

    def shortage_text(self, cfg: SystemConfig, res) -> str:
        """The sampled shortage of passivity and the declared dissipation, in Nms/rad."""
        short = ('undefined: the discrete loop is unstable or not discretisable'
                 if res.shortage is None else f'{res.shortage:.4g} Nms/rad')
        return (f'sampled shortage of passivity {short} at {cfg.loop.rate_hz:g} Hz, delay '
                f'{self.delay_samples}; declared dissipation '
                f'{cfg.passivity_dissipation:.4g} Nms/rad')

    def reason(self, cfg: SystemConfig, changed: Iterable[str], res) -> str:
        """The violated bound, and the passive range of the changed parameter that moved
        the loop out of passivity: of the changed names that are tunable here AND enter
        Z(s) for this structure (``environment.damping`` does not, for a spring), the
        first whose value lies outside its passive range with the others fixed. Bounds
        are printed rounded inward (``fmt_inward``), so the printed value is passive."""
        flat = cfg.to_flat()
        head = (f'passivity guard ({self.describe(cfg)}): the coupled loop would be '
                f'non-passive, violated bound: {res.violated} (margin {_fmt(res.margin)}; '
                f'{self.shortage_text(cfg, res)})')
        try:
            in_z = set(_analysis().tunable_parameters(cfg))
        except Exception:  # noqa: BLE001 - a structure the library cannot list
            in_z = set(self.tunable)
        fallback = None
        for name in changed:
            if name not in self.tunable or name not in in_z:
                continue
            value = flat.get(name)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                continue
            try:
                lo, hi = _analysis().passive_range(cfg, name, model=cfg.passivity_model,
                                                   delay_samples=self.delay_samples)
            except Exception as exc:  # structure without a searchable range
                fallback = fallback or f'{head}; {name}={_fmt(value)} (no passive range: {exc})'
                continue
            side = ''
            if hi is not None and value > hi:
                side = f'; largest passive value of {name} is {fmt_inward(hi, "down")}'
            elif lo is not None and value < lo:
                side = f'; smallest passive value of {name} is {fmt_inward(lo, "up")}'
            text = (f'{head}; {name}={_fmt(value)}{side} (passive range '
                    f'[{fmt_inward(lo, "up")}, {fmt_inward(hi, "down")}] with the other '
                    'parameters fixed)')
            if side:
                return text
            fallback = fallback or text
        return fallback or head



def _decide_in_worker(flat: dict, changed: list, tunable: tuple, layout: str = 'any'):
    """``PassivityGuard._decide`` in the worker process (``guard_worker.decide``):
    ((verdict, passive, reason), the worker's pid, the seconds it took)."""
    t0 = time.perf_counter()
    g = PassivityGuard(tunable, layout)
    passive, reason = g._decide(SystemConfig.from_flat(flat), changed)
    return (g.verdict, passive, reason), os.getpid(), time.perf_counter() - t0


def combined_config(own: dict, peer: dict | None) -> SystemConfig:
    """SystemConfig of this node's flat values plus the peer's (peer wins for its names)."""
    flat = dict(own)
    if peer:
        flat.update(peer)
    return SystemConfig.from_flat(flat)
