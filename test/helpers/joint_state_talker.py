"""Test helper process: publishes numbered JointState messages on a topic until killed.

    python joint_state_talker.py TOPIC RATE_HZ
Message k carries position [k, -k], stamp k ms; it prints 'ready' once its publisher exists.
"""

import sys

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState


def main():
    topic, rate_hz = sys.argv[1], float(sys.argv[2])
    rclpy.init()
    node = Node('joint_state_talker')
    pub = node.create_publisher(JointState, topic, 10)
    count = [0]

    def tick():
        k = count[0]
        msg = JointState()
        sec, ms = divmod(k, 1000)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, ms * 1_000_000
        msg.name = ['motor', 'end_effector']
        msg.position = [float(k), float(-k)]
        pub.publish(msg)
        count[0] += 1

    node.create_timer(1.0 / rate_hz, tick)
    print('ready', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
