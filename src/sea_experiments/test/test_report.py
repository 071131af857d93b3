"""Report folder: summary JSON, PNG plots, markdown."""

import json

import numpy as np

from sea_experiments import report
from sea_experiments.runs.excitation import ExcitationResult
from sea_experiments.analysis.fitting import bode_error
from sea_experiments.analysis.stability import extract_boundaries
from sea_vsic_ros.config import SystemConfig


def test_report_folder_contents(tmp_path):
    folder = report.run_folder(tmp_path, 'demo')
    assert folder.is_dir() and report.run_folder(tmp_path, 'demo') != folder
    cfg = SystemConfig().with_values(**{'environment.type': 'spring',
                                        'environment.stiffness': 100.0})
    from sea_vsic_ros.analysis import sampled_impedance_freqresp
    w = np.geomspace(1, 15, 6)
    z = sampled_impedance_freqresp(cfg, w, 1e-3, 0)
    r = ExcitationResult('P-P spring', w, z * 1.01, np.full(6, 0.999), z, z,
                         bode_error(z * 1.01, z), bode_error(z * 1.01, z), 2.0, cfg)
    bode = report.plot_bode(folder, r, 'test')
    x, y = [5.0, 10.0], [250.0, 260.0, 270.0]
    stable = np.array([[1, 1, 0], [1, 0, 0]], bool)
    smap = report.plot_stability_map(folder, 'Pt', 'Kref', x, y, stable, x, [0, 0], [275, 263],
                                     'map', 0, extract_boundaries(x, y, stable))
    summ = report.write_summary(folder, {'a': np.float64(1.5), 'b': [np.nan, 1], 'c': r.as_dict()})
    md = report.write_markdown(folder, 'T', [('Figures', '- x')], [bode, smap])
    for p in (bode, smap):
        assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and p.stat().st_size > 5000
    data = json.loads(summ.read_text())
    assert data['a'] == 1.5 and data['b'] == [None, 1]
    assert abs(data['c']['error_vs_sampled_model']['mean_magnitude_error_pct'] - 1.0) < 1e-9
    text = md.read_text()
    assert '![bode_p_p_spring](bode_p_p_spring.png)' in text and '## Figures' in text


def _demo_chirp(**excitation):
    from sea_experiments.cli import DEMO_CHIRP
    from sea_experiments.experiment_spec import parse_experiment
    doc = dict(DEMO_CHIRP, excitation=dict(DEMO_CHIRP['excitation'], **excitation))
    return parse_experiment(doc, 'test')


def test_guard_summary_puts_margin_shortage_and_dissipation_side_by_side():
    """The demo's chirp set is the shipped pedal rendering: short of passivity by the
    issue's 0.0065 Nms/rad at the controller's delay (1, its own process) and 0.00064 at
    the composed cycle's (0), both below the pedal's declared 0.1; Pt = 100 is short by
    more than 0.1 at delay 1 and refused."""
    cfg = _demo_chirp().base_config
    g = report.guard_summary(cfg, report.GUARD_LAYOUT['ros'])
    assert g['model'] == 'sampled' and g['layout'] == 'any' and g['delay_samples'] == 1
    assert g['passive'] is True and g['margin'] > 0
    assert abs(g['shortage_nms_per_rad'] - 0.0065) < 0.0002, g
    assert g['dissipation_nms_per_rad'] == 0.1
    g0 = report.guard_summary(cfg, report.GUARD_LAYOUT['batch'])
    assert g0['delay_samples'] == 0 and abs(g0['shortage_nms_per_rad'] - 0.00064) < 2e-5
    bad = report.guard_summary(cfg.with_values(**{'torque_controller.kp': 100.0}), 'any')
    assert bad['passive'] is False and bad['margin'] < 0
    assert bad['shortage_nms_per_rad'] > bad['dissipation_nms_per_rad'] == 0.1
    line = report.guard_line('Pt 100', bad)
    assert 'refuses' in line and 'declared dissipation 0.1 Nms/rad' in line, line
    assert f'sampled shortage of passivity {bad["shortage_nms_per_rad"]:.4g} Nms/rad' in line


def test_excitation_and_map_summaries_carry_the_guard_of_the_set_under_test(tmp_path):
    from sea_experiments.cli import DEMO_MAP, run_coupled, run_excitation
    from sea_experiments.experiment_spec import parse_experiment
    spec = _demo_chirp(duration=3.0, settle_time=0.5, omega_start=6.0)
    folder, _ = run_excitation(spec, tmp_path, 'batch', {}, lambda m: None)
    data = json.loads((folder / 'summary.json').read_text())
    (res,) = data['results']
    assert res['guard'] == report.guard_summary(spec.base_config, 'composed')
    assert res['guard']['shortage_nms_per_rad'] < res['guard']['dissipation_nms_per_rad']
    assert '## Guard' in (folder / 'report.md').read_text()
    cs = DEMO_MAP['coupled_stability']          # a 1 x 2 map: the summary, not the map
    cmap = parse_experiment(dict(DEMO_MAP, coupled_stability=dict(
        cs, x=dict(cs['x'], values=[10.0]), y=dict(cs['y'], values=[250.0, 280.0]),
        environments=dict(cs['environments'], values=[0.1]))), 'demo')
    folder, _ = run_coupled(cmap, tmp_path, 'batch', {}, lambda m: None, search_on=False)
    data = json.loads((folder / 'summary.json').read_text())
    for m in data['maps']:
        g = m['guard']
        # the map's suites judge the continuous model under warn; the sampled shortage
        # of the set stands next to its margin all the same
        assert g['mode'] == 'warn' and g['model'] == 'continuous' and g['delay_samples'] == 0
        assert g['shortage_nms_per_rad'] > 0 and g['dissipation_nms_per_rad'] == 0.0
    assert 'sampled shortage of passivity' in (folder / 'report.md').read_text()
