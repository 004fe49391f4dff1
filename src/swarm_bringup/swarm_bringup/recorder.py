"""A node that records every topic of the run to MCAP and hands selected messages on."""

from __future__ import annotations

import time
from typing import Any, Callable

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import Empty
from swarm_ros_common import LATCHED_QOS, wire
from swarm_teleop_core import topics

from .bag import BagWriter, message_class

RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
BEST_EFFORT_RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                                    reliability=ReliabilityPolicy.BEST_EFFORT,
                                    durability=DurabilityPolicy.VOLATILE)
# rosbag2's YAML form of the QoS the recorder requested (reliable, volatile, keep last): what
# a channel says when the graph no longer shows its publishers.
OFFERED_QOS = (f'- history: 1\n  depth: {RECORD_QOS.depth}\n  reliability: 1\n  durability: 2\n'
               '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n'
               '  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n'
               '  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n'
               '    nsec: 854775807\n  avoid_ros_namespace_conventions: false\n')
IGNORED = {'/parameter_events'}
_FOREVER_NS = 9223372036854775807


def _duration_yaml(ns: int) -> str:
    sec, nsec = divmod(min(int(ns), _FOREVER_NS) if ns else _FOREVER_NS, 1_000_000_000)
    return f'    sec: {sec}\n    nsec: {nsec}\n'


def offered_qos_yaml(profiles: list[Any]) -> str:
    """The publishers' offered QoS as rosbag2 writes it in a channel's
    ``offered_qos_profiles`` (a YAML list, enums as their rmw numbers), from
    ``get_publishers_info_by_topic``'s profiles; '' for none."""
    lines = []
    for q in profiles:
        lines.append(
            f'- history: {int(q.history.value)}\n  depth: {int(q.depth)}\n'
            f'  reliability: {int(q.reliability.value)}\n  durability: {int(q.durability.value)}\n'
            f'  deadline:\n{_duration_yaml(q.deadline.nanoseconds)}'
            f'  lifespan:\n{_duration_yaml(q.lifespan.nanoseconds)}'
            f'  liveliness: {int(q.liveliness.value)}\n'
            '  liveliness_lease_duration:\n'
            f'{_duration_yaml(q.liveliness_lease_duration.nanoseconds)}'
            '  avoid_ros_namespace_conventions: false\n')
    return ''.join(lines)


