"""MuJoCo world simulator: physics of the slaves, range-gated pose relays, /clock.

Clock modes:
- ``lockstep``: publishes /clock and step k's states, then waits until every slave's force (and
  the operator's) stamped t_k has arrived, or ``step_timeout`` wall seconds (missed steps are
  counted and logged); results do not depend on CPU load.
- ``realtime``: steps at wall-clock rate and applies the latest fresh forces.
"""

from __future__ import annotations

from collections import deque
import sys
import time

from geometry_msgs.msg import Point, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import ColorRGBA, Empty, Float64MultiArray, MultiArrayDimension
from swarm_ros_common import CONTROL_QOS, declare, fill_xyz, load_scenario_param, \
    LATCHED_QOS, MONITOR_QOS, NodeExit, run_node, stamp, stamp_ns, to_ns, vector
from swarm_teleop_core import topics
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.physics import PointMassBackend
from swarm_teleop_core.physics_mujoco import MujocoBackend
from swarm_teleop_core.simulate import clip_force
from visualization_msgs.msg import Marker, MarkerArray

CLOCK_MODES = ('lockstep', 'realtime')
PHYSICS = ('mujoco', 'point_mass')
STEADY = Clock(clock_type=ClockType.STEADY_TIME)


class WorldSim(Node):
    """The simulated world of the swarm; the only node that knows every position."""

    def __init__(self) -> None:
        super().__init__('world_sim')
        self.scenario = s = load_scenario_param(self)
        self.mode = declare(self, 'clock_mode', 'lockstep', 'lockstep | realtime')
        physics = declare(self, 'physics', 'mujoco', 'Physics backend: mujoco | point_mass')
        self.step_timeout = declare(self, 'step_timeout', 2.0,
                                    'lockstep: wall seconds to wait for all forces of a step')
        self.startup_timeout = declare(self, 'startup_timeout', 60.0,
                                       'Wall seconds to wait at step 0 for the subscribers '
                                       'and, in lockstep, every participant')
        self.min_subscribers = declare(self, 'min_subscribers', 1,
                                       'Step 0 waits until every state topic has this many '
                                       'subscribers (2 with a recorder)')
        self.wait_for_start = declare(self, 'wait_for_start_signal', False,
                                      f'Step 0 also waits for {topics.WORLD_START} (sent by a '
                                      'recorder once it hears every topic)')
        self.absent_after = declare(self, 'absent_after_missed', 5,
                                    'lockstep: consecutive missed steps after which a sender '
                                    'is not waited for until it publishes again')
        self.force_timeout = declare(self, 'force_timeout', 0.1,
                                     'realtime: forces older than this many sim seconds are '
                                     'not applied')
        self.silent_after = declare(self, 'silent_after', 1.0,
                                    'realtime: a slave that published once and then not for '
                                    'this many sim seconds is absent (its pose is no longer '
                                    'relayed) until it publishes again')
        self.expect_operator = declare(self, 'expect_operator', True,
                                       'lockstep: also wait for the operator force of a step')
        self.max_control_force = declare(self, 'max_control_force', 1.0e4,
                                         'Bound on |u_i| where slave forces enter the world [N]')
        self.duration = declare(self, 'duration', float(s.duration),
                                'Sim time at which stepping stops (<= 0: never)')
        self.exit_at_end = declare(self, 'exit_at_end', False,
                                   'Exit with code 0 once duration is reached')
        self.linger = declare(self, 'linger', 0.5,
                              'Wall seconds to keep running after the end before exiting')
        self.ack_timeout = declare(self, 'ack_timeout', 10.0,
                                   'Wall seconds to wait at exit for subscribers to acknowledge '
                                   'every published message')
        self.marker_every = declare(self, 'marker_every', 5, 'Steps between marker updates')
        self.republish_period = declare(self, 'republish_period', 0.2,
                                        'lockstep: wall seconds between re-sends of the current '
                                        'step while waiting (late joiners)')
        self.real_time_factor = declare(self, 'real_time_factor', 1.0,
                                        'realtime: sim seconds per wall second')
        drop = declare(self, 'relay_drop_probability', 0.0,
                       'Fault injection: probability that a relayed pose is dropped')
        delay = declare(self, 'relay_delay_steps', 0,
                        'Fault injection: relayed poses arrive this many control periods late')
        link_faults = declare(self, 'link_faults', '',
                              'Per-link faults "i-j:drop:delay;..." (override the globals)')
        fault_seed = declare(self, 'fault_seed', 0, 'Seed of the relay-drop draws')
        if self.mode not in CLOCK_MODES:
            raise SwarmTeleopError(f'parameter clock_mode: must be one of '
                                   f'{", ".join(CLOCK_MODES)}, got {self.mode!r}')
        if physics not in PHYSICS:
            raise SwarmTeleopError(f'parameter physics: must be one of {", ".join(PHYSICS)}, '
                                   f'got {physics!r}')
        self.relay_faults = _relay_faults(s, drop, delay, link_faults)
        self.fault_rng = np.random.default_rng(fault_seed)
        self.pending_relays: dict[tuple[int, int], deque] = {k: deque()
                                                             for k in self.relay_faults}
        self.delivered: list[tuple[object, PoseStamped]] = []
        self.relays_dropped = 0
        backend_cls = MujocoBackend if physics == 'mujoco' else PointMassBackend
        self.backend = backend_cls(s.masses, s.dim, s.timestep)
        self.backend.reset(s.positions, s.velocities)
        self._check_inertia()

        self.n = s.n_slaves
        self.h_ns = to_ns(s.period)
        self.k = 0
        self.end_step = int(round(self.duration / s.period)) if self.duration > 0 else None
        self.finished = False
        self.forces = np.zeros((self.n, s.dim))
        self.force_stamp = np.full(self.n, -1, dtype=np.int64)
        self.operator_force = np.zeros(s.dim)
        self.operator_stamp = -1
        self.missed_steps = 0
        self.missed_by_slave = np.zeros(self.n, dtype=int)
        self.consecutive_missed = np.zeros(self.n + 1, dtype=int)  # last entry: operator
        self.absent = np.zeros(self.n + 1, dtype=bool)
        self.step_started = time.monotonic()
        self.last_publish = 0.0
        self.step_wall_time = 0.0
        # pose -> force latency: wall time from publishing state t to the first force for t
        self.published_at: dict[int, int] = {}
        self.answered: set[tuple[int, int]] = set()
        self.latencies: deque[float] = deque(maxlen=5000)
        self.latency_summary = [float('nan'), float('nan')]

        self.clock_pub = self.create_publisher(ClockMsg, topics.CLOCK, CONTROL_QOS)
        self.odom_pubs = [self.create_publisher(Odometry, topics.odom(i + 1), CONTROL_QOS)
                          for i in range(self.n)]
        self.relay_pubs = {}
        for i, j in s.tree.edges:
            self.relay_pubs[(i, j)] = self.create_publisher(
                PoseStamped, topics.relay(i + 1, j + 1), CONTROL_QOS)
            self.relay_pubs[(j, i)] = self.create_publisher(
                PoseStamped, topics.relay(j + 1, i + 1), CONTROL_QOS)
        self.links_pub = self.create_publisher(Float64MultiArray, topics.WORLD_LINKS, MONITOR_QOS)
        self.status_pub = self.create_publisher(Float64MultiArray, topics.WORLD_STATUS,
                                                MONITOR_QOS)
        self.marker_pub = self.create_publisher(MarkerArray, topics.WORLD_MARKERS, MONITOR_QOS)
        for i in range(self.n):
            self.create_subscription(WrenchStamped, topics.cmd_force(i + 1),
                                     lambda msg, i=i: self._on_force(i, msg), CONTROL_QOS)
        self.create_subscription(WrenchStamped, topics.OPERATOR_FORCE, self._on_operator,
                                 CONTROL_QOS)
        self.start_signal = False
        self.create_subscription(Empty, topics.WORLD_START, self._on_start_signal, LATCHED_QOS)
        self.publisher_counts: dict[str, int] = {}
        self.create_timer(2.0, self._check_publishers, clock=STEADY)
        if self.mode == 'lockstep':
            # stepping is event-driven (force callbacks); the watchdog handles time-outs only
            self.create_timer(max(0.005, min(0.05, self.step_timeout / 10)),
                              self._lockstep_watchdog, clock=STEADY)
        else:
            self.create_timer(s.period / self.real_time_factor, self._realtime_step,
                              clock=STEADY)
        self.get_logger().info(
            f'{s.name}: {self.n} slaves, {physics} physics, {self.mode} at h = {s.period:g} s, '
            f'r = {s.radius:g}, f_bar = {s.f_bar:g}')
        self.started = False  # step 0 goes out once the subscribers are there

    # --- inputs -----------------------------------------------------------------------------
    def _check_inertia(self) -> None:
        lam1, lam2 = self.backend.inertia_bounds()
        m = self.scenario.masses
        if not (np.allclose(lam1, m, rtol=1e-9) and np.allclose(lam2, m, rtol=1e-9)):
            raise SwarmTeleopError(f'physics inertia bounds {lam1}..{lam2} differ from the '
                                   f'masses {m} the design assumes (P.1)')

    def _checked(self, topic: str, msg: WrenchStamped, bound: float
                 ) -> tuple[int, np.ndarray] | None:
        """(stamp, force) of an incoming force, or None: non-finite or future-stamped input is
        rejected, magnitudes above ``bound`` are clipped; each with a warning."""
        force = vector(msg.wrench.force, self.scenario.dim)
        if not np.all(np.isfinite(force)):
            self.get_logger().warning(f'{topic}: ignored a non-finite force',
                                      throttle_duration_sec=5.0)
            return None
        t = stamp_ns(msg.header.stamp)
        if t > self.t_ns:
            self.get_logger().warning(f'{topic}: ignored a force stamped {t / 1e9:.3f} s, '
                                      f'after the current step ({self.t_ns / 1e9:.3f} s)',
                                      throttle_duration_sec=5.0)
            return None
        if np.linalg.norm(force) > bound * (1 + 1e-9):
            self.get_logger().warning(f'{topic}: |f| = {np.linalg.norm(force):.4g} clipped to '
                                      f'{bound:g}', throttle_duration_sec=5.0)
            force = clip_force(force, bound)
        return t, force

    def _resolve(self, topic: str, held_t: int, held: np.ndarray, t: int, force: np.ndarray
                 ) -> np.ndarray | None:
        """The force to keep for stamp t; None if the message is older than what is held.
        Two different forces for one step mean two publishers: keep the weaker, warn."""
        if t < held_t:
            return None
        if t == held_t and not np.allclose(force, held):
            self.get_logger().warning(f'{topic}: two different forces for t = {t / 1e9:.3f} s '
                                      '(more than one publisher?); applying the weaker',
                                      throttle_duration_sec=5.0)
            return force if np.linalg.norm(force) < np.linalg.norm(held) else held
        return force

    def _on_force(self, i: int, msg: WrenchStamped) -> None:
        topic = topics.cmd_force(i + 1)
        if topics.parse_slave_frame(msg.header.frame_id) != i + 1:
            self.get_logger().warning(
                f'{topic}: rejected a force whose frame_id {msg.header.frame_id!r} is not '
                f'{topics.slave_name(i + 1)!r}', throttle_duration_sec=5.0)
            return
        checked = self._checked(topic, msg, self.max_control_force)
        if checked is None:
            return
        t, force = checked
        self._note_latency(i, t)
        kept = self._resolve(topic, int(self.force_stamp[i]), self.forces[i], t, force)
        if kept is None:
            return
        self.forces[i], self.force_stamp[i] = kept, t
        if self.absent[i]:
            self.get_logger().info(f't = {self.t_ns / 1e9:.3f} s: {topics.slave_name(i + 1)} '
                                   'is publishing again; relaying its pose again')
            self.absent[i] = False
        self.consecutive_missed[i] = 0
        if self.mode == 'lockstep':
            self._try_advance()

    def _note_latency(self, i: int, t: int) -> None:
        sent = self.published_at.get(t)
        if sent is not None and (i, t) not in self.answered:
            self.answered.add((i, t))
            self.latencies.append((time.monotonic_ns() - sent) / 1e6)

    def _on_operator(self, msg: WrenchStamped) -> None:
        checked = self._checked(topics.OPERATOR_FORCE, msg, self.scenario.f_bar)
        if checked is None:
            return
        t, force = checked
        kept = self._resolve(topics.OPERATOR_FORCE, self.operator_stamp, self.operator_force,
                             t, force)
        if kept is None:
            return
        self.operator_force, self.operator_stamp = kept, t
        self.absent[self.n] = False
        self.consecutive_missed[self.n] = 0
        if self.mode == 'lockstep':
            self._try_advance()

    def _on_start_signal(self, _msg: Empty) -> None:
        self.start_signal = True
        if self.mode == 'lockstep' and not self.started:
            self._try_start()

    def _check_publishers(self) -> None:
        """Warn (once per change) when a force topic has more than one publisher."""
        for topic in [topics.OPERATOR_FORCE] + [topics.cmd_force(i + 1) for i in range(self.n)]:
            count = self.count_publishers(topic)
            if count > 1 and self.publisher_counts.get(topic, 1) <= 1:
                self.get_logger().warning(f'{topic} has {count} publishers; conflicting forces '
                                          'for one step are resolved to the weaker')
            self.publisher_counts[topic] = count

    # --- stepping ---------------------------------------------------------------------------
    @property
    def t_ns(self) -> int:
        return self.k * self.h_ns

    def _waiting_for(self) -> list[int]:
        """Senders (slave indices, n = operator) whose input for the current step is missing."""
        t = self.t_ns
        missing = [i for i in range(self.n) if self.force_stamp[i] != t and not self.absent[i]]
        if self.expect_operator and self.operator_stamp != t and not self.absent[self.n]:
            missing.append(self.n)
        return missing

    def _subscribers_ready(self) -> bool:
        return (self.start_signal or not self.wait_for_start) and \
            all(p.get_subscription_count() >= self.min_subscribers for p in self.odom_pubs)

    def _try_advance(self) -> None:
        if self.started and not self.finished and not self._waiting_for():
            self._advance()

    def _lockstep_watchdog(self) -> None:
        if self.finished:
            return
        now = time.monotonic()
        if not self.started:
            self._try_start()
            return
        timeout = self.startup_timeout if self.k == 0 else self.step_timeout
        if now - self.step_started > timeout:
            for sender in self._waiting_for():
                self.consecutive_missed[sender] += 1
                name = 'operator' if sender == self.n else topics.slave_name(sender + 1)
                if sender < self.n:
                    self.missed_by_slave[sender] += 1
                self.get_logger().warning(
                    f'step {self.k} (t = {self.t_ns / 1e9:.3f} s): no input from {name} '
                    f'within {timeout:g} s; stepping without it')
                if self.consecutive_missed[sender] >= self.absent_after:
                    self._mark_absent(sender, f'silent for {self.absent_after} steps; no '
                                      'longer waiting for it')
            self.missed_steps += 1
            self._advance()
        elif now - self.last_publish > min(self.republish_period, timeout / 2):
            # re-sent early enough that a slave waiting for a relay that will not come (a
            # silent neighbour) answers before this step times out
            self._publish_step(new_step=False)

    def _try_start(self) -> None:
        """Publish step 0 once every state topic has ``min_subscribers`` (or on time-out)."""
        waited = time.monotonic() - self.step_started
        if self._subscribers_ready() or waited > self.startup_timeout:
            if not self._subscribers_ready():
                self.get_logger().warning(f'starting without {self.min_subscribers} '
                                          'subscribers on every state topic or without the '
                                          'start signal')
            self.started = True
            self._publish_step()
            self.step_started = time.monotonic()

    def _realtime_step(self) -> None:
        if not self.started:
            self._try_start()
        elif not self.finished:
            horizon = self.t_ns - to_ns(self.silent_after)
            for i in np.flatnonzero((self.force_stamp >= 0) & (self.force_stamp < horizon)
                                    & ~self.absent[:self.n]):
                self._mark_absent(i, f'no force for {self.silent_after:g} s')
            self._advance()

    def _mark_absent(self, sender: int, why: str) -> None:
        """From now on: zero force, not waited for and, for a slave, its pose not relayed (a
        dead robot transmits nothing), until it publishes again."""
        self.absent[sender] = True
        name = 'operator' if sender == self.n else topics.slave_name(sender + 1)
        what = 'its force is zero' if sender == self.n or self.force_stamp[sender] < 0 else \
            'its force is zero and its pose is no longer relayed'
        self.get_logger().error(f't = {self.t_ns / 1e9:.3f} s: {name}: {why}; absent ({what})')

    def _applied_forces(self) -> np.ndarray:
        t = self.t_ns
        if self.mode == 'lockstep':
            fresh = self.force_stamp == t
            operator_fresh = self.operator_stamp == t
        else:
            horizon = t - to_ns(self.force_timeout)
            fresh = self.force_stamp >= horizon
            operator_fresh = self.operator_stamp >= horizon
        forces = np.where(fresh[:, None], self.forces, 0.0)
        if operator_fresh:
            forces[0] += self.operator_force  # the operator acts on slave 1 only
        return forces

    def _advance(self) -> None:
        started = time.monotonic()
        self.backend.step(self._applied_forces(), self.scenario.period)
        self.k += 1
        if self.end_step is not None and self.k >= self.end_step:
            self.finished = True
        self._publish_step()
        self.step_started = time.monotonic()
        self.step_wall_time = time.monotonic() - started
        if self.finished:
            self.get_logger().info(f'finished at t = {self.t_ns / 1e9:.3f} s '
                                   f'({self.missed_steps} missed steps)')
            if self.exit_at_end:  # linger so the last step reaches every subscriber
                self.create_timer(self.linger, self._exit, clock=STEADY)

    def _exit(self) -> None:
        """Exit once every subscriber has acknowledged what was published (a lagging recorder
        would otherwise lose the last steps), waiting at most ``ack_timeout``."""
        deadline = time.monotonic() + self.ack_timeout
        publishers = [self.clock_pub, self.links_pub, self.status_pub, *self.odom_pubs,
                      *self.relay_pubs.values()]
        for pub in publishers:
            left = deadline - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(seconds=left)):
                self.get_logger().warning(f'exiting before every subscriber acknowledged '
                                          f'{pub.topic_name} (ack_timeout {self.ack_timeout:g} s)')
                break
        raise NodeExit(0, 'finished')

    # --- outputs ----------------------------------------------------------------------------
    def _relays(self, now, x: np.ndarray, lengths: np.ndarray) -> None:
        """Range-gated relays, through the injected drops and delays (decided once a step)."""
        r = self.scenario.radius
        in_range = {}
        for (i, j), length in zip(self.scenario.tree.edges, lengths):
            in_range[(i, j)] = in_range[(j, i)] = length < r
        # a slave that published and then fell silent is taken for dead: it transmits nothing
        # (one that never published is relayed, so the world can be tested on its own)
        gone = self.absent[:self.n] & (self.force_stamp >= 0)
        self.delivered = []
        for (receiver, sender), (drop, delay) in self.relay_faults.items():
            queue = self.pending_relays[(receiver, sender)]
            # out of range, or from a silent sender, nothing is delivered
            if in_range[(receiver, sender)] and not gone[sender]:
                if drop > 0.0 and self.fault_rng.random() < drop:
                    self.relays_dropped += 1
                    if delay == 0 and self.mode == 'lockstep':
                        self.delivered.append((self.relay_pubs[(receiver, sender)],
                                               self._dropped_notice(now)))
                else:
                    queue.append((self.k + delay, self._pose(now, x[sender])))
            while queue and queue[0][0] <= self.k:
                _, msg = queue.popleft()
                if in_range[(receiver, sender)]:
                    self.delivered.append((self.relay_pubs[(receiver, sender)], msg))
        for pub, msg in self.delivered:
            pub.publish(msg)

    def _publish_step(self, new_step: bool = True) -> None:
        s = self.scenario
        x, v = self.backend.positions, self.backend.velocities
        now = stamp(self.t_ns)
        if self.t_ns not in self.published_at:
            self.published_at[self.t_ns] = time.monotonic_ns()
            old = self.t_ns - 200 * self.h_ns
            self.published_at.pop(old, None)
            if self.k % 50 == 0:
                self.answered = {key for key in self.answered if key[1] > old}
        lengths = s.tree.link_lengths(x)
        if new_step:
            self._relays(now, x, lengths)
        else:  # a re-send of the current step: the same relays again
            for pub, msg in self.delivered:
                pub.publish(msg)
        for i in range(self.n):
            msg = Odometry()
            msg.header.stamp = now
            msg.header.frame_id = topics.WORLD_FRAME
            msg.child_frame_id = topics.slave_name(i + 1)
            fill_xyz(msg.pose.pose.position, x[i])
            msg.pose.pose.orientation.w = 1.0
            fill_xyz(msg.twist.twist.linear, v[i])
            self.odom_pubs[i].publish(msg)
        self.clock_pub.publish(ClockMsg(clock=now))
        self.links_pub.publish(self._links(lengths))
        if self.k % 25 == 0 and self.latencies:
            self.latency_summary = np.percentile(np.array(self.latencies), [50, 99]).tolist()
        self.status_pub.publish(_array(
            'step,sim_time,missed_steps,step_wall_time,absent_slaves,latency_median_ms,'
            'latency_p99_ms,relays_dropped',
            [self.k, self.t_ns / 1e9, self.missed_steps, self.step_wall_time,
             int(self.absent[:self.n].sum()), *self.latency_summary, self.relays_dropped]))
        if self.k % max(1, self.marker_every) == 0 or self.finished:
            self.marker_pub.publish(self._markers(now, x, lengths))
        self.last_publish = time.monotonic()

    def _dropped_notice(self, now) -> PoseStamped:
        """In place of a dropped relay: no position (NaN), only "nothing for this step"."""
        msg = self._pose(now, np.full(self.scenario.dim, np.nan))
        msg.header.frame_id = topics.DROPPED_FRAME
        return msg

    def _pose(self, now, position: np.ndarray) -> PoseStamped:
        msg = PoseStamped()
        msg.header.stamp = now
        msg.header.frame_id = topics.WORLD_FRAME
        fill_xyz(msg.pose.position, position)
        msg.pose.orientation.w = 1.0
        return msg

    def _links(self, lengths: np.ndarray) -> Float64MultiArray:
        r = self.scenario.radius
        rows = np.column_stack([lengths, r - lengths, (lengths < r).astype(float)])
        edges = ','.join(f'{i + 1}-{j + 1}' for i, j in self.scenario.tree.edges)
        msg = Float64MultiArray()
        msg.layout.dim = [
            MultiArrayDimension(label=f'links:{edges}', size=len(lengths), stride=rows.size),
            MultiArrayDimension(label='length,margin,in_range', size=3, stride=3)]
        msg.data = rows.ravel().tolist()
        return msg

    def _markers(self, now, x: np.ndarray, lengths: np.ndarray) -> MarkerArray:
        s = self.scenario
        markers = []
        for i in range(self.n):
            m = Marker()
            m.header.stamp, m.header.frame_id = now, topics.WORLD_FRAME
            m.ns, m.id, m.type, m.action = 'slaves', i, Marker.SPHERE, Marker.ADD
            fill_xyz(m.pose.position, x[i])
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = m.scale.z = 0.1
            m.color = ColorRGBA(r=1.0, g=0.8, b=0.1, a=1.0) if i == 0 else \
                ColorRGBA(r=0.2, g=0.4, b=1.0, a=1.0)
            markers.append(m)
        links = Marker()
        links.header.stamp, links.header.frame_id = now, topics.WORLD_FRAME
        links.ns, links.id, links.type, links.action = 'links', 0, Marker.LINE_LIST, Marker.ADD
        links.pose.orientation.w = 1.0
        links.scale.x = 0.02
        for (i, j), length in zip(s.tree.edges, lengths):
            colour = _margin_colour((s.radius - length) / s.radius)
            for k in (i, j):
                p = Point()
                fill_xyz(p, x[k])
                links.points.append(p)
                links.colors.append(colour)
        markers.append(links)
        return MarkerArray(markers=markers)


