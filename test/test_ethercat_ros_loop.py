"""Full loop through ROS (root): ethercat_bridge node + vsic_controller + reference_generator
close the VSIC loop through the real pysoem master and the soft slave, inside a network
namespace the test creates (DDS stays on its loopback; no EtherCAT frame leaves it).

The controller and reference generator run with SCHED_FIFO 10 on all their threads
(chrt), the bridge's cycle thread and the soft slave with SCHED_FIFO 30. Run at 500 Hz: on this shared 2-core machine the three Python nodes plus the soft slave
do not keep up with 1 kHz through DDS (state->command latency grows to tens of ms and the
bridge's stale-command watchdog trips, as it should). The EtherCAT cycle alone holds
1 kHz (benchmarks/bench_ethercat.py). The stale-command timeout is 150 ms here: the DDS
pipeline of the loaded box has occasional 50 ms stalls (the 50 ms default then trips
the safe state; that path is tested in test_ethercat_node.py and test_ethercat_bridge.py).
"""

import json
import subprocess
import sys

import pytest

from sea_vsic_ros.ethercat.soft_slave.netns import in_netns, virtual_segment, why_unavailable

pytestmark = [pytest.mark.root, pytest.mark.ros, pytest.mark.slow]
REASON = why_unavailable()
if REASON:
    print(f'\n*** EtherCAT ROS loop test SKIPPED: {REASON} ***\n', file=sys.stderr)


def _run_loop(ros_env):
    with virtual_segment('sv_ros') as ns:
        argv = [sys.executable, '-m', 'sea_vsic_ros.ethercat.soft_slave.ros_loop',
                '--rate', '500', '--seconds', '3', '--rt-priority', '30',
                '--command-timeout', '0.15', '--node-rt-priority', '10']
        r = subprocess.run(in_netns(ns, argv), capture_output=True, text=True, timeout=150,
                           env=ros_env)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith('RESULT ')]
    assert r.returncode == 0 and lines, f'{r.stdout[-3000:]}\n{r.stderr[-3000:]}'
    res = json.loads(lines[-1][7:])
    return res, res['diag_last'][1]


def test_vsic_nodes_render_the_spring_through_the_ethercat_bridge(ros_env):
    if REASON:
        pytest.skip(f'EtherCAT ROS loop test needs a private network namespace: {REASON}')
    for attempt in range(2):
        res, diag = _run_loop(ros_env)
        if diag['trips'] == "{'estop': 1}":
            break
        # a trip other than the estop is the bridge's safety doing its job after a stall
        # of the whole box (seen once in ~10 full-suite runs: the 100 ms process-data
        # watchdog of the slave, {'al_state': 1}); say so loudly and run once more
        print(f'\n*** EtherCAT ROS loop attempt {attempt + 1}: unexpected trips '
              f'{diag["trips"]} (rate {diag.get("rate_hz")} Hz); retrying once ***\n',
              file=sys.stderr)
    assert res['enable'][0], res['enable']
    assert diag['trips'] == "{'estop': 1}", (diag, res['bridge_log_tail'])  # only estop
    # spring Kref = 100 Nm/rad of config/brake_pedal.yaml rendered at the pedal
    # (least-squares tau_s / th_e; the DDS round trip adds a variable delay to the loop,
    # which moves the rendered stiffness on a loaded machine: a band, not a point)
    lat = (diag.get('latency_p50_ms'), diag.get('latency_p99_ms'))
    assert 0.6 * res['kref'] < res['slope_enabled'] < 1.25 * res['kref'], (res, lat)
    assert res['tau_m_peak_enabled'] > 1.0           # the motor did work
    assert float(diag['rate_hz']) == pytest.approx(500, rel=0.1)   # the bridge's own cycle
    assert res['estop'][0] and res['tau_m_max_after_estop'] == 0.0
    assert res['exit_codes']['ethercat_bridge'] == 0
