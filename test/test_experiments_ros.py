"""Experiments over ROS against the node suite (simulated pedal, lockstep 1 kHz)."""

import dataclasses
import os
import threading
from pathlib import Path

import numpy as np
import pytest

from sea_experiments.runs import coupled, excitation as X
from sea_experiments.bag import read_bag
from sea_experiments.experiment_spec import parse_experiment
from sea_experiments.runs.errors import ExperimentAborted
from sea_experiments.runs.params_file import write_params_file
from sea_experiments.runs.suite import Suite

pytestmark = [pytest.mark.ros, pytest.mark.slow]

#: the brake pedal's declared dissipation (config/brake_pedal.yaml): these sets are the
#: pedal's, judged by the default sampled guard as the shipped file judges them
PEDAL_DISSIPATION = {'passivity_dissipation': 0.1}

TINY_MAP = {
    'name': 'tiny_map', 'kind': 'coupled_stability',
    'system': {'torque_controller.type': 'p', 'environment.type': 'spring',
               **PEDAL_DISSIPATION},
    'coupled_stability': {
        'x': {'parameter': 'torque_controller.kp', 'values': [10.0]},
        'y': {'parameter': 'environment.stiffness', 'values': [240.0, 300.0]},
        'environments': {'type': 'inertia', 'values': [0.01]},
        'impact': {'torque': 2.0, 'duration': 0.01}, 'settle': 0.1, 'record': 1.2}}

#: brake-pedal spring rendering, a 6 s chirp over 4-15.5 rad/s (enough windows, short run)
SHORT_CHIRP = {'name': 'ros_chirp', 'kind': 'excitation',
               'system': {'torque_controller.type': 'p', 'environment.type': 'spring',
                          'environment.stiffness': 100.0, **PEDAL_DISSIPATION},
               'excitation': {'signal': 'chirp', 'amplitude': 0.02, 'omega_start': 4.0,
                              'omega_end': 15.5, 'duration': 6.0, 'settle_time': 1.0,
                              'cycles_per_window': 2}}


def test_ros_and_batch_backends_agree_on_shared_points(ros_env, tmp_path):
    doc = dict(TINY_MAP, coupled_stability=dict(
        TINY_MAP['coupled_stability'],
        y={'parameter': 'environment.stiffness', 'values': [240.0, 255.0, 300.0]}))
    spec = parse_experiment(doc, 'tiny')
    (ros,) = coupled.run_ros(spec, tmp_path, ros_env, progress=print)
    (batch,) = coupled.run_batch(spec)
    detail = [[v.as_dict() for v in row] for row in ros.verdicts]
    assert ros.stable.tolist() == batch.stable.tolist() == [[True, True, False]], detail
    # the same response, not only the same verdict: 255 is reached by SetParameters
    # on the running suite (the impact time comes from the plant's own answer; a probe
    # whose queue lags the lockstep plant once put the record window before the impact)
    for r, b in zip(ros.verdicts[0][:2], batch.verdicts[0][:2]):
        assert r.decay_rate == pytest.approx(b.decay_rate, rel=0.05, abs=0.02), detail
    # the report's energy trace (issue 14) is the recorded trial's: the least (300) and
    # most stable points were kept, and the growing one generates energy at the port
    assert sorted(ros.traces) == [(0, 0), (0, 2)] or sorted(ros.traces) == [(0, 1), (0, 2)]
    for tr in coupled.energy_traces(spec, ros):
        assert len(tr['t']) > 1000 and np.all(np.isfinite(tr['energy']))
        if tr['reason'] == 'growing':       # not 'aborted' (a plant safe state)
            assert tr['energy'].min() < -0.1 * tr['energy'].max()
    # every run's bag was closed and reads back; each run's first bag (the composed
    # suite's own, from state 0; its later segments hold one trial each, the last one
    # what ran after the last trial) holds the warm-up and the first trial
    bags = sorted(p for p in (tmp_path / 'bags').iterdir() if p.is_dir())
    assert bags
    for b in bags:
        contents = read_bag(b, deserialize=False)
        first = b.name.count('_') == 2          # s<i>_e<j>_<n>; segments: ..._<m>
        assert contents.counts['/sea/plant/state'] > (1000 if first else 0), b.name


