"""Issue #24, ROS-free: the guard judges the sampled loop that runs (loop.rate_hz, the
layout's delay) by its shortage of passivity in Nms/rad against the declared
``passivity_dissipation``; every reason names the shortage."""

import json
import os
import subprocess
import sys
import time

import pytest

from sea_vsic_ros import analysis
from sea_vsic_ros.analysis.sampled import check_passivity_sampled
from sea_vsic_ros.config import SystemConfig
from sea_vsic_ros.nodes import reference_generator, vsic_controller
from sea_vsic_ros.runtime.guard_decision import PassivityGuard
from sea_vsic_ros.nodes.params import RejectedChange

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_guard_exact import PEDAL, pedal  # noqa: E402


@pytest.fixture(autouse=True)
def in_process(monkeypatch):
    monkeypatch.setenv('SEA_VSIC_GUARD_WORKER', '0')      # the worker runs this same code


#: issue 24's table: Kref -> ((shortage, w) at delay 0, (shortage, w) at delay 1)
TABLE = {0.0: ((0.0011, 718.0), (0.0111, 419.0)),
         100.0: ((0.00064, 726.0), (0.0065, 420.0)),
         200.0: ((0.00020, 765.0), (0.0020, 443.0))}


@pytest.mark.parametrize('kref', sorted(TABLE))
@pytest.mark.parametrize('delay', [0, 1])
def test_the_shortage_table_in_nms_per_rad(kref, delay):
    res = check_passivity_sampled(pedal(**{'environment.stiffness': kref}), 1e-3, delay)
    short, w = TABLE[kref][delay]
    assert res.shortage == pytest.approx(short, rel=0.03)
    assert res.shortage_frequency == pytest.approx(w, rel=0.02)


def test_sea_passivity_prints_the_shortage_of_each_layout():
    cmd = [sys.executable, '-m', 'sea_vsic_ros.analysis.cli', PEDAL, '--json', '--no-bounds',
           '--set', 'environment.stiffness=200']
    out = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True,
                                    timeout=120).stdout)
    by = out['shortage_by_layout']
    assert by['composed']['delay_samples'] == by['suite']['delay_samples'] == 0
    assert by['ethercat']['delay_samples'] == by['any']['delay_samples'] == 1
    assert by['composed']['shortage'] == pytest.approx(0.00020, rel=0.03)
    assert by['ethercat']['shortage'] == pytest.approx(0.0020, rel=0.03)
    assert out['dissipation'] == 0.1 and out['passive'] is True


# -- the decision ------------------------------------------------------------------------
@pytest.mark.parametrize('layout', ['composed', 'suite', 'ethercat', 'any'])
def test_the_shipped_set_is_admitted_under_enforce_with_the_declared_dissipation(layout):
    cfg = pedal()
    assert cfg.passivity_guard == 'enforce' and cfg.passivity_model == 'sampled'
    assert cfg.passivity_dissipation == 0.1
    guard = PassivityGuard(reference_generator.TUNABLE, layout)
    guard.check(cfg, ['environment.stiffness'])        # does not raise
    v = guard.verdict
    assert v['passive'] is True and 0 < v['shortage'] < v['dissipation'] == 0.1
    assert v['delay_samples'] == analysis.layout_delay(layout)


def test_a_shortage_above_the_declared_dissipation_is_refused_naming_both():
    # Pt = 100 is continuous-passive (the continuous range of Pt is [0, inf)); at 1 kHz
    # with one sample of delay its sampled shortage is above 0.1 Nms/rad
    cfg = pedal(**{'torque_controller.kp': 100.0})
    assert analysis.check_passivity(cfg, model='continuous').passive
    short = check_passivity_sampled(cfg, 1e-3, 1).shortage
    assert short > 0.1
    guard = PassivityGuard(vsic_controller.TUNABLE, 'any')
    with pytest.raises(RejectedChange) as exc:
        guard.check(cfg, ['torque_controller.kp'])
    reason = str(exc.value)
    assert f'sampled shortage of passivity {short:.4g} Nms/rad' in reason, reason
    assert 'declared dissipation 0.1 Nms/rad' in reason, reason
    assert 'largest passive value of torque_controller.kp is ' in reason, reason
    hi = float(reason.split('largest passive value of torque_controller.kp is ')[1].split()[0])
    assert 10.0 < hi < 100.0
    assert analysis.check_passivity(cfg.with_values(**{'torque_controller.kp': hi}),
                                    model='sampled', delay_samples=1).passive
    # the composed simulator (delay 0) is short by less: the same Pt passes there
    PassivityGuard(vsic_controller.TUNABLE, 'composed').check(cfg, ['torque_controller.kp'])


