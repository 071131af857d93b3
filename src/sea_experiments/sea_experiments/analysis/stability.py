"""Coupled-stability classification and passivity-boundary comparison (thesis ch. 3.3, 4.5.2, 8.2).

ROS-free. A coupled-stability trial couples the rendered impedance to one of the most
destabilising environments (inertias for spring rendering, springs for mass/damper
rendering), applies an impact and records the response. The thesis's criterion is
"chatter observed after the impact -> not passive". This module makes it
quantitative and robust to one noisy sample:

Criterion (``classify_response``)
    The post-impact record of one signal (default: spring torque tau_s) is cut into
    consecutive windows of ``window`` seconds, starting ``skip`` seconds after the
    impact. In each window the linear trend is removed (a moving equilibrium is not an
    oscillation) and the RMS value a_k is the window's oscillation amplitude
    (sqrt of its oscillation energy). Windows below ``noise_floor`` count as at rest.

    * diverged   -> unstable: a non-finite sample, or |x| above ``limit``, or the run
                    was aborted by the plant (e.g. safe state);
    * settled    -> stable: the last ``settle_windows`` windows are all at rest;
    * otherwise the log-amplitude slope sigma (1/s) of a least-squares line through
      ln a_k over the windows above the floor decides: sigma < -min_decay_rate means
      the oscillation energy decays (stable); sigma >= -min_decay_rate means it grows
      or persists (unstable: sustained chatter / limit cycle). The ratio
      a_last / a_first is reported beside it.

    A single spike cannot flip the verdict: it raises one window's RMS, and the slope is
    fitted through all windows. ``min_decay_rate`` sets how slow a decay still counts as
    stable (default 0.05 1/s); a marginally passive rendering (Re Z ~ 0 at the coupled
    frequency) decays at sigma ~ 0, which is therefore classified unstable, the
    conservative side of the boundary. Heavy coupled inertias decay slowly even when
    passive (sigma ~ Bvir / 2M), so the threshold must stay well below that: with the
    brake pedal and a 1 kg m^2 inertia, 0.5 1/s would call passive points unstable and
    move the spring boundary ~9 % low; 0.05 1/s keeps it within ~4 % (batch simulator).

Boundary extraction (``extract_boundaries``): on a grid classified along the bound
axis y for each value of the sweep axis x, the boundary is the midpoint between the
last stable and the first unstable grid value (upper) and between the last unstable
and the first stable one (lower); the grid spacing there is its resolution. A column
without a transition gives no boundary (censored). ``boundary_error`` then reports
100 |y_exp - y_theory| / |y_theory| per column and its average, the "average error"
of ch. 8.2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from .fitting import AnalysisError

STABLE = 'stable'
UNSTABLE = 'unstable'


@dataclass(frozen=True)
class StabilityCriterion:
    window: float = 0.25           # s, length of one energy window
    skip: float = 0.05             # s after the impact before the first window
    noise_floor: float = 1e-3      # RMS below which a window is at rest (signal units)
    limit: float = math.inf        # |x| above which the response has diverged
    min_decay_rate: float = 0.05   # 1/s, slowest amplitude decay still counted as stable
    settle_windows: int = 2        # trailing windows at rest -> settled (stable)
    min_windows: int = 4           # windows needed for a verdict

    def __post_init__(self):
        for name in ('window', 'noise_floor', 'min_decay_rate'):
            if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
                raise AnalysisError(f'StabilityCriterion.{name} must be finite and > 0')
        if self.skip < 0 or not self.limit > 0:
            raise AnalysisError('StabilityCriterion: skip must be >= 0 and limit > 0')
        if self.settle_windows < 1 or self.min_windows < 3:
            raise AnalysisError('StabilityCriterion: settle_windows >= 1, min_windows >= 3')


@dataclass(frozen=True)
class StabilityVerdict:
    verdict: str                   # 'stable' / 'unstable'
    reason: str                    # 'settled', 'decaying', 'growing', 'persistent', 'diverged', 'aborted'
    decay_rate: float              # sigma, 1/s (nan if not fitted)
    amplitude_ratio: float         # a_last / a_first
    window_rms: tuple[float, ...] = field(default=())

    @property
    def stable(self) -> bool:
        return self.verdict == STABLE

    def as_dict(self) -> dict:
        return {'verdict': self.verdict, 'reason': self.reason,
                'decay_rate': None if math.isnan(self.decay_rate) else self.decay_rate,
                'amplitude_ratio': None if math.isnan(self.amplitude_ratio) else
                self.amplitude_ratio,
                'window_rms': list(self.window_rms)}


def window_rms(t, x, t_impact: float, criterion: StabilityCriterion) -> np.ndarray:
    """Detrended RMS of x in consecutive windows after t_impact + skip."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    start = t_impact + criterion.skip
    n_win = int(math.floor((t[-1] - start) / criterion.window + 1e-9)) if len(t) else 0
    rms = []
    for k in range(n_win):
        lo = start + k * criterion.window
        sel = (t >= lo) & (t < lo + criterion.window)
        if np.count_nonzero(sel) < 4:
            raise AnalysisError(f'window {k} after the impact holds fewer than 4 samples; '
                                'the window is shorter than 4 sample periods')
        ts, xs = t[sel], x[sel]
        coef = np.polyfit(ts - ts.mean(), xs, 1)
        resid = xs - np.polyval(coef, ts - ts.mean())
        rms.append(float(np.sqrt(np.mean(resid ** 2))))
    return np.asarray(rms)


