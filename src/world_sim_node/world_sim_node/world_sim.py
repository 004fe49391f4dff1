"""MuJoCo world simulator: physics of the slaves, range-gated pose relays, /clock.

The simulator is one plant among several: it owns the physics, /clock and the lockstep
barrier, and composes the swarm's network (``NetworkOutputs``, the same unit ``swarm_network``
runs for robots) in its own process. The node moves data between topics and the core: forces
go through a ``ForceInbox`` (checked, bounded), the lockstep ``StepBarrier`` says when a step
may advance and who is absent, the ``RelayNetwork`` decides which poses are relayed (range,
injected drops and delays).

Clock modes:
- ``lockstep``: publishes /clock and step k's states, then waits until every slave's force (and
  the operator's) stamped t_k has arrived, or ``step_timeout`` wall seconds (missed steps are
  counted and logged); results do not depend on CPU load.
- ``realtime``: steps at wall-clock rate and applies the latest fresh forces. The monitoring
  topics of a step (links, status, markers) go out once every slave has answered it, or
  else right after the next step's states: they never stand between a state and the force
  for it.
"""

from __future__ import annotations

from dataclasses import dataclass
import sys
import time

from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Empty, UInt32MultiArray
from swarm_ros_common import CONTROL_QOS, declare, LATCHED_QOS, load_scenario_param, \
    request_exit, run_node, scheduling, to_ns, wire
from swarm_ros_common.ports import slave_ports
from swarm_teleop_core import topics
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.el_plant import inertia_excursions, world_backend
from swarm_teleop_core.world.barrier import StepBarrier
from swarm_teleop_core.world.inbox import ForceInbox
from swarm_teleop_core.world.latency import LatencyMeter
from swarm_teleop_core.world.relays import RelayNetwork

from .clocks import CLOCKS, STEADY
from .config import declare_world_config
from .network_outputs import NetworkOutputs, Outgoing


@dataclass(frozen=True)
class StepSnapshot:
    """What the monitoring topics of step k show, kept while they wait to go out."""

    k: int
    t: int  # ns
    x: np.ndarray
    v: np.ndarray
    lengths: np.ndarray
    operator: np.ndarray | None  # the last operator force received
    last: bool  # the final step


