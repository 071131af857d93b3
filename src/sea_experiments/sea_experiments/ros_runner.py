"""Running experiments against the node suite over ROS (simulator or real pedal).

The experiment drives the other nodes only through topics, parameters and services:

* ``params_file``: the ROS 2 params file of one run (``/**`` shared plant/loop values,
  per-node sections) written from a validated ``SystemConfig``;
* ``SuiteProbe``: an rclpy node in its own context and spinning thread that records
  plant/state, reference/torque and controller/command (stamp-indexed), sets parameters
  through the standard SetParameters service and calls plant/impact, plant/enable,
  plant/estop;
* ``Suite``: bring-up of plant_sim + vsic_controller + reference_generator
  (``sea_vsic_ros.bringup``) plus the ``bag_recorder`` as processes; a watchdog that
  aborts the experiment when a node disappears or the state stream stalls, leaving
  the plant in its safe state (estop) and the partial bag closed (SIGINT to the
  recorder).

On hardware (``plant`` = the EtherCAT bridge) the same probe and recorder are used;
the steps only a person can do (coupling an external motion source, a human impact)
are prompted (``hardware_step``) or skipped with a message.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from sea_vsic_ros import param_schema as schema
from sea_vsic_ros.config import SystemConfig
from sea_vsic_ros.nodes.clients import RESEND_AFTER_S, SpinThread, call_service

SIM_SUITE = schema.SIM_SUITE


class ExperimentSkipped(RuntimeError):
    """A step only a person can do was not done (no operator): stopped before anything
    moved."""


class ExperimentAborted(RuntimeError):
    """A node disappeared or stopped answering; the plant was put in its safe state."""


def _nest(flat: Mapping[str, Any]) -> dict:
    out: dict = {}
    for k, v in flat.items():
        d = out
        parts = k.split('.')
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = v
    return out


def node_parameters(cfg: SystemConfig) -> dict[str, dict[str, Any]]:
    """Flat parameters of ``cfg`` split into the sections each node declares."""
    flat = cfg.to_flat()
    # the sections are parameters.yaml's ownership: /** for what the plant shares
    sections = schema.sections()
    per = {n: {k: v for k, v in flat.items() if k in sections[n]}
           for n in ('vsic_controller', 'reference_generator')}
    return {'/**': {k: v for k, v in flat.items() if k in sections['/**']}, **per}


def write_params_file(path: str | Path, cfg: SystemConfig,
                      plant_sim: Mapping[str, Any] | None = None,
                      controller_extra: Mapping[str, Any] | None = None) -> Path:
    """ROS 2 params file for the three nodes from one configuration."""
    import yaml
    sections = node_parameters(cfg)
    if controller_extra:
        sections['vsic_controller'].update(controller_extra)
    if plant_sim:
        sections['plant_sim'] = dict(plant_sim)
    doc = {}
    for name, flat in sections.items():
        key = name if name == '/**' else f'/**/{name}'
        doc[key] = {'ros__parameters': _nest(flat)}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def param_msg(name, value):
    """rcl_interfaces Parameter of a Python bool / int / float / str value."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    v = ParameterValue()
    if isinstance(value, bool):
        v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        v.type, v.string_value = ParameterType.PARAMETER_STRING, value
    else:
        raise TypeError(f'{name}: unsupported parameter value {value!r}')
    return Parameter(name=name, value=v)


