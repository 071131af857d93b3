"""The computational delay of each layout, measured (ROS-free): a torque pulse commanded
in answer to sample k first moves sample k + 1 + d. ``analysis.sampled.
LAYOUT_DELAY_SAMPLES`` (what the guard's sampled model uses) must equal what is measured
here, so a change of a plant host's cycle order that adds a sample of delay fails."""

from pathlib import Path

import numpy as np
import pytest

from sea_vsic_ros.analysis import layout_delay
from sea_vsic_ros.analysis.sampled import LAYOUT_DELAY_SAMPLES
from sea_vsic_ros.ethercat.bridge import BridgeParams, EthercatBridge
from sea_vsic_ros.ethercat.fake_transport import FakeTransport
from sea_vsic_ros.ethercat.slave_config import load_slave_config
from sea_vsic_ros.runtime.cycle import Cycle
from sea_plant_sim.offline import build_simulator, node_parameters
from sea_plant_sim.plant_sim_node import build_supervisor

ROOT = Path(__file__).resolve().parents[1]
PEDAL = [str(ROOT / 'config' / 'brake_pedal.yaml')]
K0, STEPS, PULSE = 20, 30, 1.0


def first_moved(with_pulse, without) -> int:
    diff = np.abs(np.asarray(with_pulse) - np.asarray(without))
    return int(np.flatnonzero(diff > 1e-12 * max(1.0, np.max(np.abs(without))) + 1e-15)[0])


def sim_cycle_velocities(pulse: bool) -> list[float]:
    """The composed cycle (runtime.cycle.Cycle: read -> controller -> plant.step), the
    plant step the three-process plant also runs for the command answering its state."""
    fp = node_parameters('plant_sim', PEDAL, {'coupling.type': 'free'})
    sim = build_simulator(fp)
    k = {'k': -1}

    def controller(m, tau_d):
        k['k'] += 1
        return PULSE if (pulse and k['k'] == K0) else 0.0

    out = []
    cycle = Cycle(sim, lambda m: 0.0, controller, build_supervisor(sim, fp))
    for i in range(STEPS):
        out.append(cycle.step(i, i * 1_000_000).sample.w_m)
    return out


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def ethercat_velocities(pulse: bool, composed: bool) -> list[float]:
    """The bridge against the fake transport (the soft slave's drive model behind it):
    standalone ``step()`` with the latest ``set_command`` (the command answering sample
    k arrives before cycle k + 1), or the composed ``read_cycle``/``write_cycle``."""
    cfg = load_slave_config(ROOT / 'config' / 'ethercat' / 'sea_pedal_drive.yaml')
    clock = Clock()
    fake = FakeTransport(clock=clock)
    bridge = EthercatBridge(fake, cfg, BridgeParams(enable_ramp_s=0.0), clock=clock)
    bridge.bring_up()
    ok, msg = bridge.set_enabled(True)
    assert ok, msg
    for _ in range(10):
        clock.t += 0.001
        bridge.set_command(0.0)
        bridge.step()
    out, command = [], 0.0
    for i in range(STEPS):
        clock.t += 0.001
        if composed:
            s = bridge.read_cycle()
        else:
            bridge.set_command(command)
            s = bridge.step()
        assert s is not None
        out.append(s.w_m)
        command = PULSE if (pulse and i == K0) else 0.0      # the answer to sample i
        if composed:
            bridge.write_cycle(command)
    return out


@pytest.mark.parametrize('layout', ['composed', 'suite'])
def test_simulated_plant_delay_is_zero(layout):
    d = first_moved(sim_cycle_velocities(True), sim_cycle_velocities(False)) - K0 - 1
    assert d == layout_delay(layout) == 0


@pytest.mark.parametrize('composed', [False, True])
def test_ethercat_bridge_delay_is_one_sample(composed):
    d = first_moved(ethercat_velocities(True, composed),
                    ethercat_velocities(False, composed)) - K0 - 1
    assert d == layout_delay('ethercat') == 1


def test_any_is_the_largest():
    assert layout_delay('any') == max(v for k, v in LAYOUT_DELAY_SAMPLES.items() if k != 'any')
    with pytest.raises(ValueError, match='unknown layout'):
        layout_delay('carrier pigeon')


# -- the three-process suite over DDS --------------------------------------------------
# plant_sim counts, per integration step, how many samples older than the step's own
# state k the applied command is (diagnostics ``command_delay_samples``: "delay:steps").
# With the ZOH order checked above (a command applied over [t_k, t_k+1) first moves
# sample k + 1), that count is the loop's computational delay, cycle by cycle.

