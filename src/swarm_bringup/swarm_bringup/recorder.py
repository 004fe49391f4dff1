"""A node that records every topic of the run to MCAP and hands selected messages on."""

from __future__ import annotations

import time
from typing import Any, Callable

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from .bag import BagWriter, message_class

RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
# rosbag2's YAML form of the QoS the recorder requested (reliable, volatile, keep last).
OFFERED_QOS = ('- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n'
               '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n'
               '  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n'
               '  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n'
               '    nsec: 854775807\n  avoid_ros_namespace_conventions: false\n')
IGNORED = {'/rosout', '/parameter_events'}


class Recorder(Node):
    """Subscribes (raw) to the known topics at once and to any other topic as it appears."""

    def __init__(self, bag: BagWriter, known: dict[str, str],
                 on_message: Callable[[str, Any, int], None], decode: set[str], **kwargs: Any
                 ) -> None:
        super().__init__('swarm_recorder', **kwargs)
        self.bag = bag
        self.on_message = on_message
        self.decode = decode
        self.topics: set[str] = set()
        self.received = 0
        for topic, type_name in known.items():
            self._subscribe(topic, type_name)
        self.create_timer(0.5, self._discover)
        self.create_timer(1.0, self.bag.flush)

    def _subscribe(self, topic: str, type_name: str) -> None:
        if topic in self.topics or topic in IGNORED:
            return
        cls = message_class(type_name)
        self.bag.add_channel(topic, type_name, OFFERED_QOS)
        self.create_subscription(cls, topic, lambda data, t=topic, c=cls: self._on(t, c, data),
                                 RECORD_QOS, raw=True)
        self.topics.add(topic)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic not in self.topics and topic not in IGNORED and types:
                self._subscribe(topic, types[0])

    def _on(self, topic: str, cls: Any, data: bytes) -> None:
        now = time.time_ns()
        if self.bag.closed:
            return
        self.bag.write(topic, data, now, now)
        self.received += 1
        if topic in self.decode:
            self.on_message(topic, deserialize_message(data, cls), now)