def test_environments_side_by_side_give_the_map_of_the_batch_simulator(ros_env, tmp_path):
    """``parallel=2``: the two environments of a map at once, each on a suite of its own in
    its own namespace; every per-environment verdict and every decay rate is the batch
    simulator's (an independent implementation of the same loop), and each suite's bag
    holds its own namespace's loop."""
    doc = dict(TINY_MAP, coupled_stability=dict(
        TINY_MAP['coupled_stability'],
        environments={'type': 'inertia', 'values': [0.01, 0.1]}))
    spec = parse_experiment(doc, 'tiny2')
    (ros,) = coupled.run_ros(spec, tmp_path, ros_env, progress=print, parallel=2)
    (batch,) = coupled.run_batch(spec)
    assert ros.per_environment == batch.per_environment == \
        [[['stable', 'unstable']], [['stable', 'unstable']]], ros.per_environment
    assert ros.stable.tolist() == batch.stable.tolist()
    stable_ros = ros.verdicts[0][0]
    assert stable_ros.decay_rate == pytest.approx(batch.verdicts[0][0].decay_rate,
                                                  rel=0.05, abs=0.02)
    for e in (0, 1):
        (first,) = [b for b in (tmp_path / 'bags').iterdir() if b.name == f's0_e{e}_1']
        counts = read_bag(first, deserialize=False).counts
        assert counts[f'/sea_env{e}/plant/state'] > 1000, counts
        assert not any(t.startswith(f'/sea_env{1 - e}/') for t in counts), counts


def test_parallel_is_refused_below_one(ros_env, tmp_path):
    with pytest.raises(ValueError, match='at least 1'):
        coupled.run_ros(parse_experiment(TINY_MAP, 'tiny'), tmp_path, ros_env, parallel=0)


def test_ros_chirp_matches_analysis_and_bag_is_complete(ros_env, tmp_path):
    spec = parse_experiment(SHORT_CHIRP, 'ros_chirp')
    cfg = spec.base_config
    pf = write_params_file(tmp_path / 'p.yaml', cfg,
                           plant_sim=X.excitation_parameters(spec.excitation))
    with Suite(pf, tmp_path / 'logs', ros_env, bag_path=tmp_path / 'bag') as suite:
        suite.wait_sim_time(6.0)
        data = suite.probe.arrays(0.0, 6.0)
    r = X.analyse('ros', data, spec.excitation, cfg)
    assert r.error_sampled.max_magnitude_error_pct < 3.0
    assert r.error_sampled.max_abs_phase_error_deg < 3.0
    s = suite.bag_summary
    assert s['dropped'] == 0
    bag = read_bag(tmp_path / 'bag', deserialize=False)
    for topic, c in s['topics'].items():
        assert bag.counts.get(topic, 0) == c['received']
    assert bag.counts['/sea/plant/state'] >= 6000


def test_node_disappearing_aborts_with_safe_state_and_closed_bag(ros_env, tmp_path):
    spec = parse_experiment(TINY_MAP, 'tiny')
    cfg = spec.base_config.with_values(**{'environment.stiffness': 100.0})
    pf = write_params_file(tmp_path / 'p.yaml', cfg,
                           plant_sim={'coupling.type': 'inertia', 'coupling.mass': 0.01,
                                      'lockstep.wait_subscribers': 4})
    suite = Suite(pf, tmp_path / 'logs', ros_env, bag_path=tmp_path / 'bag',
                  stall_timeout=3.0).start()
    suite.wait_sim_time(0.5)
    threading.Timer(0.5, lambda: suite.bringup.kill('vsic_controller')).start()
    with pytest.raises(ExperimentAborted, match='vsic_controller|no plant/state'):
        suite.wait_sim_time(1e9)
    assert suite.aborted
    if suite.bringup.layout == 'composed':
        # the plant (the simulator in the same process) went with its controller
        assert not suite.bringup.running('plant_sim')
    else:
        # plant: safe state latched (its own lockstep timeout, or our estop)
        log = suite.bringup.log('plant_sim')
        assert 'safe' in log or 'latch' in log or 'estop' in log, log[-2000:]
    bag = read_bag(tmp_path / 'bag', deserialize=False)      # closed and readable
    assert bag.counts['/sea/plant/state'] > 100


