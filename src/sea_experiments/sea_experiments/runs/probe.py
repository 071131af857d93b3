"""The one probe: an rclpy node in its own context and spinning thread, beside the
suite's nodes. The node tests (``test/nodes_support.py``) use ``Probe`` as it is; the
experiments' ``SuiteProbe`` is a ``Probe`` plus the stamp-indexed recording of
plant/state and reference/torque, the experiment-as-controller responder and the plant
services an experiment calls.

Service calls are made through ``sea_vsic_ros.nodes.clients.call_service``: a request
that is safe to repeat (the parameter services, plant/start, plant/estop,
plant/enable false) is asked again when its reply is lost; plant/enable true and
plant/impact never are. A failed call raises the probe's ``error`` (AssertionError in
the tests, ExperimentAborted in an experiment).
"""

from __future__ import annotations

import os
import re
import threading
import time
from typing import Any, Mapping

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from sea_vsic_ros.nodes import contract as c
from sea_vsic_ros.nodes.clients import RESEND_AFTER_S, SpinThread, call_service
from sea_vsic_ros.nodes.dds_profile import use_loop_profile
from sea_vsic_ros.nodes.trust import MessageAuth, load_key

from .errors import ExperimentAborted

NS = '/sea'
PARAMETER_SERVICES = (GetParameters, SetParameters, SetParametersAtomically)
LOOP_TOPICS = (c.STATE_TOPIC, c.REFERENCE_TOPIC, c.COMMAND_TOPIC)

#: how long a parameter service call may take before it fails: a change of an
#: environment parameter runs the joint guard (an exact passivity test in each of two
#: processes and two more round trips): seconds on a busy 2-core machine
PARAMETER_CALL_TIMEOUT_S = 20.0


def param_msg(name, value):
    """rcl_interfaces Parameter of a Python bool / int / float / str value."""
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
    return ParameterMsg(name=name, value=v)


