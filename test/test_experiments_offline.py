"""Experiments on the ROS-free simulators: Bode fidelity, coupled-stability boundary,
system identification, and the bad-input path of the console scripts."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from sea_experiments.runs import excitation as X
from sea_experiments.cli import DEMO_MAP
from sea_experiments.runs.coupled import run_batch
from sea_experiments.experiment_spec import load_experiment, parse_experiment

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_chirp_bode_matches_analysis_pedal_spring_and_irp():
    """Brake-pedal P-P spring and IR-P spring: |Z| within 3 %, phase within 3 deg of the
    analysis library's sampled-loop Z1(jw) (the loop the 1 kHz simulator runs)."""
    doc = {'name': 'bode', 'kind': 'excitation',
           'system': {'environment.type': 'spring', 'environment.stiffness': 100.0},
           'excitation': {'signal': 'chirp', 'amplitude': 0.02, 'omega_start': 3.0,
                          'omega_end': 15.5, 'duration': 8.0, 'settle_time': 1.0,
                          'cycles_per_window': 2, 'cases': [
                              {'label': 'P-P', 'system': {'torque_controller.type': 'p'}},
                              {'label': 'IR-P', 'system': {
                                  'torque_controller.type': 'ir', 'torque_controller.ki': 10.0,
                                  'torque_controller.cutoff': 100.0,
                                  'velocity_filter.cutoff': 100.0,
                                  'environment.stiffness': 220.0}}]}}
    spec = parse_experiment(doc, 'test')
    for case in spec.excitation.cases:
        cfg = spec.base_config.with_values(**case.system)
        r = X.analyse(case.label, X.simulate_offline(spec.excitation, cfg), spec.excitation, cfg)
        assert len(r.omega) >= 3
        assert r.error_sampled.max_magnitude_error_pct < 3.0, case.label
        assert r.error_sampled.max_abs_phase_error_deg < 3.0, case.label
        assert r.quality.min() > 0.99
        # the two cases render different impedances: a swapped model would fail
        other = spec.base_config.with_values(**spec.excitation.cases[0].system) \
            if case.label == 'IR-P' else spec.base_config.with_values(
                **spec.excitation.cases[1].system)
        from sea_vsic_ros.analysis import sampled_impedance_freqresp
        from sea_experiments.analysis.fitting import bode_error
        wrong = bode_error(r.measured, sampled_impedance_freqresp(other, r.omega, 1e-3, 0))
        assert wrong.mean_magnitude_error_pct > 10


def test_batch_spring_map_boundary_within_5_percent_of_theory():
    spec = parse_experiment(DEMO_MAP, 'demo')
    (r,) = run_batch(spec)
    err = r.errors['continuous_upper']
    assert len(err['error_pct']) == 2            # both columns have a boundary
    assert err['mean_error_pct'] < 5.0
    # the boundary moves with Pt as the theory says (lower Pt, higher Kref bound)
    assert err['theoretical'][0] > err['theoretical'][1]
    assert err['experimental'][0] >= err['experimental'][1]


def test_batch_map_verdicts_per_environment_are_recorded():
    spec = parse_experiment(DEMO_MAP, 'demo')
    (r,) = run_batch(spec)
    assert len(r.per_environment) == 2
    # a point is stable only if stable with every environment
    combined = np.array([[v == 'stable' for v in row] for row in r.per_environment[0]]) & \
        np.array([[v == 'stable' for v in row] for row in r.per_environment[1]])
    assert np.array_equal(combined, r.stable)


def test_system_id_recovers_the_simulated_plant():
    from dataclasses import replace
    from sea_experiments.runs.system_identification import identify
    spec = load_experiment(ROOT / 'config/experiments/ch8_1_system_id.yaml')
    sid = replace(spec.system_id, duration=10.0, f_start_hz=0.2)
    ident = identify(sid, spec.base_config)
    assert ident['stiffness'] == pytest.approx(252.0, rel=0.01)
    assert ident['inertia'] == pytest.approx(0.00052, rel=0.03)
    assert ident['damping'] == pytest.approx(0.0111, rel=0.03)
    assert ident['stiffness_r2'] > 0.99 and ident['closed_loop_r2'] > 0.95