def test_system_id_over_ros_writes_loadable_params(ros_env, tmp_path):
    import subprocess
    import sys
    import yaml
    from sea_vsic_ros.params_yaml import load_system_config
    spec = tmp_path / 'sid.yaml'
    spec.write_text(yaml.safe_dump({
        'name': 'sid', 'kind': 'system_id', 'system': {'command_mode': 'velocity'},
        'system_id': {'static_stiffness': {'torques': [-4.0, -2.0, 2.0, 4.0]},
                      'closed_loop': {'f_start_hz': 0.2, 'f_end_hz': 10.0, 'duration': 6.0,
                                      'amplitude': 1.0}}}))
    p = subprocess.run([sys.executable, '-c', 'import sys; from sea_experiments.cli import '
                        'system_id_main as m; sys.exit(m())', str(spec), '--out',
                        str(tmp_path / 'runs')], env=ros_env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    (params,) = (tmp_path / 'runs').glob('sid_*/identified_params.yaml')
    cfg = load_system_config(params)
    assert cfg.plant.stiffness == pytest.approx(252.0, rel=0.01)
    assert cfg.plant.inertia == pytest.approx(0.00052, rel=0.03)
    assert cfg.plant.damping == pytest.approx(0.0111, rel=0.03)


def _external_plant(tmp_path, ros_env, plant_params, cfg=None, tag='plant'):
    """A simulator somebody else started, standing in for the pedal: the experiment only
    brings up the controller and the reference generator next to it (or nothing). Its
    session key is the operator's file, named to the experiment in SEA_VSIC_KEY_FILE."""
    from sea_experiments.runs.suite import KEY_FILE_VAR
    from sea_vsic_ros.bringup import Bringup
    from sea_vsic_ros.nodes.trust import create_key_file
    cfg = cfg or parse_experiment(TINY_MAP, 'tiny').base_config
    pf = write_params_file(tmp_path / f'{tag}.yaml', cfg, plant_sim=plant_params)
    key = ros_env.get(KEY_FILE_VAR) or create_key_file(str(tmp_path / 'session.key'))
    ros_env[KEY_FILE_VAR] = key
    return Bringup([str(pf)], env=ros_env, log_dir=str(tmp_path / f'{tag}_logs'),
                   nodes=['plant_sim'], key_file=key).start()


def test_coupled_stability_on_an_external_plant_with_an_operator(ros_env, tmp_path,
                                                                   monkeypatch, capsys):
    monkeypatch.setenv('SEA_VSIC_OPERATOR', 'confirm')
    spec = parse_experiment(TINY_MAP, 'tiny')
    plant = _external_plant(tmp_path, ros_env, {
        'coupling.type': 'inertia', 'coupling.mass': 0.01, 'impact.torque': 2.0,
        'impact.duration': 0.01, 'lockstep.timeout': 20.0, 'lockstep.wait_subscribers': 4})
    try:
        (ext,) = coupled.run_ros(spec, tmp_path / 'run', ros_env, progress=print,
                                 plant='external')
    finally:
        plant.stop()
    out = capsys.readouterr().out
    assert 'couple the inertia of 0.01 kg m^2 to the pedal' in out
    assert 'enable the drive' in out
    (batch,) = coupled.run_batch(spec)
    assert ext.stable.tolist() == batch.stable.tolist() == [[True, False]], \
        [[v.as_dict() for v in row] for row in ext.verdicts]
    # the experiment brought up only the controller and the reference generator
    logs = sorted(p.name for p in (tmp_path / 'run' / 'logs').rglob('*.log'))
    assert logs and not any('plant_sim' in n for n in logs), logs


def test_coupled_stability_on_an_external_plant_without_an_operator_moves_nothing(
        ros_env, tmp_path, monkeypatch):
    from sea_experiments.runs.errors import ExperimentSkipped
    monkeypatch.delenv('SEA_VSIC_OPERATOR', raising=False)
    spec = parse_experiment(TINY_MAP, 'tiny')
    with pytest.raises(ExperimentSkipped, match='needs an operator to couple the inertia'):
        coupled.run_ros(spec, tmp_path / 'run', ros_env, plant='external')
    assert not (tmp_path / 'run' / 'logs').exists()      # nothing was started


def test_chirp_on_an_external_motion_source(ros_env, tmp_path, monkeypatch):
    from sea_experiments.cli import run_excitation
    monkeypatch.setenv('SEA_VSIC_OPERATOR', 'confirm')
    spec = parse_experiment(dict(SHORT_CHIRP, name='ext_chirp'), 'ext_chirp')
    # the "operator" set the motion source up on the external plant beforehand
    params = dict(X.excitation_parameters(spec.excitation), **{
        'lockstep.timeout': 20.0, 'lockstep.wait_subscribers': 4})
    plant = _external_plant(tmp_path, ros_env, params)
    (tmp_path / 'run').mkdir()
    try:
        _, summary = run_excitation(spec, tmp_path, 'ros', ros_env, print,
                                    folder=tmp_path / 'run', plant='external')
    finally:
        plant.stop()
    (r,) = summary['results']
    e = r['error_vs_sampled_model']
    assert e['max_magnitude_error_pct'] < 3.0 and e['max_abs_phase_error_deg'] < 3.0, e


def test_system_id_on_an_external_plant(ros_env, tmp_path, monkeypatch, capsys):
    """Both steps against a plant the experiment did not start (the operator set the
    drive up for each: a stiff locked-actuator loop, then the Pm velocity loop)."""
    from sea_experiments.runs import system_identification as S
    from sea_experiments.experiment_spec import load_experiment
    monkeypatch.setenv('SEA_VSIC_OPERATOR', 'confirm')
    root = Path(__file__).resolve().parents[1]
    spec = load_experiment(root / 'config/experiments/ch8_1_system_id.yaml', root=root)
    sid = spec.system_id
    sid = dataclasses.replace(sid, duration=6.0, f_start_hz=0.2)
    cfg = spec.base_config.with_values(command_mode='velocity')
    kp = cfg.motion_controller.kp
    plant = _external_plant(tmp_path, ros_env, {
        'coupling.type': 'free', 'sim.drive_gains': 'own', 'sim.drive_kp': 50 * kp,
        'sim.drive_ki': 50.0, 'impact.duration': S.HOLD_TIME, 'lockstep.timeout': 20.0,
        'lockstep.wait_subscribers': 2}, cfg, 'locked')
    try:
        tau, defl, _ = S.static_stiffness_ros(sid, cfg, tmp_path / 'run', ros_env,
                                              external=True)
    finally:
        plant.stop()
    plant = _external_plant(tmp_path, ros_env, {
        'coupling.type': 'free', 'sim.drive_gains': 'controller', 'lockstep.timeout': 20.0,
        'lockstep.wait_subscribers': 2}, cfg, 'free')
    try:
        chirp = S.closed_loop_chirp_ros(sid, cfg, tmp_path / 'run', ros_env, external=True)
    finally:
        plant.stop()
    out = capsys.readouterr().out
    assert 'set the drive up for a locked actuator' in out and 'enable the drive' in out
    ident = S.identify(sid, spec.base_config, static=(tau, defl), chirp=chirp[:3])
    assert ident['stiffness'] == pytest.approx(252.0, rel=0.01)
    assert ident['inertia'] == pytest.approx(0.00052, rel=0.03)
    assert ident['damping'] == pytest.approx(0.0111, rel=0.03)
    # nothing but the recorder was started by the experiment
    assert not list((tmp_path / 'run' / 'logs').rglob('plant_sim.log'))


def test_the_session_key_of_an_experiment(tmp_path):
    """SEA_VSIC_KEY_FILE when set; a new key per run when the experiment starts its own
    plant; beside an external plant, the key such a plant finds by default
    ($ROS_HOME/sea_vsic/session.key), and a clear stop when there is none."""
    from sea_experiments.runs.errors import ExperimentAborted
    from sea_experiments.runs.suite import KEY_FILE_VAR, session_key_file
    from sea_vsic_ros.nodes.trust import create_key_file, default_key_file
    env = {'ROS_HOME': str(tmp_path / 'ros')}
    assert session_key_file(env, external_plant=False) is None
    with pytest.raises(ExperimentAborted, match=f'set {KEY_FILE_VAR}'):
        session_key_file(env, external_plant=True)
    os.makedirs(tmp_path / 'ros' / 'sea_vsic')
    default = create_key_file(default_key_file(env))
    assert session_key_file(env, external_plant=True) == default
    copy = create_key_file(str(tmp_path / 'copy.key'))
    for external in (False, True):
        assert session_key_file(dict(env, **{KEY_FILE_VAR: copy}), external) == copy
    with pytest.raises(ExperimentAborted, match='no session key at SEA_VSIC_KEY_FILE='):
        session_key_file(dict(env, **{KEY_FILE_VAR: str(tmp_path / 'gone.key')}), False)