class SuiteProbe:
    """The experiment's own rclpy node: records the loop topics, sets parameters, calls
    the plant services. Own context, spun on a thread."""

    def __init__(self, namespace: str = '/sea', name: str = 'experiment',
                 domain_id: int | None = None):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_srvs.srv import SetBool, Trigger
        from rcl_interfaces.srv import GetParameters, SetParameters
        from sea_vsic_ros.nodes import contract as c

        self.c = c
        self.ns = '/' + namespace.strip('/')
        self.context = rclpy.Context()
        if domain_id is None:
            domain_id = int(os.environ.get('ROS_DOMAIN_ID', '0'))
        rclpy.init(context=self.context, domain_id=int(domain_id),
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = Node(name, namespace=self.ns, context=self.context)
        self.lock = threading.Lock()
        self.state: dict[int, tuple] = {}
        self.reference: dict[int, float] = {}
        self.command: dict[int, tuple] = {}
        self.created = time.monotonic()
        self.last_rx = None              # monotonic time of the last plant/state
        self.last_advance = None         # ... of the last state with a new stamp
        self.latest_stamp_ns = -1
        qos = c.loop_qos(10000)
        self.subs = {
            c.STATE_TOPIC: self.node.create_subscription(JointState, c.STATE_TOPIC,
                                                         self._on_state, qos, raw=True),
            c.REFERENCE_TOPIC: self.node.create_subscription(JointState, c.REFERENCE_TOPIC,
                                                             self._on_ref, qos)}
        self.set_clients = {
            n: self.node.create_client(SetParameters, f'{self.ns}/{n}/set_parameters')
            for n in ('vsic_controller', 'reference_generator', 'plant_sim')}
        self.get_clients = {
            n: self.node.create_client(GetParameters, f'{self.ns}/{n}/get_parameters')
            for n in ('vsic_controller', 'reference_generator', 'plant_sim')}
        self._GetParameters = GetParameters
        from diagnostic_msgs.msg import DiagnosticArray
        self.diagnostics: dict[str, dict[str, str]] = {}     # node short name -> values
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.start_client = self.node.create_client(Trigger, c.START_SERVICE)
        self.impact_client = self.node.create_client(Trigger, c.IMPACT_SERVICE)
        self.estop_client = self.node.create_client(Trigger, c.ESTOP_SERVICE)
        self.enable_client = self.node.create_client(SetBool, c.ENABLE_SERVICE)
        self._Trigger, self._SetBool, self._SetParameters = Trigger, SetBool, SetParameters
        self._JointState = JointState
        self._cmd_pub = None
        self._responder = None
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spin = SpinThread(self.executor).start()

    def command_publisher(self):
        if self._cmd_pub is None:
            self._cmd_pub = self.node.create_publisher(self._JointState, self.c.COMMAND_TOPIC,
                                                       self.c.loop_qos(100))
        return self._cmd_pub

    def set_responder(self, mode: str, value_of_time):
        """Answer every plant/state with controller/command ``value_of_time(t)`` (the
        experiment acting as the controller, e.g. a velocity reference for system id)."""
        self.command_publisher()
        self._responder = (mode, value_of_time)

    def _on_state(self, data: bytes):
        # raw subscription: the contract's fast parser; anything it refuses (a non-finite
        # or otherwise odd state) is still recorded as it came, from the full message
        s, _ = self.c.parse_state_cdr(data)
        if s is not None:
            k, row = s.stamp_ns, (s.th_m, s.th_e, s.w_m, s.w_e, s.tau_m, s.tau_s)
        else:
            from rclpy.serialization import deserialize_message
            try:
                msg = deserialize_message(data, self._JointState)
            except Exception:  # noqa: BLE001 - undecodable: nothing to record
                return
            if len(msg.position) != 2 or len(msg.effort) != 2:
                return
            k = self.c.stamp_to_ns(msg.header.stamp)
            row = (msg.position[0], msg.position[1], msg.velocity[0] if msg.velocity
                   else np.nan, msg.velocity[1] if len(msg.velocity) > 1 else np.nan,
                   msg.effort[0], msg.effort[1])
        if self._responder is not None:
            mode, fn = self._responder
            self._cmd_pub.publish(self.c.serialize_command(
                self.c.Command(k, mode, float(fn(k * 1e-9)))))
        with self.lock:
            self.state[k] = row
            if k > self.latest_stamp_ns:
                self.latest_stamp_ns = k
                self.last_advance = time.monotonic()
            self.last_rx = time.monotonic()

    def _on_diag(self, msg):
        for st in msg.status:
            node = st.name.split(': ', 1)[0].rstrip('/').split('/')[-1]
            with self.lock:
                self.diagnostics[node] = {kv.key: kv.value for kv in st.values}

    def _on_ref(self, msg):
        if len(msg.effort) == 1:
            with self.lock:
                self.reference[self.c.stamp_to_ns(msg.header.stamp)] = msg.effort[0]

    def _on_cmd(self, msg):
        with self.lock:
            self.command[self.c.stamp_to_ns(msg.header.stamp)] = (
                msg.effort[0] if msg.effort else np.nan,
                msg.velocity[0] if msg.velocity else np.nan)

    # -- data ---------------------------------------------------------------------------
    def sim_time(self) -> float:
        with self.lock:
            return self.latest_stamp_ns * 1e-9

    def arrays(self, t0: float = -np.inf, t1: float = np.inf) -> dict[str, np.ndarray]:
        """State (and matching tau_d) samples with t0 <= stamp <= t1, ordered by stamp."""
        with self.lock:
            keys = sorted(k for k in self.state if t0 <= k * 1e-9 <= t1)
            st = np.array([self.state[k] for k in keys]).reshape(-1, 6)
            ref = np.array([self.reference.get(k, np.nan) for k in keys])
        t = np.array(keys, float) * 1e-9
        return {'t': t, 'th_m': st[:, 0], 'th_e': st[:, 1], 'w_m': st[:, 2], 'w_e': st[:, 3],
                'tau_m': st[:, 4], 'tau_s': st[:, 5], 'tau_d': ref}

    def clear(self):
        with self.lock:
            self.state.clear()
            self.reference.clear()
            self.command.clear()

    # -- services -----------------------------------------------------------------------
    def _call(self, client, request, timeout, resend_after=None):
        return call_service(client, request, timeout, resend_after, ExperimentAborted)

    def set_parameters(self, node: str, values: Mapping[str, Any], timeout: float = 10.0):
        """SetParameters on ``node``; returns [(name, successful, reason)]."""
        req = self._SetParameters.Request()
        req.parameters = [param_msg(k, v) for k, v in values.items()]
        res = self._call(self.set_clients[node], req, timeout, RESEND_AFTER_S)
        return [(k, r.successful, r.reason) for k, r in zip(values, res.results)]

    def get_parameters(self, node: str, names, timeout: float = 10.0) -> dict:
        from rclpy.parameter import parameter_value_to_python
        req = self._GetParameters.Request()
        req.names = list(names)
        res = self._call(self.get_clients[node], req, timeout, RESEND_AFTER_S)
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}

    def start_plant(self, timeout: float = 10.0) -> str:
        """plant/start (a lockstep plant started with ``lockstep.autostart: false``)."""
        res = self._call(self.start_client, self._Trigger.Request(), timeout, timeout / 4)
        if not res.success:
            raise ExperimentAborted(f'plant/start refused: {res.message}')
        return res.message

    def impact(self, timeout: float = 5.0) -> float:
        """plant/impact; returns the plant time (s) from which it acts: the stamp the
        plant reports (``stamp_ns=`` in its answer), else this probe's newest stamp."""
        import re
        res = self._call(self.impact_client, self._Trigger.Request(), timeout)
        if not res.success:
            raise ExperimentAborted(f'plant/impact refused: {res.message}')
        m = re.search(r'stamp_ns=(\d+)', res.message)
        return int(m.group(1)) * 1e-9 if m else self.sim_time()

    def has_impact_service(self, timeout: float = 1.0) -> bool:
        """Whether the plant offers plant/impact (the simulator does, the bridge not)."""
        return self.impact_client.wait_for_service(timeout_sec=timeout)

    def enable(self, on: bool = True, timeout: float = 5.0) -> str:
        req = self._SetBool.Request()
        req.data = bool(on)
        return self._call(self.enable_client, req, timeout).message

    def estop(self, timeout: float = 2.0) -> str:
        # latching twice changes nothing: ask again soon if the reply is lost
        return self._call(self.estop_client, self._Trigger.Request(), timeout,
                          timeout / 4).message

    def close(self):
        self._spin.stop()
        self.node.destroy_node()
        import rclpy
        rclpy.try_shutdown(context=self.context)


