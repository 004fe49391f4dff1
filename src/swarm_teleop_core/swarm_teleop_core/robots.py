"""The robot side of a run on hardware: the robots file (which body is which slave, its pose
and command topics, its model and limits), the bridges' velocity estimate and the holonomic
reference model.

A robots file (``experiment --plant robots --robots FILE``)::

    robots:
      1: {body: tb3_1, pose_topic: /vrpn_mocap/tb3_1/pose, command_topic: /tb3_1/cmd_vel}
      2: {body: tb3_2, pose_topic: /vrpn_mocap/tb3_2/pose, command_topic: /tb3_2/cmd_vel,
          pose_type: odometry, command_type: twist, v_max: 0.2, w_max: 2.0,
          mocap_latency: 0.015, response_time: 0.05}

Every slave of the scenario needs an entry. ``model`` defaults to the scenario slave's and
must agree with it; the limits default to the scenario's (unicycle) or are required for a
holonomic robot (``v_max``). ``mocap_latency`` [s] (default 0.02: receipt-stamped drivers hide
it) and ``response_time`` [s] (default 0: the robot's velocity response, e.g. a first-order
time constant) are part of the input delay the design covers (docs/robots.md, "Delay").
Every problem is reported at once.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ScenarioError
from .scenario import Scenario

POSE_TYPES = ('pose', 'odometry')  # geometry_msgs/PoseStamped, nav_msgs/Odometry
COMMAND_TYPES = ('twist_stamped', 'twist')  # geometry_msgs/TwistStamped, Twist
ADAPTED_MODELS = ('unicycle', 'point_mass')  # the bridge's adapter table (robot_bridge)
ENTRY_KEYS = {'body': True, 'pose_topic': False, 'pose_type': False, 'command_topic': False,
              'command_type': False, 'model': False, 'v_max': False, 'w_max': False,
              'tracking_error': False, 'mocap_latency': False, 'response_time': False}
DEFAULT_MOCAP_LATENCY = 0.02  # [s] a motion-capture system's latency, pose to driver


@dataclass(frozen=True)
class Robot:
    """One slave's robot."""

    slave_id: int
    body: str
    pose_topic: str
    pose_type: str
    command_topic: str
    command_type: str
    model: str
    v_max: float
    w_max: float  # inf for a holonomic robot
    tracking_error: float  # e_max of a holonomic robot under its controller [m]
    mocap_latency: float = DEFAULT_MOCAP_LATENCY  # [s] (input delay)
    response_time: float = 0.0  # [s] the robot's response to a command (input delay)


def default_robot(scenario: Scenario, slave_id: int, body: str | None = None) -> Robot:
    """The emulated robot of a slave: ``robot_K``, vrpn_mocap's and diff_drive's topics."""
    model = scenario.slave_models[slave_id - 1]
    body = body or f'robot_{slave_id}'
    return Robot(slave_id, body, f'vrpn_mocap/{body}/pose', 'pose', f'{body}/cmd_vel',
                 'twist_stamped', model.name, float(getattr(model, 'v_max', math.inf)),
                 float(getattr(model, 'w_max', math.inf)), 0.0)


