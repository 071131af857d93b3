"""Every params file in config/ (top level and config/structures/) loads into the three
nodes' declared parameters, builds the core objects the nodes build, and is passive
under the analysis library's continuous test (so the guard lets it start)."""

import glob
import os

import pytest

from sea_vsic_ros.analysis import check_passivity
from sea_vsic_ros.config import SystemConfig
from sea_vsic_ros.nodes.core_adapter import build_controller, build_reference, controller_limits
from sea_plant_sim.offline import node_parameters

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
FILES = sorted(glob.glob(os.path.join(ROOT, 'config', '*.yaml'))
               + glob.glob(os.path.join(ROOT, 'config', 'structures', '*.yaml')))


def test_there_is_one_file_per_structure():
    names = {os.path.basename(f) for f in FILES}
    assert {'brake_pedal.yaml', 'table_3_1.yaml', 'table_7_1.yaml'} <= names
    for s in ('pp_spring', 'ir_p_filtered_spring', 'lead_spring', 'lag_spring', 'pi_null',
              'i_null', 'damper', 'voigt', 'mass', 'mass_damper', 'mass_spring_damper'):
        assert f'{s}.yaml' in names


@pytest.mark.parametrize('path', FILES, ids=os.path.basename)
def test_params_file_builds_and_is_passive(path):
    fc = node_parameters('vsic_controller', [path])
    fr = node_parameters('reference_generator', [path])
    fp = node_parameters('plant_sim', [path])
    for flat in (fc, fr, fp):                          # the shared /** section agrees
        assert {k: v for k, v in flat.items() if k.startswith('plant.')} == \
            {k: v for k, v in fc.items() if k.startswith('plant.')}
    cfg_c = SystemConfig.from_flat(fc)
    build_controller(cfg_c, controller_limits(fc))
    build_reference(SystemConfig.from_flat(fr), fr['bumpless_time_constant'])
    from sea_plant_sim.sim_adapter import build_simulator
    build_simulator(fp)
    combined = dict(fc)
    combined.update({k: v for k, v in fr.items() if k.startswith('environment.')})
    res = check_passivity(SystemConfig.from_flat(combined))
    assert res.passive, res.violated
