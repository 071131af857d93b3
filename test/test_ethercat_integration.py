"""The real pysoem master against the project's software EtherCAT slave (root only).

Each test runs one scenario of ``sea_vsic_ros.ethercat.soft_slave.scenarios`` inside a
network namespace the test creates, with both ends of a veth pair in it (no frame can
leave it), and checks what the scenario measured. Without root the tests skip LOUDLY.

The bridge runs with ``wkc_miss_limit`` = MISS_LIMIT (20 cycles, 20 ms at 1 kHz) instead
of the pedal's 3: the soft slave is a Python process on a shared 2-core VM, and a 3 ms
gap in its answers (host CPU steal, which SCHED_FIFO cannot prevent) is a normal event
there, not a fault of the master, and a few such gaps can fall next to each other. The
consecutive-miss trip itself is tested exactly in test_ethercat_bridge.py; the link and
restart scenarios below still trip (hundreds of misses); total misses stay bounded.
"""

import json
import subprocess
import sys

import pytest

from sea_vsic_ros.ethercat.soft_slave.netns import in_netns, virtual_segment, why_unavailable

pytestmark = [pytest.mark.root]

REASON = why_unavailable()
if REASON:
    print(f'\n*** EtherCAT integration tests SKIPPED: {REASON} ***\n', file=sys.stderr)


@pytest.fixture(scope='module')
def segment():
    if REASON:
        pytest.skip(f'EtherCAT integration tests need a private network namespace: {REASON}')
    with virtual_segment('sv_ecat') as ns:
        yield ns


MISS_LIMIT = 20


def miss_bound(cycles, host_steal):
    """Isolated working-counter misses allowed: 2 % of the cycles, at least 10, plus the
    share of the run's CPU time the host took (/proc/stat steal): a slave the host does
    not run cannot answer; under load the soft slave also runs slower than the master,
    so the 2 % covers the cycles it answers late without being a fault of the master."""
    return max(10, (0.02 + host_steal) * cycles)


def scenario(ns, name, *extra, timeout=60):
    argv = [sys.executable, '-m', 'sea_vsic_ros.ethercat.soft_slave.scenarios', name,
            '--rt-priority', '30', '--wkc-miss-limit', str(MISS_LIMIT), *extra]
    r = subprocess.run(in_netns(ns, argv), capture_output=True, text=True, timeout=timeout)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith('RESULT ')]
    assert r.returncode == 0 and lines, f'scenario {name} failed:\n{r.stdout}\n{r.stderr}'
    return json.loads(lines[-1][len('RESULT '):])


def test_bringup_identity_sdos_and_two_pdo_mappings(segment):
    res = scenario(segment, 'bringup')
    main, ee = res['main'], res['ee_encoder']
    assert main['sizes'] == [9, 19] and ee['sizes'] == [5, 14]     # remapped PDOs
    for r in (main, ee):
        assert r['al'].startswith('OP') and r['expected_wkc'] == 3
        assert r['operation_enabled'] and r['tau_s_consistent'] and not r['latched'], r
        assert r['wkc_misses'] <= miss_bound(r['cycles'], res['host_steal_fraction']), r
    assert main['kv_sdo'] == pytest.approx(0.0576)                  # startup SDO landed


def test_lost_mailbox_replies_are_repeated_by_soems_repeat_request(segment):
    # the slave loses the first 4 frames that emptied its read mailbox (SDO answers);
    # SOEM toggles the SM1 repeat request and reads the answer again each time, so the
    # start-up SDOs and the CoE readout of the mapping land on the first bring-up.
    # (Without the repeat in the soft ESC: each loss is a WkcError of an SDO; 6 exceed
    # the bridge's 3 bring-up attempts.)
    res = scenario(segment, 'bringup', '--drop-mailbox-replies', '4')
    main = res['main']
    assert main['sizes'] == [9, 19] and res['ee_encoder']['sizes'] == [5, 14], res
    assert main['kv_sdo'] == pytest.approx(0.0576) and main['operation_enabled']
    # each of the 4 losses is answered by a repeat request before anything else; a frame
    # the loaded host loses on its own is repeated too, so count the drops, not repeats
    events = res['mailbox_events']
    drops = [i for i, e in enumerate(events) if 'dropped the reply' in e]
    assert len(drops) == 4, events
    assert all(i + 1 < len(events) and 'mailbox repeat request' in events[i + 1]
               for i in drops), events
    assert not any('attempt' in m and 'failed' in m for m in main['bridge_log']), main


def test_vsic_loop_through_the_bridge_renders_the_virtual_spring(segment):
    res = scenario(segment, 'rendering', '--seconds', '3')
    assert res['operation_enabled'] and not res['latched'], (res['trip_reason'], res)
    # the operator (position source, 0.08 rad at 0.5 Hz) feels tau_s = Kref th_e with
    # Kref = 40 Nm/rad rendered through the K = 252 Nm/rad spring: least-squares slope
    assert res['slope_enabled'] == pytest.approx(res['kref'], rel=0.15), res
    assert res['tau_s_peak'] > 0.5 * res['kref'] * 0.08
    assert res['tau_error_rms'] < 0.35 * res['tau_s_peak'], res
    # isolated working-counter misses come from the shared box, not the master: on a
    # quiet box there are none (benchmarks/bench_ethercat.py), so the bound scales with
    # the CPU time the host took (miss_bound)
    assert res['wkc_misses'] <= miss_bound(res['cycles'], res['host_steal_fraction']), res


def test_stalled_master_trips_the_slave_watchdog_then_recovers_on_enable(segment):
    res = scenario(segment, 'stall')
    assert res['before']['operation_enabled']
    assert res['al_code_during_stall'] == 0x001B, res                # SM watchdog
    assert any('watchdog expired' in e for e in res['slave_events'])
    assert res['recovered'] and res['latched']                      # safe state, latched
    assert res['drive_state_after_recovery'] in ('fault', 'switch_on_disabled')
    assert res['after_enable']['operation_enabled'], res


def test_link_pulled_300ms_ends_safe_and_recovers_cleanly_after_enable(segment):
    res = scenario(segment, 'link')
    assert res['before']['operation_enabled']
    assert 0.29 <= res['link_down_s'] < 0.4
    assert res['tripped'] and res['latched']
    assert res['trips'].get('wkc_loss', 0) + res['trips'].get('al_state', 0) >= 1
    assert res['recovered'] and res['al_after_recovery'].startswith('OP')
    assert res['drive_state_after_recovery'] != 'operation_enabled'
    assert res['after_enable']['operation_enabled'], res


def test_restarted_slave_ends_safe_and_recovers_cleanly_after_enable(segment):
    res = scenario(segment, 'restart')
    assert res['slave_starts'] == 2 and res['tripped'] and res['latched']
    assert res['recovered'] and sum(res['recoveries'].values()) == 1
    assert res['drive_state_after_recovery'] != 'operation_enabled'
    assert res['after_enable']['operation_enabled'], res