class WorldSim(Node):
    """The simulated world of the swarm; the only node that knows every position."""

    def __init__(self) -> None:
        super().__init__('world_sim')
        self.scenario = s = load_scenario_param(self)
        self.config = c = declare_world_config(self, s)
        self.design_compute_delay = declare(
            self, 'design_compute_delay_steps', 1,
            'realtime: periods of force lateness the design covers (beyond: overloaded)')
        self.backend = world_backend(c.physics, s)  # each slave as its model builds it
        self.ports = slave_ports(s)  # each slave's topics and types, by its model
        self.backend.reset(s.positions, s.velocities)
        self.inertia_excursions = 0  # steps at which some M_i(x_i) left its [lambda_1, lambda_2]
        self._check_inertia(starting=True)
        self.n = s.n_slaves
        self.operator = self.n  # sender index of the operator's force
        self.inbox = ForceInbox(np.r_[np.full(self.n, c.max_control_force), s.f_bar], s.dim,
                                [p.command_topic for p in self.ports]
                                + [topics.OPERATOR_FORCE])
        self.barrier = StepBarrier(self.n, c.absent_after, c.expect_operator)
        self.relays = RelayNetwork(s.tree, c.link_faults, c.fault_seed)
        # per receiver, the relays of the current step: (publisher, CDR bytes)
        self.delivered: list[Outgoing] = [[] for _ in range(self.n)]
        self.h_ns = to_ns(s.period)
        self.k = 0
        self.end_step = int(round(c.duration / s.period)) if c.duration > 0 else None
        self.finished = False
        self.started = False  # step 0 goes out once the subscribers are there
        self.start_signal = False
        self.step_started = time.monotonic()
        self.last_publish = 0.0
        self.step_wall_time = 0.0
        self.latency = LatencyMeter(self.h_ns)
        self.latency_summary = [float('nan'), float('nan')]
        self.smallest_margin = float('inf')  # r - the longest tree link, over the run so far
        self.publishing_summary = [float('nan'), float('nan')]
        # realtime: the current step's monitoring, until every slave has answered the step
        self.unsent_monitoring: StepSnapshot | None = None

        self.clock_pub = self.create_publisher(ClockMsg, topics.CLOCK, CONTROL_QOS)
        self.odom_pubs = [self.create_publisher(p.state_type, p.state_topic, CONTROL_QOS)
                          for p in self.ports]
        # lockstep fault injection: a notice per dropped relay, on the links that may drop
        # one without delay (the only ones whose receiver could wait for it)
        notices = [pair for pair, (drop, delay) in c.link_faults.items()
                   if drop > 0.0 and delay == 0] if CLOCKS[c.mode].announce_drops else []
        self.network = NetworkOutputs(self, s, self.ports, notices)
        # the hot path goes as CDR bytes (swarm_ros_common.wire): no message conversions
        self.odom_wire = [p.state_template() for p in self.ports]
        self.clock_wire = wire.clock_template()
        for i in range(self.n):
            self.create_subscription(self.ports[i].command_type, self.ports[i].command_topic,
                                     lambda data, i=i: self._on_force(i, data), CONTROL_QOS,
                                     raw=True)
        self.create_subscription(WrenchStamped, topics.OPERATOR_FORCE, self._on_operator,
                                 CONTROL_QOS, raw=True)
        self.create_subscription(Empty, topics.WORLD_START, self._on_start_signal, LATCHED_QOS)
        self.create_subscription(UInt32MultiArray, topics.WORLD_DEAD_SLAVES, self._on_deaths,
                                 LATCHED_QOS)
        self.publisher_counts: dict[str, int] = {}
        self.create_timer(2.0, self._check_publishers, clock=STEADY)
        self.clock = CLOCKS[c.mode](self)
        self.get_logger().info(
            f'{s.name}: {self.n} slaves, {c.physics} physics, {c.mode} at h = {s.period:g} s, '
            f'r = {s.radius:g}, f_bar = {s.f_bar:g}, {scheduling()}')
        log = self.get_logger()
        # one call site per kind of warning, so each is throttled on its own
        self._warn = {'non_finite': lambda m: log.warning(m, throttle_duration_sec=5.0),
                      'future': lambda m: log.warning(m, throttle_duration_sec=5.0),
                      'clipped': lambda m: log.warning(m, throttle_duration_sec=5.0),
                      'conflict': lambda m: log.warning(m, throttle_duration_sec=5.0),
                      'frame': lambda m: log.warning(m, throttle_duration_sec=5.0)}

    @property
    def t_ns(self) -> int:
        return self.k * self.h_ns

    def sender_name(self, sender: int) -> str:
        return 'operator' if sender == self.operator else topics.slave_name(sender + 1)

    # --- inputs -----------------------------------------------------------------------------
    def _check_inertia(self, starting: bool = False) -> None:
        """P.1 at the current state, read from the engine (mj_fullM): every M_i(x_i) inside
        the [lambda_1, lambda_2] its model certifies (point masses: exactly m_i). Refuses to
        start outside; during a run, logs every step at which it leaves."""
        out = inertia_excursions(self.backend, self.scenario.slave_models)
        if not out:
            return
        text = '; '.join(f'{topics.slave_name(i + 1)}: eig M = {lo:.6g}..{hi:.6g}'
                         for i, lo, hi in out)
        if starting:
            raise SwarmTeleopError(f'physics inertia outside the bounds the design assumes '
                                   f'(P.1): {text}')
        self.inertia_excursions += 1
        self.get_logger().error(f't = {self.t_ns / 1e9:.3f} s: M(x) left [lambda_1, lambda_2] '
                                f'(P.1): {text}', throttle_duration_sec=5.0)

    def _read_force(self, sender: int, data: bytes) -> tuple[int, str, np.ndarray] | None:
        try:
            if sender < self.n:
                return self.ports[sender].read_command(data)
            return wire.read_wrench_stamped(data)
        except wire.WireError as exc:
            self._warn['frame'](f'{self.inbox.names[sender]}: ignored a malformed force ({exc})')
            return None

    def _offer(self, sender: int, t: int, force: np.ndarray) -> bool:
        """Hand a force to the inbox; log what it said; True when it was kept."""
        received = self.inbox.offer(sender, t, force[:self.scenario.dim], self.t_ns)
        for kind, text in received.warnings:
            self._warn[kind](text)
        if received.valid:
            now = time.monotonic_ns()
            self.barrier.heard(sender, now)
            if sender != self.operator:
                self.latency.answered_by(sender, t, now)
        return received.kept

    def _on_force(self, i: int, data: bytes) -> None:
        force = self._read_force(i, data)
        if force is None:
            return
        t, frame, vector_ = force
        if topics.parse_slave_frame(frame) != i + 1:
            self._warn['frame'](f'{self.ports[i].command_topic}: rejected a force whose frame_id '
                                f'{frame!r} is not {topics.slave_name(i + 1)!r}')
            return
        if not self._offer(i, t, vector_):
            return
        if self.barrier.arrived(i):
            self.get_logger().info(f't = {self.t_ns / 1e9:.3f} s: {topics.slave_name(i + 1)} '
                                   'is publishing again; relaying its pose again')
        self.clock.on_input()
        if self.unsent_monitoring is not None and \
                self.barrier.slaves_answered(self.t_ns, self.inbox.stamps):
            self.publish_unsent_monitoring()

    def _on_operator(self, data: bytes) -> None:
        force = self._read_force(self.operator, data)
        if force is None or not self._offer(self.operator, force[0], force[2]):
            return
        self.barrier.arrived(self.operator)
        self.clock.on_input()

    def _on_start_signal(self, _msg: Empty) -> None:
        self.start_signal = True
        self.clock.on_start_signal()

    def _on_deaths(self, msg: UInt32MultiArray) -> None:
        """The runner saw these slaves' processes end: absent at once (no waiting for a
        silence to be noticed), until they publish again."""
        for slave_id in msg.data:
            i = int(slave_id) - 1
            if 0 <= i < self.n and not self.barrier.absent[i]:
                self.mark_absent(i, 'its process ended (reported by the runner)')

    def _check_publishers(self) -> None:
        """Warn (once per change) when a force topic has more than one publisher."""
        for topic in [topics.OPERATOR_FORCE] + [p.command_topic for p in self.ports]:
            count = self.count_publishers(topic)
            if count > 1 and self.publisher_counts.get(topic, 1) <= 1:
                self.get_logger().warning(f'{topic} has {count} publishers; conflicting forces '
                                          'for one step are resolved to the weaker')
            self.publisher_counts[topic] = count

    # --- stepping ---------------------------------------------------------------------------
    def _subscribers_ready(self) -> bool:
        c = self.config
        return (self.start_signal or not c.wait_for_start) and \
            all(p.get_subscription_count() >= c.min_subscribers for p in self.odom_pubs)

    def try_advance(self) -> None:
        if self.started and not self.finished and \
                self.barrier.complete(self.t_ns, self.inbox.stamps):
            self.advance()

    def try_start(self) -> None:
        """Publish step 0 once every state topic has ``min_subscribers`` (or on time-out)."""
        waited = time.monotonic() - self.step_started
        if self._subscribers_ready() or waited > self.config.startup_timeout:
            if not self._subscribers_ready():
                self.get_logger().warning(f'starting without {self.config.min_subscribers} '
                                          'subscribers on every state topic or without the '
                                          'start signal')
            self.started = True
            self.publish_step()
            self.step_started = time.monotonic()

    def mark_absent(self, sender: int, why: str) -> None:
        """From now on: zero force, not waited for and, for a slave, its pose not relayed (a
        dead robot transmits nothing), until it publishes again."""
        self.barrier.absent[sender] = True
        silent_slave = sender != self.operator and self.inbox.stamps[sender] >= 0
        what = 'its force is zero and its pose is no longer relayed' if silent_slave else \
            'its force is zero'
        self.get_logger().error(f't = {self.t_ns / 1e9:.3f} s: {self.sender_name(sender)}: '
                                f'{why}; absent ({what})')

    def _applied_forces(self) -> np.ndarray:
        fresh = self.clock.fresh(self.inbox.stamps, self.t_ns)
        forces = np.where(fresh[:self.n, None], self.inbox.forces[:self.n], 0.0)
        if fresh[self.operator]:
            forces[0] += self.inbox.forces[self.operator]  # the operator acts on slave 1 only
        return forces

    def advance(self) -> None:
        started = time.monotonic()
        unsent = self.unsent_monitoring  # realtime: a slave did not answer in this period
        self.unsent_monitoring = None
        self.backend.step(self._applied_forces(), self.scenario.period)
        self.k += 1
        if not self.scenario.point_masses_only:
            self._check_inertia()
        if self.end_step is not None and self.k >= self.end_step:
            self.finished = True
        self.publish_step(earlier=unsent)  # after the new states, which it must not delay
        self.step_started = time.monotonic()
        self.step_wall_time = time.monotonic() - started
        if self.finished:
            held = getattr(self.clock, 'held', None)
            self.get_logger().info(f'finished at t = {self.t_ns / 1e9:.3f} s '
                                   f'({self.barrier.missed_steps} missed steps'
                                   + ('' if held is None else f', {held} ticks held for a '
                                      'force later than covered') + ')')
            if self.config.exit_at_end:  # linger so the last step reaches every subscriber
                self.create_timer(self.config.linger, self._exit, clock=STEADY)

    def _exit(self) -> None:
        """Exit once every subscriber has acknowledged what was published (a lagging recorder
        would otherwise lose the last steps), waiting at most ``ack_timeout``."""
        deadline = time.monotonic() + self.config.ack_timeout
        publishers = [self.clock_pub, *self.odom_pubs, *self.network.publishers()]
        for pub in publishers:
            left = deadline - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(seconds=left)):
                self.get_logger().warning(f'exiting before every subscriber acknowledged '
                                          f'{pub.topic_name} (ack_timeout '
                                          f'{self.config.ack_timeout:g} s)')
                break
        request_exit(self, 0, 'finished')

    # --- outputs ----------------------------------------------------------------------------
    def _relay_messages(self, x: np.ndarray, lengths: np.ndarray) -> None:
        """This step's relays (decided once a step) as (publisher, message) pairs, listed by
        receiver."""
        self.delivered = self.network.step_relays(self.relays.step(
            self.k, x, lengths, self.scenario.radius, self.barrier.gone(self.inbox.stamps),
            self.clock.announce_drops))

    def publish_step(self, new_step: bool = True,
                     earlier: StepSnapshot | None = None) -> None:
        """The control topics of step k (relays, states, /clock) at once, then the monitoring
        topics: at once in lockstep; in realtime once every slave has answered, or else after
        the next step's states, so that they never delay a state or the taking of a force."""
        s = self.scenario
        x, v = self.backend.positions, self.backend.velocities
        now = self.t_ns
        self.latency.published(self.t_ns, self.k, time.monotonic_ns())
        lengths = s.tree.link_lengths(x)
        self.smallest_margin = min(self.smallest_margin, float(s.radius - lengths.max()))
        if new_step:
            self._relay_messages(x, lengths)
        # slave by slave, its relays then its state (a re-send: the same relays): the first
        # slaves compute while the world still publishes for the others
        for relays, pub, template, xi, vi in zip(self.delivered, self.odom_pubs,
                                                 self.odom_wire, x, v):
            for relay_pub, data in relays:
                relay_pub.publish(data)
            pub.publish(template.fill(now, xi, vi))
        self.clock_pub.publish(self.clock_wire.fill(now))
        self.latency.sent(now, time.monotonic_ns())
        self.last_publish = time.monotonic()
        operator = self.inbox.forces[self.operator].copy() if \
            self.inbox.stamps[self.operator] >= 0 else None  # the last one received
        snapshot = StepSnapshot(self.k, now, x.copy(), v.copy(), lengths, operator,
                                self.finished)
        if earlier is not None:  # the previous step's, not sent for want of an answer
            self.publish_monitoring(earlier)
        if self.clock.defer_monitoring and not self.finished:
            self.unsent_monitoring = snapshot
        else:
            self.publish_monitoring(snapshot)

    def publish_unsent_monitoring(self) -> None:
        """Realtime: every slave answered the current step; its monitoring goes out now."""
        snapshot, self.unsent_monitoring = self.unsent_monitoring, None
        if snapshot is not None:
            self.publish_monitoring(snapshot)

    def publish_monitoring(self, step: StepSnapshot) -> None:
        """``/world/links``, and (decimated) ``/world/status`` and markers, of one step."""
        s = self.scenario
        self.network.publish_links(step.t, step.lengths, s.tree.link_rates(step.x, step.v))
        if step.k % 25 == 0 and self.latency.latencies:
            self.latency_summary = self.latency.percentiles()
            self.publishing_summary = self.latency.publishing_percentiles()
        if step.k % self.config.monitor_every == 0 or step.last:
            self.publish_status(step.k)
        if step.k % max(1, self.config.marker_every) == 0 or step.last:
            self.network.publish_markers(step.t, step.x, step.lengths, step.operator)

    def publish_status(self, k: int | None = None) -> None:
        """/world/status of step k (default: the current one) with today's counters."""
        k = self.k if k is None else k
        pacer = getattr(self.clock, 'pacer', None)
        self.network.publish_status(k * self.h_ns, {
            'step': k, 'sim_time': k * self.h_ns / 1e9,
            'missed_steps': self.barrier.missed_steps, 'step_wall_time': self.step_wall_time,
            'absent_slaves': int(self.barrier.absent[:self.n].sum()),
            'latency_median_ms': self.latency_summary[0],
            'latency_p99_ms': self.latency_summary[1],
            'publish_median_ms': self.publishing_summary[0],
            'publish_p99_ms': self.publishing_summary[1],
            'relays_dropped': self.relays.dropped,
            'real_time_factor': pacer.factor if pacer else float('nan'),
            'late_steps': pacer.late_steps if pacer else 0,
            'worst_lateness': pacer.worst_lateness if pacer else 0,
            'smallest_margin': self.smallest_margin,
            **({'held_ticks': self.clock.held} if pacer else {})})


def main(args: list[str] | None = None) -> int:
    return run_node(WorldSim, args)


if __name__ == '__main__':
    sys.exit(main())