class Recorder:
    """The bag_recorder as a process; ``stop()`` closes the bag (SIGINT)."""

    def __init__(self, bag_path: Path, env: Mapping[str, str], namespace: str = '/sea',
                 storage: str = 'mcap'):
        self.path = Path(bag_path)
        self.proc = subprocess.Popen(
            [sys.executable, '-m', 'sea_experiments.bag_recorder', '--ros-args', '-p',
             f'output:={self.path}', '-p', f'storage:={storage}', '-p', f'namespace:={namespace}'],
            env=dict(env), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True)
        self._lines: list[str] = []
        self._started = threading.Event()
        self._reader = threading.Thread(target=self._read, name='recorder-out', daemon=True)
        self._reader.start()
        # no short time-out: importing rclpy and rosbags alone can take a minute on a
        # loaded 2-core machine; a recorder that never says so is ended here
        t_end = time.monotonic() + 300.0
        while not self._started.wait(0.1):
            if self.proc.poll() is not None or time.monotonic() > t_end:
                if self.proc.poll() is None:
                    self.proc.kill()
                self._reader.join(2.0)
                raise RuntimeError('bag_recorder did not start:\n' + ''.join(self._lines))

    def _read(self):
        for line in self.proc.stdout:
            self._lines.append(line)
            if 'bag_recorder: recording' in line:
                self._started.set()

    def matched(self) -> dict[str, int]:
        """The recorder's last ``bag_recorder: matched {...}`` (publishers per topic)."""
        import json
        for line in reversed(list(self._lines)):
            if line.startswith('bag_recorder: matched '):
                return json.loads(line.split(': matched ', 1)[1])
        return {}

    def stop(self, timeout: float = 30.0) -> dict:
        import json
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._reader.join(5.0)
        out = ''.join(self._lines)
        for line in out.splitlines():
            if line.startswith('bag_recorder summary: '):
                return json.loads(line.split(': ', 1)[1])
        return {'error': 'recorder gave no summary', 'output': out[-2000:]}


