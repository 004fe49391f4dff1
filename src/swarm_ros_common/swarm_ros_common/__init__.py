"""Helpers shared by the swarm's rclpy nodes (the mathematics stays in swarm_teleop_core).

The names below are re-exported from the modules that hold them: ``qos`` (the QoS profiles),
``params`` (parameters, scenario and design loading), ``stamps`` (time stamps, vectors),
``executors`` and ``entry`` (a node process's spin loop and teardown); ``codec`` and ``wire``
(the messages), ``ports`` (each slave's topics by its model) are imported by name.
"""

from swarm_teleop_core.scenario import installed_config, load_scenario, Scenario

from .entry import NodeExit, request_exit, run_node, run_nodes, scheduling, TEARDOWN_LIMIT
from .executors import EXECUTOR_ENV, executor_kind, EXECUTORS, make_executor
from .params import declare, load_design_param, load_scenario_param
from .qos import CONTROL_QOS, LATCHED_QOS, MONITOR_QOS
from .stamps import fill_xyz, stamp, stamp_ns, to_ns, vector

__all__ = ['CONTROL_QOS', 'declare', 'EXECUTOR_ENV', 'executor_kind', 'EXECUTORS', 'fill_xyz',
           'installed_config', 'LATCHED_QOS', 'load_design_param', 'load_scenario',
           'load_scenario_param', 'make_executor', 'MONITOR_QOS', 'NodeExit', 'request_exit',
           'run_node', 'run_nodes', 'Scenario', 'scheduling', 'stamp', 'stamp_ns',
           'TEARDOWN_LIMIT', 'to_ns', 'vector']
