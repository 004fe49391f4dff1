"""Drive the swarm from a terminal: keys -> geometry_msgs/Twist (for ``master_bridge`` in
``twist`` mode, which turns it into the bounded operator force on slave 1).

    w / s : +x / -x      a / d : +y / -y      r / f : +z / -z (3-D scenarios)
    space or k : stop    + / - : speed up / down    q or Ctrl-C : quit

The last command is published at ``rate`` Hz until another key changes it, so the bridge's
``input_timeout`` only zeroes the force when this program stops.
"""

from __future__ import annotations

import os
import select
import sys
import termios
import tty

from geometry_msgs.msg import Twist
import numpy as np
from rclpy.node import Node
from swarm_ros_common import CONTROL_QOS, declare, request_exit, run_node

DIRECTIONS = {'w': (1, 0, 0), 's': (-1, 0, 0), 'a': (0, 1, 0), 'd': (0, -1, 0),
              'r': (0, 0, 1), 'f': (0, 0, -1), ' ': (0, 0, 0), 'k': (0, 0, 0)}
SPEED_STEP = 1.25


def command_for(key: str, direction: np.ndarray, speed: float) -> tuple[np.ndarray, float, bool]:
    """(direction, speed, quit) after one key press."""
    if key in ('q', '\x03'):
        return direction, speed, True
    if key == '+':
        return direction, speed * SPEED_STEP, False
    if key == '-':
        return direction, speed / SPEED_STEP, False
    if key in DIRECTIONS:
        return np.array(DIRECTIONS[key], dtype=float), speed, False
    return direction, speed, False


class TeleopKeyboard(Node):
    """Reads keys from the terminal without waiting for Enter; publishes a Twist."""

    def __init__(self) -> None:
        super().__init__('teleop_keyboard')
        topic = declare(self, 'twist_topic', '/cmd_vel', 'Where the Twist commands go')
        self.speed = declare(self, 'speed', 0.5, 'Linear speed of a key press [m/s]')
        rate = declare(self, 'rate', 10.0, 'Publishing rate [Hz]')
        self.direction = np.zeros(3)
        self.pub = self.create_publisher(Twist, topic, CONTROL_QOS)
        self.fd = sys.stdin.fileno()
        self.saved = termios.tcgetattr(self.fd) if os.isatty(self.fd) else None
        if self.saved is not None:
            tty.setcbreak(self.fd)
        self.create_timer(1.0 / rate, self._tick)
        print(__doc__.split('\n\n')[1], flush=True)
        print(f'publishing on {topic} at {rate:g} Hz', flush=True)

    def _tick(self) -> None:
        while select.select([self.fd], [], [], 0.0)[0]:
            key = os.read(self.fd, 1).decode(errors='ignore')
            if not key:
                request_exit(self, 0)
                return
            self.direction, self.speed, done = command_for(key, self.direction, self.speed)
            if done:
                self._publish(np.zeros(3))
                request_exit(self, 0)
                return
            print(f'velocity {np.round(self.speed * self.direction, 3).tolist()} m/s',
                  flush=True)
        self._publish(self.speed * self.direction)

    def _publish(self, velocity: np.ndarray) -> None:
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.linear.z = (float(v) for v in velocity)
        self.pub.publish(msg)

    def destroy_node(self) -> None:
        if self.saved is not None:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self.saved)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(TeleopKeyboard, args)


if __name__ == '__main__':
    sys.exit(main())
