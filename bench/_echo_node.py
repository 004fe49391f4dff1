"""Echo node of the latency benchmark: answers each PoseStamped with a WrenchStamped.

It moves data as a slave does: raw (CDR) subscription, a pre-serialized answer patched with
the request's stamp, the EventsExecutor (``--executor single`` for rclpy's default).
"""

from __future__ import annotations

import argparse
import sys

import _common  # noqa: F401  (import paths)
from geometry_msgs.msg import PoseStamped, WrenchStamped
import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from swarm_ros_common import CONTROL_QOS, make_executor, wire

ZERO = np.zeros(3)


class Echo(Node):
    def __init__(self) -> None:
        super().__init__('bench_echo')
        self.pub = self.create_publisher(WrenchStamped, '/bench/pong', CONTROL_QOS)
        self.answer = wire.wrench_template('bench')
        self.create_subscription(PoseStamped, '/bench/ping', self.on_ping, CONTROL_QOS,
                                 raw=True)

    def on_ping(self, data: bytes) -> None:
        self.pub.publish(self.answer.fill(wire.read_stamp(data), ZERO))


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--executor', choices=('events', 'single'), default='events')
    args = parser.parse_args()
    rclpy.init()
    node = Echo()
    executor = make_executor(args.executor)
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
