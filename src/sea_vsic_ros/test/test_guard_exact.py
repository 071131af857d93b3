"""Issue #11, ROS-free: the exact test near zero, inward-rounded bounds, reasons that
name the parameter that moved the loop, and strict params files."""

import os
import re

import pytest

from sea_vsic_ros import analysis
from sea_vsic_ros.config import SystemConfig
from sea_vsic_ros.params_yaml import check_params_files, load_params_yaml
from sea_vsic_ros.nodes import reference_generator, vsic_controller
from sea_vsic_ros.runtime.guard_decision import PassivityGuard, fmt_inward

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


def test_wildcard_section_keys_no_node_declares_are_errors(tmp_path):
    """``/**`` is shared: a key only the plant declares is fine for the controller, a key
    no node declares is an error naming the close match (it used to be ignored)."""
    from sea_vsic_ros.param_schema import suite_names
    suite = suite_names()
    p = _file(tmp_path, '/**:\n  ros__parameters:\n'
                        '    loop: {rate_hz: 1000.0, mode: lockstep}\n'
                        '    plant: {stifness: 100.0}\n'
                        '    safety: {max_torque: 50.0}\n'
                        '    passivity_gaurd: enforce\n'
                        '    qos_overrides: {/parameter_events: {publisher: {depth: 10}}}\n')
    errors, warnings = check_params_files([p], '/sea/vsic_controller', KNOWN, suite)
    assert not warnings and len(errors) == 2, errors
    for typo, right in (('plant.stifness', 'plant.stiffness'),
                        ('passivity_gaurd', 'passivity_guard')):
        assert any(f"'{typo}' is not a parameter of any node" in e
                   and f"did you mean '{right}'" in e for e in errors), (typo, errors)
    assert 'safety.max_torque' not in KNOWN and 'safety.max_torque' in suite   # plant-only


@pytest.mark.parametrize('how', ['wildcard', '-p'])
def test_a_typo_no_node_declares_stops_a_node_at_start(tmp_path, ros_env, how):
    """The node process itself refuses it (not only the offline checker): a ``/**`` key,
    or a ``-p`` override (rclpy's parameter overrides: what the files and -p set)."""
    import subprocess
    import sys
    p = _file(tmp_path, '/**:\n  ros__parameters:\n    loop: {rate_hz: 1000.0}\n'
                        + ('    pasivity_guard: enforce\n' if how == 'wildcard' else ''))
    code = ('import sys, rclpy\n'
            'from sea_vsic_ros.nodes.reference_generator import ReferenceGeneratorNode\n'
            'rclpy.init(args=sys.argv)\n'
            'try:\n    ReferenceGeneratorNode()\n'
            'except Exception as e:\n    print("REFUSED", e); sys.exit(3)\n'
            'print("STARTED")\n')
    extra = ['-p', 'pasivity_guard:=enforce'] if how == '-p' else []
    out = subprocess.run([sys.executable, '-c', code, '--ros-args', '--params-file', p,
                          *extra], capture_output=True, text=True, timeout=60, env=ros_env)
    assert out.returncode == 3, out.stdout + out.stderr
    assert "'pasivity_guard' is not a parameter of any node" in out.stdout, out.stdout
    assert "did you mean 'passivity_guard'" in out.stdout, out.stdout
    assert out.stdout.count('pasivity_guard') == 1, out.stdout     # named once


def test_overrides_other_nodes_declare_still_start(tmp_path, ros_env):
    """A ``-p`` or ``/**`` key only another node declares is not an error."""
    import subprocess
    import sys
    p = _file(tmp_path, '/**:\n  ros__parameters:\n    safety: {max_torque: 50.0}\n')
    code = ('import sys, rclpy\n'
            'from sea_vsic_ros.nodes.reference_generator import ReferenceGeneratorNode\n'
            'rclpy.init(args=sys.argv)\n'
            'import os\nReferenceGeneratorNode()\nprint("STARTED", flush=True)\n'
            'os._exit(0)\n')
    out = subprocess.run([sys.executable, '-c', code, '--ros-args', '--params-file', p,
                          '-p', 'torque_controller.kp:=5.0'], capture_output=True,
                         text=True, timeout=60, env=ros_env)
    assert out.returncode == 0 and 'STARTED' in out.stdout, out.stdout + out.stderr


def test_the_shipped_params_files_are_clean():
    from sea_plant_sim.offline import _specs
    from sea_vsic_ros.param_schema import suite_names as suite_parameter_names
    for name in ('brake_pedal.yaml', 'table_3_1.yaml', 'table_7_1.yaml'):
        for node in ('vsic_controller', 'reference_generator', 'plant_sim'):
            known = [s.name for s in _specs(node)] + ['use_sim_time']
            path = os.path.join(ROOT, 'config', name)
            assert check_params_files([path], f'/sea/{node}', known,
                                      suite_parameter_names()) == ([], []), (name, node)
