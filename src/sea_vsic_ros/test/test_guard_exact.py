"""Issue #11, ROS-free: the exact test near zero, inward-rounded bounds, reasons that
name the parameter that moved the loop, and strict params files."""

import os
import re

import pytest

from sea_vsic_ros import analysis
from sea_vsic_ros.config import SystemConfig, check_params_files, load_params_yaml
from sea_vsic_ros.nodes import reference_generator, vsic_controller
from sea_vsic_ros.nodes.guard import PassivityGuard, fmt_inward

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))))
PEDAL = os.path.join(ROOT, 'config', 'brake_pedal.yaml')


def pedal(**changes) -> SystemConfig:
    flat = load_params_yaml(PEDAL, 'vsic_controller')
    flat.update({k: v for k, v in load_params_yaml(PEDAL, 'reference_generator').items()
                 if k.startswith('environment.')})
    flat.update(changes)
    return SystemConfig.from_flat(flat)


# -- near zero -------------------------------------------------------------------------
@pytest.mark.parametrize('model', ['continuous', 'sampled'])
@pytest.mark.parametrize('changes', [
    {'torque_controller.type': 'pi', 'torque_controller.ki': -9.6e-12},
    {'torque_controller.type': 'pi', 'torque_controller.ki': -1e-9},
    {'torque_controller.type': 'pi', 'torque_controller.kp': 100.0,
     'torque_controller.ki': -5e-8},
    {'torque_controller.type': 'i', 'torque_controller.ki': -1e-13},
    {'motion_controller.type': 'pi', 'motion_controller.ki': -1e-11},
])
def test_a_negative_integral_gain_never_hides_its_rhp_pole(changes, model):
    res = analysis.check_passivity(pedal(**changes), model=model)
    assert not res.passive
    name = [k for k in changes if k.endswith('.ki')][0]
    assert name in res.violated and 'RHP' in res.violated, res.violated


def test_an_integral_gain_within_round_off_of_zero_is_refused_as_undecidable():
    res = analysis.check_passivity(pedal(**{'torque_controller.type': 'pi',
                                            'torque_controller.ki': 3e-12}))
    assert not res.passive and 'within round-off of 0' in res.violated
    # a visible integral gain is judged by the polynomial test as before
    ok = analysis.check_passivity(pedal(**{'torque_controller.type': 'pi',
                                           'torque_controller.ki': 0.0}))
    assert ok.passive


# -- inward rounding -------------------------------------------------------------------
def test_fmt_inward_never_steps_outside():
    assert fmt_inward(263.4829300084904, 'down') == '263.482'
    assert fmt_inward(263.4829300084904, 'up') == '263.483'
    for x in (1.0, 0.1, 123456.5, 9.9999995, 1e-7 * 3.3333337, -2.22222251):
        assert float(fmt_inward(x, 'down')) <= x <= float(fmt_inward(x, 'up'))
    assert fmt_inward(None, 'down') == 'unbounded'


LARGEST = re.compile(r'largest passive value of (\S+) is ([-0-9.e+]+)')
SMALLEST = re.compile(r'smallest passive value of (\S+) is ([-0-9.e+]+)')


@pytest.mark.parametrize('changes', [
    {'environment.stiffness': 1000.0},
    {'environment.stiffness': 280.0, 'torque_controller.kp': 5.0},
    {'environment.stiffness': 258.0, 'torque_controller.kp': 20.0},
    {'environment.stiffness': 258.0, 'motion_controller.kp': 0.2},
])
def test_the_printed_bound_is_itself_passive(changes):
    cfg = pedal(**changes)
    assert not analysis.check_passivity(cfg).passive
    guard = PassivityGuard(reference_generator.TUNABLE)
    reason = guard.reason(cfg, ['environment.stiffness'], analysis.check_passivity(cfg))
    m = LARGEST.search(reason)
    assert m and m.group(1) == 'environment.stiffness', reason
    assert analysis.check_passivity(cfg.with_values(**{m.group(1): float(m.group(2))})).passive


