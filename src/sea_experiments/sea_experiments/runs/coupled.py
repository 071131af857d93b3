"""Coupled-stability maps (thesis ch. 3.3 Figs. 3.7/3.8, 4.5.2 Fig. 4.6, 8.2 Figs. 8.1-8.4).

For every grid point the rendering is coupled to each of the most destabilising
environments of the spec (inertias for spring/damper rendering, springs for mass
rendering), the pedal receives an impact and the post-impact spring torque tau_s is
classified by ``stability.classify_response`` (growth/persistence of oscillation
energy over windows). A point is stable only if it is stable with every environment.
The map's boundary is compared with the analysis library's passive range of the y
parameter at each x (``passive_range``; continuous model, and the sampled model at
the loop rate when requested), as the average boundary error of ch. 8.2.

Backends: ``batch`` runs all points of one environment at once on
``sea_plant_sim.model.BatchSimulator`` (fresh state per point); ``ros`` drives the
node suite (``runs.suite``): gains through SetParameters with the guard in ``warn``
mode, the environment through the simulator's ``coupling.*`` parameters (a restart per
environment, as changing what is bolted to a pedal is), the impact through
``plant/impact``; after an unstable point the suite is restarted so the next point
starts from rest.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from sea_plant_sim.model import BatchSimulator, Inertia, Spring
from sea_vsic_ros.analysis import NoPassiveValue, layout_delay, passive_range
from sea_vsic_ros.config import SystemConfig

from ..analysis.stability import (StabilityCriterion, StabilityVerdict, boundary_error,
                                  classify_response, combine_environments,
                                  extract_boundaries)
from ..experiment_spec import ExperimentSpec
from ..report import energy_trace
from .batch_sim import simulate
from .errors import ExperimentAborted

WARM_UP = 0.5          # s of sim time after a (re)start before the first trial
EXTERNAL_SUITE = ('reference_generator', 'vsic_controller')   # the plant is somebody else's
CONTROLLER_PREFIXES = ('torque_controller.', 'motion_controller.', 'velocity_filter.')
REFERENCE_PREFIXES = ('environment.',)


def criterion_of(spec: ExperimentSpec) -> StabilityCriterion:
    crit = spec.coupled_stability.criterion
    return StabilityCriterion(**{k: (int(v) if k in ('settle_windows', 'min_windows')
                                     else float(v)) for k, v in crit.items()})


def environments_of(spec: ExperimentSpec):
    cs = spec.coupled_stability
    make = Inertia if cs.environment_type == 'inertia' else Spring
    return [make(float(v)) for v in cs.environment_values]


@dataclass
class MapResult:
    series_value: float | None
    x_values: list
    y_values: list
    verdicts: list                      # [i][j] StabilityVerdict (combined over environments)
    per_environment: list = field(default_factory=list)   # [e][i][j] verdict strings
    theory_lo: list = field(default_factory=list)
    theory_hi: list = field(default_factory=list)
    theory_sampled_lo: list = field(default_factory=list)
    theory_sampled_hi: list = field(default_factory=list)
    errors: dict = field(default_factory=dict)
    seconds: float = 0.0
    # recorded post-impact (t, tau_s, th_e) of the representative points (ROS backend),
    # {(i, j): (env index, t, tau_s, th_e)}; the batch backend re-simulates them instead
    traces: dict = field(default_factory=dict)

    @property
    def stable(self) -> np.ndarray:
        return np.array([[v.stable for v in row] for row in self.verdicts], bool)

    def as_dict(self) -> dict:
        return {'series_value': self.series_value, 'x': self.x_values, 'y': self.y_values,
                'stable': self.stable.tolist(),
                'verdicts': [[v.as_dict() for v in row] for row in self.verdicts],
                'per_environment': self.per_environment,
                'theory_continuous': {'lower': self.theory_lo, 'upper': self.theory_hi},
                'theory_sampled': {'lower': self.theory_sampled_lo,
                                   'upper': self.theory_sampled_hi},
                'boundary_errors': self.errors, 'seconds': self.seconds}


def _series_base(spec: ExperimentSpec, s) -> SystemConfig:
    cs = spec.coupled_stability
    base = spec.base_config
    return base.with_values(**{cs.series.parameter: s}) if cs.series else base


def guarded_base(spec: ExperimentSpec, s) -> SystemConfig:
    """The base set of series value ``s`` as the map's suites run it.

    The map probes past the passive boundary on purpose: the guard only warns, and
    judges the continuous model, whose refusal reasons take milliseconds; the sampled
    one at the inertias' dissipation (0) admits none of these sets, and the range search
    of each of its reasons scans the whole grid (seconds per point). The report carries
    the sampled shortage next to the margin all the same (report.guard_summary)."""
    return _series_base(spec, s).with_values(passivity_guard='warn',
                                             passivity_model='continuous')


def theory(spec: ExperimentSpec, base: SystemConfig, sampled: bool = False):
    """(lo, hi) lists of the passive range of y at every x (None = unbounded/none)."""
    cs = spec.coupled_stability
    y_mid = float(np.median(cs.y.values))
    lo, hi = [], []
    for x in cs.x.values:
        cfg = base.with_values(**{cs.x.parameter: x, cs.y.parameter: y_mid})
        try:
            # the sampled theory at the delay of the loop the map simulates (the batch
            # simulator stands for the simulator's layouts)
            a, b = passive_range(cfg, cs.y.parameter,
                                 model='sampled' if sampled else 'continuous',
                                 delay_samples=layout_delay('composed'))
        except NoPassiveValue:
            a = b = math.nan
        lo.append(a)
        hi.append(b)
    return lo, hi


def score(result: MapResult, spec: ExperimentSpec):
    cs = spec.coupled_stability
    bounds = extract_boundaries(cs.x.values, cs.y.values, result.stable)
    sides = ('lower', 'upper') if cs.bound_side == 'both' else (cs.bound_side,)
    out = {}
    for label, lo, hi in (('continuous', result.theory_lo, result.theory_hi),
                          ('sampled', result.theory_sampled_lo, result.theory_sampled_hi)):
        if not lo:
            continue
        table = dict(zip(cs.x.values, zip(lo, hi)))

        def th(x, table=table):
            a, b = table[x]
            return (None if a is None or (isinstance(a, float) and math.isnan(a)) else a,
                    None if b is None or (isinstance(b, float) and math.isnan(b)) else b)
        for side in sides:
            out[f'{label}_{side}'] = boundary_error(bounds, th, side).as_dict()
    result.errors = out
    return bounds


def run_batch(spec: ExperimentSpec, *, progress=None, sampled_theory: bool = False,
              options=None) -> list[MapResult]:
    """The whole map on the batch simulator (one BatchSimulator per environment)."""
    cs = spec.coupled_stability
    crit = criterion_of(spec)
    envs = environments_of(spec)
    results = []
    for s in (cs.series.values if cs.series else (None,)):
        t_start = time.monotonic()
        base = _series_base(spec, s)
        cfgs = [base.with_values(**{cs.x.parameter: x, cs.y.parameter: y})
                for x in cs.x.values for y in cs.y.values]
        nx, ny = len(cs.x.values), len(cs.y.values)
        per_env_verdicts = []
        for e_i, env in enumerate(envs):
            per_env_verdicts.append(simulate(cfgs, [env] * len(cfgs), cs, crit, options))
            if progress:
                progress(f'series {s} environment {e_i + 1}/{len(envs)} done')
        verdicts = [[combine_environments([pv[i * ny + j] for pv in per_env_verdicts])
                     for j in range(ny)] for i in range(nx)]
        res = MapResult(s, list(cs.x.values), list(cs.y.values), verdicts,
                        [[[pv[i * ny + j].verdict for j in range(ny)] for i in range(nx)]
                         for pv in per_env_verdicts])
        res.theory_lo, res.theory_hi = theory(spec, base)
        if sampled_theory:
            res.theory_sampled_lo, res.theory_sampled_hi = theory(spec, base, sampled=True)
        score(res, spec)
        res.seconds = time.monotonic() - t_start
        results.append(res)
    return results


def _split(values: dict):
    ctl = {k: v for k, v in values.items() if k.startswith(CONTROLLER_PREFIXES)}
    ref = {k: v for k, v in values.items() if k.startswith(REFERENCE_PREFIXES)}
    other = {k: v for k, v in values.items() if k not in ctl and k not in ref}
    return ctl, ref, other


def _safe_state_seen(tau_m: np.ndarray, run: int = 20) -> bool:
    """The plant ended the trial applying exactly zero torque for the last ``run``
    samples: its latched safe state (which persists until plant/enable)."""
    tail = np.asarray(tau_m)[-run:]
    return len(tail) == run and bool(np.all(tail == 0.0))


def _set_point(suite, point: dict, log):
    ctl, ref, other = _split(point)
    if other:
        raise ValueError(f'{sorted(other)} cannot change at run time (restart needed)')
    for node, vals in (('vsic_controller', ctl), ('reference_generator', ref)):
        if vals:
            res = suite.probe.set_parameters(node, vals)
            bad = [r for r in res if not r[1]]
            if bad:
                log(f'  {node} rejected {bad}')
            # read back: the trial must run with the values it is filed under
            for _ in range(50):
                got = suite.probe.get_parameters(node, list(vals))
                if all(got[k] == v for k, v in vals.items()):
                    break
                time.sleep(0.02)
            else:
                raise RuntimeError(f'{node} reports {got} after SetParameters {vals}')


def _trial(suite, cs, crit, external: bool = False, keep: list | None = None
           ) -> StabilityVerdict:
    """Settle, impact (plant/impact, or the operator's strike on hardware without it),
    record, classify; ``keep`` receives (t - t_impact, tau_s, th_e) of the trial."""
    t_set = suite.probe.sim_time()
    suite.wait_sim_time(t_set + cs.settle)
    if not external or suite.probe.has_impact_service():
        t_imp = suite.probe.impact()
    else:
        # lazy: the ROS backend (bringup, rclpy) loads only for a run on the node suite
        from .operator import hardware_step
        if not hardware_step(f'strike the pedal once (about {cs.impact_torque:g} Nm for '
                             f'{cs.impact_duration:g} s) right after confirming'):
            suite.abort('the plant has no plant/impact service and no operator is there to '
                        'strike the pedal')
        t_imp = suite.probe.sim_time()
    suite.wait_sim_time(t_imp + cs.record)
    a = suite.probe.arrays(t_imp, t_imp + cs.record)
    if keep is not None:
        keep[:] = [a['t'] - t_imp, a['tau_s'], a['th_e']]
    return classify_response(a['t'], a['tau_s'], t_imp, crit,
                             aborted=_safe_state_seen(a['tau_m']))


ENVIRONMENT_UNITS = {'inertia': 'kg m^2', 'spring': 'Nm/rad'}


def _couple_external(cs, ev) -> None:
    """On a plant that is not the simulator the environment is bolted on by a person."""
    # lazy: the ROS backend (bringup, rclpy) loads only for a run on the node suite
    from .operator import operator_step
    what = (f'couple the {cs.environment_type} of {ev:g} '
            f'{ENVIRONMENT_UNITS[cs.environment_type]} to the pedal')
    operator_step(what, f'coupled stability on an external plant needs an operator to '
                        f'{what}; nothing was moved')


def run_ros(spec: ExperimentSpec, run_dir, env: dict, *, progress=None,
            sampled_theory: bool = False, record_bag: bool = True,
            plant: str = 'sim', parallel: int = 1) -> list[MapResult]:
    """The map over ROS against the node suite (see module doc).

    ``plant='external'``: the plant (EtherCAT bridge, or a simulator somebody else
    started) is already running; only the controller and the reference generator are
    brought up. The operator couples each environment, enables the drive after every
    (re)start and, where the plant has no ``plant/impact`` service, strikes the pedal
    (``runs.operator.hardware_step``); without an operator the run stops before anything
    moves (``ExperimentSkipped``).

    ``parallel`` > 1 (the simulator only): up to that many environments at once, each on
    a suite of its own in its own namespace (``/sea_env<i>``): the environments of a map
    are independent series of trials, and a lockstep suite's verdicts do not depend on
    the wall time it gets. One pedal has one environment at a time: an external plant
    always runs them one after another, in the suite's namespace.
    """
    # lazy: the ROS backend (bringup, rclpy) loads only for a run on the node suite
    from concurrent.futures import ThreadPoolExecutor
    from .operator import enable_drive
    from .params_file import write_params_file
    from .suite import Suite
    if plant not in ('sim', 'external'):
        raise ValueError(f"plant is 'sim' or 'external', not {plant!r}")
    if int(parallel) < 1:
        raise ValueError(f'parallel is at least 1, not {parallel!r}')
    external = plant == 'external'
    cs = spec.coupled_stability
    crit = criterion_of(spec)
    results = []
    log = progress or (lambda m: None)
    workers = 1 if external else min(int(parallel), len(cs.environment_values))
    stop = threading.Event()

    def sweep(s_i, base, e_i, ev, namespace):
        """Every grid point of the map with environment ``ev``: (verdicts, kept)."""
        nx, ny = len(cs.x.values), len(cs.y.values)
        coupling = ({'coupling.type': 'inertia', 'coupling.mass': float(ev)}
                    if cs.environment_type == 'inertia' else
                    {'coupling.type': 'spring', 'coupling.stiffness': float(ev)})
        plant_params = None if external else dict(
            coupling, **{'impact.torque': cs.impact_torque,
                         'impact.duration': cs.impact_duration,
                         'lockstep.timeout': 20.0,    # a loaded machine
                         # start stepping only when controller, reference
                         # generator, probe (and recorder) all listen
                         'lockstep.wait_subscribers': 4 if record_bag else 3})
        if external:
            _couple_external(cs, ev)
        verdicts = [[None] * ny for _ in range(nx)]
        kept = {}
        suite = None
        n_start = 0
        try:
            for i, x in enumerate(cs.x.values):
                for j, y in enumerate(cs.y.values):
                    if stop.is_set():
                        raise ExperimentAborted('stopped: another environment of the map '
                                                'failed, or the run was interrupted')
                    point = {cs.x.parameter: x, cs.y.parameter: y}
                    kept[i, j] = []
                    for attempt in range(2):
                        if suite is None:
                            n_start += 1
                            cfg0 = base.with_values(**point)
                            tag = f's{s_i}_e{e_i}_{n_start}'
                            pf = write_params_file(run_dir / 'params' / f'{tag}.yaml', cfg0,
                                                   plant_sim=plant_params)
                            suite = Suite(pf, run_dir / 'logs' / tag, env,
                                          bag_path=(run_dir / 'bags' / tag) if record_bag
                                          else None, namespace=namespace,
                                          nodes=EXTERNAL_SUITE if external else None).start()
                            if external:
                                enable_drive(suite, 'controller starts commanding torque')
                            t0 = suite.wait_first_state()
                            suite.wait_sim_time(t0 + WARM_UP)
                        else:
                            _set_point(suite, point, log)
                        v = _trial(suite, cs, crit, external, kept[i, j])
                        if not v.stable:        # restart from rest for the next point
                            suite.close()
                            suite = None
                        if v.reason != 'aborted':
                            break
                        # the plant went to its safe state (latched): that can be the
                        # instability (deflection limit) or a stalled loop; retry once
                        # from a fresh start before calling it unstable
                        log('  plant safe state during the trial; retrying from rest')
                    verdicts[i][j] = v
                    log(f'  env {cs.environment_type} {ev:g}: {cs.x.parameter}={x:g} '
                        f'{cs.y.parameter}={y:g} -> {v.verdict} ({v.reason}, decay rate '
                        f'{v.decay_rate:.3g} 1/s)')
        finally:
            if suite is not None:
                suite.close()
        return verdicts, kept

    for s_i, s in enumerate(cs.series.values if cs.series else (None,)):
        t_start = time.monotonic()
        base = guarded_base(spec, s)
        nx, ny = len(cs.x.values), len(cs.y.values)
        envs = list(enumerate(cs.environment_values))
        if workers == 1:
            swept = [sweep(s_i, base, e_i, ev, '/sea') for e_i, ev in envs]
        else:
            with ThreadPoolExecutor(max_workers=workers,
                                    thread_name_prefix='coupled-env') as pool:
                futures = [pool.submit(sweep, s_i, base, e_i, ev, f'/sea_env{e_i}')
                           for e_i, ev in envs]
                try:
                    swept = [f.result() for f in futures]     # the first failure raises
                except BaseException:
                    # the other environments stop after their trial in progress (their
                    # suites close on the way out) instead of running the map to its end
                    stop.set()
                    raise
        per_env = [v for v, _ in swept]
        per_env_kept = [k for _, k in swept]
        verdicts = [[combine_environments([pe[i][j] for pe in per_env]) for j in range(ny)]
                    for i in range(nx)]
        res = MapResult(s, list(cs.x.values), list(cs.y.values), verdicts,
                        [[[pe[i][j].verdict for j in range(ny)] for i in range(nx)]
                         for pe in per_env])
        for i, j, e in representative_points(res):
            if per_env_kept[e].get((i, j)):
                res.traces[i, j] = (e, *per_env_kept[e][i, j])
        res.theory_lo, res.theory_hi = theory(spec, _series_base(spec, s))
        if sampled_theory:
            res.theory_sampled_lo, res.theory_sampled_hi = theory(spec, _series_base(spec, s),
                                                                  sampled=True)
        score(res, spec)
        res.seconds = time.monotonic() - t_start
        results.append(res)
    return results


# -- the observed energy of representative trials (run-time monitor) --------------------

def _instability(v: StabilityVerdict) -> tuple:
    """Sort key, larger = less stable: unstable before stable, then the fitted decay
    rate (diverged/aborted = +inf, settled = -inf, unfitted persistent = 0)."""
    if v.reason in ('diverged', 'aborted'):
        rate = math.inf
    elif math.isnan(v.decay_rate):
        rate = -math.inf if v.stable else 0.0
    else:
        rate = v.decay_rate
    return (not v.stable, rate)


def representative_points(result: MapResult) -> list[tuple[int, int, int]]:
    """(i, j, environment index) of the least and the most stable point of every
    column x_i of the map; the environment is the first one that gave the point its
    combined verdict (the destabilising one for an unstable point)."""
    out = []
    for i, row in enumerate(result.verdicts):
        order = sorted(range(len(row)), key=lambda j: _instability(row[j]))
        for j in dict.fromkeys((order[-1], order[0])):
            verdict = row[j].verdict
            envs = [e for e, pe in enumerate(result.per_environment) if pe[i][j] == verdict]
            out.append((i, j, envs[0] if envs else 0))
    return out


def energy_traces(spec: ExperimentSpec, result: MapResult, options=None) -> list[dict]:
    """The run-time monitor's observed energy at the human port (``report.energy_trace``,
    i.e. ``core.energy_observer.EnergyObserver``) after the impact, for the representative
    points of the map: the recorded trials of the ROS backend, or (batch backend) the
    same trial re-simulated on ``BatchSimulator`` (fresh state, settle, impact, record).
    [{i, j, x, y, environment, verdict, t, energy}]."""
    cs = spec.coupled_stability
    points = representative_points(result)
    missing = [p for p in points if (p[0], p[1]) not in result.traces]
    recorded = dict(result.traces)
    if missing:
        envs = environments_of(spec)
        base = _series_base(spec, result.series_value)
        sim = BatchSimulator([base.with_values(**{cs.x.parameter: result.x_values[i],
                                                   cs.y.parameter: result.y_values[j]})
                              for i, j, _ in missing], options,
                             environments=[envs[e] for _, _, e in missing])
        sim.run(int(round(cs.settle / sim.Ts)), record=())
        sim.impact(cs.impact_torque, cs.impact_duration)
        n_rec = int(round(cs.record / sim.Ts))
        rec = sim.run(n_rec, record=('tau_s', 'th_e'))
        for p, (i, j, e) in enumerate(missing):
            recorded[i, j] = (e, np.arange(n_rec) * sim.Ts, rec['tau_s'][p], rec['th_e'][p])
    out = []
    for i, j, _ in points:
        e, t, tau_s, th_e = recorded[i, j]
        v = result.verdicts[i][j]
        out.append({'i': i, 'j': j, 'x': result.x_values[i], 'y': result.y_values[j],
                    'environment': f'{cs.environment_type} {cs.environment_values[e]:g} '
                                   f'{ENVIRONMENT_UNITS[cs.environment_type]}',
                    'verdict': v.verdict,
                    'reason': v.reason, 't': np.asarray(t, float),
                    'energy': energy_trace(tau_s, th_e)})
    return out