@pytest.mark.parametrize('exe, mutate, message', [
    ('coupled_stability', lambda d: d['coupled_stability'].update(impakt=1), 'unknown key'),
    ('coupled_stability', lambda d: d['coupled_stability']['y'].update(start=300.0, stop=1.0),
     'impossible grid'),
    ('chirp_excitation', lambda d: d['excitation'].pop('omega_end'), 'omega_end'),
])
def test_bad_experiment_file_fails_before_anything_moves(tmp_path, exe, mutate, message):
    src = {'coupled_stability': 'fig4_6_leadlag_kvir_eta.yaml',
           'chirp_excitation': 'fig4_7_leadlag_chirp.yaml'}[exe]
    doc = yaml.safe_load((ROOT / 'config/experiments' / src).read_text())
    mutate(doc)
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(doc))
    out = tmp_path / 'runs'
    p = subprocess.run([sys.executable, '-c', f'import sys; from sea_experiments.cli import '
                        f'{exe}_main as m; sys.exit(m())', str(bad), '--out', str(out)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert message in p.stderr
    assert not out.exists()                      # no run folder, no node started


def test_batch_mass_damper_map_finds_both_bounds_of_the_theory():
    """Fig. 8.3 set-up: the lower Mref bound within 5 % (thesis ch. 8.2 reports 8.9 % on
    the pedal) and the upper bound, which is near Mref = 0 where a percentage means
    nothing, within one grid step in most columns."""
    spec = load_experiment(ROOT / 'config/experiments/fig8_3_mass_damper.yaml', root=ROOT)
    (r,) = run_batch(spec)
    lo, hi = r.errors['continuous_lower'], r.errors['continuous_upper']
    step = spec.coupled_stability.y.values[1] - spec.coupled_stability.y.values[0]
    assert len(lo['error_pct']) == len(spec.coupled_stability.x.values)
    assert lo['mean_error_pct'] < 5.0, lo
    assert len(hi['abs_error']) >= 4
    assert max(hi['abs_error']) <= step + 1e-9, hi
    # the passive range narrows as Bref grows, in the simulation as in the theory
    assert lo['experimental'][-1] > lo['experimental'][0]
    assert hi['experimental'][-1] < hi['experimental'][0]


def test_coupled_report_shows_the_observed_energy_of_its_least_and_most_stable_points(tmp_path):
    """Issue 14: the coupled-stability report carries the run-time monitor's energy
    trace; the growing point generates energy at the port (E < 0), the decaying one
    does not, and a recorded trial (ROS backend) is observed as recorded."""
    from sea_experiments.runs import coupled
    from sea_experiments import report
    from sea_experiments.cli import run_coupled
    spec = parse_experiment(DEMO_MAP, 'demo')
    folder, _ = run_coupled(spec, tmp_path, 'batch', {}, lambda m: None)
    png = folder / 'energy_map_0.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 5000
    assert '![energy_map_0](energy_map_0.png)' in (folder / 'report.md').read_text()

    (r,) = run_batch(spec)
    traces = coupled.energy_traces(spec, r)
    assert sorted((tr['i'], tr['y']) for tr in traces) == [(0, 250.0), (0, 280.0),
                                                           (1, 250.0), (1, 280.0)]
    cs = spec.coupled_stability
    for tr in traces:
        assert len(tr['energy']) == round(cs.record / 1e-3) and np.all(np.isfinite(tr['energy']))
        e0 = tr['energy'].max()                  # what the impact put in
        assert e0 > 1e-3
        if tr['verdict'] == 'stable':
            assert tr['energy'].min() > -0.01 * e0, tr
        else:                      # the port gives back more than the impact put in
            assert tr['energy'].min() < -0.1 * e0, tr
    # recorded traces (ROS backend) are observed as recorded, not re-simulated
    t = np.arange(100) * 1e-3
    th_e = 0.01 * np.sin(20 * t)
    r.traces = {(i, j): (e, t, 100.0 * th_e, th_e) for i, j, e in coupled.representative_points(r)}
    for tr in coupled.energy_traces(spec, r):
        assert np.array_equal(tr['energy'], report.energy_trace(100.0 * th_e, th_e))
