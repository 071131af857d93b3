"""Lost service replies, over DDS: the guard's PeerParameters and ``call_service``.

DDS can lose a service reply (the server's reply writer not yet matched to the client's
reply reader, ros2/ros2#1253; the server logs "failed to send response (timeout)").
CI lost the controller's GetParameters reply once, and the controller waited for its
peer until the bring-up gave up. Here the peer's server drops its first replies on
purpose: the caller must withdraw the unanswered request, ask again and get the
answer; without the re-send it never would.
"""

import time

import pytest
import rclpy
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor

from sea_vsic_ros.nodes.clients import SpinThread, call_service
from sea_vsic_ros.nodes.guard_peers import PeerParameters

pytestmark = pytest.mark.ros
PEER = '/sea/peer'
VALUES = {'environment.stiffness': 120.0, 'environment.damping': 0.5}


def _double(x):
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=x)


@pytest.fixture
def graph(ros_domain):
    """A peer whose GetParameters server drops the first ``drop[0]`` replies."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    peer = rclpy.create_node('peer', namespace='/sea', context=ctx,
                             start_parameter_services=False)
    asked = []
    drop = [0]

    def answer(req, res):
        asked.append(list(req.names))
        res.values = [_double(VALUES[n]) for n in req.names]
        return res
    srv = peer.create_service(GetParameters, f'{PEER}/get_parameters', answer)
    send = srv.send_response

    def lossy_send(response, header):   # the fault: this reply never leaves the server
        if drop[0] > 0:
            drop[0] -= 1
            return
        send(response, header)
    srv.send_response = lossy_send
    node = rclpy.create_node('tracker', namespace='/sea', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(peer)
    ex.add_node(node)
    spin = SpinThread(ex, 0.02).start()
    yield node, asked, drop
    spin.stop()
    ex.shutdown()
    node.destroy_node()
    peer.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _wait(pred, timeout):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and not pred():
        time.sleep(0.01)
    return pred()


def test_lost_replies_are_asked_again(graph):
    node, asked, drop = graph
    drop[0] = 2
    seen = []
    peer = PeerParameters(node, PEER, VALUES, seen.append, retry_s=0.05,
                          request_timeout_s=0.3)
    # on_change runs on the executor just after values are set: wait for both
    assert _wait(lambda: peer.known and seen, 10), (peer.status(), asked)
    assert peer.values == VALUES and seen == [VALUES]
    assert peer.requests == 3 and peer.unanswered == 2 and len(asked) == 3
    assert peer.status() == 'known'


def test_without_a_timeout_a_lost_reply_waits_for_ever(graph):
    """The control case: the same fault with no re-send leaves the values unknown."""
    node, asked, drop = graph
    drop[0] = 1
    peer = PeerParameters(node, PEER, VALUES, retry_s=0.05, request_timeout_s=float('inf'))
    assert _wait(lambda: len(asked) == 1, 10)
    time.sleep(1.5)
    assert not peer.known and peer.requests == 1 and len(asked) == 1
    assert peer.status() == f'asked {PEER}/get_parameters'


def test_call_service_asks_an_idempotent_request_again(graph):
    node, asked, drop = graph
    drop[0] = 2
    cli = node.create_client(GetParameters, f'{PEER}/get_parameters')
    t0 = time.monotonic()
    res = call_service(cli, GetParameters.Request(names=['environment.damping']), 10.0,
                       resend_after=0.3)
    assert [v.double_value for v in res.values] == [0.5]
    assert len(asked) == 3 and 0.5 < time.monotonic() - t0 < 5.0


def test_call_service_without_resend_reports_the_lost_reply(graph):
    node, asked, drop = graph
    drop[0] = 1
    cli = node.create_client(GetParameters, f'{PEER}/get_parameters')
    with pytest.raises(TimeoutError, match=r'did not answer in 1 s \(1 request\)'):
        call_service(cli, GetParameters.Request(names=['environment.damping']), 1.0,
                     error=TimeoutError)
    assert len(asked) == 1
    with pytest.raises(TimeoutError, match='not available'):
        call_service(node.create_client(GetParameters, '/sea/nobody/get_parameters'),
                     GetParameters.Request(), 0.2, error=TimeoutError)
