"""One slave of the swarm: its own K_i(t) update and law (13), from local data only.

Subscribes to exactly its own state, its initial-tree neighbours' relayed poses and, in
lockstep, the world's notices of relays to it that the fault injection dropped.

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
from typing import Any

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from swarm_ros_common import CONTROL_QOS, declare, load_design_param, \
    load_scenario_param, MONITOR_QOS, run_node, to_ns, wire
from swarm_ros_common.ports import slave_port
from swarm_teleop_core import smallvec, topics
from swarm_teleop_core.controllers import CONTROLLERS, slave_controller
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.neighbours import HELD, HISTORY, LOST, NeighbourTracker
from swarm_teleop_interfaces.msg import ControllerState, RelayDropped

STEADY = Clock(clock_type=ClockType.STEADY_TIME)


def _slave_id_from_argv(argv: list[str]) -> int | None:
    """Peek at ``-p slave_id:=K`` so the node can be named slave_K before it exists."""
    for arg in argv:
        if arg.startswith('slave_id:='):
            value = arg.split(':=', 1)[1]
            return int(value) if value.isdigit() else None
    return None


class LockstepSchedule:
    """Compute as soon as a step's own state and expected relays are in; a watchdog catches
    relays that never come. Only a relay of this very step is fresh."""

    def __init__(self, slave: 'SwarmSlave') -> None:
        self.slave = slave
        self.fresh_age = 0
        # the watchdog only catches relays that never come, so it wakes rarely (idle wake-ups
        # of many processes would eat the two cores)
        slave.create_timer(max(0.02, slave.lockstep_wait / 10), self._watchdog, clock=STEADY)

    def on_input(self) -> None:
        self.slave.try_compute()

    def on_resent(self) -> None:
        # the world re-sends a step only while it waits for forces: relays of this step that
        # have not come by now are lost (a silent neighbour); do not wait
        if self.slave.last_computed >= 0:
            self.slave.compute(*self.slave.pending[-1])

    def _watchdog(self) -> None:
        slave = self.slave
        if slave.pending and time.monotonic() - slave.pending_since > slave.lockstep_wait:
            slave.compute(*slave.pending[-1])


class RealtimeSchedule:
    """Event-driven: compute as soon as a new own state is in and the relays of that step from
    every neighbour that was fresh have come (as a sensor callback would), or ``relay_wait``
    wall seconds after the state, with the newest relays there are. A relay is fresh while at
    most ``stale_after`` old."""

    def __init__(self, slave: 'SwarmSlave') -> None:
        self.slave = slave
        self.fresh_age = to_ns(slave.stale_after)
        self.waiting = False
        self.timer = slave.create_timer(max(1e-4, slave.relay_wait), self._waited,
                                        clock=STEADY)
        self.timer.cancel()

    def on_input(self) -> None:
        slave = self.slave
        if not slave.pending:
            return
        t, x, v = slave.pending[-1]
        if slave.neighbours.ready(t, slave.last_computed):
            self.timer.cancel()
            self.waiting = False
            slave.compute(t, x, v)
        elif not self.waiting:
            self.waiting = True
            self.timer.reset()

    def on_resent(self) -> None:
        pass

    def _waited(self) -> None:
        self.timer.cancel()
        self.waiting = False
        if self.slave.pending:
            self.slave.compute(*self.slave.pending[-1])


SCHEDULES = {'lockstep': LockstepSchedule, 'realtime': RealtimeSchedule}


class SwarmSlave(Node):
    """Slave ``slave_id`` (1-based)."""

    def __init__(self, name: str = 'slave', **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.slave_id = declare(self, 'slave_id', 0, 'This slave\'s id, 1-based (1: informed)')
        self.scenario = s = load_scenario_param(self)
        if not 1 <= self.slave_id <= s.n_slaves:
            raise SwarmTeleopError(f'parameter slave_id: must be in 1..{s.n_slaves} for '
                                   f'{s.source}, got {self.slave_id}')
        self.design = load_design_param(self, s)
        controller = declare(self, 'controller', 'tree_connectivity',
                             'Law: ' + ' | '.join(CONTROLLERS))
        mode = declare(self, 'clock_mode', 'lockstep',
                       'lockstep: wait for every relay of a step; realtime: compute on '
                       'each new own state')
        self.lockstep_wait = declare(self, 'lockstep_wait', 1.0,
                                     'lockstep: wall seconds to wait for the relays of a step')
        self.stale_after = declare(self, 'stale_after', 2.0 * s.period,
                                   'realtime: sim seconds after which a relay is not fresh')
        self.relay_wait = declare(self, 'relay_wait', 0.25 * s.period,
                                  'realtime: wall seconds to wait, after a new own state, for '
                                  'the relays of its step before computing without them')
        self.monitor_every = declare(self, 'monitor_every', 1,
                                     'Publish the controller state every this many steps '
                                     '(the force: every step)')
        # before its first step, wait (at most startup_wait) until its outputs are matched, so
        # that nothing it publishes is lost to a subscriber still being matched (a recorder)
        self.min_subscribers = (
            declare(self, 'min_force_subscribers', 0,
                    'Matched subscribers of cmd_force to wait for before the first step'),
            declare(self, 'min_state_subscribers', 0,
                    'Matched subscribers of controller_state to wait for before the first '
                    'step'))
        self.startup_wait = declare(self, 'startup_wait', 1.0,
                                    'Wall seconds from the first own state to wait for those '
                                    'subscribers at most')
        self.hold_time = declare(self, 'hold_time', 0.5,
                                 'Sim seconds a silent neighbour\'s last position is held '
                                 'before its link is treated as lost')
        if controller not in CONTROLLERS:
            raise SwarmTeleopError(f'parameter controller: must be one of '
                                   f'{", ".join(CONTROLLERS)}, got {controller!r}')
        if self.monitor_every < 1:
            raise SwarmTeleopError(f'parameter monitor_every: must be >= 1, got '
                                   f'{self.monitor_every}')
        if mode not in topics.CLOCK_MODES:
            raise SwarmTeleopError(f'parameter clock_mode: must be lockstep or realtime, '
                                   f'got {mode!r}')
        i = self.slave_id - 1
        self.law = slave_controller(controller, self.design, s.tree, s.positions, i)
        self.neighbours = NeighbourTracker(list(s.tree.neighbours[i]), s.dim)
        self.dim = s.dim
        # own states not answered yet, oldest first: a step is computed once its relays are
        # all here, whatever order the topics' messages are taken in (a joining slave's
        # queues start at different steps)
        self.pending: deque[tuple[int, np.ndarray, np.ndarray]] = deque(maxlen=HISTORY)
        self.last_computed = -1
        self.computed = 0
        self.last_command: bytes | None = None
        self.pending_since = 0.0

        # the model adapts the node: point masses Odometry/PoseStamped/WrenchStamped, arms
        # sensor_msgs/JointState (swarm_ros_common.ports)
        self.port = slave_port(s, self.slave_id)
        self.neighbour_ports = {j: slave_port(s, j + 1) for j in s.tree.neighbours[i]}
        self.force_pub = self.create_publisher(self.port.command_type, self.port.command_topic,
                                               CONTROL_QOS)
        self.state_pub = self.create_publisher(ControllerState,
                                               topics.controller_state(self.slave_id),
                                               MONITOR_QOS)
        # the control loop reads and writes CDR bytes (swarm_ros_common.wire)
        self.frame = topics.slave_name(self.slave_id)
        self.force_wire = self.port.command_template()
        self.neighbour_ids = [j + 1 for j in self.neighbours.neighbours]
        self.state_wire = wire.controller_state_template(self.slave_id, self.neighbour_ids,
                                                         self.scenario.dim, self.frame)
        self.create_subscription(self.port.state_type, self.port.state_topic, self._on_own_state,
                                 CONTROL_QOS, raw=True)
        for j in self.neighbours.neighbours:
            port = self.neighbour_ports[j]
            self.create_subscription(port.relay_type, port.relay_topic(self.slave_id),
                                     lambda data, j=j: self._on_relay(j, data), CONTROL_QOS,
                                     raw=True)
        if mode == 'lockstep':  # the world's notices of relays its fault injection dropped
            self.create_subscription(RelayDropped, topics.relay_drops(self.slave_id),
                                     self._on_relay_dropped, CONTROL_QOS, raw=True)
        self.schedule = SCHEDULES[mode](self)
        self.gated = max(self.min_subscribers) > 0
        if self.gated:
            self.gate_timer = self.create_timer(0.02, self._open_gate, clock=STEADY)
        nb = ', '.join(topics.slave_name(j + 1) for j in self.neighbours.neighbours)
        self.get_logger().info(f'{topics.slave_name(self.slave_id)}: {controller} law, '
                               f'neighbours {nb}, K_i(0) = {self.design.K0[i]:.4g}')

    # --- inputs -----------------------------------------------------------------------------
    def _on_own_state(self, data: bytes) -> None:
        try:
            t, child, x, v = self.port.read_state(data)
        except wire.WireError as exc:
            self.get_logger().warning(f'malformed own state ignored ({exc})',
                                      throttle_duration_sec=5.0)
            return
        if child != self.frame:
            self.get_logger().warning(f'own state with child_frame_id {child!r} '
                                      'ignored', throttle_duration_sec=5.0)
            return
        x, v = x[:self.dim], v[:self.dim]
        if not smallvec.finite(x, v):
            self.get_logger().warning('non-finite own state ignored', throttle_duration_sec=5.0)
            return
        if t <= self.last_computed:
            if t == self.last_computed and self.last_command is not None:
                self.force_pub.publish(self.last_command)  # the world re-sent this step
            return
        if self.pending and t <= self.pending[-1][0]:
            if t == self.pending[-1][0]:
                self.schedule.on_resent()
            return
        if not self.pending:  # the wait runs from the oldest state not answered
            self.pending_since = time.monotonic()
        self.pending.append((t, x, v))
        self.schedule.on_input()

    def _on_relay(self, j: int, data: bytes) -> None:
        try:
            t, _frame, position = self.neighbour_ports[j].read_relay(data)
        except wire.WireError:
            return
        if self.neighbours.on_relay(j, t, position[:self.dim]):
            self.schedule.on_input()

    def _on_relay_dropped(self, data: bytes) -> None:
        """Lockstep: the step's relay from a neighbour was dropped; do not wait for it."""
        try:
            t, sender, receiver = wire.read_relay_dropped(data)
        except wire.WireError:
            return
        j = sender - 1
        if receiver == self.slave_id and j in self.neighbour_ports:
            self.neighbours.on_dropped(j, t)
            self.schedule.on_input()

    # --- computing --------------------------------------------------------------------------
    def try_compute(self) -> None:
        """Compute the newest pending step whose expected relays have all come."""
        for t, x, v in reversed(self.pending):
            if self.neighbours.ready(t, self.last_computed):
                self.compute(t, x, v)
                return

    def _open_gate(self) -> None:
        """Start computing once the outputs are matched (or after ``startup_wait``)."""
        matched = (self.force_pub.get_subscription_count(),
                   self.state_pub.get_subscription_count())
        short = matched[0] < self.min_subscribers[0] or matched[1] < self.min_subscribers[1]
        # the wait is counted from the first state, which comes once the world has started
        waited = time.monotonic() - self.pending_since if self.pending else 0.0
        if short and (not self.pending or waited < self.startup_wait):
            return
        if short:
            self.get_logger().warning(f'starting with {matched} matched subscribers of '
                                      f'(force, state) instead of {self.min_subscribers} '
                                      f'after {waited:.1f} s')
        self.gated = False
        self.gate_timer.cancel()  # not destroyed inside its own callback (EventsExecutor)
        self.schedule.on_input()

    def compute(self, t: int, x: np.ndarray, v: np.ndarray) -> None:
        if self.gated:
            return  # the pending state is computed when the gate opens
        while self.pending and self.pending[0][0] <= t:
            self.pending.popleft()
        self.neighbours.take(t)
        for j, status in self.neighbours.update(t, self.schedule.fresh_age,
                                                to_ns(self.hold_time), x,
                                                self.scenario.radius):
            self._log_transition(j, status, t)
        command = self.law(x, v, self.neighbours.usable())
        data = self.force_wire.fill(t, command.force)
        self.force_pub.publish(data)
        self.last_command, self.last_computed = data, t
        self.computed += 1
        if (self.computed - 1) % self.monitor_every:
            return
        links = self.neighbours.report(x)
        self.state_pub.publish(self.state_wire.fill(
            t, command.K, smallvec.norm(command.s), smallvec.norm(command.theta),
            command.force, [length for length, _ in links], [status for _, status in links]))

    def _log_transition(self, j: int, status: int, t: int) -> None:
        name = topics.slave_name(j + 1)
        last = self.neighbours.links[j].stamp / 1e9
        if status == HELD:
            self.get_logger().warning(f't = {t / 1e9:.3f} s: no data from {name} since '
                                      f't = {last:.3f} s; holding its last position for '
                                      f'{self.hold_time:g} s')
        elif status == LOST and t - self.neighbours.links[j].stamp <= to_ns(self.hold_time):
            self.get_logger().error(f't = {t / 1e9:.3f} s: link to {name} lost (its last '
                                    f'position, from t = {last:.3f} s, is r or more away)')
        elif status == LOST:
            self.get_logger().error(f't = {t / 1e9:.3f} s: link to {name} lost (no data for '
                                    f'more than {self.hold_time:g} s)')
        else:
            self.get_logger().info(f't = {t / 1e9:.3f} s: {name} is back')


def main(args: list[str] | None = None) -> int:
    slave_id = _slave_id_from_argv(sys.argv if args is None else args)
    name = topics.slave_name(slave_id) if slave_id else 'slave'
    return run_node(lambda: SwarmSlave(name), args)


if __name__ == '__main__':
    sys.exit(main())
