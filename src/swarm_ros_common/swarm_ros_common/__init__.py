"""Helpers shared by the swarm's rclpy nodes (the mathematics stays in swarm_teleop_core)."""

from __future__ import annotations

from pathlib import Path
import sys
from typing import Any, Callable

from builtin_interfaces.msg import Time
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.design import Design, load_design_file
from swarm_teleop_core.errors import ScenarioError, SwarmTeleopError
from swarm_teleop_core.scenario import load_scenario, Scenario

# Control-loop data (states, relays, forces, clock): nothing may be dropped in lockstep; the
# depth lets a slow subscriber (the recorder) lag by many steps without losing samples.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# Monitoring data (link status, controller state, markers, feedback): the same profile on
# purpose, since the runner computes its metrics from it and must not lose a sample either.
MONITOR_QOS = CONTROL_QOS

# One-shot signals that a late subscriber must still get (latched).
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


class NodeExit(Exception):
    """Raised from a callback to end the process with an exit code."""

    def __init__(self, code: int, message: str = '') -> None:
        super().__init__(message)
        self.code = code


def declare(node: Node, name: str, default: Any, description: str) -> Any:
    """Declare a typed parameter (type from the default) with a description; return its value."""
    return node.declare_parameter(
        name, default, ParameterDescriptor(description=description)).value


def stamp(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def stamp_ns(t: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def to_ns(seconds: float) -> int:
    """Seconds to integer nanoseconds (rounded)."""
    return int(round(seconds * 1e9))


def vector(msg: Any, dim: int) -> np.ndarray:
    """First ``dim`` components of a geometry_msgs Vector3 or Point."""
    return np.array([msg.x, msg.y, msg.z][:dim], dtype=float)


def fill_xyz(target: Any, values: np.ndarray) -> None:
    """Write up to three components into a Vector3 or Point (missing ones are zero)."""
    padded = np.zeros(3)
    padded[:len(values)] = values
    target.x, target.y, target.z = (float(v) for v in padded)


def load_scenario_param(node: Node) -> Scenario:
    """The scenario named by the ``scenario_file`` parameter (declared here)."""
    path = declare(node, 'scenario_file', '',
                   'Scenario YAML file: the one source of truth of the swarm')
    if not path:
        raise ScenarioError('scenario_file', '', 'parameter is empty: pass '
                            '-p scenario_file:=PATH')
    return load_scenario(installed_config(path))


def installed_config(path: str, kind: str = 'scenarios') -> str:
    """``path`` itself when it exists; else the file of that name installed with
    swarm_bringup (share/swarm_bringup/config/KIND/), so a node finds ``default.yaml`` or
    ``config/scenarios/default.yaml`` from any directory; else ``path`` unchanged."""
    if not path or Path(path).exists() or Path(path).is_absolute():
        return path
    from ament_index_python.packages import get_package_share_directory, \
        PackageNotFoundError
    try:
        share = Path(get_package_share_directory('swarm_bringup'))
    except PackageNotFoundError:
        return path
    for candidate in (share / path, share / 'config' / kind / path):
        if candidate.is_file():
            return str(candidate)
    return path


def load_design_param(node: Node, scenario: Scenario) -> Design:
    """The design from ``design_file`` (``design --json`` output), else from the scenario."""
    path = declare(node, 'design_file', '',
                   'Design JSON written by `design --json`; empty: design from the scenario')
    if path:
        design = load_design_file(path)
        if len(design.B) != scenario.n_slaves:
            raise ScenarioError(path, 'B', f'design is for {len(design.B)} slaves, the '
                                f'scenario has {scenario.n_slaves}')
    else:
        design = make_design(scenario)
    if not design.runnable:
        raise SwarmTeleopError(f'{Path(path).name if path else scenario.source}: '
                               f'infeasible design: {design.failure}')
    return design


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Jazzy-style process entry: spin until Ctrl-C or shutdown; user errors exit 2."""
    prog = Path(sys.argv[0]).name
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except NodeExit as done:
        code = done.code
        if str(done):
            print(f'{prog}: {done}', file=sys.stderr if code else sys.stdout)
    except SwarmTeleopError as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
