"""The topics of a run the recorder subscribes to, and how it treats each (recorded only,
decoded live, kept raw, read for stamps)."""

from __future__ import annotations

from typing import Any

from swarm_ros_common import codec
from swarm_ros_common.ports import slave_ports
from swarm_teleop_core import topics
from swarm_teleop_core.scenario import Scenario


def known_topics(scenario: Scenario, safety: bool = True) -> dict[str, str]:
    """Every topic the system publishes, with its type (subscribed before nodes start; the
    start signal waits for a publisher of each): the safety watchdog's only when it runs."""
    known = {topics.CLOCK: 'rosgraph_msgs/msg/Clock',
             topics.OPERATOR_FORCE: 'geometry_msgs/msg/WrenchStamped',
             topics.OPERATOR_FEEDBACK: 'geometry_msgs/msg/WrenchStamped',
             topics.WORLD_LINKS: codec.LINKS_TYPE,
             topics.WORLD_STATUS: codec.STATUS_TYPE,
             topics.DIAGNOSTICS: codec.DIAGNOSTICS_TYPE,
             topics.WORLD_MARKERS: 'visualization_msgs/msg/MarkerArray',
             topics.SAFETY_ESTOP: 'std_msgs/msg/Bool',
             topics.SAFETY_STATUS: codec.SAFETY_STATUS_TYPE,
             topics.SAFETY_OPERATOR_SCALE: 'std_msgs/msg/Float64',
             '/rosout': 'rcl_interfaces/msg/Log'}  # node warnings, for viewers
    ports = slave_ports(scenario)  # the topics and types of each slave's model
    for i, port in enumerate(ports, start=1):
        known[port.state_topic] = port.state_type_name
        known[port.command_topic] = port.command_type_name
        known[topics.controller_state(i)] = codec.CONTROLLER_STATE_TYPE
    for i, j in scenario.tree.edges:
        known[ports[j].relay_topic(i + 1)] = ports[j].relay_type_name
        known[ports[i].relay_topic(j + 1)] = ports[i].relay_type_name
    if not safety:
        for topic in (topics.SAFETY_ESTOP, topics.SAFETY_STATUS, topics.SAFETY_OPERATOR_SCALE):
            del known[topic]
    return known


def decoded_topics(scenario: Scenario) -> set[str]:
    """Topics the runner decodes live, for the progress line and the supervisor (the world's
    status, the safety watchdog's); the metrics are computed from the bag once it is closed,
    so recording costs no decoding."""
    return {topics.WORLD_STATUS, topics.SAFETY_STATUS}


def raw_topics(scenario: Scenario) -> set[str]:
    """Topics the runner keeps undecoded, only the newest message, decoded when the progress
    line is drawn: ``/world/links``, each slave's state and the driving device's command
    (for a driven session's commanded and measured speeds)."""
    return {topics.WORLD_LINKS, topics.OPERATOR_COMMAND, topics.OPERATOR_JOY,
            *(port.state_topic for port in slave_ports(scenario))}


def stamped_topics(scenario: Scenario) -> set[str]:
    """Topics whose stamps the runner reads live from the raw bytes (when a slave last
    answered, to date a death)."""
    return {port.command_topic for port in slave_ports(scenario)}


def sim_stamped_topics(scenario: Scenario) -> set[str]:
    """Topics whose messages start with a sim-time stamp (a header, or /clock's time): their
    MCAP log time is that stamp. The others (/rosout, the markers, /world/start, the e-stop
    and the operator scale) are logged at the last /clock time."""
    return set(known_topics(scenario)) - {'/rosout', topics.WORLD_MARKERS, topics.SAFETY_ESTOP,
                                          topics.SAFETY_OPERATOR_SCALE}


GROUND_TRUTH = 'emulator/ground_truth'  # robot_emulator's PoseArray, for metrics only


def plant_topics(config: Any) -> dict[str, str]:
    """What a non-simulated plant adds to the record: the emulator's ground truth, each
    robot's command (reliable writers; the best-effort motion capture is not recorded)."""
    if getattr(config, 'plant', 'sim') == 'sim':
        return {}
    from swarm_teleop_core.robots import default_robot, load_robots
    scenario = config.scenario
    robots = load_robots(config.robots, scenario) if config.robots else \
        {k: default_robot(scenario, k) for k in range(1, scenario.n_slaves + 1)}
    out = {r.command_topic: 'geometry_msgs/msg/TwistStamped' if
           r.command_type == 'twist_stamped' else 'geometry_msgs/msg/Twist'
           for r in robots.values()}
    if config.plant == 'emulated':
        out[GROUND_TRUTH] = 'geometry_msgs/msg/PoseArray'
    return out
