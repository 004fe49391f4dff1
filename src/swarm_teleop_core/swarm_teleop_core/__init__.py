"""Pure core of connectivity-preserving swarm teleoperation over a tree (no rclpy here)."""

from .autodesign import auto_design, make_design
from .design import Design, HeuristicParameters, theorem1_design
from .errors import DesignError, ScenarioError, SwarmTeleopError
from .graph import Tree
from .law import SlaveCommand, SlaveGains, slave_law, swarm_law
from .scenario import Scenario, load_scenario, parse_scenario

__all__ = ['Design', 'DesignError', 'HeuristicParameters', 'Scenario', 'ScenarioError',
           'SlaveCommand', 'SlaveGains', 'SwarmTeleopError', 'Tree', 'auto_design',
           'load_scenario', 'make_design', 'parse_scenario', 'slave_law', 'swarm_law',
           'theorem1_design']
