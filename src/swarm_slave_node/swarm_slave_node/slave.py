"""One slave of the swarm: its own K_i(t) update and law (13), from local data only.

Subscribes to exactly its own state and its initial-tree neighbours' relayed poses.

Neighbour data: a neighbour is *fresh* while its relay is current (lockstep: stamped with this
step; realtime: at most ``stale_after`` sim seconds old). Once it stops arriving (out of range
or lost) the slave logs it once, reports it in its controller state and *holds* the last
position for ``hold_time`` sim seconds; after that the link is *lost* and the neighbour is
left out of theta_i and K_i until its data comes back.
"""

from __future__ import annotations

from collections import deque
import sys
import time

from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from swarm_ros_common import CONTROL_QOS, declare, fill_xyz, load_design_param, \
    load_scenario_param, MONITOR_QOS, run_node, stamp, stamp_ns, to_ns, vector
from swarm_teleop_core import topics
from swarm_teleop_core.controllers import CONTROLLERS, slave_controller
from swarm_teleop_core.errors import SwarmTeleopError

FRESH, HELD, LOST = topics.NEIGHBOUR_FRESH, topics.NEIGHBOUR_HELD, topics.NEIGHBOUR_LOST
STATUS_NAMES = {FRESH: 'fresh', HELD: 'held', LOST: 'lost'}
STEADY = Clock(clock_type=ClockType.STEADY_TIME)
HISTORY = 64  # steps of own states and relays kept to match them by stamp


def _slave_id_from_argv(argv: list[str]) -> int | None:
    """Peek at ``-p slave_id:=K`` so the node can be named slave_K before it exists."""
    for arg in argv:
        if arg.startswith('slave_id:='):
            value = arg.split(':=', 1)[1]
            return int(value) if value.isdigit() else None
    return None