class Suite:
    """plant_sim + vsic_controller + reference_generator (+ recorder) for one run."""

    def __init__(self, params_file: Path, log_dir: Path, env: Mapping[str, str], *,
                 bag_path: Path | None = None, namespace: str = '/sea',
                 stall_timeout: float = 15.0, start_timeout: float = 120.0, nodes=None,
                 layout: str | None = None, storage: str = 'mcap'):
        from sea_vsic_ros.bringup import Bringup
        from sea_vsic_ros.config import load_params_yaml
        self.env = dict(env)
        self.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        nodes = SIM_SUITE if nodes is None else nodes
        # composed: the three nodes in one process (sea_suite); SEA_VSIC_LAYOUT=composed
        # selects it for every experiment (an external plant always runs separate)
        layout = layout or self.env.get('SEA_VSIC_LAYOUT', 'separate')
        if sorted(nodes) != sorted(SIM_SUITE):
            layout = 'separate'
        # the start gate: a lockstep plant waits for plant/start, which start() calls once
        # the recorder and the probe have matched every publisher (complete bags)
        self.gated = 'plant_sim' in nodes and load_params_yaml(
            params_file, 'plant_sim').get('loop.mode', 'lockstep') == 'lockstep'
        overrides = {'plant_sim': {'lockstep.autostart': False}} if self.gated else None
        self.bringup = Bringup([str(params_file)], namespace=namespace, env=self.env,
                               log_dir=str(log_dir), nodes=nodes, overrides=overrides,
                               layout=layout)
        self.bag_path = bag_path
        self.storage = storage
        self.namespace = namespace
        self.stall_timeout = stall_timeout
        self.start_timeout = start_timeout
        self.recorder: Recorder | None = None
        self.probe: SuiteProbe | None = None
        self.bag_summary: dict | None = None
        self.aborted: str | None = None

    def start(self, timeout: float = 90.0) -> 'Suite':
        self.probe = SuiteProbe(self.namespace, domain_id=int(self.env['ROS_DOMAIN_ID']))
        if 'vsic_controller' not in self.bringup.nodes:
            self.probe.command_publisher()      # the experiment is the plant's controller
        if self.bag_path is not None:
            self.recorder = Recorder(self.bag_path, self.env, self.namespace, self.storage)
        self.bringup.start()
        try:
            self.bringup.wait_connected(timeout)
            if self.gated:
                self.open_start_gate(timeout)
        except Exception as exc:
            self.abort(f'bring-up failed: {exc}')
            raise ExperimentAborted(f'bring-up failed: {exc}') from exc
        return self

    #: loop topic -> the node that publishes it (the experiment itself when absent)
    WRITERS = {'plant/state': 'plant_sim', 'reference/torque': 'reference_generator',
               'controller/command': 'vsic_controller'}

    def gate_missing(self) -> str | None:
        """What the start gate still waits for, or None. DDS matches each writer/reader
        pair from both ends separately, and a reliable writer sends only to the readers
        it has matched itself: so every loop topic's publishers must be matched by the
        recorder's and the probe's readers (reader side), and every publishing node must
        count all the topic's subscriptions as matched (writer side, its
        ``output_subscribers`` in diagnostics)."""
        ns = self.namespace.rstrip('/')
        node = self.probe.node
        matched = self.recorder.matched() if self.recorder is not None else {}
        for rel, writer in self.WRITERS.items():
            topic = f'{ns}/{rel}'
            if writer not in self.bringup.nodes:
                continue
            pubs = node.count_publishers(topic)
            if pubs < 1:
                return f'a publisher of {topic}'
            if self.recorder is not None and matched.get(topic, 0) < pubs:
                return f'the recorder to match the {pubs} publisher(s) of {topic}'
            sub = self.probe.subs.get(topic)
            if sub is not None and sub.get_publisher_count() < pubs:
                return f'the probe to match the publisher(s) of {topic}'
            with self.probe.lock:
                d = dict(self.probe.diagnostics.get(writer, {}))
            readers = node.count_subscribers(topic)
            if int(d.get('output_subscribers', -1)) < readers:
                return (f'{writer} to match all {readers} subscriptions of {topic} '
                        f'(its diagnostics: {d.get("output_subscribers", "none yet")})')
        return None

    def open_start_gate(self, timeout: float = 60.0):
        """plant/start once nothing is missing (see ``gate_missing``)."""
        t_end = time.monotonic() + timeout
        while (why := self.gate_missing()) is not None:
            if time.monotonic() > t_end:
                raise TimeoutError(f'start gate: still waiting for {why} after {timeout} s')
            time.sleep(0.05)
        self.probe.start_plant()

    def check(self):
        """Raise ExperimentAborted (after making the plant safe) if the suite broke."""
        for n in self.bringup.nodes:
            if not self.bringup.running(n):
                self.abort(f'node {n} disappeared (exit code {self.bringup.procs[n].poll()})')
        if self.probe:
            now = time.monotonic()
            if self.probe.last_rx is None:
                if now - self.probe.created > self.start_timeout:
                    self.abort(f'no plant/state within {self.start_timeout:g} s of start')
            elif now - self.probe.last_rx > self.stall_timeout:
                self.abort(f'no plant/state for {self.stall_timeout:g} s')
            elif now - self.probe.last_advance > self.stall_timeout:
                self.abort(f'plant/state stamps stopped advancing for {self.stall_timeout:g} s '
                           '(a node is not answering: see the node logs, e.g. a start-up '
                           'configuration refused by passivity_guard=enforce)')

    def abort(self, reason: str):
        self.aborted = reason
        # the simulator if it is ours and still running; an external plant always
        if self.probe is not None and ('plant_sim' not in self.bringup.nodes
                                       or self.bringup.running('plant_sim')):
            try:
                self.probe.estop()
            except Exception:  # noqa: BLE001 - best effort, the plant's watchdog also trips
                pass
        self.close()
        raise ExperimentAborted(reason + ' -> plant safe state requested, bag closed')

    def wait_first_state(self, timeout: float | None = None) -> float:
        """Block until the first plant/state arrived; returns its stamp (s)."""
        self.wait_sim_time(0.0, timeout)     # sim_time() is -1 ns before the first state
        return self.probe.sim_time()

    def wait_sim_time(self, t: float, timeout: float | None = None, progress=None):
        """Block until plant/state reached sim time t (checking the suite meanwhile)."""
        end = None if timeout is None else time.monotonic() + timeout
        while self.probe.sim_time() < t:
            self.check()
            if end is not None and time.monotonic() > end:
                self.abort(f'sim time {t:g} s not reached within {timeout:g} s')
            if progress:
                progress(self.probe.sim_time())
            time.sleep(0.02)

    def close(self):
        # the nodes first: each one's last diagnostics (final published count) reaches
        # the recorder, which then compares what it recorded with what was sent
        self.bringup.stop()
        if self.recorder is not None and self.bag_summary is None:
            self.bag_summary = self.recorder.stop()
        if self.probe is not None:
            self.probe.close()
            self.probe = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()


