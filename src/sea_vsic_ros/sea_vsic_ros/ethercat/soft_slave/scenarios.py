"""Scenarios of the real SOEM master (pysoem) against the soft slave on a veth pair.

Run INSIDE the namespace made by ``netns.virtual_segment`` (root)::

    ip netns exec NS python -m sea_vsic_ros.ethercat.soft_slave.scenarios NAME [--seconds S]

Each scenario starts its own soft slave on SLAVE_IF, drives the bridge on MASTER_IF,
and prints one JSON line ``RESULT {...}`` with what it measured. Scenarios:
``bringup`` (identity, startup SDOs, two different PDO mappings, OP), ``rendering``
(VSIC core controller + reference generator close the loop through the bridge:
virtual spring), ``stall`` (stalled master trips the slave watchdog), ``link`` (link
down 300 ms), ``restart`` (slave process restarted), ``bench`` (timing at 1 kHz).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from ...config import SystemConfig
from ...core.controller import ControllerLimits, VSICController
from ...core.reference import ReferenceGenerator
from ..bridge import BridgeParams, EthercatBridge
from ..cycle_thread import CycleThread
from ..slave_config import load_slave_config
from ..transport import PysoemTransport
from .netns import MASTER_IF, SLAVE_IF


def _config_dir() -> Path:
    for parent in Path(__file__).resolve().parents:
        if (parent / 'config' / 'ethercat').is_dir():
            return parent / 'config' / 'ethercat'
    raise FileNotFoundError('config/ethercat not found above ' + __file__)


CFG = _config_dir() / 'sea_pedal_drive.yaml'
EE_CFG = _config_dir() / 'sea_pedal_drive_ee_encoder.yaml'


def cpu_times() -> tuple[float, float]:
    """(all, steal) CPU time of the machine so far [s], from /proc/stat: steal is the
    time the hypervisor ran something else while this VM wanted the CPU."""
    with open('/proc/stat') as fh:
        fields = [int(x) for x in fh.readline().split()[1:]]
    tick = os.sysconf('SC_CLK_TCK')
    return sum(fields[:8]) / tick, (fields[7] if len(fields) > 7 else 0) / tick


def steal_fraction(before: tuple[float, float], after: tuple[float, float]) -> float:
    """Share of the machine's CPU time the host took between two ``cpu_times()``."""
    return round((after[1] - before[1]) / max(1e-9, after[0] - before[0]), 4)


class Slave:
    """The soft slave as a child process (own process group, so it dies with us)."""

    def __init__(self, amplitude=0.05, frequency=0.5, log_path=None, rt_priority=0,
                 drop_mailbox_replies=0):
        self.args = [sys.executable, '-m', 'sea_vsic_ros.ethercat.soft_slave', SLAVE_IF,
                     '--amplitude', str(amplitude), '--frequency', str(frequency),
                     '--rt-priority', str(rt_priority),
                     '--drop-mailbox-replies', str(drop_mailbox_replies)]
        self.log_path = log_path or f'/tmp/soft_slave_{os.getpid()}.log'
        self.proc = None
        self.starts = 0

    def start(self):
        self.log = open(self.log_path, 'a')
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=self.log,
                                     text=True, start_new_session=True)
        line = self.proc.stdout.readline()
        if not line.startswith('READY'):
            raise RuntimeError(f'soft slave did not start: {line!r}')
        self.starts += 1
        return self

    def kill(self):
        if self.proc and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(5)

    def stop(self):
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(3)
            except subprocess.TimeoutExpired:
                self.kill()

    def events(self):
        return Path(self.log_path).read_text().splitlines()


def _bridge(cfg_path=CFG, **kw) -> EthercatBridge:
    sys_cfg = SystemConfig()
    params = BridgeParams(stiffness=sys_cfg.plant.stiffness,
                          transmission_ratio=sys_cfg.plant.transmission_ratio,
                          wkc_miss_limit=RT['wkc_miss_limit'], **kw)
    logs = []
    b = EthercatBridge(PysoemTransport(MASTER_IF), load_slave_config(cfg_path), params,
                       log=lambda m: logs.append(f'{time.monotonic():.3f} {m}'))
    b.logs = logs
    return b


def _wait(pred, timeout, step=0.01):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if pred():
            return True
        time.sleep(step)
    return pred()


class Feeder:
    """Stands in for the controller: answers every sample with a command."""

    def __init__(self, bridge, value=0.0):
        self.bridge, self.value, self.samples = bridge, value, []

    def __call__(self, s):
        self.samples.append(s)
        self.bridge.set_command(self.value)


def _enable_and_wait(b, timeout=1.5):
    ok, msg = b.set_enabled(True)
    reached = ok and _wait(lambda: b.last_sample is not None and b.last_sample.enabled,
                           timeout)
    return {'enable_ok': ok, 'enable_msg': msg, 'operation_enabled': bool(reached)}


