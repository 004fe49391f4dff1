"""The swarm's network as seen on the topics, shared by every plant.

A plant (the MuJoCo simulator stepping in lockstep or realtime, or robots whose states come
from robot bridges) owns the states; the network decides and carries what the slaves may hear
of one another, and what the runner, recorder and viewers see of the swarm:

- the relays of a neighbour's pose to a slave, only within r (``slave_K/neighbours/slave_J/
  pose``), and in lockstep the notices of relays dropped by fault injection
  (``slave_K/relay_drops``);
- the link table ``/world/links``, the counters ``/world/status`` and ``/diagnostics``, and
  the scene ``/world/markers``.

The decisions are the pure core's (``swarm_teleop_core.world.relays.RelayNetwork`` for a
stepping plant, ``world.network.StateNetwork`` for states that arrive one at a time); this
unit holds the publishers and the wire templates. The simulator composes it in its own
process (no extra DDS hop between physics and relays); ``swarm_network`` is the same unit as
a node of its own, fed by any source of slave states.
"""

from __future__ import annotations

from typing import Any, Iterable

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.node import Node
from swarm_ros_common import codec, CONTROL_QOS, MONITOR_QOS, wire
from swarm_teleop_core import topics
from swarm_teleop_core.scenario import Scenario
from swarm_teleop_core.world.network import Relay
from swarm_teleop_core.world.relays import Delivery
from swarm_teleop_interfaces.msg import RelayDropped, TreeLinks, WorldStatus
from visualization_msgs.msg import MarkerArray

from . import messages

Outgoing = list[tuple[Any, bytes]]  # (publisher, CDR bytes)


class NetworkOutputs:
    """The network's publishers on ``node``: relays (and drop notices), links, status,
    diagnostics, markers, each written from a CDR template patched in place."""

    def __init__(self, node: Node, scenario: Scenario, ports: list[Any],
                 drop_notices: Iterable[tuple[int, int]] = ()) -> None:
        """``ports``: each slave's topics and types (``swarm_ros_common.ports``);
        ``drop_notices``: the directed relays (receiver, sender), 0-based, whose dropped
        relays are announced to the receiver (lockstep: it must not wait for them)."""
        s = self.scenario = scenario
        self.h_ns = int(round(s.period * 1e9))
        self.relay_pubs: dict[tuple[int, int], Any] = {}
        for i, j in s.tree.edges:
            for receiver, sender in ((i, j), (j, i)):
                port = ports[sender]
                self.relay_pubs[(receiver, sender)] = node.create_publisher(
                    port.relay_type, port.relay_topic(receiver + 1), CONTROL_QOS)
        self.relay_wire = [p.relay_template(topics.WORLD_FRAME) for p in ports]
        notices = sorted(set(drop_notices))
        self.drop_pubs = {receiver: node.create_publisher(
            RelayDropped, topics.relay_drops(receiver + 1), CONTROL_QOS)
            for receiver in sorted({r for r, _ in notices})}
        self.dropped_wire = {(r, j): wire.relay_dropped_template(r + 1, j + 1, topics.WORLD_FRAME)
                             for r, j in notices}
        self.links_pub = node.create_publisher(TreeLinks, topics.WORLD_LINKS, MONITOR_QOS)
        self.status_pub = node.create_publisher(WorldStatus, topics.WORLD_STATUS, MONITOR_QOS)
        self.diagnostics_pub = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                     MONITOR_QOS)
        self.marker_pub = node.create_publisher(MarkerArray, topics.WORLD_MARKERS, MONITOR_QOS)
        self.links_wire = wire.links_template(list(s.tree.edges), s.radius, topics.WORLD_FRAME)
        self.marker_wire = messages.MarkerTemplate(s)

    def step_relays(self, deliveries: Iterable[Delivery]) -> list[Outgoing]:
        """A stepping plant's relays of one step (``RelayNetwork.step``), per receiver: a
        relay, or a drop notice where the delivery carries no position."""
        out: list[Outgoing] = [[] for _ in range(self.scenario.n_slaves)]
        for d in deliveries:
            if d.position is None:
                out[d.receiver].append((self.drop_pubs[d.receiver], self.dropped_wire[
                    (d.receiver, d.sender)].fill(d.step * self.h_ns)))
            else:
                out[d.receiver].append((self.relay_pubs[(d.receiver, d.sender)],
                                        self.relay_wire[d.sender].fill(d.step * self.h_ns,
                                                                       d.position)))
        return out

    def send_relays(self, relays: Iterable[Relay]) -> None:
        """States that arrived one at a time (``StateNetwork.state``): relayed at once."""
        for relay in relays:
            self.relay_pubs[(relay.receiver, relay.sender)].publish(
                self.relay_wire[relay.sender].fill(relay.stamp, relay.position))

    def publish_links(self, t_ns: int, lengths: np.ndarray, rates: np.ndarray) -> None:
        """``/world/links``: every tree link's length, rate and margin r - length."""
        self.links_pub.publish(self.links_wire.fill(t_ns, lengths, rates,
                                                    self.scenario.radius - lengths))

    def publish_markers(self, t_ns: int, x: np.ndarray, lengths: np.ndarray,
                        operator_force: np.ndarray | None = None) -> None:
        self.marker_pub.publish(self.marker_wire.fill(t_ns, x, lengths, operator_force))

    def publish_status(self, t_ns: int, counters: dict[str, Any]) -> None:
        """``/world/status`` (the fields of ``codec.encode_world_status``) and the same as
        ``/diagnostics`` for ROS tools, with the counters the status has no field for."""
        status = codec.encode_world_status(counters, t_ns, topics.WORLD_FRAME)
        self.status_pub.publish(status)
        extra = {k: v for k, v in counters.items() if k not in codec.WORLD_STATUS_FIELDS}
        self.diagnostics_pub.publish(codec.world_diagnostics(status, extra))

    def publishers(self) -> list[Any]:
        """Every publisher of the unit (for an exit that waits for acknowledgements)."""
        return [self.links_pub, self.status_pub, self.diagnostics_pub, self.marker_pub,
                *self.relay_pubs.values(), *self.drop_pubs.values()]
