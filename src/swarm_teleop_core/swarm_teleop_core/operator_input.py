"""Operator input devices -> the operator's velocity command, and that command -> the bounded
force f on slave 1 (Assumption 2: |f| <= f_bar). No ROS here: the master bridge, the keyboard
teleop and the runner's keyboard all use these functions.

Devices:
- keyboard: key layouts ``wasd`` (this package's) and ``twist_keyboard`` (the layout of ROS's
  teleop_twist_keyboard, holonomic: a point mass has no heading, so the keys that turn there
  strafe here);
- joystick: ``sensor_msgs/Joy`` axes and buttons mapped as teleop_twist_joy maps them (an
  enable, or deadman, button; a turbo button; one axis and scale per component);
- twist: any ``geometry_msgs/Twist`` / ``TwistStamped`` (Nav2, Foxglove's Teleop panel).
Every command is a linear velocity [m/s] (for a joint-space slave, joint rates [rad/s]);
the bridge tracks it with slave 1 (``tracking_force``): a force from the velocity error plus
the force that holds the swarm at that velocity, saturated at f_bar. A force device (wrench
input) is not a velocity and goes through unchanged, saturated as well.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Sequence

import numpy as np

from .world.inbox import clip_force

QUIT_KEYS = ('\x03', '\x04')  # Ctrl-C, Ctrl-D: quit in every layout


@dataclass(frozen=True)
class KeyCommand:
    """What the keyboard asks for: a unit-ish direction, a speed [m/s], and whether to quit."""

    direction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    speed: float = 0.5
    quit: bool = False

    @property
    def velocity(self) -> np.ndarray:
        return self.speed * np.asarray(self.direction, dtype=float)


@dataclass(frozen=True)
class KeyLayout:
    """A key map: direction keys, speed keys (factor per press), quit keys, and what any other
    key does (``None``: nothing; else stop)."""

    name: str
    moves: dict[str, tuple[float, float, float]]
    speed_keys: dict[str, float]
    quit_keys: tuple[str, ...]
    other_keys_stop: bool
    help: str


WASD = KeyLayout(
    'wasd',
    moves={'w': (1, 0, 0), 's': (-1, 0, 0), 'a': (0, 1, 0), 'd': (0, -1, 0),
           'r': (0, 0, 1), 'f': (0, 0, -1), ' ': (0, 0, 0), 'k': (0, 0, 0)},
    speed_keys={'+': 1.25, '=': 1.25, '-': 0.8},
    quit_keys=('q',), other_keys_stop=False,
    help='w/s: +x/-x   a/d: +y/-y   r/f: +z/-z   space or k: stop   +/-: speed x1.25 / '
         '/1.25   q or Ctrl-C: quit')

TWIST_KEYBOARD = KeyLayout(
    'twist_keyboard',
    # teleop_twist_keyboard's holonomic (shift) table; its lower-case turning keys strafe
    moves={'i': (1, 0, 0), ',': (-1, 0, 0), 'j': (0, 1, 0), 'l': (0, -1, 0),
           'u': (1, 1, 0), 'o': (1, -1, 0), 'm': (-1, 1, 0), '.': (-1, -1, 0),
           'I': (1, 0, 0), '<': (-1, 0, 0), 'J': (0, 1, 0), 'L': (0, -1, 0),
           'U': (1, 1, 0), 'O': (1, -1, 0), 'M': (-1, 1, 0), '>': (-1, -1, 0),
           't': (0, 0, 1), 'b': (0, 0, -1), 'k': (0, 0, 0), 'K': (0, 0, 0)},
    speed_keys={'q': 1.1, 'z': 0.9, 'w': 1.1, 'x': 0.9},
    quit_keys=(), other_keys_stop=True,
    help='u i o / j k l / m , . : move (k: stop; shift: the same)   t/b: +z/-z   q/z or '
         'w/x: speed x1.1 / x0.9   any other key: stop   Ctrl-C: quit')

KEY_LAYOUTS = {layout.name: layout for layout in (WASD, TWIST_KEYBOARD)}


def key_layout(name: str) -> KeyLayout:
    """The layout called ``name``; a clear error naming the choices otherwise."""
    if name not in KEY_LAYOUTS:
        raise ValueError(f'key layout: must be one of {", ".join(KEY_LAYOUTS)}, got {name!r}')
    return KEY_LAYOUTS[name]


def press(layout: KeyLayout, key: str, command: KeyCommand) -> KeyCommand:
    """The command after one key press."""
    if key in QUIT_KEYS or key in layout.quit_keys:
        return replace(command, quit=True)
    if key in layout.speed_keys:
        return replace(command, speed=command.speed * layout.speed_keys[key])
    if key in layout.moves:
        x, y, z = layout.moves[key]
        return replace(command, direction=(float(x), float(y), float(z)))
    if layout.other_keys_stop and key.isprintable():
        return replace(command, direction=(0.0, 0.0, 0.0))
    return command


@dataclass(frozen=True)
class JoyMapping:
    """sensor_msgs/Joy -> velocity, as teleop_twist_joy maps it: component c is
    ``scale[c] * axes[axis[c]]`` (``turbo_scale`` while the turbo button is held), an axis of
    -1 leaves the component at zero, and with ``require_enable`` nothing moves unless the
    enable (deadman) button, or the turbo button, is held."""

    axis: tuple[int, int, int] = (1, 0, -1)
    scale: tuple[float, float, float] = (0.5, 0.5, 0.5)
    turbo_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    enable_button: int = 0
    turbo_button: int = -1
    require_enable: bool = True

    def check(self) -> list[str]:
        """Problems with the mapping, as ``parameter: reason`` lines (empty: usable)."""
        problems = []
        for name, values in (('scale_linear', self.scale),
                             ('scale_linear_turbo', self.turbo_scale)):
            if not all(math.isfinite(v) for v in values):
                problems.append(f'{name}: must be finite numbers, got {list(values)}')
        for name, index in (('axis_linear.x', self.axis[0]), ('axis_linear.y', self.axis[1]),
                            ('axis_linear.z', self.axis[2]), ('enable_button',
                                                              self.enable_button),
                            ('enable_turbo_button', self.turbo_button)):
            if index < -1:
                problems.append(f'{name}: must be an index >= 0, or -1 for none, got {index}')
        if self.require_enable and self.enable_button < 0 and self.turbo_button < 0:
            problems.append('enable_button: require_enable_button needs an enable (or turbo) '
                            'button, got -1')
        return problems


def _held(buttons: Sequence[int], index: int) -> bool:
    return 0 <= index < len(buttons) and bool(buttons[index])


def joy_velocity(mapping: JoyMapping, axes: Sequence[float],
                 buttons: Sequence[int]) -> np.ndarray:
    """The velocity command of one Joy message (zero when the deadman is released; an axis
    the message does not have reads as zero)."""
    turbo = _held(buttons, mapping.turbo_button)
    enabled = _held(buttons, mapping.enable_button) or turbo or not mapping.require_enable
    velocity = np.zeros(3)
    if not enabled:
        return velocity
    scale = mapping.turbo_scale if turbo else mapping.scale
    for c, index in enumerate(mapping.axis):
        if 0 <= index < len(axes):
            value = float(axes[index])
            velocity[c] = scale[c] * value if math.isfinite(value) else 0.0
    return velocity


def feedforward_gain(f_bar: float, steady_speed: float | None) -> float:
    """c = f_bar / v_ss [N s/m]: the force per unit speed that keeps the swarm travelling.

    Under a constant push f on slave 1 the law (13) settles to a common velocity
    v = (f / c_1) / sum_i (K_i + D_i) / c_i (``following.steady_push_state``, from Remark 1
    and (7), (8) summing to zero on the tree), linear in f while K_i (22) stays near K_i(0):
    0.131 m/s per N from 0.1 N to f_bar on the default scenario, within 0.2 %. So the design's
    steady-state speed v_ss at |f| = f_bar gives the force c v for any v below v_ss. 0 when
    the design has no steady-state speed (then the feedback alone tracks)."""
    if steady_speed is None or not math.isfinite(steady_speed) or not steady_speed > 0.0:
        return 0.0
    return float(f_bar) / float(steady_speed)


def tracking_force(command: np.ndarray, velocity: np.ndarray, gain: float, feedforward: float,
                   f_bar: float) -> np.ndarray:
    """The operator force that makes slave 1, and with it the swarm, move at ``command``:

        f = sat_{f_bar}(c v_cmd + k_v (v_cmd - v_1)),

    c = ``feedforward`` (``feedforward_gain``: the travelling state's force per m/s, so the
    feedback term is zero once the swarm moves at v_cmd) and k_v = ``gain`` [N s/m] (a damper
    between slave 1 and the commanded velocity: it takes the swarm there and corrects the
    model's error). Saturated at f_bar with its direction kept, so |f| <= f_bar whatever
    slave 1 does (Assumption 2: Theorem 1 holds for any force so bounded, feedback included).
    A command faster than the design can follow (|v_cmd| > v_ss) asks more than f_bar: the
    swarm then moves at about v_ss.

    A zero command (keys released, a joystick's deadman let go) is the operator letting go:
    f = 0, not a brake, so that the swarm synchronises and comes to rest by the law alone, as
    Theorem 1 has it for f = 0."""
    v_cmd = np.asarray(command, dtype=float)
    v_1 = np.asarray(velocity, dtype=float)
    if not v_cmd.any():
        return np.zeros_like(v_1 if v_1.shape == v_cmd.shape else v_cmd)
    return clip_force(feedforward * v_cmd + gain * (v_cmd - v_1), f_bar)


def describe_command(velocity: np.ndarray, f_bar: float, dim: int, unit: str = 'm') -> str:
    """One line for a terminal: the velocity command, its speed, and the bound on the force
    the bridge tracks it with."""
    v = np.asarray(velocity, dtype=float)[:dim]
    return (f'command v = [{", ".join(f"{c:+.2f}" for c in v)}] {unit}/s (speed '
            f'{np.linalg.norm(v):.2f} {unit}/s), tracked by the bridge with |f| <= f_bar '
            f'{f_bar:g} N')


def describe_tracking(command: np.ndarray, measured: float | None, limit: float | None,
                      unit: str = 'm', dim: int = 3) -> str:
    """One line for a status: the commanded velocity and speed, the swarm's measured speed
    and the design's limit (its steady-state speed at f_bar), in the model's unit per s."""
    v = np.asarray(command, dtype=float)[:dim]
    shown = f'{measured:.2f}' if measured is not None and math.isfinite(measured) else '-'
    line = (f'command [{", ".join(f"{c:+.2f}" for c in v)}] = {np.linalg.norm(v):.2f} '
            f'{unit}/s, swarm {shown} {unit}/s')
    if limit is not None and math.isfinite(limit):
        line += f', limit {limit:.2f} {unit}/s'
        if np.linalg.norm(v) > limit:
            line += ' (beyond the limit: the swarm follows at about it)'
    return line
