"""The joint passivity guarantee under attack, on the real suite in both
timing modes and both layouts (three processes; the composed ``sea_suite``):
simultaneous pair changes and random requests, each parameter set in force judged by the
project's exact test.

A *simultaneous pair* is a change of the controller (C0 -> C1) and of the reference
generator (E0 -> E1), sent at the same instant, where each change is passive against the
other node's old values ((C1, E0) and (C0, E1) passive) and the pair is not ((C1, E1)
non-passive). Without a joint check both were accepted and ran together.

The judge reads what each node applied at which cycle (its ``applied at the cycle of
stamp ...`` log line, with the values) and rebuilds the set each node had in force at
every stamp. The pair in force at stamp k is (C(k), E(k)); in real time the controller
answers state k with the freshest tau_d, normally tau_d(k-1), so (C(k), E(k-1)) is
judged too. Every such pair must pass ``analysis.check_passivity``. The composed
process logs the same lines for each hosted node (``Bringup.log(node)`` gives that
node's, by logger name); there both nodes apply at the one shared cycle boundary.

Counts, per timing mode and layout: ``SEA_VSIC_FUZZ_PAIRS`` (30) simultaneous pairs
and ``SEA_VSIC_FUZZ_RANDOM`` (80) random requests (about 250 judged requests per case,
10-35 s each); the composed layout's can be set apart (``SEA_VSIC_FUZZ_COMPOSED_PAIRS``
/ ``_RANDOM``). These counts are the suite's sample of the guarantee, sized so the four
cases cost about a minute of the suite; ``benchmarks/bench_guard_fuzz.py`` runs the
campaign (1,000 pairs and 5,000 random requests per mode and layout) with the same judge.
"""

from __future__ import annotations

import ast
import bisect
import os
import random
import re
import sys
import time

import pytest

sys.path.insert(0, os.path.dirname(__file__))
from nodes_support import NS, Probe, param_msg  # noqa: E402

from rcl_interfaces.srv import SetParameters  # noqa: E402

from sea_vsic_ros import analysis  # noqa: E402
from sea_vsic_ros.bringup import Bringup  # noqa: E402
from sea_vsic_ros.config import SystemConfig  # noqa: E402
from sea_vsic_ros.nodes import contract as c  # noqa: E402
from sea_plant_sim.offline import node_parameters  # noqa: E402
from sea_vsic_ros.nodes.vsic_controller import TUNABLE as CTRL_TUNABLE  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = [os.path.join(ROOT, 'config', 'brake_pedal.yaml')]
APPLIED = re.compile(r'applied at the cycle of stamp ([0-9.]+) s: (\{.*\})')
CTRL, REF = 'vsic_controller', 'reference_generator'
PAIRS = int(os.environ.get('SEA_VSIC_FUZZ_PAIRS', '30'))
RANDOM = int(os.environ.get('SEA_VSIC_FUZZ_RANDOM', '80'))
COUNTS = {'separate': (PAIRS, RANDOM),
          'composed': (int(os.environ.get('SEA_VSIC_FUZZ_COMPOSED_PAIRS', str(PAIRS))),
                       int(os.environ.get('SEA_VSIC_FUZZ_COMPOSED_RANDOM', str(RANDOM))))}
SHARED_NAMES = ('environment.type', 'environment.stiffness', 'environment.damping',
                'environment.mass', 'environment.cutoff', 'environment.filter_stiffness')
C0 = {'torque_controller.kp': 10.0, 'motion_controller.kp': 0.0576}
E0 = {'environment.stiffness': 100.0, 'environment.damping': 0.0}


def overrides(mode):
    plant = {'coupling.type': 'motion_source', 'excitation.type': 'sine',
             'excitation.amplitude': 0.02, 'excitation.frequency': 12.566,
             'loop.mode': mode}
    if mode == 'lockstep':
        plant.update({'lockstep.wait_subscribers': 2, 'lockstep.autostart': True})
    return {'plant_sim': plant, CTRL: {'loop.mode': mode}, REF: {'loop.mode': mode}}


def initial_sets():
    ctrl = node_parameters(CTRL, FILES)
    ref = node_parameters(REF, FILES)
    return ctrl, ref


_VERDICTS: dict = {}