def classify_response(t, x, t_impact: float, criterion: StabilityCriterion = StabilityCriterion(),
                      *, aborted: bool = False) -> StabilityVerdict:
    """Stable / unstable verdict of one post-impact response (criterion in module doc)."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    if t.shape != x.shape or t.ndim != 1:
        raise AnalysisError('classify_response: t and x must be 1-D of equal length')
    nan = float('nan')
    if aborted:
        return StabilityVerdict(UNSTABLE, 'aborted', nan, nan)
    after = t >= t_impact
    if not np.all(np.isfinite(x[after])) or np.any(np.abs(x[after]) > criterion.limit):
        return StabilityVerdict(UNSTABLE, 'diverged', nan, nan)
    rms = window_rms(t, x, t_impact, criterion)
    if len(rms) < criterion.min_windows:
        raise AnalysisError(f'classify_response: {len(rms)} windows after the impact, need '
                            f'{criterion.min_windows}; record at least '
                            f'{criterion.skip + criterion.min_windows * criterion.window:.3g} s')
    floor = criterion.noise_floor
    ratio = float(max(rms[-1], floor) / max(rms[0], floor))
    if np.all(rms[-criterion.settle_windows:] < floor):
        return StabilityVerdict(STABLE, 'settled', nan, ratio, tuple(rms))
    above = rms >= floor
    idx = np.nonzero(above)[0]
    tk = (np.arange(len(rms)) + 0.5) * criterion.window
    if len(idx) < 3:
        # fewer than three active windows, yet not at rest at the end: intermittent
        # bursts, i.e. persistent.
        return StabilityVerdict(UNSTABLE, 'persistent', nan, ratio, tuple(rms))
    slope = float(np.polyfit(tk[idx], np.log(rms[idx]), 1)[0])
    if slope < -criterion.min_decay_rate:
        return StabilityVerdict(STABLE, 'decaying', slope, ratio, tuple(rms))
    reason = 'growing' if slope > criterion.min_decay_rate else 'persistent'
    return StabilityVerdict(UNSTABLE, reason, slope, ratio, tuple(rms))


def combine_environments(verdicts: Sequence[StabilityVerdict]) -> StabilityVerdict:
    """A grid point is stable only if every coupled environment was stable."""
    if not verdicts:
        raise AnalysisError('combine_environments: no trials')
    for v in verdicts:
        if not v.stable:
            return v
    return max(verdicts, key=lambda v: (v.decay_rate if not math.isnan(v.decay_rate) else -math.inf))


# -- boundaries ----------------------------------------------------------------------

@dataclass(frozen=True)
class Boundary:
    x: float
    lower: float | None           # experimental lower bound on y (None: not observed)
    upper: float | None           # experimental upper bound on y
    lower_resolution: float | None
    upper_resolution: float | None


def extract_boundaries(x_values: Sequence[float], y_values: Sequence[float],
                       stable: np.ndarray) -> list[Boundary]:
    """Per x column, the y midpoints of the outermost unstable->stable transitions.

    ``stable[i, j]`` is the verdict at x_values[i], y_values[j] (y ascending). The lower
    boundary is between the first stable y and the unstable value below it; the upper
    between the last stable y and the unstable value above it. Columns with no stable
    point or no transition on a side give None on that side.
    """
    x = np.asarray(x_values, float)
    y = np.asarray(y_values, float)
    s = np.asarray(stable, bool)
    if s.shape != (len(x), len(y)):
        raise AnalysisError(f'extract_boundaries: verdict grid {s.shape} != ({len(x)}, {len(y)})')
    if np.any(np.diff(y) <= 0):
        raise AnalysisError('extract_boundaries: y values must increase strictly')
    out = []
    for i, xi in enumerate(x):
        idx = np.nonzero(s[i])[0]
        if len(idx) == 0:
            out.append(Boundary(float(xi), None, None, None, None))
            continue
        lo, hi = idx[0], idx[-1]
        lower = lres = upper = ures = None
        if lo > 0:
            lower, lres = 0.5 * (y[lo - 1] + y[lo]), float(y[lo] - y[lo - 1])
        if hi < len(y) - 1:
            upper, ures = 0.5 * (y[hi] + y[hi + 1]), float(y[hi + 1] - y[hi])
        out.append(Boundary(float(xi), None if lower is None else float(lower),
                            None if upper is None else float(upper), lres, ures))
    return out


@dataclass(frozen=True)
class BoundaryError:
    side: str
    x: tuple[float, ...]
    experimental: tuple[float, ...]
    theoretical: tuple[float, ...]
    error_pct: tuple[float, ...]
    resolution_pct: tuple[float, ...]   # half the grid spacing, relative to theory

    @property
    def abs_error(self) -> tuple[float, ...]:
        """|y_exp - y_theory| in the units of y: the figure to read where the bound is
        near zero and the percentage is ill-conditioned."""
        return tuple(abs(e - t) for e, t in zip(self.experimental, self.theoretical))

    @property
    def mean_error_pct(self) -> float:
        return float(np.mean(self.error_pct)) if self.error_pct else float('nan')

    @property
    def within_resolution(self) -> int:
        """Columns whose boundary is within half a grid step of the theory."""
        return sum(1 for e, r in zip(self.error_pct, self.resolution_pct) if e <= r + 1e-12)

    def as_dict(self) -> dict:
        return {'side': self.side, 'x': list(self.x), 'experimental': list(self.experimental),
                'theoretical': list(self.theoretical), 'error_pct': list(self.error_pct),
                'resolution_pct': list(self.resolution_pct),
                'abs_error': list(self.abs_error),
                'within_resolution': self.within_resolution,
                'mean_error_pct': None if not self.error_pct else self.mean_error_pct}


def boundary_error(boundaries: Sequence[Boundary],
                   theory: Callable[[float], tuple[float | None, float | None]],
                   side: str = 'upper') -> BoundaryError:
    """Average boundary error in percent against the analysis bound (ch. 8.2).

    ``theory(x)`` returns (lower, upper) of the theoretical passive range at x (None or
    +-inf where unbounded). Columns where either value is missing are skipped.
    """
    if side not in ('lower', 'upper'):
        raise AnalysisError("boundary_error: side is 'lower' or 'upper'")
    xs, ex, th, err, res = [], [], [], [], []
    for b in boundaries:
        exp = getattr(b, side)
        bound = theory(b.x)[0 if side == 'lower' else 1]
        if exp is None or bound is None or not math.isfinite(bound) or bound == 0:
            continue
        r = getattr(b, side + '_resolution')
        xs.append(b.x)
        ex.append(exp)
        th.append(float(bound))
        err.append(100.0 * abs(exp - bound) / abs(bound))
        res.append(100.0 * 0.5 * r / abs(bound))
    return BoundaryError(side, tuple(xs), tuple(ex), tuple(th), tuple(err), tuple(res))
