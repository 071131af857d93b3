"""Test helper process: receives N JointState messages and prints one line per message.

    python joint_state_listener.py TOPIC N
Prints 'ready', then 'msg <position0> <position1>' per message; exits 0 after N messages.
"""

import sys

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState


def main():
    topic, wanted = sys.argv[1], int(sys.argv[2])
    rclpy.init()
    node = Node('joint_state_listener')
    received = []

    def on_msg(msg):
        received.append(msg)
        print(f'msg {msg.position[0]:.0f} {msg.position[1]:.0f}', flush=True)

    node.create_subscription(JointState, topic, on_msg, 10)
    print('ready', flush=True)
    try:
        while rclpy.ok() and len(received) < wanted:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