class Probe:
    """rclpy node in its own context + spinning thread: records topics (every message,
    with its receive time), keeps the diagnostics, calls services.

    ``record``: topics kept as JointState message lists; ``domain_id`` None takes
    ROS_DOMAIN_ID from the environment; ``error``: what a failed service call raises;
    ``start`` False leaves the spinning to :meth:`start` (create entities first).
    """

    def __init__(self, name='test_probe', record=LOOP_TOPICS, depth=100000, *,
                 namespace: str = NS, domain_id: int | None = None,
                 error: type[Exception] = AssertionError, start: bool = True):
        self.ns = '/' + namespace.strip('/')
        self.error = error
        # the suite's own loopback profile (as every sea_vsic executable): a node started
        # after this probe learns of it from its periodic announcements, which the
        # profile sends every 250 ms instead of 3 s
        use_loop_profile()
        self.context = rclpy.Context()
        init = {} if domain_id is None else {'domain_id': int(domain_id)}
        # no signal handlers: the probe lives inside a test or an experiment process,
        # whose own Ctrl-C handling must stay in charge
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO,
                   **init)
        self.node = Node(name, namespace=self.ns, context=self.context)
        self.lock = threading.Lock()
        self.msgs = {t: [] for t in record}
        self.rx_times = {t: [] for t in record}
        self.diagnostics = []
        self.latest_diagnostics: dict[str, dict[str, str]] = {}   # node short name ->
        self.subs = {t: self.node.create_subscription(JointState, t, self._cb(t),
                                                      c.loop_qos(depth)) for t in record}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.pubs = {}
        self.clients = {}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spin = None
        if start:
            self.start()

    def start(self) -> 'Probe':
        """Spin the node on a thread of its own."""
        if self._spin is None:
            self._spin = SpinThread(self.executor).start()
        return self

    def _cb(self, topic):
        def cb(msg):
            t = time.monotonic()
            with self.lock:
                self.msgs[topic].append(msg)
                self.rx_times[topic].append(t)
        return cb

    def _on_diag(self, msg):
        with self.lock:
            for s in msg.status:
                self.diagnostics.append((time.monotonic(), s))
                node = s.name.split(': ', 1)[0].rstrip('/').split('/')[-1]
                self.latest_diagnostics[node] = {kv.key: kv.value for kv in s.values}

    def last_diagnostics(self, node_name: str) -> dict:
        with self.lock:
            for _, s in reversed(self.diagnostics):
                if s.name.split(': ', 1)[0].endswith('/' + node_name):   # '<node>: <task>'
                    d = {kv.key: kv.value for kv in s.values}
                    d['_level'] = s.level
                    d['_message'] = s.message
                    return d
        return {}

    def wait_diagnostics(self, node_name, pred, timeout=10.0) -> dict:
        t_end = time.monotonic() + timeout
        d = {}
        while time.monotonic() < t_end:
            d = self.last_diagnostics(node_name)
            if d and pred(d):
                return d
            time.sleep(0.1)
        raise AssertionError(f'diagnostics of {node_name} never satisfied the condition; '
                             f'last: {d}')

    def count(self, topic) -> int:
        with self.lock:
            return len(self.msgs[topic])

    def snapshot(self, topic) -> list:
        with self.lock:
            return list(self.msgs[topic])

    def wait_for(self, pred, timeout, what='condition', poll=0.02):
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            if pred():
                return
            time.sleep(poll)
        raise AssertionError(f'timeout after {timeout} s waiting for {what}')

    def client(self, srv_type, name):
        """The service client of ``name`` (absolute), created once."""
        key = (srv_type, name)
        if key not in self.clients:
            self.clients[key] = self.node.create_client(srv_type, name)
        return self.clients[key]

    def call(self, srv_type, name, request, timeout=PARAMETER_CALL_TIMEOUT_S,
             idempotent=None, resend_after=None):
        """One service call (client kept for the next). An idempotent request (by default
        the parameter services) is asked again when its reply is lost (``call_service``,
        after ``resend_after`` s, default RESEND_AFTER_S); plant/enable true and
        plant/impact never are."""
        if idempotent is None:
            idempotent = srv_type in PARAMETER_SERVICES
        resend = (resend_after or RESEND_AFTER_S) if idempotent else None
        return call_service(self.client(srv_type, name), request, timeout, resend,
                            self.error)

    def set_parameters(self, node, **values):
        """SetParameters (what `ros2 param set` calls): list of SetParametersResult."""
        return self.set_parameters_raw(node, [param_msg(k, v) for k, v in values.items()])

    def set_parameters_atomically(self, node, **values):
        req = SetParametersAtomically.Request(
            parameters=[param_msg(k, v) for k, v in values.items()])
        return self.call(SetParametersAtomically,
                         f'{self.ns}/{node}/set_parameters_atomically', req).result

    def set_parameters_raw(self, node, params: list[ParameterMsg],
                           timeout=PARAMETER_CALL_TIMEOUT_S):
        req = SetParameters.Request(parameters=params)
        return self.call(SetParameters, f'{self.ns}/{node}/set_parameters', req,
                         timeout).results

    def get_parameters(self, node, *names, timeout=PARAMETER_CALL_TIMEOUT_S):
        # lazy: the guard node module (rclpy) loads only when a probe runs
        from sea_vsic_ros.nodes.guard_peers import parameter_value
        res = self.call(GetParameters, f'{self.ns}/{node}/get_parameters',
                        GetParameters.Request(names=list(names)), timeout)
        return {n: parameter_value(v) for n, v in zip(names, res.values)}

    def wait_matched(self, timeout=30.0):
        """Until every recorded topic has a matched publisher (rmw matched count)."""
        self.wait_for(lambda: all(sub.get_publisher_count() >= 1
                                  for sub in self.subs.values()), timeout,
                      'matched publishers on ' + ', '.join(self.subs))

    def start_lockstep(self, timeout=30.0, observers=1):
        """plant/start once this probe will see every sample: a plant started with
        lockstep.autostart false sends its first state only then.

        DDS matches each reader/writer pair from both ends separately, and a reliable
        writer sends only to readers it has matched itself; so besides this probe's own
        (reader-side) matches, wait until the controller's and reference generator's
        diagnostics count their peer plus ``observers`` matched readers.
        """
        self.wait_matched(timeout)
        writers = {c.REFERENCE_TOPIC: 'reference_generator', c.COMMAND_TOPIC: 'vsic_controller'}
        for topic in self.subs.keys() & writers.keys():
            self.wait_diagnostics(writers[topic], lambda d: int(
                d.get('output_subscribers', 0)) >= 1 + observers, timeout)
        res = self.trigger(c.START_SERVICE)
        assert res.success, res.message
        return res

    def enable(self, on=True, timeout=10.0):
        return self.call(SetBool, f'{self.ns}/{c.ENABLE_SERVICE}', SetBool.Request(data=on),
                         timeout, idempotent=not on)

    def trigger(self, name, timeout=10.0, resend_after=None):
        return self.call(Trigger, f'{self.ns}/{name}', Trigger.Request(), timeout,
                         idempotent=name in (c.START_SERVICE, c.ESTOP_SERVICE),
                         resend_after=resend_after)

    def publish(self, topic, msg):
        if topic not in self.pubs:
            self.pubs[topic] = self.node.create_publisher(JointState, topic, c.loop_qos(100))
        self.pubs[topic].publish(msg)

    def close(self):
        if self._spin is not None:
            self._spin.stop()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class SuiteProbe:
    """The experiment's probe: a :class:`Probe` (``self.probe``) that also records
    plant/state (raw, the contract's fast parser) and reference/torque by stamp, answers
    plant/state as the controller when asked (``set_responder``) and calls the plant
    services, raising ExperimentAborted when one fails."""

    PEERS = ('vsic_controller', 'reference_generator', 'plant_sim')

    def __init__(self, namespace: str = NS, name: str = 'experiment',
                 domain_id: int | None = None, loop_topics: bool = True,
                 key_file: str | None = None):
        if domain_id is None:
            domain_id = int(os.environ.get('ROS_DOMAIN_ID', '0'))
        # every entity exists before the node spins, as for any rclpy node
        self.probe = Probe(name, record=(), namespace=namespace, domain_id=domain_id,
                           error=ExperimentAborted, start=False)
        self.ns, self.node, self.context = self.probe.ns, self.probe.node, self.probe.context
        self.lock = self.probe.lock
        self.diagnostics = self.probe.latest_diagnostics
        self.state: dict[int, tuple] = {}
        self.reference: dict[int, float] = {}
        self.command: dict[int, tuple] = {}
        self.created = time.monotonic()
        self.last_rx = None              # monotonic time of the last plant/state
        self.last_advance = None         # ... of the last state with a new stamp
        self.latest_stamp_ns = -1
        qos = c.loop_qos(10000)
        # loop_topics False: no reader on the loop topics (``runs.bag_probe``: the composed
        # suite's data come from its own bag, and no reader paces its lockstep loop)
        self.subs = {
            c.STATE_TOPIC: self.node.create_subscription(JointState, c.STATE_TOPIC,
                                                         self._on_state, qos, raw=True),
            c.REFERENCE_TOPIC: self.node.create_subscription(JointState, c.REFERENCE_TOPIC,
                                                             self._on_ref, qos)
        } if loop_topics else {}
        # clients up front: discovery of the services runs while the suite starts
        for n in self.PEERS:
            self.probe.client(SetParameters, f'{self.ns}/{n}/set_parameters')
            self.probe.client(GetParameters, f'{self.ns}/{n}/get_parameters')
        for name_ in (c.START_SERVICE, c.IMPACT_SERVICE, c.ESTOP_SERVICE):
            self.probe.client(Trigger, f'{self.ns}/{name_}')
        self.probe.client(SetBool, f'{self.ns}/{c.ENABLE_SERVICE}')
        self._cmd_pub = None
        self._key_file = key_file     # the suite's session key: the answers are signed
        self._responder = None
        self.probe.start()

    def command_publisher(self):
        if self._cmd_pub is None:
            self._cmd_pub = self.node.create_publisher(JointState, c.COMMAND_TOPIC,
                                                       c.loop_qos(100))
            if self._key_file:        # the plant takes only authenticated commands
                self._cmd_pub = MessageAuth(load_key(self._key_file), self.ns).signed(
                    self._cmd_pub, c.COMMAND_TOPIC)
        return self._cmd_pub

    def set_responder(self, mode: str, value_of_time):
        """Answer every plant/state with controller/command ``value_of_time(t)`` (the
        experiment acting as the controller, e.g. a velocity reference for system id)."""
        self.command_publisher()
        self._responder = (mode, value_of_time)

    def _on_state(self, data: bytes):
        # raw subscription: the contract's fast parser; anything it refuses (a non-finite
        # or otherwise odd state) is still recorded as it came, from the full message
        s, _ = c.parse_state_cdr(data)
        if s is not None:
            k, row = s.stamp_ns, (s.th_m, s.th_e, s.w_m, s.w_e, s.tau_m, s.tau_s)
        else:
            # lazy: rclpy loads only when a probe runs
            from rclpy.serialization import deserialize_message
            try:
                msg = deserialize_message(data, JointState)
            except Exception:  # noqa: BLE001 - undecodable: nothing to record
                return
            if len(msg.position) != 2 or len(msg.effort) != 2:
                return
            k = c.stamp_to_ns(msg.header.stamp)
            row = (msg.position[0], msg.position[1], msg.velocity[0] if msg.velocity
                   else np.nan, msg.velocity[1] if len(msg.velocity) > 1 else np.nan,
                   msg.effort[0], msg.effort[1])
        if self._responder is not None:
            mode, fn = self._responder
            self._cmd_pub.publish(c.serialize_command(c.Command(k, mode, float(fn(k * 1e-9)))))
        with self.lock:
            self.state[k] = row
            if k > self.latest_stamp_ns:
                self.latest_stamp_ns = k
                self.last_advance = time.monotonic()
            self.last_rx = time.monotonic()

    def _on_ref(self, msg):
        if len(msg.effort) == 1:
            with self.lock:
                self.reference[c.stamp_to_ns(msg.header.stamp)] = msg.effort[0]

    # -- data ---------------------------------------------------------------------------
    def sim_time(self) -> float:
        with self.lock:
            return self.latest_stamp_ns * 1e-9

    def arrays(self, t0: float = -np.inf, t1: float = np.inf,
               final: bool = False) -> dict[str, np.ndarray]:
        """State (and matching tau_d) samples with t0 <= stamp <= t1, ordered by stamp.
        ``final``: no more data will be asked of this probe (``BagProbe`` then resumes no
        recording; this probe's subscriptions have nothing to stop)."""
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
    def set_parameters(self, node: str, values: Mapping[str, Any], timeout: float = 10.0):
        """SetParameters on ``node``; returns [(name, successful, reason)]."""
        res = self.probe.set_parameters_raw(
            node, [param_msg(k, v) for k, v in values.items()], timeout)
        return [(k, r.successful, r.reason) for k, r in zip(values, res)]

    def get_parameters(self, node: str, names, timeout: float = 10.0) -> dict:
        # lazy: rclpy loads only when a probe runs
        from rclpy.parameter import parameter_value_to_python
        res = self.probe.call(GetParameters, f'{self.ns}/{node}/get_parameters',
                              GetParameters.Request(names=list(names)), timeout)
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}

    def start_plant(self, timeout: float = 10.0) -> str:
        """plant/start (a lockstep plant started with ``lockstep.autostart: false``)."""
        res = self.probe.trigger(c.START_SERVICE, timeout, resend_after=timeout / 4)
        if not res.success:
            raise ExperimentAborted(f'plant/start refused: {res.message}')
        return res.message

    def impact(self, timeout: float = 5.0) -> float:
        """plant/impact; returns the plant time (s) from which it acts: the stamp the
        plant reports (``stamp_ns=`` in its answer), else this probe's newest stamp."""
        res = self.probe.trigger(c.IMPACT_SERVICE, timeout)
        if not res.success:
            raise ExperimentAborted(f'plant/impact refused: {res.message}')
        m = re.search(r'stamp_ns=(\d+)', res.message)
        return int(m.group(1)) * 1e-9 if m else self.sim_time()

    def has_impact_service(self, timeout: float = 1.0) -> bool:
        """Whether the plant offers plant/impact (the simulator does, the bridge not)."""
        return self.probe.client(Trigger, f'{self.ns}/{c.IMPACT_SERVICE}').wait_for_service(
            timeout_sec=timeout)

    def enable(self, on: bool = True, timeout: float = 5.0) -> str:
        return self.probe.enable(bool(on), timeout).message

    def estop(self, timeout: float = 2.0) -> str:
        # latching twice changes nothing: ask again soon if the reply is lost
        return self.probe.trigger(c.ESTOP_SERVICE, timeout, resend_after=timeout / 4).message

    def close(self):
        self.probe.close()
