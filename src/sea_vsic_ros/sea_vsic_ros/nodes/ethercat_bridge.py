"""ROS 2 node ``ethercat_bridge``: the plant side of the contract on real hardware.

Same topics/services as the simulator plant (docs/architecture.md sections 3-5): publishes
``plant/state`` (output side), subscribes ``controller/command``, serves ``plant/enable``
(SetBool) and ``plant/estop`` (Trigger), publishes ``/diagnostics`` at 1 Hz with what
the cycle measures. The cycle (EtherCAT exchange, safety) runs in its own thread at
``loop.rate_hz`` with absolute-deadline sleeps; everything else is the ROS-free
``sea_vsic_ros.ethercat.bridge.EthercatBridge``.

Parameters (parameters.yaml): ``plant.*``, ``loop.rate_hz``, ``loop.mode`` (must be
realtime), ``command_mode``, the plant-side supervisor's ``watchdog.timeout`` and
``safety.max_torque|max_velocity|max_deflection|max_torque_rate`` (output side; the
same names as the simulator's), and ``ethercat.*`` (interface, slave config YAML,
timeouts, recovery bounds); all read-only: a change needs a restart of the bridge.
Diagnostics carry the supervisor's words (``enabled``, ``safe_state``, ``latched``
true/false, ``latch_reason``) beside the bus's.

``bridge_params(values)`` and ``open_transport(values, log)`` are shared with the
composed loop (``sea_suite`` with ``plant:=ethercat``), which hosts this node with
``composed=True``: same name, parameters, services and diagnostics, but its cycle is
``runtime.cycle.Cycle`` (read -> reference -> controller -> supervisor -> write).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from std_srvs.srv import SetBool, Trigger

from . import contract as c
from .. import param_schema as schema
from ..config import SystemConfig
from ..ethercat.bridge import BridgeParams, EthercatBridge
from ..ethercat.bus_lifecycle import BridgeError
from ..ethercat.cycle_thread import CycleThread
from ..ethercat.port_check import FIND_PORT, check_port, check_raw_socket
from ..ethercat.slave_config import load_slave_config
from ..ethercat.transport import PysoemTransport, TransportError
from ..startup import StartupError
from .diagnostics import ERROR, OK, WARN
from .loopnode import LoopNode, duplicate_names
from .params import ParamSpec, RejectedChange, schema_specs
from .duplicate import PLANT_NODES, DuplicateWatch, two_streams
from .timing import run_node
from .trust import guard_command_input, signed_output, verified_input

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
    """This node's declarations (parameters.yaml); ``cfg`` gives the model's defaults."""
    defaults = cfg.to_flat() if cfg else {}
    defaults['ethercat.slave_config'] = _default_slave_config()
    return schema_specs('ethercat_bridge', defaults)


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


def bridge_params(v) -> BridgeParams:
    """The bridge's parameters from the node's flat parameter values (the flat name ->
    field map is parameters.yaml's ``fields: BridgeParams``)."""
    SystemConfig.from_flat(v)      # the model's rules of plant.* and loop.* (ConfigError)
    rate = float(v['loop.rate_hz'])
    return BridgeParams(**schema.model_kwargs('BridgeParams', v, required=True),
                        exchange_timeout_s=min(0.8 / rate, 0.002))


def open_transport(v, log):
    """The real port, checked before the master opens it."""
    ifname = v['ethercat.interface']
    warning = check_port(ifname, bool(v['ethercat.allow_addressed_interface']))
    if warning:
        log.warning(warning)
    check_raw_socket(ifname)
    return PysoemTransport(ifname)


class EthercatBridgeNode(LoopNode):
    """``composed=True``: hosted by the composed loop (``nodes.composed``, plant
    ``ethercat``), which runs the bus in its cycle; the node keeps its parameters,
    services, publisher and diagnostics, but has no command subscription and no cycle
    thread of its own."""

    def __init__(self, *, transport=None, composed: bool = False, **kwargs):
        super().__init__('ethercat_bridge', **kwargs)
        self.composed = composed
        self._setup_parameters(specs(), self._validate)
        v = self.params.values
        self.command_mode = v['command_mode']
        rate = float(v['loop.rate_hz'])
        self.slave_cfg = load_slave_config(resolve_config_path(v['ethercat.slave_config']))
        bp = bridge_params(v)
        log = self.get_logger()
        if transport is None:
            transport = open_transport(v, log)
        self.transport = transport
        try:
            self.bridge = EthercatBridge(transport, self.slave_cfg, bp,
                                         log=lambda m: log.info(m))
        except BridgeError as exc:
            raise StartupError(f'the slave config does not fit this bridge: {exc}',
                               'map the needed channel in ethercat.slave_config, or change '
                               'command_mode / loop.rate_hz') from None
        self._setup_diagnostics(1.0 / rate)
        self.state_pub = signed_output(     # trust.authenticate (nodes/trust.py)
            self, self.create_publisher(c.JointState, c.STATE_TOPIC,
                                        c.loop_qos(int(v['qos_depth']))), c.STATE_TOPIC)
        # keep-last 1 best-effort, as the real-time simulator: a reliable deep queue lets
        # a slow executor build a backlog of old commands, which the arrival-time
        # watchdog alone would apply as fresh. The bridge also refuses answers to states
        # older than the timeout (under host CPU steal a pipeline can answer states
        # that are over a second old)
        self.pub = self.state_pub
        self.create_service(SetBool, c.ENABLE_SERVICE, self._on_enable)
        self.create_service(Trigger, c.ESTOP_SERVICE, self._on_estop)
        # the cycle thread releases the GIL in SOEM calls; a short switch interval lets
        # it get the GIL back quickly from the executor thread
        sys.setswitchinterval(min(sys.getswitchinterval(), 2e-4))
        self.unpublished = 0
        self.cycle = None               # composed: the composed loop's runtime.cycle.Cycle
        self.cycle_thread = None
        if composed:                    # the composed loop brings the bus up and cycles
            self._as_composed_plant(rate)
            self._watch_connection(lambda: None)
            return
        self.create_subscription(c.JointState, c.COMMAND_TOPIC,
                                 verified_input(self, c.COMMAND_TOPIC, self._on_command),
                                 c.input_qos('realtime'),
                                 raw=True)   # serialized CDR: contract.parse_command_cdr
        self._cmd_gate = guard_command_input(self, c.period_ns(rate), None, ordered=False)
        # a second plant or controller on this domain and namespace: safe state, says so
        DuplicateWatch(self, lambda why: self.bridge.supervisor.latched or self.bridge.trip(why),
                       c.STATE_TOPIC, c.COMMAND_TOPIC, duplicate_names(PLANT_NODES),
                       duplicate_names([c.CONTROLLER_NODE]),
                       lambda: two_streams(self._cmd_gate))
        self._watch_connection(lambda: None if self.count_publishers(c.COMMAND_TOPIC)
                               else f'a publisher of {c.COMMAND_TOPIC}')
        # bring-up runs in the cycle thread (at its priority): from OP on, the slave's
        # process-data watchdog wants the cycle to follow without a gap
        self.cycle_thread = CycleThread(self.bridge, self._on_sample,
                                        rt_priority=int(v['ethercat.rt_priority']),
                                        bring_up=True)
        self.cycle_thread.start()
        self.wait_bring_up(self.cycle_thread)
        self.log_running()

    def _as_composed_plant(self, rate: float):
        """What ``composed.ComposedSuite`` needs of its plant node (as plant_sim's)."""
        self.mode = 'realtime'          # loop.mode: the bridge owns the clock
        self.period_ns = c.period_ns(rate)
        self.sim = self.bridge          # the cycle's plant object
        self.supervisor = self.bridge.supervisor
        self.step_plant = self.bridge.write_cycle
        self._lock = self.bridge._lock
        self.clock_pub = None
        self.max_steps = 0
        self.commands = 0
        self.k = 0

    def configure_supervisor(self):
        """(Every supervisor parameter of the bridge is read-only.)"""

    #: s the bus may take from INIT to OP (the slave's start-up, its SII, the PDO remap)
    BRING_UP_TIMEOUT = 60.0

    def wait_bring_up(self, loop) -> None:
        """Wait for the cycle thread ``loop`` (a RealtimeLoop whose setup is the bus
        bring-up) to reach OP: a timeout stops it, a failure closes the bus; both raise
        a StartupError that names the fix."""
        if not loop.ready.wait(self.BRING_UP_TIMEOUT):
            loop.stop()
            raise StartupError(f'EtherCAT bring-up did not finish within '
                               f'{self.BRING_UP_TIMEOUT:g} s',
                               'check the bus (cable, drive power) and retry')
        if loop.setup_error is not None:
            loop.join(timeout=1.0)
            self.raise_bring_up_failure(loop.setup_error)

    def raise_bring_up_failure(self, exc: BaseException):
        self.transport.close()
        v = self.params.values
        raise bring_up_failure(exc, v['ethercat.interface'], v['ethercat.slave_config']) or exc

    def log_running(self):
        v = self.params.values
        rate = float(v['loop.rate_hz'])
        self.get_logger().info(f'ethercat_bridge running at {rate:g} Hz on '
                               f'{v["ethercat.interface"]} ({self.command_mode} mode)'
                               + (' (composed)' if self.composed else '')
                               + f'; drive disabled until {c.ENABLE_SERVICE}')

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
        msg = c.serialize_state(s)       # CDR fast path (a PlantSample is a PlantState)
        try:
            self.state_pub.publish(msg)
        except Exception:  # noqa: BLE001 - the context goes away first on SIGINT
            if self.context.ok():
                raise

    # -- executor callbacks ---------------------------------------------------------
    def _on_command(self, data: bytes):
        cmd, reason = c.parse_command_cdr(data, self.command_mode)
        if cmd is None:
            self.rejected_msgs(c.COMMAND_TOPIC, reason)
            return
        if self._cmd_gate.refuse(cmd.stamp_ns, cmd.value, self.bridge.stamp_clock()):
            return                                        # message trust (nodes/trust.py)
        self.stats.latency(max(0.0, (self.bridge.stamp_clock() - cmd.stamp_ns) * 1e-9))
        self.bridge.set_command(cmd.value, stamp_ns=cmd.stamp_ns)

    def _on_enable(self, request, response):
        response.success, response.message = self.bridge.set_enabled(bool(request.data))
        if response.success and request.data and self.cycle is not None:
            self.cycle.enabled()        # composed: the watchdog re-arms on a new command
        self.get_logger().info(f'{c.ENABLE_SERVICE}({request.data}): {response.message}')
        return response

    def _on_estop(self, request, response):
        self.bridge.estop()
        response.success, response.message = True, 'drive disabled, latched until enable'
        self.get_logger().warning('estop')
        return response

    def report(self):
        snap = self.bridge.snapshot()
        loop = self.cycle_thread or getattr(self, 'loop_driver', None)
        if loop is not None:
            snap['cycle_overruns'] = loop.missed
            snap['cycle_exceptions'] = loop.errors
            snap['cycle_scheduling'] = loop.rt_status
        extra = getattr(self, 'report_extra', None)     # the composed loop's own counts
        if extra is not None:
            snap.update(extra())
        if snap['phase'] == 'failed':
            return ERROR, f'bus recovery gave up: {snap["last_recovery_error"]}', snap
        if snap['phase'] != 'operational':
            return ERROR, f'bus {snap["phase"]}: {self.bridge.recovery_reason}', snap
        if snap['drive_held_disabled'] and snap['trip_reason'] not in BENIGN:
            return WARN, f'safe state: {snap["trip_reason"]}', snap
        if snap['drive_held_disabled']:
            return OK, f'drive disabled ({snap["trip_reason"]})', snap
        return OK, f'drive {snap["drive_state"]}', snap

    def shutdown(self):
        self.bridge.trip('node shutdown')
        loop = self.cycle_thread or getattr(self, 'loop_driver', None)
        if loop is not None:
            loop.stop()
            loop.join(timeout=1.0)
        try:
            for _ in range(5):   # send "disable voltage" before leaving
                self.bridge.step()
            snap = self.bridge.snapshot()
            say = self.get_logger().warning if snap['drive_state'] == 'operation_enabled' \
                else self.get_logger().info
            say(f'shutdown: safe state, drive {snap["drive_state"]} (statusword '
                f'{snap["statusword"]}); bus to INIT')
            self.bridge.t.request_state(None, 1)
            self.bridge.t.close()
        except Exception as exc:  # noqa: BLE001 - best effort on the way out
            self.get_logger().warning(f'shutdown: {exc}')


def main(args=None):
    run_node(lambda: EthercatBridgeNode(), args)


if __name__ == '__main__':
    main()
