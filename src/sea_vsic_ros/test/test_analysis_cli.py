"""The ``sea-passivity`` command (installed console script, run as a subprocess)."""

import json
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

from sea_vsic_ros.analysis import passive_range
from sea_vsic_ros.params_yaml import load_system_config

HERE = pathlib.Path(__file__).resolve().parent
DATA = HERE / 'data'
ROOT = HERE.parents[2]


def _command():
    """The installed entry point as `ros2 run sea_vsic_ros sea-passivity` resolves it."""
    shim = ROOT / 'scripts' / 'ros2_run'
    if shim.exists():
        r = subprocess.run([str(shim), '--which', 'sea_vsic_ros', 'sea-passivity'],
                           capture_output=True, text=True)
        if r.returncode == 0 and r.stdout.strip():
            return [r.stdout.strip()]
    exe = shutil.which('sea-passivity')
    return [exe] if exe else [sys.executable, '-m', 'sea_vsic_ros.analysis.cli']


CMD = _command()


def run(*args, timeout=120):
    env = dict(os.environ, MPLBACKEND='Agg')
    return subprocess.run(CMD + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def test_json_schema_and_values_table_7_1():
    r = run(DATA / 'table_7_1.yaml', '--json')
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert set(out) == {'passive', 'violated', 'margin', 'rendered', 'bounds', 'shortage',
                        'shortage_frequency', 'dissipation', 'layout', 'delay_samples',
                        'shortage_by_layout'}
    # Table 7.1's discrete loop is unstable at 1 kHz: no shortage is defined
    assert out['shortage'] is None and out['layout'] == 'any'
    assert out['passive'] is True and out['violated'] is None and out['margin'] > 0
    assert set(out['rendered']) == {'stiffness', 'damping', 'mass'}
    cfg = load_system_config(DATA / 'table_7_1.yaml')
    for name in ('environment.stiffness', 'environment.damping', 'environment.mass'):
        lo, hi = passive_range(cfg, name)
        assert out['bounds'][name] == pytest.approx([lo, hi], rel=1e-6)
    assert out['bounds']['environment.mass'][1] == pytest.approx(1.5e-3, rel=0.02)
    assert out['bounds']['environment.damping'] == pytest.approx([-0.1, 0.62], rel=0.01)
    assert out['bounds']['environment.cutoff'][1] is None          # unbounded -> null


def test_text_report_brake_pedal():
    # the layout of the text report, on the continuous verdict (the file declares no
    # dissipation, so the default sampled model refuses it: the test below)
    r = run(DATA / 'brake_pedal.yaml', '--model', 'continuous')
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith('PASSIVE (continuous)')
    assert 'environment.stiffness' in r.stdout and 'Kvir' in r.stdout


def test_a_file_without_a_model_is_judged_sampled_against_its_strict_dissipation():
    r = run(DATA / 'brake_pedal.yaml', '--json', '--no-bounds')
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out['passive'] is False and out['delay_samples'] == 1, out
    assert out['shortage'] > 0 == out['dissipation'], out
    assert 'sampled shortage' in out['violated'], out


def test_sampled_model_reports_the_violation():
    r = run(DATA / 'table_7_1.yaml', '--json', '--model', 'sampled', '--no-bounds')
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out['passive'] is False and 'unstable' in out['violated'] and out['margin'] < 0


def test_map_png_with_closed_form_overlay(tmp_path):
    png = tmp_path / 'kb.png'
    r = run(DATA / 'table_7_1.yaml', '--no-bounds', '--points', '60', '--map',
            'environment.stiffness', 'environment.damping', png, '--xlim', '0', '300',
            '--ylim', '-0.3', '1.0')
    assert r.returncode == 0, r.stderr
    data = png.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 5000
    assert 'closed form agrees on' in r.stdout


@pytest.mark.parametrize('args,needle', [
    ([DATA / 'bad_inertia.yaml'], 'plant.inertia'),
    ([DATA / 'bad_structure.yaml'], 'torque_controller.type'),
    ([DATA / 'bad_nan.yaml'], 'plant.stiffness'),
    ([DATA / 'does_not_exist.yaml'], 'No such file'),
    ([DATA / 'table_7_1.yaml', '--map', 'environment.foo', 'environment.mass', 'x.png'],
     'environment.foo'),
    ([DATA / 'table_7_1.yaml', '--model', 'quantum'], 'invalid choice'),
    ([DATA / 'table_7_1.yaml', '--rate', 'nan', '--model', 'sampled'], '--rate'),
])
def test_bad_input_one_line_error_exit_2(args, needle):
    r = run(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('sea-passivity: error:'), r.stderr
    assert needle in lines[0]
    assert r.stdout == ''


PROJECT_CONFIGS = sorted((ROOT / 'config').glob('*.yaml')) + \
    sorted((ROOT / 'config' / 'structures').glob('*.yaml'))


@pytest.mark.parametrize('path', PROJECT_CONFIGS,
                         ids=[str(p.relative_to(ROOT)) for p in PROJECT_CONFIGS])
def test_reads_the_project_params_files(path, capsys):
    """Every params file the nodes load (config/, config/structures/) is read by the CLI
    (in-process main) and its verdict equals the library's."""
    from sea_vsic_ros.analysis import check_passivity
    from sea_vsic_ros.analysis.cli import main
    assert main([str(path), '--json', '--no-bounds']) == 0
    out = json.loads(capsys.readouterr().out)
    cfg = load_system_config(path)
    res = check_passivity(cfg, model=cfg.passivity_model)
    assert out['passive'] == res.passive and out['violated'] == res.violated