def _relay_faults(scenario, drop: float, delay: int, spec: str
                  ) -> dict[tuple[int, int], tuple[float, int]]:
    """(drop probability, delay steps) per directed relay (receiver, sender)."""
    def check(p: float, d: int, where: str) -> tuple[float, int]:
        if not (0.0 <= p <= 1.0) or d < 0:
            raise SwarmTeleopError(f'parameter {where}: drop must be in [0, 1] and delay >= 0, '
                                   f'got {p!r}, {d!r}')
        return p, d
    default = check(drop, delay, 'relay_drop_probability/relay_delay_steps')
    faults = {}
    for i, j in scenario.tree.edges:
        faults[(i, j)] = faults[(j, i)] = default
    for item in filter(None, (part.strip() for part in spec.split(';'))):
        try:
            link, p, d = item.split(':')
            a, b = (int(v) - 1 for v in link.split('-'))
            value = check(float(p), int(d), f'link_faults ({item!r})')
        except ValueError:
            raise SwarmTeleopError(f'parameter link_faults: {item!r} is not "i-j:drop:delay"'
                                   ) from None
        if (a, b) not in faults:
            raise SwarmTeleopError(f'parameter link_faults: {a + 1}-{b + 1} is not a tree link')
        faults[(a, b)] = faults[(b, a)] = value
    return faults


def _margin_colour(fraction: float) -> ColorRGBA:
    """Green with a wide margin, red near r, grey once out of range."""
    if fraction <= 0:
        return ColorRGBA(r=0.5, g=0.5, b=0.5, a=1.0)
    c = float(np.clip(fraction / 0.5, 0.0, 1.0))
    return ColorRGBA(r=1.0 - c, g=c, b=0.0, a=1.0)


def _array(label: str, values: list[float]) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(values), stride=len(values))]
    msg.data = [float(v) for v in values]
    return msg


def main(args: list[str] | None = None) -> int:
    return run_node(WorldSim, args)


if __name__ == '__main__':
    sys.exit(main())