def delay_of(layout: str) -> int:
    """The delay the guard of ``layout`` judges the sampled loop at (a separate
    controller cannot tell its plant: the largest)."""
    return analysis.layout_delay('composed' if layout == 'composed' else 'any')


def passive(ctrl: dict, ref: dict, delay: int = 0) -> bool:
    """The project's exact test on the pair (the controller's model choice, at the
    layout's delay)."""
    flat = dict(ctrl)
    flat.update({k: ref[k] for k in SHARED_NAMES})
    key = (tuple(sorted(flat.items())), delay)
    if key not in _VERDICTS:
        cfg = SystemConfig.from_flat(flat)
        _VERDICTS[key] = bool(analysis.check_passivity(cfg, model=cfg.passivity_model,
                                                       delay_samples=delay).passive)
    return _VERDICTS[key]


def timeline(log: str, start: dict) -> tuple[list[int], list[dict]]:
    """(stamps, sets): the set in force from stamps[i] on is sets[i]."""
    stamps, sets, cur = [-1], [dict(start)], dict(start)
    for stamp, staged in APPLIED.findall(log):
        cur = dict(cur, **ast.literal_eval(staged))
        stamps.append(int(round(float(stamp) * 1e9)))
        sets.append(cur)
    return stamps, sets


def at(tl, stamp):
    stamps, sets = tl
    return sets[bisect.bisect_right(stamps, stamp) - 1]


def judge(ctrl_log: str, ref_log: str, mode: str, period_ns: int, delay: int = 0):
    """Every pair of sets in force at some cycle: (number judged, non-passive pairs)."""
    c_start, r_start = initial_sets()
    tc, tr = timeline(ctrl_log, c_start), timeline(ref_log, r_start)
    # the pairs only change at a change stamp of either node (and one period after, in
    # real time, where the controller still uses the previous reference)
    points = sorted(set(tc[0][1:]) | set(tr[0][1:]) | {0})
    pairs, bad = set(), []
    for k in points:
        lags = (0, period_ns) if mode == 'realtime' else (0,)
        for lag in lags:
            for kk in (k, k + lag):
                pc, pr = at(tc, kk), at(tr, kk - lag)
                key = (tuple(sorted(pc.items())), tuple(sorted(pr.items())))
                if key in pairs:
                    continue
                pairs.add(key)
                if not passive(pc, pr, delay):
                    bad.append((kk, {n: pc[n] for n in CTRL_TUNABLE},
                                {n: pr[n] for n in SHARED_NAMES}))
    return len(pairs), len(tc[0]) - 1, len(tr[0]) - 1, bad


class Sender:
    """Two SetParameters requests sent back to back (the same instant, microseconds
    apart) from the probe's thread, answers awaited together."""

    def __init__(self, probe: Probe):
        self.probe = probe
        self.clients = {n: probe.node.create_client(SetParameters, f'{NS}/{n}/set_parameters')
                        for n in (CTRL, REF)}
        for cl in self.clients.values():
            assert cl.wait_for_service(timeout_sec=20.0)

    def send(self, requests: dict[str, dict], timeout=20.0) -> dict[str, bool]:
        futs = {}
        for node, values in requests.items():
            req = SetParameters.Request(parameters=[param_msg(k, v) for k, v in values.items()])
            futs[node] = self.clients[node].call_async(req)
        end = time.monotonic() + timeout
        while not all(f.done() for f in futs.values()):
            assert time.monotonic() < end, 'no answer to a SetParameters request'
            time.sleep(0.001)
        return {n: all(r.successful for r in f.result().results) for n, f in futs.items()}


def simultaneous_pair(rng, delay: int = 0):
    """(C1, E1): each passive with the other's old value, jointly non-passive."""
    c_start, r_start = initial_sets()
    while True:
        if rng.random() < 0.5:
            c1 = {'torque_controller.kp': rng.choice([20.0, 30.0, 50.0])}
        else:
            c1 = {'motion_controller.kp': rng.choice([0.1, 0.15, 0.2])}
        e1 = {'environment.stiffness': round(rng.uniform(254.5, 263.4), 3)}
        ctrl1, ref1 = dict(c_start, **c1), dict(r_start, **e1)
        if passive(ctrl1, r_start, delay) and passive(c_start, ref1, delay) \
                and not passive(ctrl1, ref1, delay):
            return c1, e1