class Recorder(Node):
    """Subscribes (raw) to the known topics at once and to any other topic of its namespace
    as it appears (the swarm's: another swarm in the same domain is not recorded).

    Once every known topic has a matched publisher it sends the latched start signal, so a
    world started with ``wait_for_start_signal`` takes step 0 only when nothing can be missed.
    Topics are given, and handed on, by their names relative to the recorder's namespace
    (``world/links``); the bag holds their absolute names (``/fleet_a/world/links``).
    """

    def __init__(self, bag: BagWriter, known: dict[str, str],
                 on_message: Callable[[str, Any, int], None], decode: set[str],
                 on_stamp: Callable[[str, int], None] | None = None,
                 stamped: set[str] = frozenset(), sim_stamped: set[str] = frozenset(),
                 on_raw: Callable[[str, bytes], None] | None = None,
                 raw: set[str] = frozenset(), **kwargs: Any) -> None:
        super().__init__('swarm_recorder', **kwargs)
        self.bag = bag
        self.on_message = on_message
        self.decode = decode
        self.on_stamp = on_stamp
        self.stamped = stamped  # topics whose header stamp is read from the raw bytes
        self.on_raw, self.raw = on_raw, raw  # topics handed on undecoded
        # MCAP log time = sim time: the header stamp of these topics, else the last /clock
        # (publish time keeps the recorder's wall-clock arrival)
        self.sim_stamped = sim_stamped
        self.sim_now = 0
        self.topics: set[str] = set()  # absolute names
        self.names: dict[str, str] = {}  # absolute name -> the name handed on
        self.received = 0
        self.subscriptions_by_topic: dict[str, Any] = {}
        self.types: dict[str, str] = {}
        self.channels: set[str] = set()
        for topic, type_name in known.items():
            self._subscribe(self.resolve_topic_name(topic), type_name, topic)
        self.gate = [self.subscriptions_by_topic[self.resolve_topic_name(topic)]
                     for topic in known]
        self.start_pub = self.create_publisher(Empty, topics.WORLD_START, LATCHED_QOS)
        self.gate_timer = self.create_timer(0.1, self._open_gate)
        self.gate_opened: float | None = None  # monotonic time the start signal was sent
        self.gate_opened_system_ns: int | None = None  # and its system time [ns]
        self.create_timer(0.5, self._discover)
        self.create_timer(1.0, self.bag.flush)

    def _subscribe(self, topic: str, type_name: str, name: str) -> None:
        """Subscribe now to absolute ``topic``, handed on as ``name``; the bag's channel is
        added at the first message, when the graph knows the publishers whose offered QoS it
        records (a latched topic reads as transient local, as rosbag2 records it)."""
        if topic in self.topics or topic in IGNORED:
            return
        cls = message_class(type_name)
        self.types[topic] = type_name
        self.names[topic] = name
        # a sensor driver's best-effort stream (motion capture) is recorded best effort: a
        # reliable reader would not match it
        offered = [info.qos_profile.reliability for info in
                   self.get_publishers_info_by_topic(topic)]
        qos = BEST_EFFORT_RECORD_QOS if offered and all(
            r == ReliabilityPolicy.BEST_EFFORT for r in offered) else RECORD_QOS
        self.subscriptions_by_topic[topic] = self.create_subscription(
            cls, topic, lambda data, t=topic, c=cls: self._on(t, c, data), qos, raw=True)
        self.topics.add(topic)

    def _open_gate(self) -> None:
        if all(sub.get_publisher_count() > 0 for sub in self.gate):
            self.start_pub.publish(Empty())
            self.destroy_timer(self.gate_timer)
            self.gate_opened = time.monotonic()
            self.gate_opened_system_ns = time.time_ns()  # a plant's run clock is system time

    def unmatched(self) -> list[str]:
        """The known topics (relative names) no publisher of which has been discovered."""
        return [self.names[sub.topic_name] for sub in self.gate
                if sub.get_publisher_count() == 0]

    def _discover(self) -> None:
        ns = self.get_namespace()
        for topic, types in self.get_topic_names_and_types():
            name = topics.relative(ns, topic)
            if topic not in self.topics and topic not in IGNORED and types and name:
                self._subscribe(topic, types[0], name)

    def _own_log(self, data: bytes, cls: Any) -> bool:
        """Whether a ``/rosout`` line (absolute by ROS convention, so shared by every swarm
        of the domain) comes from a node of this recorder's namespace."""
        ns = self.get_namespace()
        if ns == topics.ROOT:
            return True
        return deserialize_message(data, cls).name.startswith(ns[1:].replace('/', '.') + '.')

    def _on(self, topic: str, cls: Any, data: bytes) -> None:
        now = time.time_ns()
        if self.bag.closed:
            return
        log_time = self.sim_now
        name = self.names[topic]
        if topic == topics.ROSOUT and not self._own_log(data, cls):
            return
        if name in self.sim_stamped:
            try:
                log_time = wire.read_stamp(data)
            except wire.WireError:
                pass  # the bag keeps the bytes; the time falls back to the last /clock
            if name == topics.CLOCK:
                self.sim_now = max(self.sim_now, log_time)
        if topic not in self.channels:
            offered = offered_qos_yaml([info.qos_profile for info in
                                        self.get_publishers_info_by_topic(topic)])
            self.bag.add_channel(topic, self.types[topic], offered or OFFERED_QOS)
            self.channels.add(topic)
        self.bag.write(topic, data, log_time, now)
        self.received += 1
        if name in self.decode:
            self.on_message(name, deserialize_message(data, cls), now)
        elif name in self.raw and self.on_raw is not None:
            self.on_raw(name, data)
        elif name in self.stamped and self.on_stamp is not None:
            try:
                self.on_stamp(name, wire.read_stamp(data))
            except wire.WireError:
                pass  # not ours to judge: the bag keeps the bytes, the world rejects them