def parse_robots(data: Any, scenario: Scenario, source: str) -> dict[int, Robot]:
    """Slave id -> its robot, validated against the scenario; every problem at once
    (``ScenarioError`` naming the file, field and reason)."""
    problems: list[tuple[str, str]] = []
    robots: dict[int, Robot] = {}
    top = data.get('robots') if isinstance(data, dict) else None
    if not isinstance(top, dict):
        raise ScenarioError(source, 'robots', 'must be a mapping of slave ids to robots, got '
                            f'{type(top).__name__ if isinstance(data, dict) else "no mapping"}')
    bodies: dict[str, int] = {}
    for key in top:
        if isinstance(key, bool) or not isinstance(key, int) or \
                not 1 <= key <= scenario.n_slaves:
            problems.append((f'robots.{key}', f'not a slave id of the scenario (1..'
                             f'{scenario.n_slaves})'))
    for slave_id in range(1, scenario.n_slaves + 1):
        where = f'robots.{slave_id}'
        entry = top.get(slave_id)
        if not isinstance(entry, dict):
            problems.append((where, 'missing' if entry is None else
                             f'must be a mapping, got {type(entry).__name__}'))
            continue
        for k in sorted(str(k) for k in entry if k not in ENTRY_KEYS):
            problems.append((f'{where}.{k}', f'unknown key (allowed: {", ".join(ENTRY_KEYS)})'))
        if 'body' not in entry or not isinstance(entry['body'], str) or not entry['body']:
            problems.append((f'{where}.body', 'required: the motion-capture body name'))
            continue
        base = default_robot(scenario, slave_id, entry['body'])
        if entry['body'] in bodies:
            problems.append((f'{where}.body', f'{entry["body"]!r} is also slave '
                             f'{bodies[entry["body"]]}\'s'))
        bodies[entry['body']] = slave_id
        fields: dict[str, Any] = {}
        for name, allowed in (('pose_type', POSE_TYPES), ('command_type', COMMAND_TYPES),
                              ('model', ADAPTED_MODELS)):
            value = entry.get(name, getattr(base, name))
            if value not in allowed:
                problems.append((f'{where}.{name}', f'must be one of {", ".join(allowed)}, got '
                                 f'{value!r}'))
            fields[name] = value
        if fields['model'] != base.model:
            problems.append((f'{where}.model', f'{fields["model"]!r} but the scenario\'s slave '
                             f'{slave_id} is a {base.model!r}'))
        for name in ('pose_topic', 'command_topic'):
            value = entry.get(name, getattr(base, name))
            if not isinstance(value, str) or not value:
                problems.append((f'{where}.{name}', f'must be a topic name, got {value!r}'))
            fields[name] = value
        for name in ('v_max', 'w_max', 'tracking_error'):
            value = entry.get(name, getattr(base, name))
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    math.isnan(value) or value < 0 or (value == 0 and name != 'tracking_error'):
                problems.append((f'{where}.{name}', f'must be a positive number, got '
                                 f'{value!r}'))
            fields[name] = value
        for name in ('mocap_latency', 'response_time'):
            value = entry.get(name, getattr(base, name))
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or value < 0:
                problems.append((f'{where}.{name}', f'must be a non-negative number of '
                                 f'seconds, got {value!r}'))
            fields[name] = value
        if fields['model'] == 'point_mass' and not math.isfinite(float(fields['v_max'])):
            problems.append((f'{where}.v_max', 'required for a holonomic robot [m/s]'))
        model = scenario.slave_models[slave_id - 1]
        for name in ('v_max', 'w_max'):
            limit = getattr(model, name, None)
            if limit is not None and isinstance(fields[name], (int, float)) and \
                    fields[name] > limit:
                problems.append((f'{where}.{name}', f'{fields[name]:g} exceeds the scenario\'s '
                                 f'{limit:g}, which the design checked'))
        number = {k: float(v) if isinstance(v, (int, float)) else math.nan
                  for k, v in fields.items() if k in ('v_max', 'w_max', 'tracking_error')}
        robots[slave_id] = Robot(slave_id, entry['body'], fields['pose_topic'],
                                 fields['pose_type'], fields['command_topic'],
                                 fields['command_type'], fields['model'], number['v_max'],
                                 number['w_max'], number['tracking_error'],
                                 float(fields['mocap_latency']) if isinstance(
                                     fields['mocap_latency'], (int, float)) else math.nan,
                                 float(fields['response_time']) if isinstance(
                                     fields['response_time'], (int, float)) else math.nan)
    if problems:
        (field, reason), *more = problems
        raise ScenarioError(source, field, reason, more)
    return robots


def load_robots(path: str | Path, scenario: Scenario) -> dict[int, Robot]:
    """A robots file (YAML), validated."""
    import yaml
    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise ScenarioError(str(path), '', f'cannot read: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise ScenarioError(str(path), '', f'not YAML: {exc}') from None
    return parse_robots(data, scenario, str(path))


class VelocityFilter:
    """A first-order low-pass of finite differences of a stamped position (time constant
    ``tau`` [s]): the bridges' velocity estimate from motion capture."""

    def __init__(self, dim: int, tau: float) -> None:
        self.tau = float(tau)
        self.position = np.full(dim, np.nan)
        self.velocity = np.zeros(dim)
        self.stamp: int | None = None

    def update(self, stamp_ns: int, position: np.ndarray) -> bool:
        """A new sample; False (ignored) when not newer than the last or not finite."""
        x = np.asarray(position, dtype=float)
        if not np.all(np.isfinite(x)) or (self.stamp is not None and stamp_ns <= self.stamp):
            return False
        if self.stamp is not None:
            dt = (stamp_ns - self.stamp) / 1e9
            raw = (x - self.position) / dt
            alpha = dt / (self.tau + dt)
            self.velocity = self.velocity + alpha * (raw - self.velocity)
        self.position, self.stamp = x, stamp_ns
        return True


def reference_step(x: np.ndarray, v: np.ndarray, force: np.ndarray, mass: float,
                   dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The holonomic reference model m x'' = u of (1) with M = m I, C = 0, one period of a
    held force, exactly (x += v dt + a dt^2 / 2, v += a dt)."""
    a = np.asarray(force, dtype=float) / float(mass)
    return x + v * dt + 0.5 * a * dt * dt, v + a * dt
