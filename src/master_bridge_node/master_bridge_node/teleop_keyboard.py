"""Drive the swarm from a terminal: keys -> geometry_msgs/Twist (for ``master_bridge`` in
``twist`` mode, which turns it into the bounded operator force on slave 1).

Layouts (parameter ``layout``):
- ``wasd`` (default): w/s +x/-x, a/d +y/-y, r/f +z/-z, space or k stop, +/- speed, q quits;
- ``twist_keyboard``: teleop_twist_keyboard's keys (u i o / j k l / m , . move, t/b for z,
  q/z and w/x speed, any other key stops, Ctrl-C quits), holonomic.

The last command is published at ``rate`` Hz until another key changes it, so the bridge's
``input_timeout`` only zeroes the force when this program stops. The screen shows the command
and, with ``scenario_file`` set, the force it asks for against the bound f_bar.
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
from swarm_ros_common import CONTROL_QOS, declare, installed_config, request_exit, run_node
from swarm_teleop_core import topics
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.operator_input import describe_command, key_layout, KeyCommand, press
from swarm_teleop_core.scenario import load_scenario


def command_for(key: str, direction: np.ndarray, speed: float,
                layout: str = 'wasd') -> tuple[np.ndarray, float, bool]:
    """(direction, speed, quit) after one key press (``operator_input.press``)."""
    command = press(key_layout(layout), key,
                    KeyCommand(tuple(float(v) for v in direction), speed))
    return np.array(command.direction), command.speed, command.quit


class TeleopKeyboard(Node):
    """Reads keys from the terminal without waiting for Enter; publishes a Twist."""

    def __init__(self) -> None:
        super().__init__('teleop_keyboard')
        topic = declare(self, 'twist_topic', topics.OPERATOR_COMMAND,
                        'Where the Twist commands go (relative: in the node\'s namespace)')
        speed = declare(self, 'speed', 0.5, 'Linear speed of a key press [m/s]')
        rate = declare(self, 'rate', 10.0, 'Publishing rate [Hz]')
        layout = declare(self, 'layout', 'wasd', 'Key layout: wasd | twist_keyboard')
        scenario_file = declare(self, 'scenario_file', '',
                                'Optional: the scenario, to show the force against f_bar')
        try:
            self.layout = key_layout(layout)
        except ValueError as exc:
            raise SwarmTeleopError(f'parameter {exc}') from None
        if not rate > 0:
            raise SwarmTeleopError(f'parameter rate: must be positive, got {rate:g}')
        self.scenario = load_scenario(installed_config(scenario_file)) if scenario_file \
            else None
        self.command = KeyCommand(speed=speed)
        self.pub = self.create_publisher(Twist, topic, CONTROL_QOS)
        self.fd = sys.stdin.fileno()
        self.saved = termios.tcgetattr(self.fd) if os.isatty(self.fd) else None
        if self.saved is not None:
            tty.setcbreak(self.fd)
        self.create_timer(1.0 / rate, self._tick)
        print(self.layout.help, flush=True)
        print(f'publishing on {topic} at {rate:g} Hz', flush=True)
        self._show()

    def _show(self) -> None:
        v = self.command.velocity
        if self.scenario is not None:
            print(describe_command(v, self.scenario.f_bar, self.scenario.dim,
                                   self.scenario.unit), flush=True)
        else:
            print(f'velocity {np.round(v, 3).tolist()} m/s', flush=True)

    def _tick(self) -> None:
        while select.select([self.fd], [], [], 0.0)[0]:
            key = os.read(self.fd, 1).decode(errors='ignore')
            if not key:
                request_exit(self, 0)
                return
            self.command = press(self.layout, key, self.command)
            if self.command.quit:
                self._publish(np.zeros(3))
                request_exit(self, 0)
                return
            self._show()
        self._publish(self.command.velocity)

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
