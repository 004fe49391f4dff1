"""Echo node of the latency benchmark: answers each PoseStamped with a WrenchStamped."""

from __future__ import annotations

import sys

import _common  # noqa: F401  (import paths)
from geometry_msgs.msg import PoseStamped, WrenchStamped
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from swarm_ros_common import CONTROL_QOS


class Echo(Node):
    def __init__(self) -> None:
        super().__init__('bench_echo')
        self.pub = self.create_publisher(WrenchStamped, '/bench/pong', CONTROL_QOS)
        self.create_subscription(PoseStamped, '/bench/ping', self.on_ping, CONTROL_QOS)

    def on_ping(self, msg: PoseStamped) -> None:
        out = WrenchStamped()
        out.header = msg.header
        self.pub.publish(out)


def main() -> int:
    rclpy.init()
    node = Echo()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