RT = {'priority': 0, 'wkc_miss_limit': BridgeParams.wkc_miss_limit}


def _cycle(b, cb):
    return CycleThread(b, cb, rt_priority=RT['priority'])


def _run_cycle(b, feeder, seconds):
    th = _cycle(b, feeder)
    th.start()
    time.sleep(seconds)
    return th


def scenario_bringup(args) -> dict:
    slave = Slave(rt_priority=args.rt_priority,
                  drop_mailbox_replies=args.drop_mailbox_replies).start()
    out = {}
    cpu0 = cpu_times()
    try:
        for name, path in (('main', CFG), ('ee_encoder', EE_CFG)):
            b = _bridge(path)
            b.bring_up()
            feeder = Feeder(b)
            th = _run_cycle(b, feeder, 0.3)
            en = _enable_and_wait(b)
            time.sleep(0.3)
            th.stop()
            th.join()
            s = b.last_sample
            out[name] = {'sizes': list(b.t.io_sizes(0)), 'al': b.al.describe(),
                         'expected_wkc': b.t.expected_wkc, 'wkc_misses': b.wkc_misses,
                         'kv_sdo': round(__import__('struct').unpack(
                             '<f', b.t.sdo_read(0, 0x2010, 0))[0], 6),
                         'tau_s_consistent': abs(s.tau_s - 252.0 * (s.th_e - s.th_m)) < 1e-6,
                         'cycles': b.cycles, 'latched': b.latched,
                         'trip_reason': b.trip_reason,
                         'samples': len(feeder.samples), 'bridge_log': b.logs[-6:], **en}
            b.set_enabled(False)
            b.t.close()
    finally:
        slave.stop()
    out['host_steal_fraction'] = steal_fraction(cpu0, cpu_times())
    out['slave_events'] = [e for e in slave.events() if 'AL' in e][-8:]
    out['mailbox_events'] = [e for e in slave.events() if 'mailbox' in e]
    return out


def scenario_rendering(args) -> dict:
    kref = 40.0
    cfg = SystemConfig().with_values(**{'environment.type': 'spring',
                                        'environment.stiffness': kref,
                                        'command_mode': args.mode})
    slave = Slave(amplitude=0.08, frequency=0.5, rt_priority=args.rt_priority).start()
    try:
        b = _bridge(CFG, command_mode=args.mode)
        b.bring_up()
        ctrl = VSICController(cfg, ControllerLimits(torque_limit=30.0))
        ref = ReferenceGenerator(cfg.environment, cfg.loop.period)
        log = []

        def on_sample(s):
            tau_d = ref.step(s.th_e)
            out = ctrl.step(s.th_m, s.th_e, tau_d)
            b.set_command(out.command if s.enabled else 0.0)
            log.append((s.th_e, s.tau_s, tau_d, s.enabled, s.tau_m))

        th = _cycle(b, on_sample)
        cpu0 = cpu_times()
        th.start()
        time.sleep(0.2)
        en = _enable_and_wait(b)
        time.sleep(args.seconds)
        th.stop()
        th.join()
        steal = steal_fraction(cpu0, cpu_times())
        on = [r for r in log if r[3]][-int(2.5 * 1000):]
        off = [r for r in log if not r[3]][:500]
        slope = lambda rows: (sum(a * c for a, c, *_ in rows) /  # noqa: E731
                              max(1e-12, sum(a * a for a, *_ in rows)))
        err = [abs(r[1] - r[2]) for r in on]
        res = {**en, 'mode': args.mode, 'kref': kref, 'K': 252.0, 'n_enabled': len(on),
               'slope_enabled': slope(on) if on else None,
               'slope_disabled': slope(off) if off else None,
               'tau_error_rms': math.sqrt(sum(e * e for e in err) / len(err)) if err else None,
               'tau_s_peak': max(abs(r[1]) for r in on) if on else None,
               'tau_m_peak': max(abs(r[4]) for r in on) if on else None,
               'tau_m_peak_first_100ms': max(abs(r[4]) for r in [x for x in log if x[3]][:100])
               if on else None,
               'wkc_misses': b.wkc_misses, 'cycles': len(log), 'latched': b.latched,
               'trip_reason': b.trip_reason, 'host_steal_fraction': steal,
               **{k: v for k, v in b.snapshot().items()
                                                 if k.startswith('period_')}}
        b.set_enabled(False)
        b.t.close()
    finally:
        slave.stop()
    return res


