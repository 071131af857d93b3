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
