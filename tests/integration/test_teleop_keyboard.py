"""teleop_keyboard under a pseudo-terminal: keys in, Twist commands out, clean exit."""

from __future__ import annotations

import os
import subprocess

from geometry_msgs.msg import Twist
import numpy as np
from swarm_bringup.processes import executable, ros_environment

from master_bridge_node.teleop_keyboard import command_for


def test_keys_set_direction_and_speed() -> None:
    d, speed, done = command_for('w', np.zeros(3), 0.5)
    assert list(d) == [1, 0, 0] and speed == 0.5 and not done
    d, speed, _ = command_for('+', d, speed)
    assert speed == 0.625 and list(d) == [1, 0, 0]
    d, _, _ = command_for('d', d, speed)
    assert list(d) == [0, -1, 0]
    d, _, _ = command_for(' ', d, speed)
    assert not d.any()
    assert command_for('q', d, speed)[2] and command_for('\x03', d, speed)[2]
    assert list(command_for('x', np.array([0.0, 1.0, 0.0]), 1.0)[0]) == [0, 1, 0]  # ignored


def test_teleop_keyboard_in_a_terminal(system) -> None:
    commands = system.probe.subscribe('/cmd_vel', Twist)
    master, slave = os.openpty()
    proc = subprocess.Popen([str(executable('master_bridge_node', 'teleop_keyboard')),
                             '--ros-args', '-p', 'speed:=0.5', '-p', 'rate:=20.0'],
                            stdin=slave, stdout=slave, stderr=slave,
                            env=ros_environment(system.domain_id, dict(os.environ)))
    os.close(slave)
    try:
        def latest() -> tuple[float, float]:
            return (commands[-1].linear.x, commands[-1].linear.y) if commands else (None, None)
        system.probe.spin_until(lambda: latest() == (0.0, 0.0), 30, 'the first (zero) command')
        os.write(master, b'w')
        system.probe.spin_until(lambda: latest() == (0.5, 0.0), 10, '+x at 0.5 m/s')
        os.write(master, b'+a')
        system.probe.spin_until(lambda: latest() == (0.0, 0.625), 10, '+y, 25 % faster')
        os.write(master, b' ')
        system.probe.spin_until(lambda: latest() == (0.0, 0.0), 10, 'stop')
        os.write(master, b'q')
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        output = b''
        try:
            while True:
                chunk = os.read(master, 4096)
                if not chunk:
                    break
                output += chunk
        except OSError:
            pass
        os.close(master)
    assert b'w/s: +x/-x' in output and b'velocity [0.0, 0.625, 0.0]' in output


def _controlling_terminal() -> None:
    """In the child: the pseudo-terminal on stdin becomes its controlling terminal, so ^C
    typed there is SIGINT to it, as in a real terminal."""
    import fcntl
    import termios
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


def test_teleop_twist_keyboards_layout_shows_the_command_against_f_bar(system) -> None:
    """Also: in a swarm namespace, the commands go to that swarm's cmd_vel."""
    from .harness import DEFAULT_SCENARIO
    commands = system.probe.subscribe('/fleet_b/cmd_vel', Twist)
    master, slave = os.openpty()
    proc = subprocess.Popen([str(executable('master_bridge_node', 'teleop_keyboard')),
                             '--ros-args', '-p', 'layout:=twist_keyboard', '-p', 'speed:=2.0',
                             '-p', f'scenario_file:={DEFAULT_SCENARIO}', '-r',
                             '__ns:=/fleet_b'],
                            stdin=slave, stdout=slave, stderr=slave, start_new_session=True,
                            preexec_fn=_controlling_terminal,
                            env=ros_environment(system.domain_id, dict(os.environ)))
    os.close(slave)
    output = b''
    try:
        def latest() -> tuple[float, float]:
            return (commands[-1].linear.x, commands[-1].linear.y) if commands else (None, None)
        system.probe.spin_until(lambda: latest() == (0.0, 0.0), 30, 'the first (zero) command')
        os.write(master, b'u')
        system.probe.spin_until(lambda: latest() == (2.0, 2.0), 10, 'u: forward and left')
        os.write(master, b'p')
        system.probe.spin_until(lambda: latest() == (0.0, 0.0), 10, 'any other key stops')
        os.write(master, b'\x03')  # Ctrl-C: the terminal sends SIGINT
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        try:
            while True:
                chunk = os.read(master, 4096)
                if not chunk:
                    break
                output += chunk
        except OSError:
            pass
        os.close(master)
    assert b'u i o / j k l / m , .' in output
    # the command, its speed and the bound of the force that tracks it
    assert b'command v = [+2.00, +2.00] m/s (speed 2.83 m/s), tracked by the bridge with ' \
        b'|f| <= f_bar 5 N' in output