def hardware_step(message: str, interactive: bool | None = None) -> bool:
    """A step only a person can do. Prompt on a terminal; otherwise skip with a message.
    Returns True if the operator confirmed. ``SEA_VSIC_OPERATOR=confirm`` in the
    environment confirms every step with a log line (a scripted operator: tests that
    stand a simulator in for the hardware)."""
    if os.environ.get('SEA_VSIC_OPERATOR') == 'confirm':   # a scripted operator (tests)
        print(f'[hardware step confirmed by SEA_VSIC_OPERATOR] {message}', flush=True)
        return True
    interactive = sys.stdin.isatty() if interactive is None else interactive
    if not interactive:
        print(f'[hardware step skipped, no operator] {message}', flush=True)
        return False
    input(f'[hardware step] {message} -- press Enter when done ')
    return True


def operator_step(message: str, skipped: str) -> None:
    """``hardware_step`` that stops the experiment when nobody confirms it:
    ``ExperimentSkipped(skipped)``."""
    if not hardware_step(message):
        raise ExperimentSkipped(skipped)


def enable_drive(suite: 'Suite', commanding: str) -> None:
    """A real drive is enabled only on request: the operator confirms, then plant/enable.
    ``commanding`` says who starts commanding what, e.g. 'controller ... torque'."""
    operator_step(f'enable the drive: the {commanding}',
                  'the drive was not enabled by an operator; nothing was moved')
    suite.probe.enable(True)


