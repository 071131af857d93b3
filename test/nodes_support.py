"""Shared helpers of the node integration tests: a recording/probing rclpy node that
lives in the test process (the "fourth process" next to the three nodes)."""

from __future__ import annotations

import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from sea_experiments.ros_runner import param_msg
from sea_vsic_ros.nodes import contract as c
from sea_vsic_ros.nodes.clients import RESEND_AFTER_S, SpinThread, call_service

NS = '/sea'
PARAMETER_SERVICES = (GetParameters, SetParameters, SetParametersAtomically)


class Probe:
    """rclpy node in its own context + spinning thread: records topics, calls services."""

    def __init__(self, name='test_probe', record=(c.STATE_TOPIC, c.REFERENCE_TOPIC,
                                                     c.COMMAND_TOPIC), depth=100000):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node(name, namespace=NS, context=self.context)
        self.lock = threading.Lock()
        self.msgs = {t: [] for t in record}
        self.rx_times = {t: [] for t in record}
        self.diagnostics = []
        self.subs = {t: self.node.create_subscription(JointState, t, self._cb(t),
                                                      c.loop_qos(depth)) for t in record}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.pubs = {}
        self.clients = {}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spin = SpinThread(self.executor).start()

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

    def call(self, srv_type, name, request, timeout=10.0, idempotent=None):
        """One service call (client kept for the next). An idempotent request (by default
        the parameter services) is asked again when its reply is lost (``call_service``);
        plant/enable true and plant/impact never are."""
        key = (srv_type, name)
        if key not in self.clients:
            self.clients[key] = self.node.create_client(srv_type, name)
        if idempotent is None:
            idempotent = srv_type in PARAMETER_SERVICES
        return call_service(self.clients[key], request, timeout,
                            RESEND_AFTER_S if idempotent else None, AssertionError)

    def set_parameters(self, node, **values):
        """SetParameters (what `ros2 param set` calls): list of SetParametersResult."""
        req = SetParameters.Request(parameters=[param_msg(k, v) for k, v in values.items()])
        return self.call(SetParameters, f'{NS}/{node}/set_parameters', req).results

    def set_parameters_atomically(self, node, **values):
        req = SetParametersAtomically.Request(
            parameters=[param_msg(k, v) for k, v in values.items()])
        return self.call(SetParametersAtomically, f'{NS}/{node}/set_parameters_atomically',
                         req).result

    def set_parameters_raw(self, node, params: list[ParameterMsg]):
        req = SetParameters.Request(parameters=params)
        return self.call(SetParameters, f'{NS}/{node}/set_parameters', req).results

    def get_parameters(self, node, *names):
        from sea_vsic_ros.nodes.guard import parameter_value
        res = self.call(GetParameters, f'{NS}/{node}/get_parameters',
                        GetParameters.Request(names=list(names)))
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

    def enable(self, on=True):
        return self.call(SetBool, f'{NS}/{c.ENABLE_SERVICE}', SetBool.Request(data=on),
                         idempotent=not on)

    def trigger(self, name):
        return self.call(Trigger, f'{NS}/{name}', Trigger.Request(),
                         idempotent=name in (c.START_SERVICE, c.ESTOP_SERVICE))

    def publish(self, topic, msg):
        if topic not in self.pubs:
            self.pubs[topic] = self.node.create_publisher(JointState, topic, c.loop_qos(100))
        self.pubs[topic].publish(msg)

    def close(self):
        self._spin.stop()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
