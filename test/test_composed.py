"""The composed suite (``sea_suite``: plant, reference generator and controller in one
process, one cycle thread) against what it promises beyond the shared tests:

* a burst of 50 guarded changes during a 1 kHz real-time run adds no late period (the
  exact test runs in the guard worker process, not beside the cycle);
* one staging point for the pair: two changes sent at the same instant to the two
  nodes, each passive against the other's old values but not together, never put a
  jointly non-passive pair in force (the in-force pair is reconstructed at every
  cycle from the nodes' "applied at the cycle of stamp" lines);
* SIGKILL of the composed process leaves no process behind (the guard worker exits).
"""

import os
import re
import signal
import sys
import threading
import time

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from nodes_support import Probe  # noqa: E402

from sea_vsic_ros.bringup import Bringup  # noqa: E402
from sea_vsic_ros.config import SystemConfig  # noqa: E402
from sea_vsic_ros.runtime.baseline import MachineBaseline  # noqa: E402
from sea_plant_sim.offline import node_parameters  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = [os.path.join(ROOT, 'config', 'brake_pedal.yaml')]
MOVING = {'coupling.type': 'motion_source', 'excitation.type': 'sine',
          'excitation.amplitude': 0.02, 'excitation.frequency': 12.566}
RT = {'loop.mode': 'realtime', 'rt_priority': 10}   # SCHED_FIFO if permitted (root here)


def diag(probe, node, pred=lambda d: True, timeout=20):
    return probe.wait_diagnostics(node, pred, timeout)


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:                                   # a zombie is dead too
        with open(f'/proc/{pid}/stat') as fh:
            return fh.read().split()[2] != 'Z'
    except FileNotFoundError:
        return False


@pytest.mark.realtime
@pytest.mark.ros
@pytest.mark.slow
def test_guard_burst_adds_no_late_period_and_sigkill_leaves_nothing(ros_env, tmp_path):
    overrides = {'plant_sim': {**RT, **MOVING}, 'vsic_controller': RT,
                 'reference_generator': RT}
    probe = Probe(record=())
    bare = None
    try:
        with Bringup(FILES, overrides=overrides, env=ros_env, log_dir=str(tmp_path),
                     layout='composed') as b:
            b.wait_connected(timeout=60)
            # the machine's own late periods in the same windows: an empty 1 kHz loop per
            # CPU (host steal takes one vCPU at a time), above the cycle's priority
            bare = MachineBaseline(priority=RT['rt_priority'] + 1).start()
            d = diag(probe, 'plant_sim', lambda d: int(d.get('cycles', 0)) > 3000, 60)
            assert d['latched'] == 'false', d
            # baseline window of the same kind: late periods without any change
            c0 = diag(probe, 'plant_sim', lambda x: int(x['cycles']) > int(d['cycles']))
            time.sleep(3.0)
            c1 = diag(probe, 'plant_sim', lambda x: int(x['cycles']) > int(c0['cycles']) + 2500)
            t_c1 = time.monotonic_ns()
            base_late = int(c1['late_cycles']) - int(c0['late_cycles'])
            base_cycles = int(c1['cycles']) - int(c0['cycles'])
            # the burst: 50 guarded changes, each an exact test (passive: accepted)
            w0 = int(diag(probe, 'vsic_controller').get('guard_worker_checks', 0))
            t0 = time.monotonic()
            for i in range(50):
                (r,) = probe.set_parameters('vsic_controller', **{
                    'torque_controller.kp': 10.0 + 0.5 * (i % 2 == 0)})
                assert r.successful, r.reason
            burst_s = time.monotonic() - t0
            c2 = diag(probe, 'plant_sim', lambda x: int(x['cycles']) > int(c1['cycles']) +
                      int(burst_s * 1000) + 1000, 30)
            t_c2 = time.monotonic_ns()
            bare.stop()
            dc = diag(probe, 'vsic_controller',
                      lambda x: int(x.get('guard_worker_checks', 0)) >= w0 + 50)
            late = int(c2['late_cycles']) - int(c1['late_cycles'])
            cycles = int(c2['cycles']) - int(c1['cycles'])
            worker_ms = float(dc['guard_worker_ms_total'])
            # (diagnostics arrive at 1 Hz: the bare loop's window starts 1 s early)
            bare_late = bare.late_count(t_c1 - 1_000_000_000, t_c2)
            bare, base_machine = None, bare
            print(f'\nbaseline {base_late} late of {base_cycles}; burst of 50 checks in '
                  f'{burst_s:.2f} s ({worker_ms:.0f} ms in the worker): {late} late of '
                  f'{cycles}; the empty loops beside it (per CPU): '
                  f'{base_machine.late_per_cpu(t_c1 - 1_000_000_000, t_c2)} late in that window')
            # the checks really ran, in another process
            worker = int(dc['guard_worker_pid'])
            assert worker != b.pid('vsic_controller') and alive(worker)
            assert worker_ms > 50 * 1.0, worker_ms     # >= 1 ms each: real exact tests
            # no late period caused by the checks: at most what the same machine shows
            # without them, x3 (the larger of: this loop's own baseline window scaled to
            # the burst window, and the empty loops' late periods on every CPU during the
            # burst: host steal comes in bursts and takes one vCPU at a time, so a quiet
            # baseline window or an empty loop on the other CPU alone does not show it)
            # plus 25 for a 2-core VM shared with other loads: the executor's own Python
            # (50 requests, their replies and parameter events) shares the GIL with the
            # cycle, which neither baseline sees. Checks that held the cycle's GIL gave
            # about one late period per change (50), so on a machine that is not itself
            # late this bound still tells the two apart, 2x
            allowed = 25 + 3 * max(base_late * cycles / max(1, base_cycles), bare_late)
            assert late <= allowed, (late, allowed, base_late, base_cycles)
            assert c2['latched'] == 'false', c2

            # SIGKILL of the composed process: nothing stays behind
            b.kill('plant_sim', signal.SIGKILL)
            b.wait_exit('plant_sim', 10)
            t_end = time.monotonic() + 5
            while alive(worker) and time.monotonic() < t_end:
                time.sleep(0.05)
            assert not alive(worker), 'guard worker outlived its node process'
    finally:
        if bare is not None:
            bare.stop()
        probe.close()


