"""safety_watchdog: the swarm's one e-stop, raised by watchdog rules, cleared only on request.

Reads every slave's state and command topic (raw: only stamps and finiteness), the tree's
link table (``world/links``), the runner's dead-slave notices (``world/dead_slaves``) and,
from robot bridges, each robot's tracking error; the rules are ``swarm_teleop_core.safety``.

- ``safety/estop`` (std_msgs/Bool, reliable, transient local: a late subscriber gets the
  current state at once, as twist_mux's locks): true from the first trip until a resume;
- ``safety/status`` (swarm_teleop_interfaces/SafetyStatus): why, since when, which slaves,
  and the operator-force scale from the link margins; the same on ``diagnostics``;
- services ``safety/stop`` and ``safety/resume`` (std_srvs/Trigger): resume is granted only
  when every pose is fresh and every rule holds again;
- ``safety/trip`` (diagnostic_msgs/DiagnosticStatus, ERROR) in: a stop a node raised on what
  it saw first (a robot bridge whose robot missed its motion-capture frames), latched here
  with its rule and robots like a trip of its own.

A ``false`` that another node publishes on ``safety/estop`` clears nothing: the watchdog's
state changes only by its services, and it publishes ``true`` again at once; consumers
(``swarm_ros_common.safety.EstopListener``) end a stop only on a resume the watchdog reports
in ``safety/status``.
"""

from __future__ import annotations

import math
import re
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile
from std_msgs.msg import Bool, Empty, Float64, String, UInt32MultiArray
from std_srvs.srv import Trigger
from swarm_ros_common import CONTROL_QOS, declare, LATCHED_QOS, load_scenario_param, \
    MONITOR_QOS, run_node, stamp, wire
from swarm_ros_common.ports import slave_ports
from swarm_ros_common.qos import SENSOR_QOS
from swarm_teleop_core import topics
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.safety import SafetyLimits, SafetyMonitor, Trip
from swarm_teleop_interfaces.msg import SafetyStatus, TreeLinks

TIME_BASES = ('stamp', 'wall')
# rules another node may report on safety/trip (anything else is latched as 'reported')
REPORTED_RULES = ('pose_stale', 'pose_non_finite', 'tracking')
LOSS_RULES = ('pose_stale', 'pose_non_finite')  # a resume waits for a new state of each
# The status as a latched topic, but with a history of 10 on the writer's side: with 1, a
# stop and its resume a moment later left a slow reader (the recorder on a loaded machine)
# only the resumed status, and the stop's rule and reason were missing from metrics.json.
# Compatible with every depth-1 latched reader (depth is not matched). The e-stop itself
# keeps its latest value only (LATCHED_QOS): a node that matched after a stop and its resume
# was replayed the stale `true` after the resumed status (a CI run) and stopped for good, as
# a `true` must stop and only a newer resume clears it.
EVENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=LATCHED_QOS.reliability, durability=LATCHED_QOS.durability)
STEADY = Clock(clock_type=ClockType.STEADY_TIME)