class SwarmSlave(Node):
    """Slave ``slave_id`` (1-based)."""

    def __init__(self, name: str = 'slave') -> None:
        super().__init__(name)
        self.slave_id = declare(self, 'slave_id', 0, 'This slave\'s id, 1-based (1: informed)')
        self.scenario = s = load_scenario_param(self)
        if not 1 <= self.slave_id <= s.n_slaves:
            raise SwarmTeleopError(f'parameter slave_id: must be in 1..{s.n_slaves} for '
                                   f'{s.source}, got {self.slave_id}')
        self.design = load_design_param(self, s)
        controller = declare(self, 'controller', 'tree_connectivity',
                             'Law: ' + ' | '.join(CONTROLLERS))
        self.mode = declare(self, 'clock_mode', 'lockstep',
                            'lockstep: compute on each new own state; realtime: own timer')
        self.lockstep_wait = declare(self, 'lockstep_wait', 1.0,
                                     'lockstep: wall seconds to wait for the relays of a step')
        self.stale_after = declare(self, 'stale_after', 2.0 * s.period,
                                   'realtime: sim seconds after which a relay is not fresh')
        self.hold_time = declare(self, 'hold_time', 0.5,
                                 'Sim seconds a silent neighbour\'s last position is held '
                                 'before its link is treated as lost')
        if controller not in CONTROLLERS:
            raise SwarmTeleopError(f'parameter controller: must be one of '
                                   f'{", ".join(CONTROLLERS)}, got {controller!r}')
        if self.mode not in ('lockstep', 'realtime'):
            raise SwarmTeleopError(f'parameter clock_mode: must be lockstep or realtime, '
                                   f'got {self.mode!r}')
        i = self.slave_id - 1
        self.index = i
        self.law = slave_controller(controller, self.design, s.tree, s.positions, i)
        self.neighbours = list(s.tree.neighbours[i])
        self.h_ns = to_ns(s.period)
        self.dim = s.dim
        # own states not answered yet, and the recent relays of each neighbour, oldest first:
        # a step is computed once its relays are all here, whatever order the topics'
        # messages are taken in (a joining slave's queues start at different steps)
        self.pending: deque[tuple[int, np.ndarray, np.ndarray]] = deque(maxlen=HISTORY)
        self.nb_history = {j: deque(maxlen=HISTORY) for j in self.neighbours}
        self.nb_dropped = {j: -1 for j in self.neighbours}  # newest step announced as dropped
        # the neighbour data the last computed step used
        self.nb_stamp = {j: -1 for j in self.neighbours}
        self.nb_position = {j: np.full(s.dim, np.nan) for j in self.neighbours}
        self.nb_status = {j: FRESH for j in self.neighbours}
        self.last_computed = -1
        self.last_command: WrenchStamped | None = None
        self.pending_since = 0.0

        self.force_pub = self.create_publisher(WrenchStamped, topics.cmd_force(self.slave_id),
                                               CONTROL_QOS)
        self.state_pub = self.create_publisher(Float64MultiArray,
                                               topics.controller_state(self.slave_id),
                                               MONITOR_QOS)
        self.create_subscription(Odometry, topics.odom(self.slave_id), self._on_own_state,
                                 CONTROL_QOS)
        for j in self.neighbours:
            self.create_subscription(PoseStamped, topics.relay(self.slave_id, j + 1),
                                     lambda msg, j=j: self._on_relay(j, msg), CONTROL_QOS)
        if self.mode == 'lockstep':
            # computing is event-driven; the watchdog only catches relays that never come, so
            # it wakes rarely (idle wake-ups of many processes would eat the two cores)
            self.create_timer(max(0.02, self.lockstep_wait / 10), self._lockstep_watchdog,
                              clock=STEADY)
        else:
            self.create_timer(s.period, self._realtime_tick, clock=STEADY)
        nb = ', '.join(topics.slave_name(j + 1) for j in self.neighbours)
        self.get_logger().info(f'{topics.slave_name(self.slave_id)}: {controller} law, '
                               f'neighbours {nb}, K_i(0) = {self.design.K0[i]:.4g}')

    # --- inputs -----------------------------------------------------------------------------
    def _on_own_state(self, msg: Odometry) -> None:
        if msg.child_frame_id != topics.slave_name(self.slave_id):
            self.get_logger().warning(f'own state with child_frame_id {msg.child_frame_id!r} '
                                      'ignored', throttle_duration_sec=5.0)
            return
        x = vector(msg.pose.pose.position, self.dim)
        v = vector(msg.twist.twist.linear, self.dim)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
            self.get_logger().warning('non-finite own state ignored', throttle_duration_sec=5.0)
            return
        t = stamp_ns(msg.header.stamp)
        if t <= self.last_computed:
            if t == self.last_computed and self.last_command is not None:
                self.force_pub.publish(self.last_command)  # the world re-sent this step
            return
        if self.pending and t <= self.pending[-1][0]:
            if t == self.pending[-1][0] and self.mode == 'lockstep' and self.last_computed >= 0:
                # the world re-sends a step only while it waits for forces: relays of this
                # step that have not come by now are lost (a silent neighbour); do not wait
                self._compute(*self.pending[-1])
            return
        if not self.pending:  # the wait runs from the oldest state not answered
            self.pending_since = time.monotonic()
        self.pending.append((t, x, v))
        if self.mode == 'lockstep':
            self._try_compute()

    def _on_relay(self, j: int, msg: PoseStamped) -> None:
        t = stamp_ns(msg.header.stamp)
        if msg.header.frame_id == topics.DROPPED_FRAME:  # lockstep: this step's relay is lost
            self.nb_dropped[j] = max(self.nb_dropped[j], t)
            if self.mode == 'lockstep':
                self._try_compute()
            return
        position = vector(msg.pose.position, self.dim)
        history = self.nb_history[j]
        if not np.all(np.isfinite(position)) or (history and t <= history[-1][0]):
            return
        history.append((t, position))
        if self.mode == 'lockstep':
            self._try_compute()

    # --- computing --------------------------------------------------------------------------
    def _expected(self, t: int) -> list[int]:
        """Neighbours whose relay for step t should come: those whose link delivered at the
        last step (a fresh relay, or a dropped notice), and all of them for this process's
        first step (at t = 0, or when (re)joining a running swarm), so a restarted slave's
        first force uses the same data as the law would."""
        if self.last_computed < 0:
            return list(self.neighbours)
        return [j for j in self.neighbours if self.nb_status[j] == FRESH
                or self.nb_dropped[j] == self.last_computed]

    def _relay_for(self, j: int, t: int) -> tuple[int, np.ndarray] | None:
        """Neighbour j's newest relay (stamp, position) stamped at or before t."""
        for stamp_j, position in reversed(self.nb_history[j]):  # newest first
            if stamp_j <= t:
                return stamp_j, position
        return None

    def _has_relay(self, j: int, t: int) -> bool:
        """Whether step t's relay from j is here, or was announced as dropped."""
        relay = self._relay_for(j, t)
        return self.nb_dropped[j] == t or (relay is not None and relay[0] == t)

    def _try_compute(self) -> None:
        """Compute the newest pending step whose expected relays have all come."""
        for t, x, v in reversed(self.pending):
            if all(self._has_relay(j, t) for j in self._expected(t)):
                self._compute(t, x, v)
                return

    def _lockstep_watchdog(self) -> None:
        if self.pending and time.monotonic() - self.pending_since > self.lockstep_wait:
            self._compute(*self.pending[-1])

    def _realtime_tick(self) -> None:
        if self.pending:  # only on new data
            self._compute(*self.pending[-1])

    def _update_status(self, t: int) -> None:
        fresh_age = 0 if self.mode == 'lockstep' else to_ns(self.stale_after)
        for j in self.neighbours:
            age = t - self.nb_stamp[j] if self.nb_stamp[j] >= 0 else None
            if age is not None and age <= fresh_age:
                status = FRESH
            elif age is not None and age <= to_ns(self.hold_time):
                status = HELD
            else:
                status = LOST
            if status != self.nb_status[j]:
                self._log_transition(j, status, t)
                self.nb_status[j] = status

    def _log_transition(self, j: int, status: int, t: int) -> None:
        name = topics.slave_name(j + 1)
        last = self.nb_stamp[j] / 1e9
        if status == HELD:
            self.get_logger().warning(f't = {t / 1e9:.3f} s: no data from {name} since '
                                      f't = {last:.3f} s; holding its last position for '
                                      f'{self.hold_time:g} s')
        elif status == LOST:
            self.get_logger().error(f't = {t / 1e9:.3f} s: link to {name} lost (no data for '
                                    f'more than {self.hold_time:g} s)')
        else:
            self.get_logger().info(f't = {t / 1e9:.3f} s: {name} is back')

    def _take_neighbour_data(self, t: int) -> None:
        """For step t, each neighbour's newest relay stamped at or before t."""
        for j in self.neighbours:
            relay = self._relay_for(j, t)
            if relay is not None:
                self.nb_stamp[j], self.nb_position[j] = relay

    def _compute(self, t: int, x: np.ndarray, v: np.ndarray) -> None:
        while self.pending and self.pending[0][0] <= t:
            self.pending.popleft()
        self._take_neighbour_data(t)
        self._update_status(t)
        usable = [j for j in self.neighbours if self.nb_status[j] != LOST]
        neighbour_positions = np.array([self.nb_position[j] for j in usable]).reshape(-1, self.dim)
        command = self.law(x, v, neighbour_positions)
        msg = WrenchStamped()
        msg.header.stamp = stamp(t)
        msg.header.frame_id = topics.slave_name(self.slave_id)
        fill_xyz(msg.wrench.force, command.force)
        self.force_pub.publish(msg)
        self.last_command, self.last_computed = msg, t
        self._publish_state(t, x, command)

    def _publish_state(self, t: int, x: np.ndarray, command) -> None:
        head = [t / 1e9, command.K, float(np.linalg.norm(command.s)),
                float(np.linalg.norm(command.theta)), *command.force.tolist()]
        tail = []
        for j in self.neighbours:
            length = float(np.linalg.norm(x - self.nb_position[j])) \
                if self.nb_status[j] != LOST else float('nan')
            tail += [length, float(self.nb_status[j])]
        axes = 'xyz'[:self.dim]
        msg = Float64MultiArray()
        msg.layout.dim = [
            MultiArrayDimension(label='t,K,s_norm,theta_norm,' + ','.join(f'u_{a}' for a in axes),
                                size=len(head), stride=len(head) + len(tail)),
            MultiArrayDimension(
                label='neighbours:' + ','.join(str(j + 1) for j in self.neighbours)
                      + ';length,status(0 fresh 1 held 2 lost)',
                size=len(self.neighbours), stride=2)]
        msg.data = head + tail
        self.state_pub.publish(msg)


def main(args: list[str] | None = None) -> int:
    slave_id = _slave_id_from_argv(sys.argv if args is None else args)
    name = topics.slave_name(slave_id) if slave_id else 'slave'
    return run_node(lambda: SwarmSlave(name), args)


if __name__ == '__main__':
    sys.exit(main())
