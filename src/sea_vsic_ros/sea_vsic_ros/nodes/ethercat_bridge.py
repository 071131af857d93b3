"""ROS 2 node ``ethercat_bridge``: the plant side of the contract on real hardware.

Same topics/services as the simulator plant (docs/architecture.md sections 3-5): publishes
``plant/state`` (output side), subscribes ``controller/command``, serves ``plant/enable``
(SetBool) and ``plant/estop`` (Trigger), publishes ``/diagnostics`` at 1 Hz with what
the cycle measures. The cycle (EtherCAT exchange, safety) runs in its own thread at
``loop.rate_hz`` with absolute-deadline sleeps; everything else is the ROS-free
``sea_vsic_ros.ethercat.bridge.EthercatBridge``.

Parameters: ``plant.*``, ``loop.rate_hz``, ``loop.mode`` (must be realtime),
``command_mode``, ``limits.torque|velocity|deflection`` (output side), and
``ethercat.*`` (interface, slave config YAML, timeouts, recovery bounds); all
read-only: a change needs a restart of the bridge.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from std_srvs.srv import SetBool, Trigger

from ..config import SystemConfig
from ..ethercat.bridge import BridgeError, BridgeParams, CycleThread, EthercatBridge
from ..ethercat.port_check import FIND_PORT, check_port, check_raw_socket
from ..ethercat.slave_config import load_slave_config
from ..ethercat.transport import TransportError
from ..startup import StartupError
from . import contract as c
from .diagnostics import ERROR, OK, WARN
from .loopnode import LoopNode, common_specs
from .params import BIG, ParamSpec, RejectedChange, loop_specs, plant_specs, replace_spec
from .trust import guard_command_input

BENIGN = ('not enabled yet', 'disabled on request')


def _default_slave_config() -> str:
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent / 'config' / 'ethercat' / 'sea_pedal_drive.yaml'
        if cand.exists():
            return str(cand)
    return 'config/ethercat/sea_pedal_drive.yaml'


def resolve_config_path(name: str) -> Path:
    """Absolute as given; a relative path from the working directory, else from the
    workspace root (SEA_VSIC_ROOT or the source tree above this file)."""
    path = Path(name)
    if path.exists():
        return path
    bases = [] if path.is_absolute() else \
        [os.environ.get('SEA_VSIC_ROOT')] + [str(p) for p in Path(__file__).resolve().parents]
    for base in filter(None, bases):
        if (Path(base) / path).exists():
            return Path(base) / path
    raise StartupError(f'ethercat.slave_config {name!r}: no such file (relative paths are '
                       'tried from the working directory and the workspace root)',
                       'give ethercat.slave_config the path of the slave config YAML, e.g. '
                       'config/ethercat/sea_pedal_drive.yaml')


def specs(cfg: SystemConfig | None = None) -> list[ParamSpec]:
    cfg = cfg or SystemConfig()
    from ..config import COMMAND_MODES
    d = BridgeParams()
    ro = dict(read_only=True)
    loop = replace_spec(loop_specs(cfg), 'loop.mode', default='realtime')
    return common_specs() + plant_specs(cfg) + loop + [
        ParamSpec('command_mode', cfg.command_mode, 'string', 'torque: CST, the command is '
                  'tau_m; velocity: CSV, the drive closes the motion loop on w_ref',
                  choices=COMMAND_MODES, **ro),
        ParamSpec('limits.torque', 100.0, 'double', 'saturation of tau_m (output side)',
                  'Nm', 0.0, BIG, **ro),
        ParamSpec('limits.velocity', 100.0, 'double', 'saturation of w_ref (output side)',
                  'rad/s', 0.0, BIG, **ro),
        ParamSpec('limits.deflection', 0.5, 'double', '|th_e - th_m| above this -> safe '
                  'state', 'rad', 0.0, BIG, **ro),
        # no default: EtherCAT frames are layer-2 broadcasts, and a guessed port (eth0)
        # is the office LAN on most PCs
        ParamSpec('ethercat.interface', '', 'string', 'network interface of the EtherCAT '
                  "segment (required; 'ip link' lists them)", **ro),
        ParamSpec('ethercat.allow_addressed_interface', False, 'bool', 'use an interface '
                  'with a global IP address or the default route anyway (refused '
                  'otherwise: that is a LAN port, not an EtherCAT segment)', **ro),
        ParamSpec('ethercat.slave_config', _default_slave_config(), 'string',
                  'slave config YAML (ICube ethercat_driver_ros2 conventions)', **ro),
        ParamSpec('ethercat.slave_position', 0, 'int', 'position of the drive on the bus',
                  lo=0, hi=65535, **ro),
        ParamSpec('ethercat.command_timeout', d.command_timeout_s, 'double', 'a command '
                  'older than this is stale -> safe state', 's', 1e-4, 10.0, **ro),
        ParamSpec('ethercat.wkc_miss_limit', d.wkc_miss_limit, 'int', 'consecutive '
                  'working-counter misses -> safe state and recovery', lo=1, hi=1000, **ro),
        ParamSpec('ethercat.al_check_period', d.al_check_period_s, 'double', 'AL status '
                  'probe period', 's', 1e-3, 10.0, **ro),
        ParamSpec('ethercat.enable_timeout', d.enable_timeout_s, 'double', 'enable request '
                  '-> OPERATION ENABLED within this, else safe state', 's', 1e-3, 10.0, **ro),
        ParamSpec('ethercat.enable_ramp', d.enable_ramp_s, 'double', 'after enable the '
                  'command limit ramps from 0 to limits.* over this time (no jolt at the '
                  'pedal); 0 = off', 's', 0.0, 10.0, **ro),
        ParamSpec('ethercat.recovery_min_interval', d.recovery_min_interval_s, 'double',
                  'minimum time between two recovery attempts', 's', 0.0, 60.0, **ro),
        ParamSpec('ethercat.recovery_max_attempts', d.recovery_max_attempts, 'int',
                  'recovery attempts before giving up (until the next enable request)',
                  lo=1, hi=1000, **ro),
        ParamSpec('ethercat.rt_priority', 0, 'int', 'SCHED_FIFO priority of the cycle '
                  'thread (0 = normal scheduling; needs root or CAP_SYS_NICE; on a loaded '
                  'machine 1 kHz needs it)', lo=0, hi=99, **ro),
        ParamSpec('ethercat.reconfigure_attempts', d.reconfigure_attempts, 'int',
                  'attempts at reconfiguration before escalating to full re-initialisation',
                  lo=0, hi=1000, **ro),
        ParamSpec('ethercat.bring_up_attempts', d.bring_up_attempts, 'int',
                  'start-up attempts on a bus error or a mapped size that differs from '
                  'the slave config (a wrong slave identity is not retried)',
                  lo=1, hi=100, **ro),
    ]


def bring_up_failure(exc: BaseException, ifname: str, slave_config: str
                     ) -> StartupError | None:
    """The start-up error (cause and fix) a bring-up exception is; None for a bug."""
    text = str(exc)
    if isinstance(exc, BridgeError):
        if 'vendor' in text or 'revision' in text:
            fix = (f'put the identity of the drive (from its ESI file) into {slave_config}, '
                   'or set ethercat.slave_position to the drive on the bus')
        elif 'position' in text:
            fix = 'set ethercat.slave_position to the drive (positions count from 0)'
        else:
            fix = f'make the PDO mapping in {slave_config} match the drive'
        return StartupError(f'EtherCAT bring-up on {ifname!r} refused the slave: {text}', fix)
    if isinstance(exc, TransportError):
        if 'no EtherCAT slave answered' in text:
            return StartupError(text + ' (no frame came back)',
                                'check the cable and that the drive is powered; ' + FIND_PORT)
        if 'cannot open' in text:
            return StartupError(text, 'run the bridge as root or with CAP_NET_RAW and '
                                'CAP_NET_ADMIN, on an interface that is up')
        return StartupError(f'EtherCAT bring-up on {ifname!r} failed: {text}',
                            'check the cable, the drive power and its error LED, then '
                            'restart the bridge')
    return None


class EthercatBridgeNode(LoopNode):
    def __init__(self, *, transport=None, **kwargs):
        super().__init__('ethercat_bridge', **kwargs)
        self._setup_parameters(specs(), self._validate)
        v = self.params.values
        cfg = SystemConfig.from_flat(v)
        self.mode = v['command_mode']
        rate = float(v['loop.rate_hz'])
        self.slave_cfg = load_slave_config(resolve_config_path(v['ethercat.slave_config']))
        bp = BridgeParams(
            rate_hz=rate, command_mode=self.mode, stiffness=cfg.plant.stiffness,
            transmission_ratio=cfg.plant.transmission_ratio,
            slave_position=int(v['ethercat.slave_position']),
            command_timeout_s=v['ethercat.command_timeout'],
            wkc_miss_limit=int(v['ethercat.wkc_miss_limit']),
            al_check_period_s=v['ethercat.al_check_period'],
            enable_timeout_s=v['ethercat.enable_timeout'],
            torque_limit=v['limits.torque'], velocity_limit=v['limits.velocity'],
            deflection_limit=v['limits.deflection'],
            recovery_min_interval_s=v['ethercat.recovery_min_interval'],
            recovery_max_attempts=int(v['ethercat.recovery_max_attempts']),
            reconfigure_attempts=int(v['ethercat.reconfigure_attempts']),
            bring_up_attempts=int(v['ethercat.bring_up_attempts']),
            enable_ramp_s=v['ethercat.enable_ramp'],
            exchange_timeout_s=min(0.8 / rate, 0.002))
        log = self.get_logger()
        if transport is None:      # the real port: checked before the master opens it
            ifname = v['ethercat.interface']
            warning = check_port(ifname, bool(v['ethercat.allow_addressed_interface']))
            if warning:
                log.warning(warning)
            check_raw_socket(ifname)
            from ..ethercat.transport import PysoemTransport
            transport = PysoemTransport(ifname)
        try:
            self.bridge = EthercatBridge(transport, self.slave_cfg, bp,
                                         log=lambda m: log.info(m))
        except BridgeError as exc:
            raise StartupError(f'the slave config does not fit this bridge: {exc}',
                               'map the needed channel in ethercat.slave_config, or change '
                               'command_mode / loop.rate_hz') from None
        self._setup_diagnostics(1.0 / rate)
        self.state_pub = self.create_publisher(c.JointState, c.STATE_TOPIC,
                                               c.loop_qos(int(v['qos_depth'])))
        # keep-last 1 best-effort, as the real-time simulator: a reliable deep queue lets
        # a slow executor build a backlog of old commands, which the arrival-time
        # watchdog alone would apply as fresh. The bridge also refuses answers to states
        # older than the timeout (under host CPU steal a pipeline can answer states
        # that are over a second old)
        self.create_subscription(c.JointState, c.COMMAND_TOPIC, self._on_command,
                                 c.input_qos('realtime'),
                                 raw=True)   # serialized CDR: contract.parse_command_cdr
        self._cmd_gate = guard_command_input(self, c.period_ns(rate), None, ordered=False)
        self.create_service(SetBool, c.ENABLE_SERVICE, self._on_enable)
        self.create_service(Trigger, c.ESTOP_SERVICE, self._on_estop)
        # the cycle thread releases the GIL in SOEM calls; a short switch interval lets
        # it get the GIL back quickly from the executor thread
        sys.setswitchinterval(min(sys.getswitchinterval(), 2e-4))
        self.unpublished = 0
        self._watch_connection(lambda: None if self.count_publishers(c.COMMAND_TOPIC)
                               else f'a publisher of {c.COMMAND_TOPIC}')
        # bring-up runs in the cycle thread (at its priority): from OP on, the slave's
        # process-data watchdog wants the cycle to follow without a gap
        self.cycle = CycleThread(self.bridge, self._on_sample,
                                 rt_priority=int(v['ethercat.rt_priority']), bring_up=True)
        self.cycle.start()
        if not self.cycle.ready.wait(60.0):
            self.cycle.stop()
            raise StartupError('EtherCAT bring-up did not finish within 60 s',
                               'check the bus (cable, drive power) and retry')
        if self.cycle.bring_up_error is not None:
            exc = self.cycle.bring_up_error
            self.cycle.join(timeout=1.0)
            transport.close()
            raise bring_up_failure(exc, v['ethercat.interface'],
                                   v['ethercat.slave_config']) or exc
        log.info(f'ethercat_bridge running at {rate:g} Hz on {v["ethercat.interface"]} '
                 f'({self.mode} mode); drive disabled until {c.ENABLE_SERVICE}')

    def _validate(self, flat, changed):
        if flat.get('loop.mode') != 'realtime':
            raise RejectedChange('the EtherCAT bridge owns the clock: loop.mode must be '
                                 f'realtime, got {flat.get("loop.mode")!r}')
        SystemConfig.from_flat(flat)

    # -- cycle thread -------------------------------------------------------------
    def _on_sample(self, s):
        self.stats.tick()
        if not self.connected:   # no controller yet: keep the bus cycling, publish nothing
            self.unpublished += 1
            return
        msg = c.serialize_state(c.PlantState(s.stamp_ns, s.th_m, s.th_e, s.w_m, s.w_e,
                                             s.tau_m, s.tau_s))       # CDR fast path
        try:
            self.state_pub.publish(msg)
        except Exception:  # noqa: BLE001 - the context goes away first on SIGINT
            if self.context.ok():
                raise

    # -- executor callbacks ---------------------------------------------------------
    def _on_command(self, data: bytes):
        cmd, reason = c.parse_command_cdr(data, self.mode)
        if cmd is None:
            self.rejected_msgs(c.COMMAND_TOPIC, reason)
            return
        if self._cmd_gate.refuse(cmd.stamp_ns, cmd.value, self.bridge.stamp_clock()):
            return                                        # message trust (nodes/trust.py)
        self.stats.latency(max(0.0, (self.bridge.stamp_clock() - cmd.stamp_ns) * 1e-9))
        self.bridge.set_command(cmd.value, stamp_ns=cmd.stamp_ns)

    def _on_enable(self, request, response):
        response.success, response.message = self.bridge.set_enabled(bool(request.data))
        self.get_logger().info(f'{c.ENABLE_SERVICE}({request.data}): {response.message}')
        return response

    def _on_estop(self, request, response):
        self.bridge.estop()
        response.success, response.message = True, 'drive disabled, latched until enable'
        self.get_logger().warning('estop')
        return response

    def report(self):
        snap = self.bridge.snapshot()
        snap['cycle_overruns'] = self.cycle.overruns
        snap['cycle_exceptions'] = self.cycle.errors
        snap['cycle_scheduling'] = self.cycle.rt_status
        if snap['phase'] == 'failed':
            return ERROR, f'bus recovery gave up: {snap["last_recovery_error"]}', snap
        if snap['phase'] != 'operational':
            return ERROR, f'bus {snap["phase"]}: {self.bridge.recovery_reason}', snap
        if snap['latched'] and snap['trip_reason'] not in BENIGN:
            return WARN, f'safe state: {snap["trip_reason"]}', snap
        if snap['latched']:
            return OK, f'drive disabled ({snap["trip_reason"]})', snap
        return OK, f'drive {snap["drive_state"]}', snap

    def shutdown(self):
        self.bridge.trip('node shutdown')
        self.cycle.stop()
        self.cycle.join(timeout=1.0)
        try:
            for _ in range(5):   # send "disable voltage" before leaving
                self.bridge.step()
            self.bridge.t.request_state(None, 1)
            self.bridge.t.close()
        except Exception as exc:  # noqa: BLE001 - best effort on the way out
            self.get_logger().warning(f'shutdown: {exc}')


def main(args=None):
    from .timing import run_node
    run_node(lambda: EthercatBridgeNode(), args)


if __name__ == '__main__':
    main()
