"""What a node that moves the swarm (master bridge, robot bridges) needs of the safety layer:
the e-stop, latched on the consumer's side too, and the operator-force scale."""

from __future__ import annotations

import math
from typing import Callable

from rclpy.node import Node
from std_msgs.msg import Bool, Float64
from swarm_teleop_core import topics
from swarm_teleop_interfaces.msg import SafetyStatus

from .qos import LATCHED_QOS


class EstopListener:
    """Follows the safety watchdog for one node.

    A ``true`` on ``safety/estop`` (or a stopped ``safety/status``) stops at once. A ``false``
    on ``safety/estop`` clears nothing by itself, whoever sent it (DDS does not say who did):
    the stop ends only when ``safety/status`` reports a resume the watchdog granted after
    this stop (its ``resumes`` count went up). ``on_change`` (optional) is called with the
    new state, so that a bridge can act within the period.
    """

    def __init__(self, node: Node, on_change: Callable[[bool], None] | None = None) -> None:
        self.node = node
        self.stopped = False
        self.scale = 1.0
        self.resumes = 0  # the watchdog's resume count, as last reported
        self.resumes_at_stop = 0
        self.on_change = on_change
        node.create_subscription(Bool, topics.SAFETY_ESTOP, self._on_estop, LATCHED_QOS)
        node.create_subscription(SafetyStatus, topics.SAFETY_STATUS, self._on_status,
                                 LATCHED_QOS)
        node.create_subscription(Float64, topics.SAFETY_OPERATOR_SCALE, self._on_scale,
                                 LATCHED_QOS)

    def _on_estop(self, msg: Bool) -> None:
        if msg.data:
            self._stop('e-stop')
        elif self.stopped:
            self.node.get_logger().info(f'{topics.SAFETY_ESTOP}: false; still stopped until '
                                        f'{topics.SAFETY_STATUS} reports a resume',
                                        throttle_duration_sec=5.0)

    def _on_status(self, msg: SafetyStatus) -> None:
        self.resumes = max(self.resumes, int(msg.resumes))
        if msg.stopped:
            self._stop(f'e-stop ({msg.reason})')
        elif self.stopped and self.resumes > self.resumes_at_stop:
            self.node.get_logger().warning('e-stop cleared by the safety watchdog')
            self._set(False)

    def _stop(self, why: str) -> None:
        if not self.stopped:
            self.node.get_logger().error(f'{why}: stopping')
            self.resumes_at_stop = self.resumes
        self._set(True)

    def _set(self, stopped: bool) -> None:
        changed = stopped != self.stopped
        self.stopped = stopped
        if changed and self.on_change is not None:
            self.on_change(stopped)

    def _on_scale(self, msg: Float64) -> None:
        value = float(msg.data)
        self.scale = min(1.0, max(0.0, value)) if math.isfinite(value) else 0.0

    def factor(self) -> float:
        """The factor on the operator force now: 0 while stopped, else the margin scale."""
        return 0.0 if self.stopped else self.scale
