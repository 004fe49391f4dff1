"""The swarm's network for plants that are not simulated (robots, emulated robots).

It subscribes to every slave's state topic (``slave_K/odom``, published by the robot bridges
or any other source) and relays each new state to the slave's tree neighbours while they are
within r (``world.network.StateNetwork``: injected drops and delays, dead slaves from
``/world/dead_slaves``, silent ones after ``silent_after``), as the simulator does. Every
period it publishes the run clock on /clock (the nodes with ``use_sim_time``), the link table
on ``/world/links`` and the counters on ``/world/status`` (and ``/diagnostics``), so the
runner, recorder and viewers read a robot run like a simulated one; every ``marker_every``
periods it draws the scene on ``/world/markers`` from the states it has (RViz, Foxglove, the
live view). It ends after
``duration`` seconds of run time (0: never) when ``exit_at_end``.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Empty, UInt32MultiArray
from swarm_ros_common import CONTROL_QOS, declare, LATCHED_QOS, load_scenario_param, \
    request_exit, run_node, to_ns, wire
from swarm_ros_common.ports import slave_ports
from swarm_ros_common.runclock import declare_run_clock
from swarm_teleop_core import topics
from swarm_teleop_core.world.network import StateNetwork
from swarm_teleop_core.world.relays import parse_link_faults

from .clocks import STEADY
from .network_outputs import NetworkOutputs


class SwarmNetwork(Node):
    """Relays, links and status over states from any source; the run clock."""

    def __init__(self) -> None:
        super().__init__('swarm_network')
        self.scenario = s = load_scenario_param(self)
        self.clock = declare_run_clock(self)
        drop = declare(self, 'relay_drop_probability', 0.0,
                       'Fault injection: probability that a relayed state is dropped')
        delay = declare(self, 'relay_delay_steps', 0,
                        "Fault injection: relays leave this many of the sender's states late")
        spec = declare(self, 'link_faults', '', 'Per link "i-j:drop:delay;..." (1-based)')
        seed = declare(self, 'fault_seed', 0, 'Seed of the injected drops')
        silent = declare(self, 'silent_after', 0.5,
                         'Wall seconds without a state after which a slave is absent')
        self.duration = declare(self, 'duration', 0.0, 'Run time [s] to end after (0: never)')
        self.exit_at_end = declare(self, 'exit_at_end', False, 'Exit after duration')
        self.monitor_every = max(1, declare(self, 'monitor_every', 1,
                                            'Periods between status messages'))
        self.marker_every = max(1, declare(self, 'marker_every', 5,
                                           'Periods between marker updates'))
        self.net = StateNetwork(s.tree, s.radius, s.dim,
                                parse_link_faults(s.tree, drop, delay, spec), to_ns(silent),
                                seed)
        self.ports = slave_ports(s)
        # the network unit the simulator composes, here as a node of its own
        self.network = NetworkOutputs(self, s, self.ports)
        for i, port in enumerate(self.ports):
            self.create_subscription(port.state_type, port.state_topic,
                                     lambda data, i=i: self._on_state(i, data), CONTROL_QOS,
                                     raw=True)
        self.create_subscription(UInt32MultiArray, topics.WORLD_DEAD_SLAVES, self._on_deaths,
                                 LATCHED_QOS)
        self.clock_pub = self.create_publisher(ClockMsg, topics.CLOCK, CONTROL_QOS)
        self.clock_wire = wire.clock_template()
        self.k = 0
        self.h_ns = to_ns(s.period)
        self.smallest_margin = float('inf')
        self.ages: list[float] = []  # run-clock age of each state on arrival [ms]
        self.finished = False
        # the run's duration counts from the start signal (the recorder hears every topic)
        self.wait_for_start = declare(self, 'wait_for_start_signal', False,
                                      'Count the duration from /world/start')
        self.started_at: int | None = None if self.wait_for_start else 0
        self.create_subscription(Empty, topics.WORLD_START, self._on_start, LATCHED_QOS)
        self.create_timer(s.period, self._tick, clock=STEADY)
        self.get_logger().info(
            f'{s.name}: network of {s.n_slaves} slaves, relays within r = {s.radius:g}, '
            f'period {s.period:g} s, clock epoch {self.clock.epoch_ns}')

    def _on_state(self, i: int, data: bytes) -> None:
        try:
            t, child, x, v = self.ports[i].read_state(data)
        except wire.WireError as exc:
            self.get_logger().warning(f'{self.ports[i].state_topic}: malformed ({exc})',
                                      throttle_duration_sec=5.0)
            return
        if topics.parse_slave_frame(child) != i + 1:
            self.get_logger().warning(f'{self.ports[i].state_topic}: child_frame_id {child!r} '
                                      f'is not {topics.slave_name(i + 1)!r}; ignored',
                                      throttle_duration_sec=5.0)
            return
        now = self.clock.now_ns()
        self.ages.append((now - t) / 1e6)
        self.network.send_relays(self.net.state(i, t, x, v, time.monotonic_ns()))

    def _on_start(self, _msg: Empty) -> None:
        if self.started_at is None:
            self.started_at = max(self.clock.now_ns(), 0)
            self.get_logger().info(f'start signal at t = {self.started_at / 1e9:.3f} s')

    def _on_deaths(self, msg: UInt32MultiArray) -> None:
        for slave_id in msg.data:
            if 1 <= slave_id <= self.scenario.n_slaves and not self.net.dead[slave_id - 1]:
                self.net.dead[slave_id - 1] = True
                self.get_logger().error(f'{topics.slave_name(slave_id)}: its process ended; '
                                        'its state is no longer relayed')

    def _tick(self) -> None:
        if self.finished:
            return
        s = self.scenario
        # the run clock on the period grid, as the bridges stamp the states: the master
        # bridge's forces then carry the stamps of the states' periods, as in a simulated run
        now = self.clock.now_ns() // self.h_ns * self.h_ns
        self.clock_pub.publish(self.clock_wire.fill(max(now, 0)))
        lengths = self.net.lengths()
        if np.all(np.isfinite(lengths)):
            self.smallest_margin = min(self.smallest_margin, float(s.radius - lengths.max()))
            self.network.publish_links(max(now, 0), lengths, self.net.rates())
            if self.k % self.marker_every == 0:
                self.network.publish_markers(max(now, 0), self.net.positions, lengths)
        if self.k % self.monitor_every == 0:
            self._publish_status(max(now, 0))
        self.k += 1
        if self.duration > 0 and self.started_at is not None and \
                now >= self.started_at + to_ns(self.duration):
            self.finished = True
            self._publish_status(max(now, 0))
            self.get_logger().info(f'finished at t = {now / 1e9:.3f} s')
            if self.exit_at_end:
                self.create_timer(1.0, lambda: request_exit(self, 0, 'finished'), clock=STEADY)

    def _publish_status(self, now: int) -> None:
        absent = self.net.silent(time.monotonic_ns())
        ages = np.array(self.ages[-500:]) if self.ages else np.array([np.nan])
        self.network.publish_status(now, {
            'step': self.k, 'sim_time': now / 1e9, 'missed_steps': 0, 'step_wall_time': 0.0,
            'absent_slaves': int(absent.sum()),
            # the age of a state when it reaches the network: motion capture to bridge out
            'latency_median_ms': float(np.median(ages)),
            'latency_p99_ms': float(np.percentile(ages, 99)),
            'publish_median_ms': float('nan'), 'publish_p99_ms': float('nan'),
            'relays_dropped': self.net.dropped, 'real_time_factor': 1.0, 'late_steps': 0,
            'worst_lateness': 0, 'smallest_margin': self.smallest_margin})


def main(args: list[str] | None = None) -> int:
    return run_node(SwarmNetwork, args)


if __name__ == '__main__':
    sys.exit(main())