DOMAIN_RANGE = range(110, 200)   # below 232 (port limit); away from the interactive 42
_DOMAIN_LOCKS: list = []


def acquire_domain(domains=DOMAIN_RANGE):
    """(ROS_DOMAIN_ID, lock file) of a domain nobody else on this machine holds: an
    exclusive lock file per id; the domain is held until the file is closed."""
    import fcntl
    import tempfile
    lock_dir = os.path.join(tempfile.gettempdir(), 'sea_vsic_domains')
    os.makedirs(lock_dir, exist_ok=True)
    start = os.getpid() % len(domains)
    for i in range(len(domains)):
        d = domains[(start + i) % len(domains)]
        fh = open(os.path.join(lock_dir, f'{d}.lock'), 'w')
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        return d, fh
    raise RuntimeError('no free ROS_DOMAIN_ID')


def lock_free_domain(domains=DOMAIN_RANGE) -> int:
    """A free ROS_DOMAIN_ID (``acquire_domain``), held until this process exits."""
    d, fh = acquire_domain(domains)
    _DOMAIN_LOCKS.append(fh)
    return d


def suite_env(domain: int | None = None) -> dict:
    """Environment for the suite's processes: LOCALHOST discovery and a domain of the
    experiment's own (``domain``, else a locked free one), so that two experiments (or
    tests) on one machine never see each other's nodes."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain if domain is not None else lock_free_domain())
    env['PYTHONUNBUFFERED'] = '1'
    return env