class SafetyWatchdog(Node):
    """Feeds the safety monitor from the swarm's topics and publishes its e-stop."""

    def __init__(self) -> None:
        super().__init__('safety_watchdog')
        s = self.scenario = load_scenario_param(self)
        defaults = SafetyLimits()
        self.time_base = declare(self, 'time_base', 'stamp',
                                 'stamp: the rules count the states\' own stamps (a simulated '
                                 'plant: sim time) | wall: receipt on the wall clock (robots)')
        limits = SafetyLimits(
            pose_timeout=declare(self, 'pose_timeout', defaults.pose_timeout,
                                 'Seconds without a fresh state of a slave before e-stop'),
            pose_frames=declare(self, 'pose_frames', defaults.pose_frames,
                                'And distinct newer states of the other slaves received '
                                'meanwhile (a stall that delays all alike is no fault)'),
            pose_startup=declare(self, 'pose_startup', defaults.pose_startup,
                                 'Seconds after the first pose that the other slaves\' first '
                                 'poses may take, and within which no pose is stale by its '
                                 'age (streams still being matched)'),
            margin_warn=declare(self, 'margin_warn', defaults.margin_warn,
                                'Fraction of r: a link margin below it scales the operator '
                                'force down (to 0 at margin_stop)'),
            margin_stop=declare(self, 'margin_stop', defaults.margin_stop,
                                'Fraction of r: a link margin below it raises the e-stop'),
            command_timeout=declare(self, 'command_timeout', defaults.command_timeout,
                                    'Seconds without a command from a slave before e-stop'),
            plant_timeout=declare(self, 'plant_timeout', defaults.plant_timeout,
                                  'Wall seconds without any state or link table before '
                                  'e-stop (a dead world or network)'),
            tracking_error=declare(self, 'tracking_error', 1.0e9,
                                   'Metres a robot may be from its reference (robot bridges '
                                   'report it; the design\'s e_max)'),
            stop_on_slave_death=declare(self, 'stop_on_slave_death', True,
                                        'A slave whose process ended raises the e-stop '
                                        '(false: the swarm goes on without it)'))
        self.end_time = declare(self, 'duration', float(s.duration),
                                'Sim time at which the plant stops stepping (<= 0: never); '
                                'its silence after it is the end of the run, not a fault '
                                '(time_base stamp only)')
        self.duration_from_start = declare(
            self, 'duration_from_start', False,
            'Count duration from the start signal (/world/start: the newest state stamp '
            "then), not from t = 0: a plant's run clock counts from the nodes' start (the "
            'runner sets it on robots); until the signal the run has not ended')
        self.start_time: float | None = None if self.duration_from_start else 0.0
        self.start_pending = False  # the start signal came before any state
        self.check_period = declare(self, 'check_period', 0.01,
                                    'Wall seconds between rule checks')
        self.status_period = declare(self, 'status_period', 1.0,
                                     'Wall seconds between status reports besides changes')
        self.silent_until_inputs = declare(
            self, 'silent_until_inputs', False,
            'No status until every slave\'s pose and a link table came (a stop is still '
            'reported at once): bridges that wait for the watchdog hold their robots until '
            'every rule judges real data (the runner sets it on robots)')
        if self.time_base not in TIME_BASES:
            raise SwarmTeleopError(f'parameter time_base: must be one of '
                                   f'{", ".join(TIME_BASES)}, got {self.time_base!r}')
        problems = limits.check()
        if problems:
            raise SwarmTeleopError('parameter ' + '; '.join(problems))
        if not self.check_period > 0 or not self.status_period > 0:
            raise SwarmTeleopError('parameters check_period and status_period: must be '
                                   'positive')
        self.monitor = SafetyMonitor(s.n_slaves, tuple(s.tree.edges), s.radius, limits)
        self.now = 0.0  # the rules' time [s]: the newest state stamp, or the wall clock
        self.trip_wall = math.nan
        self.resumes = 0
        self.smallest_margin = math.nan

        self.estop_pub = self.create_publisher(Bool, topics.SAFETY_ESTOP, LATCHED_QOS)
        self.status_pub = self.create_publisher(SafetyStatus, topics.SAFETY_STATUS, EVENT_QOS)
        self.scale_pub = self.create_publisher(Float64, topics.SAFETY_OPERATOR_SCALE,
                                               LATCHED_QOS)
        self.scale = math.nan  # the last one published
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                     MONITOR_QOS)
        self.ports = slave_ports(s)
        # states and commands best effort: the watchdog judges freshness, and a reliable
        # reader holds every later sample back while a lost one is repaired (one slave's
        # states then arrive late in a burst, as seen at start-up on a loaded machine)
        for i, port in enumerate(self.ports):
            self.create_subscription(port.state_type, port.state_topic, self._state(i),
                                     SENSOR_QOS, raw=True)
            self.create_subscription(port.command_type, port.command_topic, self._command(i),
                                     SENSOR_QOS, raw=True)
            self.create_subscription(Float64, topics.tracking_error(i + 1), self._tracking(i),
                                     CONTROL_QOS)
        self.create_subscription(TreeLinks, topics.WORLD_LINKS, self._on_links, MONITOR_QOS)
        self.create_subscription(UInt32MultiArray, topics.WORLD_DEAD_SLAVES, self._on_deaths,
                                 LATCHED_QOS)
        self.create_subscription(String, topics.WORLD_DEAD_PROCESSES, self._on_dead_processes,
                                 LATCHED_QOS)
        self.create_subscription(Bool, topics.SAFETY_ESTOP, self._on_estop, LATCHED_QOS)
        self.create_subscription(DiagnosticStatus, topics.SAFETY_TRIP, self._on_trip,
                                 CONTROL_QOS)
        if self.duration_from_start:
            self.create_subscription(Empty, topics.WORLD_START, self._on_start, LATCHED_QOS)
        self.create_service(Trigger, topics.SAFETY_STOP, self._on_stop)
        self.create_service(Trigger, topics.SAFETY_RESUME, self._on_resume)
        self.create_timer(self.check_period, self._check, clock=STEADY)
        self.create_timer(self.status_period, self._publish_status, clock=STEADY)
        self.speaking = not self.silent_until_inputs  # the status goes out
        self._publish_estop()
        self._publish_status()
        self.get_logger().info(
            f'watching {s.n_slaves} slaves and {len(s.tree.edges)} links on the '
            f'{self.time_base} time base: pose {limits.pose_timeout:g} s and '
            f'{limits.pose_frames} frames, command '
            f'{limits.command_timeout:g} s, plant {limits.plant_timeout:g} s, margins '
            f'warn {limits.margin_warn:g} r / stop {limits.margin_stop:g} r')

    # --- inputs --------------------------------------------------------------------------------
    def _time(self, stamp_ns: int) -> float:
        if self.time_base == 'wall':
            return time.monotonic()
        t = stamp_ns / 1e9
        self.now = max(self.now, t)
        return t

    def _state(self, i: int):
        port = self.ports[i]

        def on_state(data: bytes) -> None:
            try:
                t_ns, _, x, v = port.read_state(data)
            except (ValueError, IndexError):
                x, v, t_ns = np.array([math.nan]), np.array([math.nan]), wire.read_stamp(data)
            self.monitor.pose(i, self._time(t_ns), np.concatenate([x, v]))
            self.monitor.plant_alive(time.monotonic())
            if self.start_pending:
                self._start_at(self.now)
        return on_state

    def _command(self, i: int):
        def on_command(data: bytes) -> None:
            self.monitor.command(i, self._time(wire.read_stamp(data)))
        return on_command

    def _tracking(self, i: int):
        def on_tracking(msg: Float64) -> None:
            self.monitor.tracking_error(i, float(msg.data))
        return on_tracking

    def _on_links(self, msg: TreeLinks) -> None:
        margins = np.asarray(msg.margin, dtype=float)
        if len(margins) == len(self.monitor.edges):
            self.monitor.links(margins, self.now)
            self.smallest_margin = float(margins.min()) if margins.size else math.nan
        self.monitor.plant_alive(time.monotonic())

    def _on_deaths(self, msg: UInt32MultiArray) -> None:
        for slave_id in msg.data:
            if 1 <= slave_id <= self.scenario.n_slaves:
                self.monitor.process_ended(int(slave_id) - 1)

    def _on_dead_processes(self, msg: String) -> None:
        for name in filter(None, (n.strip() for n in msg.data.split(','))):
            self.monitor.process_died(name)
        self._check()  # at once: the runner ends the run right after

    def _on_estop(self, msg: Bool) -> None:
        if self.monitor.stopped and not msg.data:
            self.get_logger().error(f'a false on {topics.SAFETY_ESTOP} while stopped was not '
                                    f'sent by this watchdog: ignored; only '
                                    f'{topics.SAFETY_RESUME} resumes', throttle_duration_sec=5.0)
            self._publish_estop()

    def _on_trip(self, msg: DiagnosticStatus) -> None:
        """A stop a node raised on what it saw first (a robot bridge: its robot's frames
        lost), latched as this watchdog's own; the wall time of the trip is the sender's."""
        if msg.level != DiagnosticStatus.ERROR:
            return
        values = {kv.key: kv.value for kv in msg.values}
        rule = values.get('rule', '')
        slaves = tuple(int(w) for w in values.get('slaves', '').replace(',', ' ').split()
                       if re.fullmatch(r'[0-9]{1,6}', w) and
                       1 <= int(w) <= self.scenario.n_slaves)
        wall, last_state = (_number(values.get(key)) for key in ('wall', 'last_state'))
        # on the stamp time base a resume waits for a state newer than the last before the
        # loss; on the wall clock (receipt times) for any state after the report
        since = last_state if self.time_base == 'stamp' and math.isfinite(last_state) else \
            self._rule_time() if self.time_base == 'wall' else -math.inf
        trip = self.monitor.report(Trip(rule if rule in REPORTED_RULES else 'reported',
                                        slaves, f'{msg.name}: {msg.message}',
                                        self._rule_time()),
                                   {k: since for k in slaves} if rule in LOSS_RULES else None)
        if trip is not None:
            self._tripped(trip, wall if math.isfinite(wall) else None)

    # --- rules and outputs --------------------------------------------------------------------
    def _rule_time(self) -> float:
        return time.monotonic() if self.time_base == 'wall' else self.now

    def _on_start(self, _msg: Empty) -> None:
        if self.start_time is None and not self.start_pending:
            if self.monitor.started:
                self._start_at(self.now)
            else:  # no state yet, so no time on the stamps' clock: the first one gives it
                self.start_pending = True

    def _start_at(self, t: float) -> None:
        self.start_time, self.start_pending = t, False
        self.get_logger().info(f'start signal: the run ends at t = '
                               f'{self.start_time + self.end_time:.3f} s')

    def _finished(self) -> bool:
        """The plant reached its end (its last step's states are in): ``duration`` after
        t = 0, or after the start signal (``duration_from_start``)."""
        h = self.scenario.period
        return self.time_base == 'stamp' and self.end_time > 0 and \
            self.start_time is not None and self.now >= self.start_time + self.end_time - h / 2

    def _check(self) -> None:
        if self._finished():
            return
        trip = self.monitor.check(self._rule_time(), wall=time.monotonic())
        if trip is not None:
            self._tripped(trip)
        elif not self.speaking and not self.monitor.missing_inputs():
            self.speaking = True
            self.get_logger().info('every slave\'s pose and a link table came: the status '
                                   'goes out')
            self._publish_status()
        scale = self.monitor.margin_scale()  # the stop itself goes on safety/estop
        if scale != self.scale:  # published on change (latched)
            self.scale = scale
            self.scale_pub.publish(Float64(data=scale))

    def _tripped(self, trip: Trip, wall: float | None = None) -> None:
        self.speaking = True  # a stop is reported whatever came
        self.trip_wall = time.time() if wall is None else wall
        self.get_logger().error(f'E-STOP ({trip.rule}) at t = {trip.t:.3f} s: {trip.reason}')
        self._publish_estop()
        self._publish_status()

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        trip = self.monitor.stop(self._rule_time(), 'stopped by request (safety/stop)')
        if trip is not None:
            self._tripped(trip)
            response.success, response.message = True, 'stopped'
        else:
            response.success = True
            response.message = f'already stopped: {self.monitor.trip.reason}'
        return response

    def _on_resume(self, request: Trigger.Request, response: Trigger.Response
                   ) -> Trigger.Response:
        was_stopped = self.monitor.stopped
        done, message = self.monitor.resume(self._rule_time(), wall=time.monotonic())
        response.success, response.message = done, message
        if done and was_stopped:
            self.resumes += 1
            self.trip_wall = math.nan
            self.get_logger().warning(f'e-stop cleared: {message}')
            self._publish_estop()
            self._publish_status()
        elif not done:
            self.get_logger().warning(f'resume {message}')
        return response

    def _publish_estop(self) -> None:
        msg = Bool()
        msg.data = self.monitor.stopped
        self.estop_pub.publish(msg)

    def _publish_status(self) -> None:
        m, trip = self.monitor, self.monitor.trip
        msg = SafetyStatus()
        t = self._rule_time() if self.time_base == 'stamp' else time.time()
        msg.header.stamp = stamp(int(round(t * 1e9)))
        msg.header.frame_id = topics.WORLD_FRAME
        msg.stopped = trip is not None
        msg.rule = trip.rule if trip else ''
        msg.reason = trip.reason if trip else 'running'
        msg.slaves = list(trip.slaves) if trip else []
        msg.stopped_at = trip.t if trip else math.nan
        msg.stopped_at_wall = self.trip_wall
        msg.operator_scale = m.scale()
        msg.smallest_margin = self.smallest_margin
        msg.trips = len(m.history)
        msg.resumes = self.resumes
        if not self.speaking:  # the diagnostics say what it waits for
            msg.reason = 'waiting for ' + ', '.join(m.missing_inputs())
            self.diagnostics_pub.publish(self._diagnostics(msg, waiting=True))
            return
        self.status_pub.publish(msg)
        self.diagnostics_pub.publish(self._diagnostics(msg))

    def _diagnostics(self, status: SafetyStatus, waiting: bool = False) -> DiagnosticArray:
        level = DiagnosticStatus.ERROR if status.stopped else \
            DiagnosticStatus.WARN if waiting else DiagnosticStatus.OK
        message = f'E-STOP: {status.reason}' if status.stopped else \
            status.reason if waiting else 'running'
        entry = DiagnosticStatus(
            level=level, name='safety_watchdog: e-stop', hardware_id='swarm', message=message,
            values=[KeyValue(key=k, value=str(v)) for k, v in (
                ('rule', status.rule), ('slaves', list(status.slaves)),
                ('stopped_at', status.stopped_at), ('operator_scale', status.operator_scale),
                ('smallest_margin', status.smallest_margin), ('trips', status.trips),
                ('resumes', status.resumes))])
        return DiagnosticArray(header=status.header, status=[entry])


def _number(text: str | None) -> float:
    try:
        return float(text) if text is not None and len(text) < 64 else math.nan
    except ValueError:
        return math.nan


def main(args: list[str] | None = None) -> int:
    return run_node(SafetyWatchdog, args)


if __name__ == '__main__':
    sys.exit(main())
