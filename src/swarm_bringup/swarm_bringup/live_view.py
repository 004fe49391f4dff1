"""``live_view``: the run, live in Foxglove (WebSocket on localhost, subprotocol foxglove.sdk.v1).

Relays the monitoring topics as they are on the wire (CDR with their ros2msg schemas, as in
``run.mcap``), so one Foxglove layout (``config/foxglove/default_layout.json``, installed to
``share/swarm_bringup/config/foxglove/``; each run also writes ``foxglove_layout.json``) shows
a live run and a recorded bag alike:

- ``/world/markers``: the 3-D scene (slaves with ids, the radius r around each, links coloured
  by margin, the operator force on slave 1);
- ``/world/links`` (length, rate, margin per link), ``/world/status``, ``/diagnostics`` (for
  Foxglove's Diagnostics panel), ``/slave_K/controller_state`` (K_i, |s_i|, |theta_i|, u_i),
  ``/operator/force``, ``/rosout``.

``/live/energy`` (JSON, computed here from ``/world/links``): V_p(t) of (3) from the link lengths,
against its bound V_p(0) + Delta of Theorem 1 and psi_max (the design from ``design_file``, else
from the scenario). The bound held means no link can reach r (Proposition 2). This channel is
live only; on a bag the same curve is ``energy.pdf`` (``replot``).

A client may also publish geometry_msgs/Twist (JSON) on ``twist_topic`` (default ``cmd_vel``
in the view's namespace, i.e. /cmd_vel in the root; Foxglove's Teleop panel): it is published
to ROS, where the master bridge in ``twist`` mode turns it into the bounded operator force.

Channels carry the absolute names (``/fleet_a/world/links`` for a view in ``/fleet_a``).

``ros2 run swarm_bringup live_view --ros-args -p scenario_file:=S [-p port:=8765]``, then open
Foxglove on ws://localhost:8765 and import the layout.
"""

from __future__ import annotations

import json
import math
import sys
import time
from typing import Any

import foxglove
from foxglove.websocket import Capability, ServerListener
from geometry_msgs.msg import Twist
import numpy as np
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from swarm_ros_common import codec, CONTROL_QOS, declare, load_design_param, \
    load_scenario_param, MONITOR_QOS, run_node
from swarm_teleop_core import topics
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.law import psi, psi_max
from swarm_teleop_core.scenario import Scenario
from swarm_teleop_interfaces.msg import TreeLinks

from .bag import message_class, message_definition
from .layout import ENERGY_TOPIC


def live_topics(scenario: Scenario) -> dict[str, str]:
    """The topics the live view relays, with their types."""
    relayed = {topics.WORLD_MARKERS: 'visualization_msgs/msg/MarkerArray',
               topics.WORLD_LINKS: codec.LINKS_TYPE,
               topics.WORLD_STATUS: codec.STATUS_TYPE,
               topics.DIAGNOSTICS: codec.DIAGNOSTICS_TYPE,
               topics.OPERATOR_FORCE: 'geometry_msgs/msg/WrenchStamped',
               topics.ROSOUT: 'rcl_interfaces/msg/Log'}
    for i in range(1, scenario.n_slaves + 1):
        relayed[topics.controller_state(i)] = codec.CONTROLLER_STATE_TYPE
    return relayed