def _fault_scenario(args, fault) -> dict:
    slave = Slave(rt_priority=args.rt_priority).start()
    try:
        b = _bridge(CFG, recovery_min_interval_s=0.3)
        b.bring_up()
        feeder = Feeder(b)
        th = _run_cycle(b, feeder, 0.3)
        before = _enable_and_wait(b)
        time.sleep(0.2)
        th, detail = fault(b, feeder, th, slave)
        recovered = _wait(lambda: b.phase == 'operational', 8.0)
        time.sleep(0.2)
        after_recovery = {'phase': b.phase, 'latched': b.latched,
                          'trip_reason': b.trip_reason,
                          'drive_state_after_recovery': b.snapshot()['drive_state'],
                          'al_after_recovery': b.al.describe()}
        again = _enable_and_wait(b, 2.0)
        time.sleep(0.2)
        th.stop()
        th.join()
        res = {'before': before, **detail, 'recovered': recovered, **after_recovery,
               'after_enable': again, 'trips': dict(b.trips),
               'recoveries': dict(b.recoveries), 'wkc_misses': b.wkc_misses,
               'logs': b.logs[-12:]}
        b.set_enabled(False)
        b.t.close()
    finally:
        slave.stop()
    res['slave_events'] = [e for e in slave.events() if 'AL' in e or 'watchdog' in e][-40:]
    return res


def scenario_stall(args) -> dict:
    def fault(b, feeder, th, slave):
        th.stop()
        th.join()                       # the master stops sending: stalled
        time.sleep(0.3)
        al = b.t.al_status(0)
        th = _cycle(b, feeder)
        th.start()
        return th, {'al_during_stall': al.describe(), 'al_code_during_stall': al.code,
                    'drive_enabled_during_stall': None}
    return _fault_scenario(args, fault)


def scenario_link(args) -> dict:
    def fault(b, feeder, th, slave):
        subprocess.run(['ip', 'link', 'set', MASTER_IF, 'down'], check=True)
        t_down = time.monotonic()          # link is down from here ...
        time.sleep(0.3)
        t_up = time.monotonic()            # ... until the up command starts
        subprocess.run(['ip', 'link', 'set', MASTER_IF, 'up'], check=True)
        down = t_up - t_down
        tripped = _wait(lambda: b.latched, 1.0)
        return th, {'link_down_s': round(down, 3), 'tripped': tripped,
                    'trip_reason_at_fault': b.trip_reason}
    return _fault_scenario(args, fault)


def scenario_restart(args) -> dict:
    def fault(b, feeder, th, slave):
        slave.kill()
        time.sleep(0.2)
        slave.start()
        tripped = _wait(lambda: b.latched, 1.0)
        return th, {'slave_starts': slave.starts, 'tripped': tripped,
                    'trip_reason_at_fault': b.trip_reason}
    return _fault_scenario(args, fault)


def scenario_bench(args) -> dict:
    slave = Slave(rt_priority=args.rt_priority).start()
    try:
        b = _bridge(CFG)
        b.bring_up()
        feeder = Feeder(b)
        th = CycleThread(b, feeder, rt_priority=args.rt_priority)
        th.start()
        _enable_and_wait(b)
        b.stats.reset()
        b.exchange_times.clear()
        misses0, cycles0 = b.wkc_misses, b.cycles
        t0 = time.monotonic()
        time.sleep(args.seconds)
        th.stop()
        th.join()
        elapsed = time.monotonic() - t0
        snap = b.snapshot()
        res = {'rt_priority': args.rt_priority, 'cycle_thread': th.rt_status,
               'seconds': round(elapsed, 2), 'cycles': b.cycles - cycles0,
               'achieved_rate_hz': (b.cycles - cycles0) / elapsed,
               'wkc_misses': b.wkc_misses - misses0, 'overruns': th.overruns,
               'latched': b.latched, 'trip_reason': b.trip_reason,
               **{k: v for k, v in snap.items()
                  if k.startswith('period_') or k.startswith('exchange_')}}
        b.set_enabled(False)
        b.t.close()
    finally:
        slave.stop()
    return res


SCENARIOS = {'bringup': scenario_bringup, 'rendering': scenario_rendering,
             'stall': scenario_stall, 'link': scenario_link, 'restart': scenario_restart,
             'bench': scenario_bench}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('name', choices=sorted(SCENARIOS))
    ap.add_argument('--seconds', type=float, default=3.0)
    ap.add_argument('--rt-priority', type=int, default=0,
                    help='SCHED_FIFO priority for the cycle thread and the slave (bench)')
    ap.add_argument('--mode', choices=('torque', 'velocity'), default='torque',
                    help='command mode of the rendering scenario (CST or CSV)')
    ap.add_argument('--wkc-miss-limit', type=int, default=BridgeParams.wkc_miss_limit,
                    help='consecutive working-counter misses that trip the bridge')
    ap.add_argument('--drop-mailbox-replies', type=int, default=0,
                    help='bringup: the slave loses its first N mailbox-emptying replies')
    args = ap.parse_args(argv)
    RT['priority'] = args.rt_priority
    RT['wkc_miss_limit'] = args.wkc_miss_limit
    res = SCENARIOS[args.name](args)
    print('RESULT ' + json.dumps(res, default=str), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
