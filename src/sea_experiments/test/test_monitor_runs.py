"""The run-time monitor in the simulator (issue 14, ROS-free, fast): no false alarms
on passive sets of every structure with encoder noise and quantisation; the coupled
instability at a guard-rejected set grows without the layer, is flagged by the
observer within tens of ms, is bounded by the passivity controller with the energy
balance closed; the safe-state reaction; the live P-P spring stiffness estimate."""

import math

import numpy as np
import pytest

from sea_vsic_ros.analysis import check_passivity, rendered
from sea_vsic_ros.core.monitor import MonitorParams
from sea_experiments import monitor_runs as mr
from sea_plant_sim.model import ClosedLoop, MotionSource, PlantOptions, Sine, Trajectory


def test_no_false_alarms_on_passive_sets_of_every_structure():
    """4 s of simulated time per structure (benchmarks/monitor_show.py runs 10 min)."""
    files = mr.structure_files()
    assert len(files) >= 14
    res = mr.false_alarms(4.0, files)
    assert set(res) == {f.rsplit('/', 1)[1][:-5] for f in files}
    thr = MonitorParams().osc_torque_threshold
    for name, r in res.items():
        assert r['alarms'] == 0, (name, r)
        assert r['generation_events'] == 0, (name, r)
        # the noise is there (not a vacuous pass) and well below the threshold
        assert 0.005 < r['max_torque_rms'] < 0.5 * thr, (name, r)


@pytest.fixture(scope='module')
def coupled_runs():
    return {mode: mr.coupled(mode, 3.0) for mode in ('off', 'monitor', 'control')}


def test_the_coupled_case_is_a_set_the_guard_rejects(coupled_runs):
    cfg = coupled_runs['off']['cfg']
    assert cfg.passivity_guard == 'warn'
    assert not check_passivity(cfg).passive


def test_without_the_layer_the_coupled_response_grows(coupled_runs):
    off = coupled_runs['off']
    assert mr.growth_rate(off['t'], off['tau_s']) > 2.0
    assert np.abs(off['tau_s']).max() > 1e3


def test_monitor_flags_generation_within_50_ms_and_changes_nothing(coupled_runs):
    off, mon = coupled_runs['off'], coupled_runs['monitor']
    n = len(off['command'])
    assert np.array_equal(off['command'], mon['command'][:n])       # flags only
    m = mon['monitor']
    assert 0 <= m.observer.first_event_sample * m.sample_period <= 0.05
    assert m.oscillation.alarms >= 1 and m.pc_energy == 0.0


def test_control_keeps_it_bounded_and_closes_the_energy_balance(coupled_runs):
    r = coupled_runs['control']
    m = r['monitor']
    assert len(r['t']) == 3000
    tau = np.abs(r['tau_s'])
    assert tau.max() < 3.0
    # bounded and not growing: the late envelope is below the early one
    assert tau[-500:].max() <= tau[200:700].max()
    assert mr.growth_rate(r['t'], r['tau_s']) < 0.2
    assert m.pc_active > 0 and m.pc_energy > 0
    # the energy that left the inertia (simulator, true state) is what the observer saw
    e0 = r['initial_energy']
    assert abs(r['energy'][-1] - r['energy_true'][-1]) <= 0.01 * e0
    assert r['energy_true'][-1] > 0.5 * e0        # the inertia lost most of its energy
    assert m.observer.energy >= -0.01 * e0


def test_control_makes_the_coupled_response_decay_with_the_energy_accounted(coupled_runs):
    """The PC's dissipative margin (armed floor) makes the response decay, not circle;
    the energy that left the inertia (simulator's true state) is what the observer saw,
    and its split into the SEA spring and the actuator matches the true split."""
    r = coupled_runs['control']
    m = r['monitor']
    t, tau = r['t'], np.abs(r['tau_s'])
    assert mr.growth_rate(r['t'], r['tau_s']) < -2.0
    assert tau[-500:].max() < 0.05 * tau[200:700].max()
    assert tau.max() < 3.0 and m.pc_conductance <= m.params.max_conductance
    e0 = r['initial_energy']
    # the inertia gave up (nearly) all its energy: the oscillation ended in the actuator
    assert r['energy_true'][-1] > 0.98 * e0
    # energy balance over the whole run, each sample, to 1 % of the initial energy
    assert np.abs(r['energy'] - r['energy_true']).max() <= 0.01 * e0
    assert np.abs(r['actuator_energy'] - r['actuator_true']).max() <= 0.01 * e0
    # the floor is the energy the PC made the port keep: armed within 0.1 s, it rose to
    # the inertia's energy; the bounded conductance pays the deficit E < F over time
    # (saturated samples), and by the end E is back at the floor
    assert t[np.nonzero(r['pc_floor'] > 0)[0][0]] < 0.1
    assert m.pc_floor > 0.95 * e0 and m.pc_saturated > 0
    assert r['energy'][-1] >= r['pc_floor'][-1] - 0.01 * e0