def test_the_default_dissipation_is_strict():
    assert SystemConfig().passivity_dissipation == 0.0
    cfg = pedal(passivity_dissipation=0.0)
    guard = PassivityGuard(reference_generator.TUNABLE, 'composed')
    with pytest.raises(RejectedChange, match='declared dissipation 0 Nms/rad'):
        guard.check(cfg, ['environment.stiffness'])


@pytest.mark.parametrize('node, tunable', [('vsic_controller', vsic_controller.TUNABLE),
                                            ('reference_generator',
                                             reference_generator.TUNABLE)])
def test_a_node_without_a_params_file_refuses_a_sampled_shortage_above_its_dissipation(
        node, tunable):
    """The schema's defaults (what a node started without a params file holds) judge
    the sampled loop: the default set is continuous-passive but short of passivity at
    1 kHz, and the declared dissipation defaults to the strict 0, so it is refused."""
    from sea_vsic_ros import param_schema
    known = set(SystemConfig.parameter_names())
    flat = {e.name: e.default for e in param_schema.node_entries(node) if e.name in known}
    cfg = SystemConfig.from_flat(flat)
    assert cfg.passivity_model == 'sampled' and cfg.passivity_guard == 'enforce'
    assert analysis.check_passivity(cfg, model='continuous').passive
    short = check_passivity_sampled(cfg, cfg.loop.period, 1).shortage
    assert short > cfg.passivity_dissipation == 0.0
    guard = PassivityGuard(tunable, 'any')
    with pytest.raises(RejectedChange) as exc:
        guard.check(cfg, [])
    reason = str(exc.value)
    assert f'sampled shortage of passivity {short:.4g} Nms/rad' in reason, reason
    assert 'declared dissipation 0 Nms/rad' in reason, reason
    assert guard.verdict['passive'] is False and guard.verdict['model'] == 'sampled'


@pytest.mark.parametrize('model', ['continuous', 'sampled'])
def test_every_reason_names_the_shortage(model):
    cfg = pedal(passivity_model=model, **{'environment.stiffness': 1000.0})
    guard = PassivityGuard(reference_generator.TUNABLE, 'any')
    with pytest.raises(RejectedChange) as exc:
        guard.check(cfg, ['environment.stiffness'])
    reason = str(exc.value)
    assert 'sampled shortage of passivity' in reason and 'Nms/rad' in reason, reason
    assert 'declared dissipation 0.1 Nms/rad' in reason, reason
    assert 'largest passive value of environment.stiffness is 263.482' in reason, reason


def test_an_unstable_discrete_loop_has_no_shortage_and_is_refused():
    # 200 Hz with one sample of delay: the discrete loop itself is unstable
    cfg = pedal(**{'loop.rate_hz': 200.0})
    guard = PassivityGuard(reference_generator.TUNABLE, 'any')
    with pytest.raises(RejectedChange, match='discrete closed loop unstable') as exc:
        guard.check(cfg, ['environment.stiffness'])
    assert 'undefined: the discrete loop is unstable' in str(exc.value)
    PassivityGuard(reference_generator.TUNABLE, 'composed').check(cfg, ['environment.stiffness'])


def test_time_per_check_and_per_range_search():
    """Fast enough for ``ros2 param set``: a check in tens of ms, the range search of a
    refusal's reason in well under a second (the guard worker runs both)."""
    cfg = pedal()
    t0 = time.perf_counter()
    for _ in range(5):
        assert analysis.check_passivity(cfg, model='sampled', delay_samples=1).passive
    per_check = (time.perf_counter() - t0) / 5
    t0 = time.perf_counter()
    for name in ('environment.stiffness', 'torque_controller.kp', 'motion_controller.kp'):
        analysis.passive_range(cfg, name, model='sampled', delay_samples=1)
    per_range = (time.perf_counter() - t0) / 3
    print(f'sampled guard: {1e3 * per_check:.1f} ms per check, '
          f'{1e3 * per_range:.0f} ms per passive-range search')
    assert per_check < 0.25 and per_range < 2.5
