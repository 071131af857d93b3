"""Console scripts: coupled_stability, chirp_excitation, system_id, sea_vsic_demo.

    coupled_stability config/experiments/fig4_6_leadlag_kvir_eta.yaml [--backend batch|ros]
    chirp_excitation  config/experiments/fig4_7_leadlag_chirp.yaml    [--backend ros|batch]
    system_id         config/experiments/ch8_1_system_id.yaml
    sea_vsic_demo                                   # the main job, no arguments

Each writes one folder under ``--out`` (default runs/): bag(s), summary.json, PNG plots,
report.md. The experiment file is validated completely before anything starts.
``--plant external`` runs against a plant that is not the simulator (e.g. the EtherCAT
bridge, started by the operator): only the controller and the reference generator are
brought up, and the steps only a person can do are prompted or skipped with a message.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from sea_vsic_ros.formatting import format_number

from .experiment_spec import ExperimentSpecError, load_experiment


class Progress:
    def __init__(self):
        self.t0 = time.monotonic()

    def __call__(self, msg: str):
        print(f'[{time.monotonic() - self.t0:6.1f} s] {msg}', flush=True)


def _repo_root() -> Path:
    return Path(os.environ.get('SEA_VSIC_ROOT', Path.cwd()))


def _load(path: str, kind: str):
    try:
        spec = load_experiment(path, root=_repo_root())
    except ExperimentSpecError as exc:
        print(f'error: {exc}', file=sys.stderr)
        raise SystemExit(2)
    if spec.kind != kind:
        print(f'error: {path} is a {spec.kind!r} experiment, this command runs {kind!r}',
              file=sys.stderr)
        raise SystemExit(2)
    return spec


def _env(domain):
    # lazy: each command loads only what it runs (the ROS backend, matplotlib)
    from .runs.domains import suite_env
    return suite_env(domain)


# -- coupled stability ------------------------------------------------------------------

def run_coupled(spec, out_root, backend, env, progress, sampled_theory=False, folder=None,
                plant='sim', search_on=True, ros_check=0, parallel=1):
    # lazy: each command loads only what it runs (the ROS backend, matplotlib)
    from .runs import coupled
    from . import report
    if backend == 'batch' and plant != 'sim':
        raise SystemExit('error: --backend batch is the simulator; --plant external needs '
                         '--backend ros')
    folder = folder or report.run_folder(out_root, spec.name)
    progress(f'coupled stability {spec.name} ({backend} backend, plant {plant}) -> {folder}')
    if backend == 'batch':
        results = coupled.run_batch(spec, progress=progress, sampled_theory=sampled_theory)
    else:
        results = coupled.run_ros(spec, folder, env, progress=progress,
                                  sampled_theory=sampled_theory, plant=plant,
                                  parallel=parallel)
    cs = spec.coupled_stability
    images, lines = [], []
    for i, r in enumerate(results):
        bounds = coupled.score(r, spec)
        title = f'{spec.name} {spec.thesis} ({backend})' + (
            f'\n{cs.series.parameter} = {r.series_value:g}' if cs.series else '')
        hi = [math.nan if v is None else v for v in r.theory_hi]
        lo = [math.nan if v is None else v for v in r.theory_lo]
        images.append(report.plot_stability_map(folder, cs.x.parameter, cs.y.parameter,
                                                r.x_values, r.y_values, r.stable,
                                                r.x_values, lo, hi, title, i, bounds))
        images.append(report.plot_map_energy(      # the run-time monitor's view
            folder, coupled.energy_traces(spec, r), cs.x.parameter, cs.y.parameter,
            f'{title}: observed energy at the human port after the impact',
            f'energy_map_{i}.png'))
        for key, e in r.errors.items():
            mean = format_number(e['mean_error_pct'], '.2f')
            resolution = format_number(max(e['resolution_pct']) if e['resolution_pct'] else None,
                                       '.2f')
            abs_error = format_number(np.mean(e['abs_error']) if e['abs_error'] else None, '.4f')
            lines.append(f'- {"series " + format(r.series_value, "g") + ", " if cs.series else ""}'
                         f'{key}: average boundary error {mean} % over '
                         f'{len(e["error_pct"])} column(s) (grid resolution +-'
                         f'{resolution} %; '
                         f'mean abs error {abs_error}'
                         f' in {cs.y.parameter}, {e["within_resolution"]}/{len(e["error_pct"])} '
                         f'within half a grid step)')
    # the base set of each map as its suites' guard judges it (the grid moves x and y)
    guards = [report.guard_summary(coupled.guarded_base(spec, r.series_value),
                                   report.GUARD_LAYOUT[backend]) for r in results]
    search, checks = None, []
    if backend == 'batch' and search_on:
        # lazy: each command loads only what it runs (the ROS backend, matplotlib)
        from .runs import boundary, boundary_ros
        progress('boundary search (batch simulator)')
        search = boundary.run_search(spec, progress=progress)
        lines += report.search_lines(search, spec)
        if ros_check:
            picked = [c for c in search.columns if c.label == 'designed' and c.found is not None
                      and c.cfg.loop.rate_hz == spec.base_config.loop.rate_hz][:ros_check]
            checks = boundary_ros.ros_check(spec, picked, folder, env, progress=progress)
            lines += report.ros_check_lines(checks)
    summary = {'experiment': spec.name, 'kind': spec.kind, 'thesis': spec.thesis,
               'backend': backend, 'source': spec.source, 'system': spec.base_config.to_flat(),
               'environments': {'type': cs.environment_type,
                                'values': list(cs.environment_values)},
               'criterion': coupled.criterion_of(spec).__dict__,
               'maps': [dict(r.as_dict(), guard=g) for r, g in zip(results, guards)],
               'search': None if search is None else search.as_dict(), 'ros_check': checks}
    bags = sorted(p.name for p in (folder / 'bags').glob('*')) if (folder / 'bags').exists() else []
    report.write_summary(folder, summary)
    report.write_markdown(folder, f'Coupled stability: {spec.name}', [
        ('Set-up', f'{spec.description}\n\nThesis: {spec.thesis}. Backend: {backend}. '
                   f'Environments: {cs.environment_type} {list(cs.environment_values)}; '
                   f'impact {cs.impact_torque:g} Nm for {cs.impact_duration:g} s; '
                   f'record {cs.record:g} s.\n\nCriterion: oscillation energy of tau_s in '
                   f'windows after the impact; stable if it decays faster than '
                   f'{coupled.criterion_of(spec).min_decay_rate:g} 1/s (sea_experiments.analysis.stability).'),
        ('Guard', '\n'.join(report.guard_line(
            f'series {r.series_value:g}, base set of the file' if cs.series else
            'base set of the file', g)
            for r, g in zip(results, guards))),
        ('Boundary error vs the analysis library', '\n'.join(lines) or 'no boundary in the grid'),
        ('Boundaries by search', report.search_table(search, spec) if search else
         'not run (--no-search, or the ros backend)'),
        ('Files', 'summary.json (all verdicts, decay rates, bounds)' +
         (f'; bags: {", ".join(bags)}' if bags else '')),
        ('Notes', '\n'.join(f'- {n}' for n in spec.notes) or '-')], images)
    for ln in lines:
        progress(ln[2:])
    return folder, summary


def coupled_stability_main(argv=None):
    ap = argparse.ArgumentParser(prog='coupled_stability', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('experiment')
    ap.add_argument('--backend', choices=['ros', 'batch'])
    ap.add_argument('--out', default='runs')
    ap.add_argument('--domain', type=int)
    ap.add_argument('--no-search', action='store_true',
                    help='batch backend: the grid map only, no boundary search')
    ap.add_argument('--ros-check', type=int, default=0, metavar='N',
                    help='batch backend: confirm the first N searched boundaries over ROS '
                         '(two trials each, 2 %% inside and outside)')
    ap.add_argument('--sampled-theory', action='store_true',
                    help='also compare with the sampled-loop passive range (slower)')
    ap.add_argument('--plant', choices=['sim', 'external'], default='sim',
                    help='external: the plant (e.g. ethercat_bridge) is already running; '
                         'an operator couples the environments, enables the drive and '
                         'strikes the pedal where there is no plant/impact service')
    ap.add_argument('--parallel', type=int, default=1, metavar='N',
                    help='ros backend, simulated plant: up to N environments at once, each '
                         'on a suite of its own (namespace /sea_env<i>); default 1')
    a = ap.parse_args(argv)
    if a.parallel < 1:
        ap.error(f'--parallel is at least 1, not {a.parallel}')
    spec = _load(a.experiment, 'coupled_stability')
    # lazy: each command loads only what it runs (the ROS backend, matplotlib)
    from .runs.errors import ExperimentSkipped
    backend = a.backend or spec.backend
    if a.plant != 'sim' and a.backend is None:
        backend = 'ros'
    try:
        folder, _ = run_coupled(spec, a.out, backend, _env(a.domain), Progress(),
                                a.sampled_theory, plant=a.plant,
                                search_on=not a.no_search, ros_check=a.ros_check,
                                parallel=a.parallel)
    except ExperimentSkipped as exc:
        print(f'skipped: {exc}', file=sys.stderr)
        return 3
    print(f'report: {folder / "report.md"}')
    return 0


# -- excitation ---------------------------------------------------------------------------

def run_excitation(spec, out_root, backend, env, progress, folder=None, plant='sim'):
    # lazy: each command loads only what it runs (the ROS backend, matplotlib)
    from .runs import excitation as X
    from . import report
    from .runs.operator import enable_drive, operator_step
    from .runs.params_file import write_params_file
    from .runs.suite import Suite
    folder = folder or report.run_folder(out_root, spec.name)
    ex = spec.excitation
    cases = ex.cases or ()
    todo = [(c.label, spec.base_config.with_values(**c.system)) for c in cases] or \
        [('base', spec.base_config)]
    progress(f'excitation {spec.name}: {ex.signal} {len(todo)} case(s), '
             f'{X.duration(ex):.1f} s each ({backend}) -> {folder}')
    results, guards, bag_summaries, energy_images = [], [], {}, []
    warm = closing = None
    for label, cfg in todo:
        slug = report._slug(label)
        if backend == 'batch':
            data = X.simulate_offline(ex, cfg)
        else:
            plant_params = X.excitation_parameters(ex) if plant == 'sim' else None
            pf = write_params_file(folder / 'params' / f'{slug}.yaml', cfg,
                                   plant_sim=plant_params)
            nodes = None if plant == 'sim' else ('vsic_controller', 'reference_generator')
            if warm is None:
                # matplotlib loads while this process only waits for the suite: from its
                # bring-up on (a second core mostly idle then) rather than from its loop,
                # whose bag writer needs that core and holds a lockstep loop back
                warm = report.warm_up()
            suite = Suite(pf, folder / 'logs' / slug, env, bag_path=folder / 'bags' / slug,
                          nodes=nodes).start()
            try:
                t0 = 0.0
                if plant != 'sim':
                    operator_step('couple the pedal to the external motion source; the drive '
                                  'is enabled next', 'excitation needs an external motion '
                                  'source on hardware; nothing was moved')
                    enable_drive(suite, 'controller starts commanding torque')
                    operator_step(f'start the {ex.signal} on the motion source '
                                  f'({X.duration(ex):.1f} s) as you confirm: its time zero is '
                                  f'the next plant/state',
                                  'excitation needs the motion source started')
                    t0 = suite.wait_first_state()   # the plant's own clock (wall time)
                T = X.duration(ex)
                last = [0.0]

                def tick(t, T=T, label=label):
                    if t - last[0] >= 5.0:
                        last[0] = t
                        progress(f'  {label}: sim time {t:5.1f} / {T:.1f} s')
                suite.wait_sim_time(t0 + T, timeout=None,
                                    progress=lambda t: tick(t - t0))   # stalls abort
                # the suite shuts down while its data are read, analysed and plotted
                data, closing = suite.final_arrays(t0, t0 + T)
                data['t'] = data['t'] - t0
            except BaseException:
                suite.close()
                raise
        try:
            r = X.analyse(label, data, ex, cfg)
            results.append(r)
            guards.append(report.guard_summary(cfg, report.GUARD_LAYOUT[backend]))
            energy = report.energy_trace(data['tau_s'], data['th_e'])
            if warm is not None:
                warm.join()
            energy_images.append(report.plot_energy(     # the run-time monitor's view
                folder, data['t'], energy,
                title=f'{spec.name} {label}: observed energy at the human port',
                name=f'energy_{slug}.png'))
        finally:
            if closing is not None:     # before the next case's suite, of the same names
                closing, suite = None, closing.join()
                bag_summaries[label] = suite.bag_summary
        e = r.error_sampled
        progress(f'  {label}: {len(r.omega)} points, |Z| error mean {e.mean_magnitude_error_pct:.2f} % '
                 f'max {e.max_magnitude_error_pct:.2f} %, phase error max '
                 f'{e.max_abs_phase_error_deg:.2f} deg, min R^2 {r.quality.min():.4f}, '
                 f'NRMSE {r.nrmse_pct:.1f} %')
    images = [report.plot_bode(folder, r, spec.name) for r in results] + energy_images
    summary = {'experiment': spec.name, 'kind': spec.kind, 'thesis': spec.thesis,
               'backend': backend, 'source': spec.source, 'system': spec.base_config.to_flat(),
               'excitation': ex.__dict__ | {'cases': [c.__dict__ for c in cases]},
               'results': [dict(r.as_dict(), guard=g) for r, g in zip(results, guards)],
               'bags': bag_summaries}
    report.write_summary(folder, summary)
    table = ['| case | points | mean abs(Z) error % | max abs(Z) error % | max phase error deg | '
             'min R^2 | NRMSE % |', '|---|---|---|---|---|---|---|']
    for r in results:
        e = r.error_sampled
        table.append(f'| {r.label} | {len(r.omega)} | {e.mean_magnitude_error_pct:.2f} | '
                     f'{e.max_magnitude_error_pct:.2f} | {e.max_abs_phase_error_deg:.2f} | '
                     f'{r.quality.min():.4f} | {r.nrmse_pct:.1f} |')
    bag_lines = [f'- {k}: received {v.get("received")}, written {v.get("written")}, '
                 f'dropped {v.get("dropped")}, missing (sent but not received) '
                 f'{v.get("missing")}' for k, v in bag_summaries.items() if v]
    report.write_markdown(folder, f'Excitation: {spec.name}', [
        ('Set-up', f'{spec.description}\n\nThesis: {spec.thesis}. {ex.signal}, amplitude '
                   f'{ex.amplitude:g} rad, backend {backend}. Z(jw) = tau_s / w_e by '
                   f'least-squares sine fits of tau_s and th_e per window; the model is the '
                   f'analysis library\'s sampled-loop Z1(jw) at {spec.base_config.loop.rate_hz:g} Hz '
                   f'(the continuous Z(jw) is in summary.json).'),
        ('Results', '\n'.join(table)),
        ('Guard', '\n'.join(report.guard_line(r.label, g) for r, g in zip(results, guards))),
        ('Bags', '\n'.join(bag_lines) or '-'),
        ('Notes', '\n'.join(f'- {n}' for n in spec.notes) or '-')], images)
    return folder, summary


def chirp_excitation_main(argv=None):
    ap = argparse.ArgumentParser(prog='chirp_excitation')
    ap.add_argument('experiment')
    ap.add_argument('--backend', choices=['ros', 'batch'], default='ros')
    ap.add_argument('--plant', choices=['sim', 'external'], default='sim')
    ap.add_argument('--out', default='runs')
    ap.add_argument('--domain', type=int)
    a = ap.parse_args(argv)
    spec = _load(a.experiment, 'excitation')
    if a.plant != 'sim' and a.backend != 'ros':
        print('error: --plant external needs --backend ros', file=sys.stderr)
        return 2
    # lazy: each command loads only what it runs (the ROS backend, matplotlib)
    from .runs.errors import ExperimentSkipped
    try:
        folder, _ = run_excitation(spec, a.out, a.backend, _env(a.domain), Progress(),
                                   plant=a.plant)
    except ExperimentSkipped as exc:
        print(f'skipped: {exc}', file=sys.stderr)
        return 3
    print(f'report: {folder / "report.md"}')
    return 0


# -- system identification -------------------------------------------------------------------

def system_id_main(argv=None):
    ap = argparse.ArgumentParser(prog='system_id', description='Static stiffness and '
                                 'closed-loop J, B (thesis ch. 8.1); writes a params YAML.')
    ap.add_argument('experiment')
    ap.add_argument('--backend', choices=['ros', 'batch'], default='ros',
                    help='ros: plant_sim alone, the experiment answering its states; '
                         'batch: the ROS-free PlantSimulator')
    ap.add_argument('--domain', type=int)
    ap.add_argument('--plant', choices=['sim', 'external'], default='sim')
    ap.add_argument('--out', default='runs')
    a = ap.parse_args(argv)
    spec = _load(a.experiment, 'system_id')
    # lazy: each command loads only what it runs (the ROS backend, matplotlib)
    from . import report
    from .runs.errors import ExperimentSkipped
    from .runs.system_identification import identify, write_identified_params
    progress = Progress()
    external = a.plant != 'sim'
    if external and a.backend != 'ros':
        print('error: --plant external needs --backend ros', file=sys.stderr)
        return 2
    folder = report.run_folder(a.out, spec.name)
    progress(f'system identification {spec.name} (plant {a.plant}) -> {folder}')
    bags = {}
    if a.backend == 'ros':
        # lazy: each command loads only what it runs (the ROS backend, matplotlib)
        from .runs.system_identification import closed_loop_chirp_ros, static_stiffness_ros
        env = _env(a.domain)
        try:
            progress('static stiffness (locked actuator, '
                     + ('torques hung by the operator)' if external else 'plant/impact torques)'))
            tau, defl, bags['static'] = static_stiffness_ros(
                spec.system_id, spec.base_config, folder, env, progress, external=external)
            progress(f'closed-loop velocity chirp {spec.system_id.f_start_hz:g}-'
                     f'{spec.system_id.f_end_hz:g} Hz, {spec.system_id.duration:g} s')
            t, w_ref, w_m, bags['chirp'] = closed_loop_chirp_ros(
                spec.system_id, spec.base_config, folder, env, progress, external=external)
        except ExperimentSkipped as exc:
            print(f'skipped: {exc}', file=sys.stderr)
            return 3
        ident = identify(spec.system_id, spec.base_config, static=(tau, defl),
                         chirp=(t, w_ref, w_m))
    else:
        ident = identify(spec.system_id, spec.base_config)
    name = spec.system_id.output_params or 'identified_params.yaml'
    out = write_identified_params(folder / Path(name).name, ident, spec.base_config)
    report.write_summary(folder, {'experiment': spec.name, 'backend': a.backend,
                                  'identified': ident, 'params_file': str(out), 'bags': bags})
    t = ident['truth']
    report.write_markdown(folder, f'System identification: {spec.name}', [
        ('Results', f'- K = {ident["stiffness"]:.2f} Nm/rad (R^2 {ident["stiffness_r2"]:.4f}; '
                    f'{"params-file" if external else "simulated"} plant {t["stiffness"]:g})\n'
                    f'- J = {ident["inertia"]:.3e} kg m^2, B = {ident["damping"]:.4g} Nms/rad '
                    f'(closed-loop first-order fit R^2 {ident["closed_loop_r2"]:.4f}; '
                    f'{"params file" if external else "simulated"} '
                    f'{t["inertia"]:g}, {t["damping"]:g}), Pm = {ident["motion_kp"]:g}\n'
                    f'- params file: {out.name}')])
    progress(f'K = {ident["stiffness"]:.2f} Nm/rad (R^2 {ident["stiffness_r2"]:.4f}), '
             f'J = {ident["inertia"]:.3e} kg m^2, B = {ident["damping"]:.4g} Nms/rad '
             f'(R^2 {ident["closed_loop_r2"]:.4f}) -> {out}')
    return 0


# -- the main job -----------------------------------------------------------------------------

DEMO_CHIRP = {
    'name': 'demo_pedal_spring_chirp', 'kind': 'excitation', 'thesis': 'ch. 4.5 / 8.3',
    'description': 'Brake pedal (ch. 8.1 parameters), P-P VSIC rendering a 100 Nm/rad '
                   'spring, end effector on an ideal motion source, logarithmic chirp.',
    'system': {'torque_controller.type': 'p', 'torque_controller.kp': 10.0,
               'environment.type': 'spring', 'environment.stiffness': 100.0,
               # the brake pedal's declared dissipation (config/brake_pedal.yaml cites its
               # source): the guard judges the sampled loop against the foot it is for
               'passivity_dissipation': 0.1},
    'excitation': {'signal': 'chirp', 'amplitude': 0.02, 'omega_start': 1.5,
                   'omega_end': 15.5, 'duration': 25.0, 'method': 'logarithmic',
                   'settle_time': 2.0, 'cycles_per_window': 2},
    'notes': ['The thesis chirp starts at 0.1 rad/s; one period there is 63 s, so the demo '
              'starts at 1.5 rad/s to stay within its time budget '
              '(config/experiments/fig4_7_leadlag_chirp.yaml runs the full sweep).'],
}
DEMO_MAP = {
    'name': 'demo_pedal_spring_map', 'kind': 'coupled_stability', 'thesis': 'ch. 3.3 / 8.2',
    'description': 'Brake pedal P-P spring rendering: passive Kref range at two Pt gains, '
                   'coupled to inertias of 0.01 and 0.1 kg m^2, 2 Nm impact.',
    'system': {'torque_controller.type': 'p', 'environment.type': 'spring',
               'passivity_guard': 'warn'},
    'coupled_stability': {
        'x': {'parameter': 'torque_controller.kp', 'values': [5.0, 10.0]},
        'y': {'parameter': 'environment.stiffness', 'values': [250.0, 260.0, 270.0, 280.0]},
        'environments': {'type': 'inertia', 'values': [0.01, 0.1]},
        'impact': {'torque': 2.0, 'duration': 0.01}, 'settle': 0.1, 'record': 1.3},
}


def demo_main(argv=None):
    """The main job: simulated pedal + controller + reference generator, a chirp of
    brake-pedal spring rendering and a small coupled-stability map, one report folder."""
    ap = argparse.ArgumentParser(prog='sea_vsic_demo', description=demo_main.__doc__)
    ap.add_argument('--out', default='runs')
    ap.add_argument('--domain', type=int)
    a = ap.parse_args(argv)
    # lazy: each command loads only what it runs (the ROS backend, matplotlib)
    from . import report
    from .experiment_spec import parse_experiment
    progress = Progress()
    env = _env(a.domain)
    root = report.run_folder(a.out, 'sea_vsic_demo')
    progress(f'sea_vsic_demo -> {root}')
    chirp = parse_experiment(DEMO_CHIRP, 'sea_vsic_demo:chirp')
    cmap = parse_experiment(DEMO_MAP, 'sea_vsic_demo:map')
    (root / 'chirp').mkdir()
    (root / 'stability').mkdir()
    progress('1/2 chirp excitation over ROS (simulated pedal, lockstep 1 kHz)')
    _, s1 = run_excitation(chirp, root, 'ros', env, progress, folder=root / 'chirp')
    progress('2/2 coupled-stability map over ROS (SetParameters, guard warn, plant/impact)')
    # its two environments side by side, one suite each (one per core of this class)
    _, s2 = run_coupled(cmap, root, 'ros', env, progress, folder=root / 'stability',
                        parallel=min(2, os.cpu_count() or 1))
    r = s1['results'][0]
    errs = [m['boundary_errors'] for m in s2['maps']]
    lines = [f'- chirp: |Z| error mean {r["error_vs_sampled_model"]["mean_magnitude_error_pct"]:.2f} %,'
             f' max phase error {r["error_vs_sampled_model"]["max_abs_phase_error_deg"]:.2f} deg, '
             f'tracking NRMSE {r["torque_tracking_nrmse_pct"]:.1f} % (chirp/report.md)']
    for e in errs:
        for k, v in e.items():
            lines.append(f'- map {k}: average boundary error {format_number(v["mean_error_pct"], ".2f")} % '
                         f'(stability/report.md)')
    guard = r['guard']          # the chirp's set: the shipped pedal rendering
    lines.append(report.guard_line('chirp set', guard) + ' (chirp/report.md)')
    report.write_summary(root, {'chirp': s1, 'coupled_stability': s2, 'guard': guard,
                                'elapsed_s': time.monotonic() - progress.t0})
    report.write_markdown(root, 'sea_vsic demo', [
        ('What ran', 'plant_sim (brake pedal, lockstep 1 kHz) + vsic_controller + '
                     'reference_generator + bag_recorder, as processes; the experiments '
                     'talk to them only through topics, parameters and services.'),
        ('Figures', '\n'.join(lines))],
        [Path('chirp') / p.name for p in sorted((root / 'chirp').glob('*.png'))] +
        [Path('stability') / p.name for p in sorted((root / 'stability').glob('*.png'))])
    progress(f'done in {time.monotonic() - progress.t0:.0f} s: {root / "report.md"}')
    return 0


if __name__ == '__main__':  # pragma: no cover
    sys.exit(demo_main())
