"""The run's clock when the plant does not publish one (robots, emulated robots).

Every node of such a run stamps with the system clock minus one epoch (parameter
``clock_epoch_ns``, set by the runner to its start), so the stamps of states, relays and
forces share one timeline starting near 0; ``swarm_network`` publishes it on /clock for the
nodes that use sim time (the master bridge, the recorder). Epoch 0: the system clock itself.
Across hosts the clocks must be synchronised (chrony, PTP), as for any ROS 2 system.
"""

from __future__ import annotations

import time

from rclpy.node import Node

from .params import declare


class RunClock:
    """``now_ns()``: nanoseconds since the run's epoch (system clock)."""

    def __init__(self, epoch_ns: int) -> None:
        self.epoch_ns = int(epoch_ns)

    def now_ns(self) -> int:
        return time.time_ns() - self.epoch_ns


def declare_run_clock(node: Node) -> RunClock:
    """The run clock of the ``clock_epoch_ns`` parameter (declared here)."""
    return RunClock(declare(node, 'clock_epoch_ns', 0,
                            'System time [ns] that is t = 0 of the run (0: the system clock)'))