APPLIED = re.compile(r'applied at the cycle of stamp ([0-9.]+) s: (\{.*\})')


def in_force_history(log, name):
    """[(stamp_ns, value of name)] in the order the node applied them."""
    import ast
    out = []
    for stamp, staged in APPLIED.findall(log):
        d = ast.literal_eval(staged)
        if name in d:
            out.append((int(round(float(stamp) * 1e9)), d[name]))
    return out


@pytest.mark.ros
@pytest.mark.slow
def test_simultaneous_pair_changes_never_put_a_non_passive_pair_in_force(ros_env, tmp_path):
    from sea_vsic_ros.analysis import check_passivity
    flat = node_parameters('vsic_controller', FILES)
    flat.update({k: v for k, v in node_parameters('reference_generator', FILES).items()
                 if k.startswith('environment.')})
    cfg = SystemConfig.from_flat(flat)

    def passive(K, kp):
        return check_passivity(cfg.with_values(**{'environment.stiffness': K,
                                                  'torque_controller.kp': kp})).passive
    K0, kp0, K1, kp1 = 100.0, 10.0, 260.0, 20.0
    # each change alone is passive against the other's old value; the pair is not
    assert passive(K0, kp0) and passive(K1, kp0) and passive(K0, kp1)
    assert not passive(K1, kp1)
    overrides = {'plant_sim': MOVING}
    probes = [Probe(name='pair_probe_a', record=()), Probe(name='pair_probe_b', record=())]
    trials, both = 12, 0
    try:
        with Bringup(FILES, overrides=overrides, env=ros_env, log_dir=str(tmp_path),
                     layout='composed') as b:
            b.wait_connected(timeout=60)
            diag(probes[0], 'plant_sim', lambda d: int(d.get('cycles', 0)) > 100, 60)
            for _ in range(trials):
                go = threading.Barrier(2)
                res = {}

                def send(i, node, name, value):
                    go.wait()
                    res[node] = probes[i].set_parameters(node, **{name: value})[0]
                ts = [threading.Thread(target=send, args=a) for a in (
                    (0, 'reference_generator', 'environment.stiffness', K1),
                    (1, 'vsic_controller', 'torque_controller.kp', kp1))]
                for t in ts:
                    t.start()
                for t in ts:
                    t.join(30)
                ok_r, ok_c = res['reference_generator'].successful, \
                    res['vsic_controller'].successful
                both += ok_r and ok_c
                assert ok_r or ok_c, (res['reference_generator'].reason,
                                      res['vsic_controller'].reason)
                # the loser names the joint check's reason
                loser = res['vsic_controller'] if ok_r else res['reference_generator']
                assert 'passivity guard' in loser.reason, loser.reason
                # back to the start pair (the accepted one only)
                if ok_r:
                    assert probes[0].set_parameters('reference_generator', **{
                        'environment.stiffness': K0})[0].successful
                if ok_c:
                    assert probes[1].set_parameters('vsic_controller', **{
                        'torque_controller.kp': kp0})[0].successful
                n = int(diag(probes[0], 'plant_sim')['cycles'])
                diag(probes[0], 'plant_sim', lambda d: int(d['cycles']) > n + 20)
            ref_log, ctrl_log = b.log('reference_generator'), b.log('vsic_controller')
    finally:
        for p in probes:
            p.close()
    assert both == 0
    # every pair in force, cycle by cycle: merge the two histories
    hk = in_force_history(ref_log, 'environment.stiffness')
    hc = in_force_history(ctrl_log, 'torque_controller.kp')
    # each trial put one change in force and took it back (a change and its reset
    # that land in one boundary are one applied set: the change never ran)
    assert trials <= len(hk) + len(hc) <= 2 * trials, (hk, hc)
    events = sorted([(s, 'K', v) for s, v in hk] + [(s, 'kp', v) for s, v in hc])
    K, kp = K0, kp0
    i = 0
    while i < len(events):
        stamp = events[i][0]
        while i < len(events) and events[i][0] == stamp:    # one boundary, both at once
            _, what, v = events[i]
            K, kp = (v, kp) if what == 'K' else (K, v)
            i += 1
        assert passive(K, kp), f'non-passive pair in force from stamp {stamp}: ' \
            f'K={K} kp={kp}'
