"""Experiment definitions (YAML under config/experiments/) and their validation.

An experiment file is checked completely before anything moves: unknown keys, missing
values, wrong types, impossible grids (empty, non-increasing, non-physical values such
as a negative inertia environment, frequencies above Nyquist, a parameter the shared
model does not know, a grid point the parameter model rejects) raise
``ExperimentSpecError`` naming the file and the key path.

One idea, one file: the experiment file's schema, as the spec types it is read into and
the checks of each section (the length is the schema's: one parser per ``kind``).

Schema (``kind`` selects the section that must be present)::

    name: fig4_6_kvir_eta           # [a-z0-9_]+, names the run folder
    kind: coupled_stability | excitation | system_id
    description: text               # optional
    thesis: "Fig. 4.6"              # optional, the figure this reproduces
    params_file: config/x.yaml      # optional ROS 2 params file (base values)
    system: {flat.name: value}      # overrides of SystemConfig names (section 4)
    backend: ros | batch            # optional (coupled_stability), default ros

    coupled_stability:
      x: AXIS                       # swept parameter (columns of the map)
      y: AXIS                       # parameter whose passive range is bounded
      series: {parameter: name, values: [..]}   # optional: one map per value
      environments: {type: inertia | spring, values: [..]}  # most destabilising
      impact: {torque: Nm, duration: s}          # applied at the end effector
      settle: s                     # before the impact
      record: s                     # after the impact
      criterion: {window:, skip:, noise_floor:, min_decay_rate:, ...}  # optional
      bound_side: upper | lower | both           # which boundary to score
      search: {tolerance:, family: [..], min_decay_rate:, record:, window:,
               rate_hz: {upper: Hz}, rate_window: {upper: s}, thesis_error_pct:,
               thesis_note:}
                                    # optional: the boundary search (sea_experiments.runs.boundary)

    excitation:
      signal: chirp | stepped_sine
      amplitude: rad                # of th_e (ideal motion source)
      omega_start, omega_end, duration, method: logarithmic|linear   # chirp
      omegas: [..], periods: n, settle_periods: n                     # stepped sine
      settle_time: s                # start-up transient discarded
      cycles_per_window: n          # chirp windows
      cases: [{label:, system: {..}}]   # one Bode curve per case (optional)

    system_id:
      static_stiffness: {torques: [..]}          # locked actuator, applied torques
      closed_loop: {f_start_hz:, f_end_hz:, duration:, amplitude:}  # velocity chirp
      output_params: path           # params YAML written for the other nodes

AXIS = {parameter: flat.name, values: [..]} or {parameter:, start:, stop:, num:}
(linear) optionally with ``spacing: log``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from sea_vsic_ros.config import ConfigError, SystemConfig
from sea_vsic_ros.params_yaml import load_params_yaml, safe_load_strict

from .analysis.fitting import AnalysisError
from .analysis.stability import StabilityCriterion


class ExperimentSpecError(ValueError):
    """An experiment file that cannot be run as written."""


KINDS = ('coupled_stability', 'excitation', 'system_id')
TOP_KEYS = {'name', 'kind', 'description', 'thesis', 'params_file', 'system', 'backend',
            'notes', *KINDS}


class _Checker:
    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, msg: str):
        raise ExperimentSpecError(f'{self.source}: {path}: {msg}')

    def mapping(self, path, value, allowed, required=()):
        if not isinstance(value, Mapping):
            self.fail(path, f'expected a mapping, got {type(value).__name__}')
        unknown = sorted(set(value) - set(allowed))
        if unknown:
            self.fail(path, f'unknown key(s) {unknown}; allowed: {sorted(allowed)}')
        missing = [k for k in required if k not in value or value[k] is None]
        if missing:
            self.fail(path, f'missing value(s) for {missing}')
        return value

    def number(self, path, value, *, positive=False, nonneg=False, integer=False):
        if value is None:
            self.fail(path, 'missing value')
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, f'expected a number, got {value!r}')
        v = float(value)
        if not math.isfinite(v):
            self.fail(path, f'must be finite, got {v}')
        if positive and v <= 0:
            self.fail(path, f'must be > 0, got {v:g}')
        if nonneg and v < 0:
            self.fail(path, f'must be >= 0, got {v:g}')
        if integer and v != int(v):
            self.fail(path, f'must be an integer, got {v:g}')
        return int(v) if integer else v

    def choice(self, path, value, choices):
        if value not in choices:
            self.fail(path, f'expected one of {list(choices)}, got {value!r}')
        return value

    def numbers(self, path, value, *, increasing=False, positive=False, nonneg=False,
                min_len=1):
        if not isinstance(value, (list, tuple)):
            self.fail(path, f'expected a list of numbers, got {value!r}')
        if len(value) < min_len:
            self.fail(path, f'needs at least {min_len} value(s), got {len(value)}')
        out = [self.number(f'{path}[{i}]', v, positive=positive, nonneg=nonneg)
               for i, v in enumerate(value)]
        if increasing and any(b <= a for a, b in zip(out, out[1:])):
            self.fail(path, f'values must increase strictly, got {out}')
        return out


@dataclass(frozen=True)
class Axis:
    parameter: str
    values: tuple[float, ...]


@dataclass(frozen=True)
class CoupledStabilitySpec:
    x: Axis
    y: Axis
    series: Axis | None
    environment_type: str            # 'inertia' or 'spring'
    environment_values: tuple[float, ...]
    impact_torque: float
    impact_duration: float
    settle: float
    record: float
    criterion: dict
    bound_side: str
    search: 'SearchSpec' = field(default_factory=lambda: SearchSpec())


@dataclass(frozen=True)
class SearchSpec:
    """Boundary search of ``sea_experiments.runs.boundary`` (defaults there)."""
    tolerance: float = 0.005                 # bracket width / |y_b| at the end
    family: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0)    # environment factors
    min_decay_rate: float = 0.005            # 1/s, the search criterion's threshold
    record: float | None = None              # s after the impact (default: record)
    window: float | None = None              # s, criterion window (default: the map's)
    rate_hz: Mapping[str, float] = field(default_factory=dict)   # side -> loop rate
    # side -> criterion window (s) of that side's columns at rate_hz (their record is
    # skip + 2 min_windows windows): a bound probed at w* ~ 1e3 rad/s needs no 2 s windows,
    # and a 1 MHz loop cannot afford them
    rate_window: Mapping[str, float] = field(default_factory=dict)
    thesis_error_pct: float | None = None    # the thesis's reported error, same figure
    thesis_note: str = ''                    # where that number is / what it covers


@dataclass(frozen=True)
class ExcitationCase:
    label: str
    system: dict


@dataclass(frozen=True)
class ExcitationSpec:
    signal: str
    amplitude: float
    omega_start: float | None = None
    omega_end: float | None = None
    duration: float | None = None
    method: str = 'logarithmic'
    omegas: tuple[float, ...] = ()
    periods: float = 6.0
    settle_periods: float = 2.0
    settle_time: float = 1.0
    cycles_per_window: float = 2.0
    cases: tuple[ExcitationCase, ...] = ()


@dataclass(frozen=True)
class SystemIdSpec:
    torques: tuple[float, ...]
    f_start_hz: float
    f_end_hz: float
    duration: float
    amplitude: float
    output_params: str | None


@dataclass(frozen=True)
class ExperimentSpec:
    name: str
    kind: str
    source: str
    system: dict                       # flat overrides (after params_file)
    base_config: SystemConfig          # params_file + system, validated
    description: str = ''
    thesis: str = ''
    backend: str = 'ros'
    coupled_stability: CoupledStabilitySpec | None = None
    excitation: ExcitationSpec | None = None
    system_id: SystemIdSpec | None = None
    notes: tuple[str, ...] = field(default=())

    def grid_configs(self):
        """Yield (series value, x, y, SystemConfig) for every coupled-stability grid point."""
        cs = self.coupled_stability
        series_vals = cs.series.values if cs.series else (None,)
        for s in series_vals:
            base = self.base_config
            if cs.series:
                base = base.with_values(**{cs.series.parameter: s})
            for xv in cs.x.values:
                for yv in cs.y.values:
                    yield s, xv, yv, base.with_values(**{cs.x.parameter: xv, cs.y.parameter: yv})


def _axis(ck: _Checker, path: str, raw, known: set[str]) -> Axis:
    ck.mapping(path, raw, {'parameter', 'values', 'start', 'stop', 'num', 'spacing'},
               required=('parameter',))
    p = raw['parameter']
    if p not in known:
        ck.fail(f'{path}.parameter', f'{p!r} is not a parameter of the shared model '
                f'(sea_vsic_ros.config); known: {sorted(known)}')
    if 'values' in raw:
        extra = {'start', 'stop', 'num', 'spacing'} & set(raw)
        if extra:
            ck.fail(path, f'give either values or start/stop/num, not both ({sorted(extra)})')
        vals = ck.numbers(f'{path}.values', raw['values'], increasing=True)
    else:
        for k in ('start', 'stop', 'num'):
            if k not in raw or raw[k] is None:
                ck.fail(path, f'missing value for {k!r} (or give values: [...])')
        start = ck.number(f'{path}.start', raw['start'])
        stop = ck.number(f'{path}.stop', raw['stop'])
        num = ck.number(f'{path}.num', raw['num'], integer=True)
        if num < 1:
            ck.fail(f'{path}.num', f'must be >= 1, got {num}')
        if num > 1 and stop <= start:
            ck.fail(path, f'impossible grid: stop ({stop:g}) must exceed start ({start:g})')
        spacing = ck.choice(f'{path}.spacing', raw.get('spacing', 'linear'), ('linear', 'log'))
        if spacing == 'log':
            if start <= 0:
                ck.fail(f'{path}.start', 'log spacing needs start > 0')
            vals = list(np.geomspace(start, stop, num))
        else:
            vals = list(np.linspace(start, stop, num))
    return Axis(p, tuple(float(v) for v in vals))


def parse_experiment(doc: Any, source: str = '<experiment>', *,
                     root: str | Path | None = None) -> ExperimentSpec:
    """Validate a loaded YAML document into an ExperimentSpec (raises ExperimentSpecError)."""
    ck = _Checker(source)
    ck.mapping('(top level)', doc, TOP_KEYS, required=('name', 'kind'))
    name = doc['name']
    if not isinstance(name, str) or not re.fullmatch(r'[a-z0-9_]+', name):
        ck.fail('name', f'must match [a-z0-9_]+, got {name!r}')
    kind = ck.choice('kind', doc['kind'], KINDS)
    for other in KINDS:
        if other != kind and other in doc:
            ck.fail(other, f'section does not belong to kind {kind!r}')
    if kind not in doc or doc[kind] is None:
        ck.fail(kind, 'missing section for this kind')

    known = set(SystemConfig.parameter_names())
    flat: dict[str, Any] = {}
    if doc.get('params_file') is not None:
        pf = Path(doc['params_file'])
        if not pf.is_absolute() and root is not None:
            pf = Path(root) / pf
        try:
            flat.update(load_params_yaml(pf))
        except ConfigError as exc:
            ck.fail('params_file', str(exc))
    system = doc.get('system') or {}
    ck.mapping('system', system, known)
    flat.update(system)
    try:
        base = SystemConfig.from_flat(flat)
    except ConfigError as exc:
        ck.fail('system', str(exc))
    backend = ck.choice('backend', doc.get('backend', 'ros'), ('ros', 'batch'))
    notes = doc.get('notes') or []
    if isinstance(notes, str):
        notes = [notes]
    kwargs: dict[str, Any] = dict(name=name, kind=kind, source=source, system=dict(system),
                                  base_config=base, description=str(doc.get('description', '')),
                                  thesis=str(doc.get('thesis', '')), backend=backend,
                                  notes=tuple(str(n) for n in notes))
    rate = base.loop.rate_hz
    body = doc[kind]
    if kind == 'coupled_stability':
        kwargs['coupled_stability'] = _coupled(ck, body, known)
    elif kind == 'excitation':
        kwargs['excitation'] = _excitation(ck, body, known, rate)
    else:
        kwargs['system_id'] = _system_id(ck, body, rate)
    spec = ExperimentSpec(**kwargs)
    _check_points(ck, spec)
    return spec


def _coupled(ck, body, known) -> CoupledStabilitySpec:
    p = 'coupled_stability'
    ck.mapping(p, body, {'x', 'y', 'series', 'environments', 'impact', 'settle', 'record',
                         'criterion', 'bound_side', 'search'},
               required=('x', 'y', 'environments', 'impact', 'record'))
    x = _axis(ck, f'{p}.x', body['x'], known)
    y = _axis(ck, f'{p}.y', body['y'], known)
    if x.parameter == y.parameter:
        ck.fail(p, 'x and y sweep the same parameter')
    series = None
    if body.get('series') is not None:
        series = _axis(ck, f'{p}.series', body['series'], known)
        if series.parameter in (x.parameter, y.parameter):
            ck.fail(f'{p}.series', 'series parameter repeats an axis')
    if len(y.values) < 2:
        ck.fail(f'{p}.y', 'a boundary needs at least 2 values along y')
    env = ck.mapping(f'{p}.environments', body['environments'], {'type', 'values'},
                     required=('type', 'values'))
    etype = ck.choice(f'{p}.environments.type', env['type'], ('inertia', 'spring'))
    evals = ck.numbers(f'{p}.environments.values', env['values'], positive=True)
    imp = ck.mapping(f'{p}.impact', body['impact'], {'torque', 'duration'},
                     required=('torque', 'duration'))
    torque = ck.number(f'{p}.impact.torque', imp['torque'])
    if torque == 0:
        ck.fail(f'{p}.impact.torque', 'an impact of 0 Nm excites nothing')
    dur = ck.number(f'{p}.impact.duration', imp['duration'], positive=True)
    settle = ck.number(f'{p}.settle', body.get('settle', 0.2), nonneg=True)
    record = ck.number(f'{p}.record', body['record'], positive=True)
    crit = body.get('criterion') or {}
    allowed = set(StabilityCriterion.__dataclass_fields__)
    ck.mapping(f'{p}.criterion', crit, allowed)
    try:
        c = StabilityCriterion(**{k: (float(v) if k not in ('settle_windows', 'min_windows')
                                      else int(v)) for k, v in crit.items()})
    except (AnalysisError, TypeError, ValueError) as exc:
        ck.fail(f'{p}.criterion', str(exc))
    need = c.skip + c.min_windows * c.window
    if record < need:
        ck.fail(f'{p}.record', f'{record:g} s is shorter than the criterion needs '
                f'(skip + min_windows * window = {need:g} s)')
    side = ck.choice(f'{p}.bound_side', body.get('bound_side', 'upper'),
                     ('upper', 'lower', 'both'))
    return CoupledStabilitySpec(x, y, series, etype, tuple(evals), torque, dur, settle, record,
                                dict(crit), side, _search(ck, body.get('search') or {}, c, side))


def _search(ck, body, crit, side) -> 'SearchSpec':
    p = 'coupled_stability.search'
    ck.mapping(p, body, {'tolerance', 'family', 'min_decay_rate', 'record', 'window',
                         'rate_hz', 'rate_window', 'thesis_error_pct', 'thesis_note'})
    kw: dict[str, Any] = {}
    if body.get('thesis_error_pct') is not None:
        kw['thesis_error_pct'] = ck.number(f'{p}.thesis_error_pct', body['thesis_error_pct'],
                                           nonneg=True)
    if 'thesis_note' in body:
        if not isinstance(body['thesis_note'], str):
            ck.fail(f'{p}.thesis_note', 'expected text')
        kw['thesis_note'] = body['thesis_note']
    if 'tolerance' in body:
        kw['tolerance'] = ck.number(f'{p}.tolerance', body['tolerance'], positive=True)
        if kw['tolerance'] >= 0.2:
            ck.fail(f'{p}.tolerance', 'a relative bracket width, < 0.2')
    if 'family' in body:
        kw['family'] = tuple(ck.numbers(f'{p}.family', body['family'], positive=True))
    if 'min_decay_rate' in body:
        kw['min_decay_rate'] = ck.number(f'{p}.min_decay_rate', body['min_decay_rate'],
                                         positive=True)
    if 'window' in body:
        kw['window'] = ck.number(f'{p}.window', body['window'], positive=True)
    if 'record' in body or 'window' in body:
        kw['record'] = ck.number(f'{p}.record', body.get('record'), positive=True)
        need = crit.skip + crit.min_windows * kw.get('window', crit.window)
        if kw['record'] < need:
            ck.fail(f'{p}.record', f'{kw["record"]:g} s is shorter than the criterion needs '
                    f'({need:g} s)')
    if 'rate_hz' in body:
        sides = ('upper', 'lower') if side == 'both' else (side,)
        rates = ck.mapping(f'{p}.rate_hz', body['rate_hz'], set(sides))
        kw['rate_hz'] = {k: ck.number(f'{p}.rate_hz.{k}', v, positive=True)
                         for k, v in rates.items()}
    if 'rate_window' in body:
        wins = ck.mapping(f'{p}.rate_window', body['rate_window'],
                          set(kw.get('rate_hz', {})))
        kw['rate_window'] = {k: ck.number(f'{p}.rate_window.{k}', v, positive=True)
                             for k, v in wins.items()}
    return SearchSpec(**kw)


def _excitation(ck, body, known, rate) -> ExcitationSpec:
    p = 'excitation'
    ck.mapping(p, body, {'signal', 'amplitude', 'omega_start', 'omega_end', 'duration',
                         'method', 'omegas', 'periods', 'settle_periods', 'settle_time',
                         'cycles_per_window', 'cases'}, required=('signal', 'amplitude'))
    sig = ck.choice(f'{p}.signal', body['signal'], ('chirp', 'stepped_sine'))
    amp = ck.number(f'{p}.amplitude', body['amplitude'], positive=True)
    nyquist = math.pi * rate
    kw: dict[str, Any] = dict(signal=sig, amplitude=amp)
    for k in ('settle_time', 'cycles_per_window', 'periods', 'settle_periods'):
        if k in body:
            kw[k] = ck.number(f'{p}.{k}', body[k], nonneg=(k == 'settle_time'),
                              positive=(k != 'settle_time'))
    if sig == 'chirp':
        for k in ('omega_start', 'omega_end', 'duration'):
            if body.get(k) is None:
                ck.fail(p, f'missing value for {k!r} (chirp)')
        w0 = ck.number(f'{p}.omega_start', body['omega_start'], positive=True)
        w1 = ck.number(f'{p}.omega_end', body['omega_end'], positive=True)
        if w1 <= w0:
            ck.fail(p, f'omega_end ({w1:g}) must exceed omega_start ({w0:g})')
        if w1 >= nyquist:
            ck.fail(f'{p}.omega_end', f'{w1:g} rad/s is above Nyquist ({nyquist:g} rad/s)')
        T = ck.number(f'{p}.duration', body['duration'], positive=True)
        method = ck.choice(f'{p}.method', body.get('method', 'logarithmic'),
                           ('logarithmic', 'linear'))
        if 'omegas' in body:
            ck.fail(f'{p}.omegas', 'belongs to signal: stepped_sine')
        kw.update(omega_start=w0, omega_end=w1, duration=T, method=method)
        if kw.get('settle_time', 1.0) >= T:
            ck.fail(f'{p}.settle_time', 'discards the whole chirp')
    else:
        if body.get('omegas') is None:
            ck.fail(p, "missing value for 'omegas' (stepped_sine)")
        ws = ck.numbers(f'{p}.omegas', body['omegas'], increasing=True, positive=True)
        if ws[-1] >= nyquist:
            ck.fail(f'{p}.omegas', f'{ws[-1]:g} rad/s is above Nyquist ({nyquist:g} rad/s)')
        for k in ('omega_start', 'omega_end', 'duration', 'method'):
            if k in body:
                ck.fail(f'{p}.{k}', 'belongs to signal: chirp')
        kw['omegas'] = tuple(ws)
        if kw.get('periods', 6.0) <= kw.get('settle_periods', 2.0) + 1:
            ck.fail(f'{p}.periods', 'must exceed settle_periods by at least one period')
    cases = []
    for i, c in enumerate(body.get('cases') or []):
        ck.mapping(f'{p}.cases[{i}]', c, {'label', 'system'}, required=('label',))
        ck.mapping(f'{p}.cases[{i}].system', c.get('system') or {}, known)
        cases.append(ExcitationCase(str(c['label']), dict(c.get('system') or {})))
    kw['cases'] = tuple(cases)
    return ExcitationSpec(**kw)


def _system_id(ck, body, rate) -> SystemIdSpec:
    p = 'system_id'
    ck.mapping(p, body, {'static_stiffness', 'closed_loop', 'output_params'},
               required=('static_stiffness', 'closed_loop'))
    st = ck.mapping(f'{p}.static_stiffness', body['static_stiffness'], {'torques'},
                    required=('torques',))
    torques = ck.numbers(f'{p}.static_stiffness.torques', st['torques'], min_len=3)
    if len(set(torques)) < 2:
        ck.fail(f'{p}.static_stiffness.torques', 'need at least two different torques')
    cl = ck.mapping(f'{p}.closed_loop', body['closed_loop'],
                    {'f_start_hz', 'f_end_hz', 'duration', 'amplitude'},
                    required=('f_start_hz', 'f_end_hz', 'duration', 'amplitude'))
    f0 = ck.number(f'{p}.closed_loop.f_start_hz', cl['f_start_hz'], positive=True)
    f1 = ck.number(f'{p}.closed_loop.f_end_hz', cl['f_end_hz'], positive=True)
    if f1 <= f0:
        ck.fail(f'{p}.closed_loop', 'f_end_hz must exceed f_start_hz')
    if f1 >= rate / 2:
        ck.fail(f'{p}.closed_loop.f_end_hz', f'{f1:g} Hz is above Nyquist ({rate / 2:g} Hz)')
    return SystemIdSpec(tuple(torques), f0, f1,
                        ck.number(f'{p}.closed_loop.duration', cl['duration'], positive=True),
                        ck.number(f'{p}.closed_loop.amplitude', cl['amplitude'], positive=True),
                        body.get('output_params'))


def _check_points(ck: _Checker, spec: ExperimentSpec):
    """Every configuration the experiment will command must pass the parameter model."""
    cs = spec.coupled_stability
    if cs is not None:
        for sv in (cs.series.values if cs.series else (None,)):
            for xv in cs.x.values:
                for yv in cs.y.values:
                    point = {cs.x.parameter: xv, cs.y.parameter: yv}
                    if cs.series:
                        point[cs.series.parameter] = sv
                    try:
                        spec.base_config.with_values(**point)
                    except ConfigError as exc:
                        ck.fail('coupled_stability', f'impossible grid point {point}: {exc}')
    if spec.excitation is not None:
        for i, c in enumerate(spec.excitation.cases):
            try:
                spec.base_config.with_values(**c.system)
            except ConfigError as exc:
                ck.fail(f'excitation.cases[{i}]', f'impossible case {c.label!r}: {exc}')


def load_experiment(path, *, root: str | Path | None = None) -> ExperimentSpec:
    """Read and validate one experiment YAML file."""
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise ExperimentSpecError(f'{path}: {exc.strerror}') from exc
    try:
        doc = safe_load_strict(text)
    except yaml.YAMLError as exc:
        raise ExperimentSpecError(f'{path}: not valid YAML: {exc}') from exc
    return parse_experiment(doc, str(path), root=root)