class LiveView(Node):
    """Subscribes raw to the monitoring topics and logs the bytes to Foxglove channels."""

    def __init__(self) -> None:
        super().__init__('live_view')
        scenario = load_scenario_param(self)
        self.design = load_design_param(self, scenario)
        self.radius = scenario.radius
        host = declare(self, 'host', '127.0.0.1', 'Address the WebSocket server binds to')
        port = declare(self, 'port', 8765, 'WebSocket port (0: any free port, logged)')
        if not 0 <= port <= 65535:
            raise SwarmTeleopError(f'parameter port: must be in 0..65535, got {port}')
        self.twist_topic = declare(self, 'twist_topic', topics.OPERATOR_COMMAND,
                                   'Where a client\'s geometry_msgs/Twist (Foxglove\'s Teleop '
                                   'panel) is published; empty: the view is read-only')
        self.twist_pub = self.create_publisher(Twist, self.twist_topic, CONTROL_QOS) \
            if self.twist_topic else None
        publish = [Capability.ClientPublish] if self.twist_pub else []
        try:
            self.server = foxglove.start_server(
                name='swarm_teleop', host=host, port=port, capabilities=publish,
                server_listener=ClientInput(self), supported_encodings=['json'])
        except Exception as exc:  # the SDK raises its own error types for a busy port
            raise SwarmTeleopError(f'live view: cannot serve on {host}:{port}: {exc}') from None
        self.channels: dict[str, Any] = {}
        for topic, type_name in live_topics(scenario).items():
            schema = foxglove.Schema(name=type_name, encoding='ros2msg',
                                     data=message_definition(type_name).encode())
            # by its absolute name, as in the bag (/fleet_a/world/links under --namespace)
            self.channels[topic] = foxglove.Channel(self.resolve_topic_name(topic),
                                                    schema=schema, message_encoding='cdr')
            self.create_subscription(message_class(type_name), topic,
                                     lambda data, t=topic: self._relay(t, data), MONITOR_QOS,
                                     raw=True)
        self.energy = foxglove.Channel(topics.resolve(self.get_namespace(), ENERGY_TOPIC),
                                       schema=ENERGY_SCHEMA)
        self.get_logger().info(f'live view on ws://{host}:{self.server.port} '
                               f'({len(self.channels)} channels)')

    def publish_client_twist(self, channel: Any, data: bytes) -> None:
        """A client's message on ``twist_topic`` (Foxglove's Teleop panel), to ROS."""
        if self.twist_pub is None or channel.topic not in (
                self.twist_topic, self.twist_pub.topic_name):
            return
        twist = twist_from_json(data) if channel.encoding == 'json' and \
            channel.schema_name in TWIST_SCHEMAS else None
        if twist is None:
            self.get_logger().warning(f'{channel.topic}: ignored a client message that is not '
                                      'a finite geometry_msgs/Twist in JSON',
                                      throttle_duration_sec=5.0)
            return
        self.twist_pub.publish(twist)

    def _relay(self, topic: str, data: bytes) -> None:
        now = time.time_ns()
        self.channels[topic].log(data, log_time=now)
        if topic == topics.WORLD_LINKS:
            links = deserialize_message(data, TreeLinks)
            self.energy.log(energy_sample(links, self.design, self.radius), log_time=now)

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


class ClientInput(ServerListener):
    """The server's callbacks (called from its thread): what clients advertise and publish.
    Subclassing ``ServerListener`` gives every callback this view does not need (subscribe,
    unsubscribe, parameters, ...) the SDK's do-nothing default."""

    def __init__(self, view: LiveView) -> None:
        self.view = view
        self.channels: dict[tuple[int, int], Any] = {}

    def on_client_advertise(self, client: Any, channel: Any) -> None:
        self.channels[(client.id, channel.id)] = channel

    def on_client_unadvertise(self, client: Any, client_channel_id: int) -> None:
        self.channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client: Any, client_channel_id: int, data: bytes) -> None:
        channel = self.channels.get((client.id, client_channel_id))
        if channel is not None:
            self.view.publish_client_twist(channel, data)


ENERGY_SCHEMA = {'type': 'object', 'properties': {
    'sim_time': {'type': 'number', 'description': 's'},
    'V_p': {'type': 'number', 'description': 'J: V_p(t) of (3) (null once a link is at r)'},
    'V_p_bound': {'type': 'number', 'description': 'J: V_p(0) + Delta of Theorem 1'},
    'psi_max': {'type': 'number', 'description': 'J: psi at r, P r^2 / Q (Prop. 1)'},
    'bound_held': {'type': 'boolean'}}}


def energy_sample(links: TreeLinks, design: Any, radius: float) -> dict[str, Any]:
    """V_p of (3) from a /world/links message's lengths, with the design's bound."""
    lengths = codec.decode_links(links)[:, 0]
    in_range = bool(np.all(lengths < radius))
    vp = float(np.sum(psi(lengths[:, None], design.P, design.Q, radius))) if in_range \
        else None
    bound = float(design.Vp0 + design.Delta)
    stamp = links.header.stamp
    return {'sim_time': (stamp.sec * 1_000_000_000 + stamp.nanosec) / 1e9,
            'V_p': vp, 'V_p_bound': bound, 'psi_max': psi_max(design.P, design.Q, radius),
            'bound_held': vp is not None and vp <= bound}


TWIST_SCHEMAS = ('geometry_msgs/msg/Twist', 'geometry_msgs/Twist')


def twist_from_json(data: bytes) -> Twist | None:
    """A Twist from Foxglove's JSON (``{"linear": {"x": ..}, "angular": {..}}``); None unless
    every given component is a finite number."""
    try:
        fields = json.loads(data)
        twist = Twist()
        for part in ('linear', 'angular'):
            values = fields.get(part, {})
            target = getattr(twist, part)
            for axis in ('x', 'y', 'z'):
                value = float(values.get(axis, 0.0))
                if not math.isfinite(value):
                    return None
                setattr(target, axis, value)
        return twist
    except (ValueError, TypeError, AttributeError):
        return None


def main(args: list[str] | None = None) -> int:
    return run_node(LiveView, args)


if __name__ == '__main__':
    sys.exit(main())