DDS_SECONDS = 4.0       # of 1 kHz running measured, after the start-up


def delay_counts(diag: dict) -> dict[int, int]:
    text = diag.get('command_delay_samples', '')
    return {int(d): int(n) for d, n in (item.split(':') for item in text.split())}


def measured_delays(before: dict[int, int], after: dict[int, int]) -> dict[int, int]:
    return {d: after[d] - before.get(d, 0) for d in after if after[d] > before.get(d, 0)}


def report_delays(mode: str, counts: dict[int, int]) -> str:
    total = sum(counts.values())
    return (f'three-process suite, {mode}, 1 kHz: {total} steps; ' +
            ', '.join(f'delay {d}: {100.0 * n / total:.2f} %' for d, n in sorted(counts.items())))


@pytest.mark.ros
@pytest.mark.slow
def test_three_process_suite_delay_in_lockstep(ros_env, tmp_path):
    """Lockstep: the plant integrates [t_k, t_k+1) only with the answer to state k, so
    every step runs at delay 0 over DDS."""
    import sys
    import time
    sys.path.insert(0, str(Path(__file__).parent))
    from nodes_support import Probe
    from sea_vsic_ros.bringup import Bringup
    probe = Probe(record=())
    try:
        with Bringup(PEDAL, env=ros_env, log_dir=str(tmp_path), layout='separate') as b:
            b.wait_connected(timeout=40)
            before = delay_counts(probe.wait_diagnostics(
                'plant_sim', lambda d: int(d['step']) > 500, 30))
            time.sleep(DDS_SECONDS)
            after = delay_counts(probe.wait_diagnostics(
                'plant_sim', lambda d: sum(delay_counts(d).values()) >
                sum(before.values()) + 1000, 30))
    finally:
        probe.close()
    counts = measured_delays(before, after)
    print('\n' + report_delays('lockstep', counts))
    assert set(counts) == {layout_delay('suite')} == {0}, counts


@pytest.mark.realtime
@pytest.mark.ros
@pytest.mark.slow
def test_three_process_suite_delay_in_real_time(ros_env, tmp_path):
    """Real time at 1 kHz (SCHED_FIFO when root): the plant steps every Ts with the
    latest command; the answer to state k holds over [t_k, t_k+1) when it arrived
    before the next deadline (delay 0), else an older one does (delay 1, 2, ...). The
    distribution is printed; the documented delay of the layout (0, what
    ``LAYOUT_DELAY_SAMPLES['suite']`` says) must be the delay of most steps, and the
    guard's 'any' (the controller's own process) must cover nearly all of them.

    A step that the machine held up (a stalled CPU, host steal) runs with an older
    command whatever the suite does, so both bounds give way by the share of the
    window an empty loop above the suite's priority was held up on the worst CPU
    (``MachineBaseline``, measured beside the run)."""
    import os
    import sys
    import time
    sys.path.insert(0, str(Path(__file__).parent))
    from nodes_support import Probe
    from test_nodes_faults import OVERRIDES, running_unlatched
    from sea_vsic_ros.bringup import Bringup
    from sea_vsic_ros.runtime.baseline import MachineBaseline
    probe = Probe(record=())
    base = MachineBaseline(priority=11 if os.geteuid() == 0 else 0).start()
    try:
        with Bringup(PEDAL, overrides=OVERRIDES, env=ros_env, log_dir=str(tmp_path),
                     layout='separate') as b:
            b.wait_connected(timeout=40)
            before = delay_counts(running_unlatched(probe))
            # the steps counted lie between the plant's two reports: from shortly before
            # this one was received to the receipt of the last
            t0 = time.monotonic_ns() - 100_000_000
            time.sleep(DDS_SECONDS)
            after = delay_counts(probe.wait_diagnostics(
                'plant_sim', lambda d: sum(delay_counts(d).values()) >
                sum(before.values()) + 0.5 * 1000 * DDS_SECONDS, 10))
            t1 = time.monotonic_ns()
            plant = probe.last_diagnostics('plant_sim')
    finally:
        probe.close()
        base.stop()
    assert plant.get('latched') == 'false', plant
    counts = measured_delays(before, after)
    total = sum(counts.values())
    lost = base.lost_fraction(t0, t1)
    print('\n' + report_delays('real time', counts) +
          f'\nmachine held an empty loop up {100 * lost:.2f} % of the window')
    share = {d: n / total for d, n in counts.items()}
    assert layout_delay('suite') == 0
    assert share.get(0, 0.0) >= max(share.values()) - lost, (share, lost)
    assert sum(v for d, v in share.items() if d <= layout_delay('any')) >= 0.99 - lost, \
        (share, lost)
