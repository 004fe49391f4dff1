"""``experiment --drive DEVICE``: an operator's session, driven from an input device.

- ``twist``: any geometry_msgs/Twist or TwistStamped on ``/cmd_vel`` (teleop_twist_keyboard,
  teleop_twist_joy, Foxglove's Teleop panel with ``--live``, your own node);
- ``joy``: sensor_msgs/Joy on ``/joy`` (the ``joy`` node), with a deadman button;
- ``keyboard``: the runner's own terminal (``--keys wasd|twist_keyboard``), no other program;
- ``wrench``: geometry_msgs/WrenchStamped on ``/master/wrench_input``, the force itself (a
  haptic master device's driver).

The master bridge turns each into the bounded operator force on slave 1; this module holds
what the runner needs to know about the devices, and the runner's keyboard.
"""

from __future__ import annotations

import math
import os
import select
import termios
import time
import tty
from typing import Any, Callable, Mapping

from geometry_msgs.msg import Twist
import numpy as np
from swarm_ros_common import CONTROL_QOS
from swarm_teleop_core import topics
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.design import Design
from swarm_teleop_core.operator_input import joy_velocity, JoyMapping, key_layout, \
    KeyCommand, press
from swarm_teleop_core.scenario import Scenario

DRIVES = ('twist', 'joy', 'keyboard', 'wrench')
# the master bridge's mode for each device
BRIDGE_MODES = {'twist': 'twist', 'keyboard': 'twist', 'joy': 'joy', 'wrench': 'topic'}
INPUT_TOPICS = {'twist': topics.OPERATOR_COMMAND, 'keyboard': topics.OPERATOR_COMMAND,
                'joy': topics.OPERATOR_JOY, 'wrench': topics.MASTER_WRENCH_INPUT}
VELOCITY_DRIVES = ('twist', 'joy', 'keyboard')  # the bridge tracks a velocity command


INPUT_TIMEOUT = 0.5  # the bridge's default: older input is no command


def device_command(newest: tuple[str, float, bytes] | None, types: Mapping[str, str],
                   resolve: Callable[[str], str], now: float | None = None) -> np.ndarray:
    """The velocity a twist or joy device commands (the newest message, zero once it is
    older than the bridge's input timeout), as the bridge reads it (the bridge's default joy
    mapping)."""
    from rclpy.serialization import deserialize_message
    from .bag import message_class
    now = time.monotonic() if now is None else now
    if newest is None or now - newest[1] > INPUT_TIMEOUT:
        return np.zeros(3)
    topic, _received, data = newest
    type_name = types.get(resolve(topic))
    if type_name is None:
        return np.zeros(3)
    msg = deserialize_message(data, message_class(type_name))
    if topic == topics.OPERATOR_JOY:
        return joy_velocity(JoyMapping(), msg.axes, msg.buttons)
    linear = msg.twist.linear if hasattr(msg, 'twist') else msg.linear
    return np.array([linear.x, linear.y, linear.z], dtype=float)


def check_device(drive: str | None, fd: int = 0) -> None:
    """What a session's device needs and can be checked before designing: a terminal on
    standard input for ``keyboard``."""
    if drive == 'keyboard' and not os.isatty(fd):
        raise SwarmTeleopError('--drive keyboard needs a terminal on standard input (use '
                               '--drive twist with a teleop node otherwise)')


def speed_limit(design: Design) -> float:
    """The design's limit on a commanded speed: its steady-state speed under |f| = f_bar
    (``following``), NaN when it has none."""
    value = (design.following or {}).get('steady_state_speed')
    return math.nan if value is None else float(value)


def follow_line(design: Design, scenario: Scenario) -> str:
    """What the session's design can follow, from what the design reports (``following``)."""
    fig = design.following or {}
    unit = scenario.unit
    follow = fig.get('follow_speed')
    limit = speed_limit(design)
    shown = 'none (a link was lost)' if follow is None or not math.isfinite(follow) else \
        f'{follow:.3g} {unit}/s'
    return (f'the design follows at {shown} (mean over the last 4 s of an 8 s f_bar push from '
            f'rest); a commanded velocity is tracked up to {limit:.3g} {unit}/s (its '
            'steady state at f_bar), faster commands move the swarm at about that speed')


def device_help(drive: str, namespace: str = topics.ROOT) -> str:
    """One line saying what the session listens to (the topic's name in the swarm's
    ``namespace``)."""
    topic = topics.resolve(namespace, INPUT_TOPICS[drive])
    return {'twist': f'publish geometry_msgs/Twist (or TwistStamped) on {topic}',
            'joy': f'publish sensor_msgs/Joy on {topic} (hold button 0 to move)',
            'keyboard': 'keys in this terminal',
            'wrench': f'publish geometry_msgs/WrenchStamped on {topic}'}[drive]


class TerminalKeyboard:
    """The runner's terminal as the input device: keys -> Twist on ``cmd_vel`` (in the
    node's namespace) at ``rate`` Hz.

    The terminal is put in cbreak mode (keys arrive without Enter, Ctrl-C still signals) and
    restored by ``close``, however the session ends."""

    def __init__(self, node: Any, scenario: Scenario, layout: str = 'wasd',
                 speed: float = 0.5, rate: float = 10.0, fd: int | None = None) -> None:
        self.fd = fd if fd is not None else 0
        check_device('keyboard', self.fd)
        try:
            self.layout = key_layout(layout)
        except ValueError as exc:
            raise SwarmTeleopError(f'--keys: {exc}') from None
        self.scenario = scenario
        self.command = KeyCommand(speed=speed)
        self.period = 1.0 / rate
        self.next_publish = 0.0
        self.publisher = node.create_publisher(Twist, topics.OPERATOR_COMMAND, CONTROL_QOS)
        self.saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)

    @property
    def quit(self) -> bool:
        return self.command.quit

    def poll(self) -> None:
        """Read the keys pressed since the last call; publish the command when due."""
        while not self.command.quit and select.select([self.fd], [], [], 0.0)[0]:
            key = os.read(self.fd, 1).decode(errors='ignore')
            if not key:  # the terminal closed
                self.command = KeyCommand(quit=True)
                break
            self.command = press(self.layout, key, self.command)
        now = time.monotonic()
        if self.command.quit or now >= self.next_publish:
            self.next_publish = now + self.period
            self._publish(np.zeros(3) if self.command.quit else self.command.velocity)

    def _publish(self, velocity: np.ndarray) -> None:
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.linear.z = (float(v) for v in velocity)
        self.publisher.publish(msg)

    def close(self) -> None:
        termios.tcsetattr(self.fd, termios.TCSADRAIN, self.saved)
