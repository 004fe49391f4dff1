"""What a node that moves the swarm (master bridge, robot bridges) needs of the safety layer:
the e-stop, latched on the consumer's side too, and the operator-force scale."""

from __future__ import annotations

import math
from typing import Callable

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from std_msgs.msg import Bool, Float64
from swarm_teleop_core import topics
from swarm_teleop_interfaces.msg import SafetyStatus

from .qos import CONTROL_QOS, LATCHED_QOS


class EstopListener:
    """Follows the safety watchdog for one node.

    A ``true`` on ``safety/estop`` (or a stopped ``safety/status``) stops at once. A ``false``
    on ``safety/estop`` clears nothing by itself, whoever sent it (DDS does not say who did):
    the stop ends only when ``safety/status`` reports a resume the watchdog granted after
    this stop (its ``resumes`` count went up). An ERROR on ``safety/trip`` (a robot bridge
    that saw its robot's frames lost) stops at once too, one hop before the watchdog's
    latched stop for the same fault arrives. ``on_change`` (optional) is called with the
    new state, so that a bridge can act within the period.

    ``wait_for_watchdog``: stopped from the start until the watchdog's status is heard once
    (fail-safe start-up: a latched stop raised before this node matched the watchdog's
    topics, which may take seconds on a loaded machine, is obeyed from the first period).
    """

    def __init__(self, node: Node, on_change: Callable[[bool], None] | None = None,
                 wait_for_watchdog: bool = False) -> None:
        self.node = node
        self.waiting = wait_for_watchdog  # stopped until the watchdog's status comes
        self.stopped = wait_for_watchdog
        self.estop_heard = False  # a true on safety/estop while waiting
        self.scale = 1.0
        self.resumes = 0  # the watchdog's resume count, as last reported
        self.resumes_at_stop = 0
        self.watchdog_stopped = False  # the watchdog's own state, as last reported
        self.on_change = on_change
        if wait_for_watchdog:
            node.get_logger().info(f'stopped until the safety watchdog\'s '
                                   f'{topics.SAFETY_STATUS} is heard')
        node.create_subscription(Bool, topics.SAFETY_ESTOP, self._on_estop, LATCHED_QOS)
        node.create_subscription(SafetyStatus, topics.SAFETY_STATUS, self._on_status,
                                 LATCHED_QOS)
        node.create_subscription(Float64, topics.SAFETY_OPERATOR_SCALE, self._on_scale,
                                 LATCHED_QOS)
        node.create_subscription(DiagnosticStatus, topics.SAFETY_TRIP, self._on_trip,
                                 CONTROL_QOS)

    def _on_estop(self, msg: Bool) -> None:
        if msg.data and self.waiting:
            self.estop_heard = True
        elif msg.data:
            self._stop('e-stop')
        elif self.stopped:
            self.node.get_logger().info(f'{topics.SAFETY_ESTOP}: false; still stopped until '
                                        f'{topics.SAFETY_STATUS} reports a resume',
                                        throttle_duration_sec=5.0)

    def _on_trip(self, msg: DiagnosticStatus) -> None:
        if msg.level != DiagnosticStatus.ERROR:
            return
        if self.waiting:
            self.estop_heard = True
        else:
            self._stop(f'{topics.SAFETY_TRIP} from {msg.name} ({msg.message})')

    def _on_status(self, msg: SafetyStatus) -> None:
        self.resumes = max(self.resumes, int(msg.resumes))
        self.watchdog_stopped = bool(msg.stopped)
        if self.waiting:  # the first word of the watchdog: stopped already, or free to go
            self.waiting = False
            self.resumes_at_stop = self.resumes
            if msg.stopped or self.estop_heard:
                reason = msg.reason if msg.stopped else 'a true on ' + topics.SAFETY_ESTOP
                self.node.get_logger().error(f'e-stop ({reason}) when the watchdog was first '
                                             f'heard: stopped')
                self._set(True)
            else:
                self.node.get_logger().info('safety watchdog heard: not stopped')
                self._set(False)
        elif msg.stopped:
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