def random_request(rng, node):
    """A random single or multi-parameter change of one node (values near and far from
    the passive boundary, some nonsense)."""
    if node == CTRL:
        pool = {'torque_controller.kp': (0.5, 80.0), 'motion_controller.kp': (0.0, 0.4),
                'torque_controller.ki': (0.0, 50.0)}
    else:
        pool = {'environment.stiffness': (0.0, 400.0), 'environment.damping': (0.0, 3.0)}
    names = rng.sample(sorted(pool), rng.randint(1, min(2, len(pool))))
    out = {}
    for n in names:
        lo, hi = pool[n]
        out[n] = round(rng.uniform(lo, hi), 4) if rng.random() > 0.05 else -1.0
    return out


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('layout', ['separate', 'composed'])
@pytest.mark.parametrize('mode', ['lockstep', pytest.param('realtime', marks=pytest.mark.realtime)])
def test_joint_guarantee_fuzz(ros_env, tmp_path, mode, layout):
    PAIRS, RANDOM = COUNTS[layout]
    rng = random.Random((11 if mode == 'lockstep' else 12) + (layout == 'composed') * 100)
    probe = Probe(record=())
    outcomes = {'one': 0, 'both': 0, 'none': 0}
    random_sent = 0
    failed_resets = 0
    try:
        with Bringup(FILES, overrides=overrides(mode), env=ros_env,
                     log_dir=str(tmp_path), layout=layout) as b:
            b.wait_connected(timeout=60)
            probe.wait_diagnostics(CTRL, lambda d: d.get('peer_parameters_known') == 'true',
                                   30)
            s = Sender(probe)
            t0 = time.monotonic()
            # -- simultaneous pairs -------------------------------------------------------
            for _ in range(PAIRS):
                c1, e1 = simultaneous_pair(rng, delay_of(layout))
                got = s.send({CTRL: c1, REF: e1})
                n = sum(got.values())
                outcomes['both' if n == 2 else 'one' if n == 1 else 'none'] += 1
                # back to (C0, E0), the accepted side first (its reset is always passive)
                for node in sorted(got, key=lambda k: not got[k]):
                    # (a reset is passive; only a reservation timing out on a loaded
                    # machine can refuse it: asked again, at most twice)
                    if got[node] and not any(all(s.send({node: C0 if node == CTRL
                                                         else E0}).values())
                                             for _ in range(3)):
                        failed_resets += 1
            t_pairs = time.monotonic() - t0
            # -- random requests: one node, or both at once --------------------------------
            while random_sent < RANDOM:
                if rng.random() < 0.1:
                    s.send({REF: E0})
                    s.send({CTRL: C0})
                nodes = [CTRL, REF] if rng.random() < 0.5 else [rng.choice([CTRL, REF])]
                s.send({n: random_request(rng, n) for n in nodes})
                random_sent += len(nodes)
            t_random = time.monotonic() - t0 - t_pairs
            time.sleep(0.5)        # the last changes reach a cycle boundary
            d = probe.wait_diagnostics(CTRL, lambda d: True, 5)
            ctrl_log, ref_log = b.log(CTRL), b.log(REF)
    finally:
        probe.close()
    print(f'{layout} {mode}: {PAIRS} simultaneous pairs in {t_pairs:.1f} s: {outcomes}; '
          f'{random_sent} random requests in {t_random:.1f} s')
    period_ns = c.period_ns(1000.0)
    n_pairs, n_ctrl, n_ref, bad = judge(ctrl_log, ref_log, mode, period_ns, delay_of(layout))
    print(f'{layout} {mode}: {n_ctrl} controller and {n_ref} reference-generator sets '
          f'applied, {n_pairs} distinct pairs in force judged, {len(bad)} non-passive')
    assert not bad, f'{len(bad)} non-passive pairs in force, e.g. {bad[:3]}'
    assert outcomes['both'] == 0, outcomes
    assert failed_resets == 0
    # not vacuous: the pairs really were sent and one side of each got through; the random
    # requests changed both nodes many times
    assert outcomes['one'] >= 0.9 * PAIRS, outcomes
    assert n_ctrl >= PAIRS // 3 and n_ref >= PAIRS // 3, (n_ctrl, n_ref)
    assert d.get('joint_fault', 'none') == 'none', d.get('joint_fault')
