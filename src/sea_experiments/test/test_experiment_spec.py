"""Experiment YAML schema: the thesis files load; bad files fail with a clear message."""

import copy
from pathlib import Path

import pytest
import yaml

from sea_experiments.experiment_spec import (ExperimentSpecError, load_experiment,
                                             parse_experiment)

ROOT = Path(__file__).resolve().parents[3]
EXP_DIR = ROOT / 'config' / 'experiments'
FILES = sorted(EXP_DIR.glob('*.yaml'))


def test_thesis_setups_are_all_present():
    names = {p.stem for p in FILES}
    for fig in ('fig3_7', 'fig3_8', 'fig3_9', 'fig4_6', 'fig4_7', 'fig8_1', 'fig8_2', 'fig8_3',
                'fig8_4', 'fig8_5', 'fig8_6', 'fig8_7', 'fig8_8', 'ch8_1'):
        assert any(n.startswith(fig) for n in names), fig


@pytest.mark.parametrize('path', FILES, ids=[p.stem for p in FILES])
def test_every_experiment_file_validates(path):
    spec = load_experiment(path, root=ROOT)
    assert spec.name == path.stem
    assert spec.base_config.plant.stiffness == 252.0
    if spec.coupled_stability:
        n = sum(1 for _ in spec.grid_configs())
        cs = spec.coupled_stability
        assert n == len(cs.x.values) * len(cs.y.values) * (len(cs.series.values) if cs.series else 1)


def test_fig4_6_carries_the_thesis_parameters():
    spec = load_experiment(EXP_DIR / 'fig4_6_leadlag_kvir_eta.yaml', root=ROOT)
    tc = spec.base_config.torque_controller
    assert (tc.type, tc.kp, tc.cutoff) == ('lead_lag', 12.0, 200.0)
    assert spec.coupled_stability.environment_type == 'inertia'
    chirp = load_experiment(EXP_DIR / 'fig4_7_leadlag_chirp.yaml', root=ROOT).excitation
    assert (chirp.omega_start, chirp.omega_end) == (0.1, 15.5)


def _doc(name='fig4_6_leadlag_kvir_eta.yaml'):
    return yaml.safe_load((EXP_DIR / name).read_text())


def test_unknown_key_is_named():
    d = _doc()
    d['coupled_stability']['impakt'] = {'torque': 1}
    with pytest.raises(ExperimentSpecError, match=r"coupled_stability: unknown key\(s\) \['impakt'\]"):
        parse_experiment(d, 'f.yaml')
    d = _doc()
    d['system']['plant.stifness'] = 250.0
    with pytest.raises(ExperimentSpecError, match='plant.stifness'):
        parse_experiment(d, 'f.yaml')


def test_missing_value_is_named():
    d = _doc()
    d['coupled_stability']['impact']['torque'] = None
    with pytest.raises(ExperimentSpecError, match=r"impact: missing value\(s\) for \['torque'\]"):
        parse_experiment(d, 'f.yaml')
    d = _doc()
    del d['coupled_stability']['y']['num']
    with pytest.raises(ExperimentSpecError, match="missing value for 'num'"):
        parse_experiment(d, 'f.yaml')
    d = _doc('fig4_7_leadlag_chirp.yaml')
    del d['excitation']['omega_end']
    with pytest.raises(ExperimentSpecError, match="omega_end"):
        parse_experiment(d, 'f.yaml')


@pytest.mark.parametrize('mutate, message', [
    (lambda d: d['coupled_stability']['y'].update(start=300.0, stop=10.0), 'impossible grid'),
    (lambda d: d['coupled_stability']['x'].update(values=[1.0, 0.5]), 'increase strictly'),
    (lambda d: d['coupled_stability']['x'].update(values=[-1.0, 0.5]), 'eta'),
    (lambda d: d['coupled_stability']['environments'].update(values=[0.1, -0.01]), '> 0'),
    (lambda d: d['coupled_stability']['x'].update(parameter='plant.spring'), 'not a parameter'),
    (lambda d: d['coupled_stability'].update(record=0.3), 'shorter than the criterion'),
    (lambda d: d['coupled_stability']['y'].update(num=1), 'at least 2 values'),
])
def test_impossible_grid_is_rejected(mutate, message):
    d = _doc()
    mutate(d)
    with pytest.raises(ExperimentSpecError, match=message):
        parse_experiment(d, 'f.yaml')


def test_mass_grid_without_cutoff_and_above_nyquist():
    d = _doc('fig8_3_mass_damper.yaml')
    d['system']['environment.cutoff'] = 0.0
    with pytest.raises(ExperimentSpecError, match='impossible grid point'):
        parse_experiment(d, 'f.yaml')
    d = _doc('fig4_7_leadlag_chirp.yaml')
    d['excitation']['omega_end'] = 5000.0
    with pytest.raises(ExperimentSpecError, match='Nyquist'):
        parse_experiment(d, 'f.yaml')


def test_wrong_kind_section_and_name():
    d = _doc()
    d['excitation'] = copy.deepcopy(_doc('fig4_7_leadlag_chirp.yaml')['excitation'])
    with pytest.raises(ExperimentSpecError, match='does not belong'):
        parse_experiment(d, 'f.yaml')
    d = _doc()
    d['name'] = 'Fig 4.6'
    with pytest.raises(ExperimentSpecError, match='name'):
        parse_experiment(d, 'f.yaml')


def test_a_key_given_twice_is_refused(tmp_path):
    # PyYAML would silently keep the last value; an experiment must not run with a
    # gain its author did not mean (two Pm lines were once in fig8_3 and fig8_7)
    text = (EXP_DIR / 'fig8_3_mass_damper.yaml').read_text()
    twice = text.replace('  torque_controller.type: p\n',
                         '  torque_controller.type: p\n  motion_controller.kp: 0.0576\n', 1)
    assert twice != text
    f = tmp_path / 'twice.yaml'
    f.write_text(twice)
    with pytest.raises(ExperimentSpecError, match=r"duplicate key 'motion_controller.kp'"):
        load_experiment(f, root=ROOT)
