"""Node parameters: typed declarations, and the scenario and design every node loads."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from swarm_teleop_core.autodesign import design_for
from swarm_teleop_core.design import Design, load_design_file
from swarm_teleop_core.design_cache import check_design_matches
from swarm_teleop_core.errors import ScenarioError, SwarmTeleopError
from swarm_teleop_core.scenario import installed_config, load_scenario, Scenario


def declare(node: Node, name: str, default: Any, description: str) -> Any:
    """Declare a typed parameter (type from the default) with a description; return its value."""
    return node.declare_parameter(
        name, default, ParameterDescriptor(description=description)).value


def load_scenario_param(node: Node) -> Scenario:
    """The scenario named by the ``scenario_file`` parameter (declared here)."""
    path = declare(node, 'scenario_file', '',
                   'Scenario YAML file: the one source of truth of the swarm')
    if not path:
        raise ScenarioError('scenario_file', '', 'parameter is empty: pass '
                            '-p scenario_file:=PATH')
    found = installed_config(path)
    if found != path:
        node.get_logger().info(f'scenario_file {path}: reading {found}')
    return load_scenario(found)


_DESIGNS: dict[tuple[str, bytes], Design] = {}


def load_design_param(node: Node, scenario: Scenario) -> Design:
    """The design from ``design_file`` (``design --json`` output; refused when it was made for
    another scenario: radius, epsilon, tree, masses), else the scenario's from the design cache
    (the first process on the machine designs, the others wait for it and read it)."""
    path = declare(node, 'design_file', '',
                   'Design JSON written by `design --json`; empty: the scenario\'s design '
                   '(from the design cache, $XDG_CACHE_HOME/swarm_teleop/designs)')
    if path:
        design = load_design_file(path)
        check_design_matches(design, scenario, path)
    else:  # slaves composed in one process share the automatic design
        key = (str(scenario.source), Path(scenario.source).read_bytes()
               if Path(str(scenario.source)).is_file() else b'')
        if key not in _DESIGNS:
            _DESIGNS[key], where = design_for(scenario)
            node.get_logger().info(f'design: {where}')
        design = _DESIGNS[key]
    if not design.runnable:
        raise SwarmTeleopError(f'{Path(path).name if path else scenario.source}: '
                               f'infeasible design: {design.failure}')
    return design
