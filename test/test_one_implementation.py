"""Each equation has one implementation (issue #13): the ch. 8.1 transmission mapping,
the environment table, the plant A matrix and the matrix exponential of the ZOH/FOH are
each written in one place of the packages' source (the signatures are those of
``scripts/architecture_metrics.py``, which prints the same count for any commit)."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _metrics():
    spec = importlib.util.spec_from_file_location(
        '_architecture_metrics', ROOT / 'scripts' / 'architecture_metrics.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_signatures_find_a_copy():
    # not vacuous: a second copy of each equation would be found
    m = _metrics()
    copies = {
        'transmission mapping (ch. 8.1)': 'inertia = n2 * inertia',
        'environment type -> fields table': "_USES = {'voigt': ('stiffness', 'damping')}",
        'plant A matrix (Fig. 2.2)': 'A = [[0, 1], [-K / J, -B / J]]',
        'matrix exponential (ZOH/FOH)': 'from scipy.linalg import expm',
    }
    for eq, line in copies.items():
        assert m.SIGNATURES[eq].search(line), eq


def test_each_equation_in_one_place():
    places = _metrics().equation_places(ROOT)
    config = 'src/sea_vsic_ros/sea_vsic_ros/config.py'
    model = 'src/sea_vsic_ros/sea_vsic_ros/core/plant_model.py'
    assert places == {
        # the mapping and its inverse, side by side
        'transmission mapping (ch. 8.1)': [f'{config}:motor_side_value',
                                           f'{config}:output_side_value'],
        'environment type -> fields table': [f'{config}:<module>'],
        'plant A matrix (Fig. 2.2)': [f'{model}:motor_matrices'],
        'matrix exponential (ZOH/FOH)': [f'{model}:expm'],
    }, places