def test_safe_state_reaction_zeroes_the_command():
    r = mr.coupled('monitor', 1.0, reaction='safe_state')
    m = r['monitor']
    k = m.oscillation.last_alarm_sample
    assert 0 < k < 600 and m.latched
    assert np.all(r['command'][k:] == 0.0) and np.any(r['command'][:k] != 0.0)


class _SumOfSines(Trajectory):
    def __init__(self, parts):
        self.parts = parts

    def position(self, t):
        return sum(p.position(t) for p in self.parts)

    def velocity(self, t):
        return sum(p.velocity(t) for p in self.parts)


def test_live_stiffness_of_a_pp_spring_is_within_2_percent_and_tracks_a_change():
    path = [f for f in mr.structure_files() if f.endswith('/pp_spring.yaml')][0]
    cfg, lim, _ = mr.load_structure(path)
    tr = _SumOfSines([Sine(0.01, 6.0, ramp_time=0.2), Sine(0.004, 17.0, ramp_time=0.2)])
    cl = ClosedLoop(cfg, lim, PlantOptions(), MotionSource(tr),
                    monitor=MonitorParams(mode='monitor'))
    rls = cl.controller.monitor.rls
    k0 = rendered(cfg)['stiffness']
    tuned = cfg.with_values(**{'environment.stiffness': 60.0})
    k1 = rendered(tuned)['stiffness']
    assert abs(k1 - k0) > 0.3 * k0
    est = {}
    for k in range(3000):
        if k == 1500:
            cl.reference.reconfigure(tuned.environment)      # a tuned change at 1.5 s
        cl.step()
        est[k + 1] = rls.estimate['stiffness']
    for k in range(1000, 1501, 50):            # window (0.2 s) filled, before the change
        assert est[k] == pytest.approx(k0, rel=0.02), k
    for k in range(2500, 3001, 50):            # within 1 s of the change
        assert est[k] == pytest.approx(k1, rel=0.02), k
    assert abs(est[1600] - k1) > 0.1 * k1      # (it did have to move)


def test_report_energy_trace_and_plot(tmp_path):
    from sea_experiments import report
    t = np.arange(2000) * 1e-3
    th = 0.01 * np.sin(6.0 * t)
    e = report.energy_trace(100.0 * th, th, 0.002)
    assert e[-1] == pytest.approx(0.002 + 50.0 * (th[-1] ** 2 - th[0] ** 2), abs=1e-12)
    p = report.plot_energy(tmp_path, t, e, np.zeros_like(t), np.zeros_like(t), title='x',
                           energy_true=e)
    assert p.exists() and p.stat().st_size > 1000


def test_a_passive_set_renders_bit_for_bit_with_the_layer_on_and_off():
    """Closed loop, noisy encoders, the P-P spring structure: E stays >= 0, so control
    mode must not touch a single command."""
    path = [f for f in mr.structure_files() if f.endswith('/pp_spring.yaml')][0]
    cfg, lim, simflat = mr.load_structure(path)
    from sea_plant_sim.sim_adapter import environment
    runs = {}
    for mode in (None, 'off', 'monitor', 'control'):
        cl = ClosedLoop(cfg, lim, PlantOptions(**mr.NOISY), environment(simflat), seed=5,
                        monitor=None if mode is None else MonitorParams(mode=mode))
        runs[mode] = cl.run(2000, record=('command', 'tau_s'))
        if mode == 'control':
            m = cl.controller.monitor
            assert m.k == 2000 and m.observer.minimum >= 0.0 and m.pc_active == 0
            assert m.observer.energy > 1e-4                     # it did observe storage
    for mode in ('off', 'monitor', 'control'):
        assert np.array_equal(runs[mode]['command'], runs[None]['command']), mode
        assert np.array_equal(runs[mode]['tau_s'], runs[None]['tau_s']), mode