# -- the reason names the parameter that moved the loop --------------------------------
def test_the_reason_names_a_parameter_that_enters_z_and_moved_the_loop():
    # a spring: environment.damping does not enter Z(s); the stiffness made it non-passive
    cfg = pedal(**{'environment.damping': 5.0, 'environment.stiffness': 1000.0})
    res = analysis.check_passivity(cfg)
    guard = PassivityGuard(reference_generator.TUNABLE)
    reason = guard.reason(cfg, ['environment.damping', 'environment.stiffness'], res)
    assert 'environment.damping' not in reason, reason
    assert 'largest passive value of environment.stiffness' in reason, reason
    # of two changed controller gains, the one outside its passive range is named
    cfg = pedal(**{'torque_controller.kp': 5.0, 'environment.stiffness': 260.0,
                   'motion_controller.kp': 0.3})
    res = analysis.check_passivity(cfg)
    assert not res.passive
    guard = PassivityGuard(vsic_controller.TUNABLE)
    reason = guard.reason(cfg, ['motion_controller.kp', 'torque_controller.kp'], res)
    m = LARGEST.search(reason) or SMALLEST.search(reason)
    assert m, reason
    lo, hi = analysis.passive_range(cfg, m.group(1))
    value = cfg.to_flat()[m.group(1)]
    assert (hi is not None and value > hi) or (lo is not None and value < lo), reason


# -- params files ----------------------------------------------------------------------
KNOWN = [s.name for s in vsic_controller.specs()] + ['use_sim_time']


def _file(tmp_path, text):
    p = tmp_path / 'p.yaml'
    p.write_text(text)
    return str(p)


def test_unknown_keys_in_a_node_section_are_errors_with_the_close_match(tmp_path):
    p = _file(tmp_path, '/**/vsic_controller:\n  ros__parameters:\n'
                        '    torque_controller: {kpp: 10.0}\n'
                        '    motion_controler: {kp: 0.05}\n'
                        '    pasivity_guard: enforce\n')
    errors, warnings = check_params_files([p], '/sea/vsic_controller', KNOWN)
    assert len(errors) == 3 and not warnings, errors
    for typo, right in (('torque_controller.kpp', 'torque_controller.kp'),
                        ('motion_controler.kp', 'motion_controller.kp'),
                        ('pasivity_guard', 'passivity_guard')):
        assert any(f"'{typo}' is not a parameter" in e and f"did you mean '{right}'" in e
                   for e in errors), (typo, errors)


def test_a_bare_section_is_warned_about_and_a_duplicate_key_refused(tmp_path):
    p = _file(tmp_path, 'vsic_controller:\n  ros__parameters:\n'
                        '    torque_controller: {kp: 1.0}\n')
    errors, warnings = check_params_files([p], '/sea/vsic_controller', KNOWN)
    assert not errors and len(warnings) == 1 and 'matches no node' in warnings[0]
    assert check_params_files([p], '/vsic_controller', KNOWN) == ([], [])
    p = _file(tmp_path, '/**/vsic_controller:\n  ros__parameters:\n'
                        '    torque_controller: {kp: 10.0, kp: 20.0}\n')
    errors, _ = check_params_files([p], '/sea/vsic_controller', KNOWN)
    assert len(errors) == 1 and "duplicate key 'kp'" in errors[0], errors


def test_the_shipped_params_files_are_clean():
    from sea_plant_sim.offline import _specs
    for name in ('brake_pedal.yaml', 'table_3_1.yaml', 'table_7_1.yaml'):
        for node in ('vsic_controller', 'reference_generator', 'plant_sim'):
            known = [s.name for s in _specs(node)] + ['use_sim_time']
            path = os.path.join(ROOT, 'config', name)
            assert check_params_files([path], f'/sea/{node}', known) == ([], []), (name, node)
