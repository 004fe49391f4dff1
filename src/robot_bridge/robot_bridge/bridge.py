"""Robot bridge: one real (or emulated) robot as a slave of the swarm.

``robot_bridge --slaves 1-4 --ros-args -p scenario_file:=S [-p robots_file:=R]`` runs one
bridge node ``bridge_K`` per slave K in one process.

In: the robot's pose, geometry_msgs/PoseStamped (motion capture: vrpn_mocap, natnet_ros2) or
nav_msgs/Odometry (the robot's own localisation), read with a best-effort QoS so that both a
best-effort and a reliable writer match. Non-finite poses are ignored; a pose older than
``stale_after`` (wall time since the last one) makes the robot stale: no state goes out, the
robot is commanded to stop, and the network takes the slave for silent.

Out, every period h: the slave's state exactly as the simulator publishes it
(nav_msgs/Odometry on ``slave_K/odom``, child frame ``slave_K``), so the slave nodes do not
change; stamped k h on the run clock, the period it goes out in (every bridge stamps the
same grid, so the slaves match their neighbours' relays and the record aligns as in a
simulated run). Then the model's actuation adapter
(``ADAPTERS``) turns the newest force from ``slave_K/cmd_force`` (and, for slave 1, the
operator's force, clipped to f_bar) into the robot's command at the same fixed rate:

- ``unicycle``: the state is the look-ahead point h = p + d e(th) and its filtered velocity;
  the command the dynamic extension's (v, w) (``models.unicycle``), within v_max and w_max, as
  TwistStamped or Twist (robots file ``command_type``) on the robot's ``cmd_vel``;
- ``point_mass`` (holonomic base, a quadrotor under its position controller): the state is
  the host-side reference model m x'' = u, streamed as a velocity setpoint
  v_ref + k_p (x_ref - x) (clipped to v_max) on ``cmd_vel``; the guarantee holds for the
  references, bodies stay within r when the design uses r - 2 e_max.

A command cut by a limit voids the guarantee: it is counted and reported (a warning, and the
count at the end).

Safety: on the swarm's e-stop (``safety/estop``, ``EstopListener``) the bridge sends its
robot's stop command at once and then every period until the watchdog resumes (zero twist
for a unicycle; for a holonomic robot its reference held where it is); states keep going out.
Without forces from the slave for ``force_timeout`` (0.2 s, well before a robot's own 0.5 s
command time-out) it commands the robot to stand still on its own.

Lost frames (the fast stop): the bridges of one process judge their motion-capture bodies
together (``FrameWatch``): a robot that missed ``stale_frames`` frames its neighbours in the
process got is stopped at once, on the frame that shows it, and the bridge raises the
swarm's e-stop on ``safety/trip`` (diagnostic_msgs/DiagnosticStatus, ERROR): every node that
moves the swarm stops on it at once, and the watchdog latches it (rule ``pose_stale``).
A lone bridge, or poses from Odometry (robots' own clocks), leave it to ``stale_after`` and
the watchdog.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Float64
from swarm_ros_common import CONTROL_QOS, declare, load_scenario_param, run_nodes, wire
from swarm_ros_common.ports import slave_port
from swarm_ros_common.qos import SENSOR_QOS
from swarm_ros_common.runclock import declare_run_clock
from swarm_ros_common.safety import EstopListener
from swarm_teleop_core import topics
from swarm_teleop_core.emulation import quaternion_yaw
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.models.unicycle import integrate_extension, lookahead_point
from swarm_teleop_core.robots import default_robot, load_robots, reference_step, Robot, \
    VelocityFilter
from swarm_teleop_core.safety import FrameWatch

STEADY = Clock(clock_type=ClockType.STEADY_TIME)


class UnicycleAdapter:
    """Look-ahead point out, the dynamic extension's (v, w) in."""

    def __init__(self, model: Any, robot: Robot) -> None:
        self.model, self.robot = model, robot
        self.v = self.w = 0.0
        self.limited = {'v': 0, 'w': 0}  # commands cut by each limit

    def state_point(self, centre: np.ndarray, heading: float) -> np.ndarray:
        return lookahead_point(centre, heading, self.model.lookahead)

    def reset(self) -> None:
        self.v = self.w = 0.0

    def stop(self, centre: np.ndarray, heading: float) -> tuple[float, float, float]:
        """The e-stop command: zero twist (diff_drive_controller then brakes at its
        acceleration limits)."""
        self.reset()
        return 0.0, 0.0, 0.0

    def command(self, force: np.ndarray, centre: np.ndarray, heading: float,
                dt: float) -> tuple[float, float, float, bool]:
        """(vx, vy, w, saturated) to send."""
        step = integrate_extension(force, self.model, heading, self.v, self.w, dt)
        self.v, self.w = step.v, step.w
        self.limited['v'] += step.saturated_v
        self.limited['w'] += step.saturated_w
        return step.v, 0.0, step.w, step.saturated


class HolonomicAdapter:
    """The reference model m x'' = u on the host, streamed as a velocity setpoint."""

    gain = 2.0  # k_p [1/s] pulling the robot onto its reference

    def __init__(self, model: Any, robot: Robot) -> None:
        self.model, self.robot = model, robot
        self.x: np.ndarray | None = None
        self.v = np.zeros(2)
        self.limited = {'v': 0}

    def state_point(self, centre: np.ndarray, heading: float) -> np.ndarray:
        if self.x is None:
            self.x = np.array(centre, dtype=float)
        return self.x

    def reset(self) -> None:
        self.x, self.v = None, np.zeros(2)

    def tracking_error(self, centre: np.ndarray) -> float:
        """The robot's distance to its reference [m] (NaN before the first reference): the
        safety watchdog stops the swarm above the robot's e_max (``tracking_error``)."""
        if self.x is None or not np.all(np.isfinite(centre)):
            return math.nan
        return float(np.linalg.norm(self.x - centre))

    def stop(self, centre: np.ndarray, heading: float) -> tuple[float, float, float]:
        """The e-stop command: hold the last reference (its velocity zeroed), so the
        robot's own controller brings it back to where the reference stopped."""
        self.v = np.zeros(2)
        if self.x is None or not np.all(np.isfinite(centre)):
            return 0.0, 0.0, 0.0
        setpoint = self.gain * (self.x - centre)
        speed = float(np.linalg.norm(setpoint))
        if speed > self.robot.v_max:
            setpoint = setpoint * (self.robot.v_max / speed)
        c, s = math.cos(heading), math.sin(heading)
        return c * setpoint[0] + s * setpoint[1], -s * setpoint[0] + c * setpoint[1], 0.0

    def command(self, force: np.ndarray, centre: np.ndarray, heading: float,
                dt: float) -> tuple[float, float, float, bool]:
        if self.x is None:
            self.x = np.array(centre, dtype=float)
        self.x, self.v = reference_step(self.x, self.v, force, self.model.mass, dt)
        setpoint = self.v + self.gain * (self.x - centre)
        speed = float(np.linalg.norm(setpoint))
        saturated = speed > self.robot.v_max
        self.limited['v'] += saturated
        if saturated:
            setpoint = setpoint * (self.robot.v_max / speed)
        # in the robot's body frame (REP 103: x forward, y left)
        c, s = math.cos(heading), math.sin(heading)
        return (c * setpoint[0] + s * setpoint[1], -s * setpoint[0] + c * setpoint[1], 0.0,
                saturated)


ADAPTERS = {'unicycle': UnicycleAdapter, 'point_mass': HolonomicAdapter}


class ProcessFrames:
    """The motion-capture frames of every bridge of one process, judged together: a body
    that missed the frames its neighbours got is lost (``FrameWatch``), and its bridge
    stops its robot on the frame that shows it. Only bodies that come through the same
    path are compared: one ``FrameWatch`` per motion-capture source (``source_of``)."""

    def __init__(self) -> None:
        self.watches: dict[tuple[str, float], FrameWatch] = {}
        self.source: dict[int, tuple[str, float]] = {}
        self.bridges: dict[int, 'RobotBridge'] = {}

    @staticmethod
    def source_of(robot: Robot) -> tuple[str, float]:
        """The driver (the pose topic without its body and last name: ``vrpn_mocap`` of
        ``/vrpn_mocap/robot_1/pose``) and the declared latency: bodies of another driver,
        or delayed differently, are not frames of the same system."""
        parts = robot.pose_topic.strip('/').split('/')
        return '/'.join(parts[:-2]) if len(parts) > 2 else '', float(robot.mocap_latency)

    def add(self, bridge: 'RobotBridge', frames: int) -> None:
        key = self.source_of(bridge.robot)
        self.watches.setdefault(key, FrameWatch()).add(bridge.slave_id, frames)
        self.source[bridge.slave_id] = key
        self.bridges[bridge.slave_id] = bridge

    def frame(self, slave_id: int, stamp_ns: int) -> None:
        watch = self.watches[self.source[slave_id]]
        for lost in watch.frame(slave_id, stamp_ns / 1e9):
            self.bridges[lost].frames_lost(watch.missed(lost))


class RobotBridge(Node):
    """One robot as slave K: its pose to the slave state, the slave's force to its command."""

    def __init__(self, name: str = 'robot_bridge', frames: ProcessFrames | None = None,
                 **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.scenario = s = load_scenario_param(self)
        self.slave_id = k = declare(self, 'slave_id', 0, "This robot's slave id (1-based)")
        if not 1 <= k <= s.n_slaves:
            raise SwarmTeleopError(f'parameter slave_id: {k} is not a slave of {s.source}')
        robots_file = declare(self, 'robots_file', '',
                              'Robots YAML (body, topics, model, limits); empty: emulated')
        self.robot = load_robots(robots_file, s)[k] if robots_file else default_robot(s, k)
        self.clock = declare_run_clock(self)
        self.stale_after = declare(self, 'stale_after', 0.2,
                                   'Wall seconds without a pose after which the robot stops')
        self.force_timeout = declare(self, 'force_timeout', 0.2,
                                     'Wall seconds after which a force is too old to apply')
        tau = declare(self, 'velocity_filter_tau', 0.05,
                      'Time constant of the velocity estimate [s]')
        self.period = declare(self, 'command_period', float(s.period),
                              'Period of the state and of the command [s] (default h)')
        stale_frames = declare(
            self, 'stale_frames', 3, 'Motion-capture frames this robot may miss that another '
            'robot of this process got: then it is stopped and the swarm\'s e-stop raised '
            '(0: off; Odometry poses: off)')
        self.raise_estop = declare(
            self, 'raise_estop', False, f'Raise the swarm\'s e-stop on {topics.SAFETY_TRIP} '
            'when this robot\'s frames are lost (only with a safety watchdog running, which '
            'alone resumes: the runner sets it then); false: only this robot stops')
        self.model = s.slave_models[k - 1]
        self.adapter = ADAPTERS[self.robot.model](self.model, self.robot)
        self.port = slave_port(s, k)
        self.filter = VelocityFilter(s.dim, tau)
        self.centre = np.full(2, np.nan)
        self.heading = 0.0
        self.pose_received = -math.inf  # monotonic s
        self.published_stamp = -1
        self.pose_used = -1  # the pose stamp of the last state published
        self.pose_ages: list[float] = []  # pose stamp to state publication [ms]
        self.period_ns = int(round(self.period * 1e9))
        self.force = np.zeros(s.dim)
        self.force_received = -math.inf
        self.operator = np.zeros(s.dim)
        self.operator_received = -math.inf
        self.stale = True
        self.lost = False  # its frames are lost (FrameWatch): stopped until one comes
        self.trip: DiagnosticStatus | None = None  # the trip raised, until the watchdog stops
        self.saturated = 0
        self.commands = 0
        self.rejected = 0
        self.state_pub = self.create_publisher(self.port.state_type, self.port.state_topic,
                                               CONTROL_QOS)
        self.state_wire = self.port.state_template()
        stamped = self.robot.command_type == 'twist_stamped'
        self.command_type = TwistStamped if stamped else Twist
        # a holonomic robot's distance to its reference, for the watchdog's tracking rule
        self.tracking_pub = self.create_publisher(
            Float64, topics.tracking_error(k), CONTROL_QOS) \
            if hasattr(self.adapter, 'tracking_error') else None
        self.command_pub = self.create_publisher(self.command_type, self.robot.command_topic,
                                                 CONTROL_QOS)
        self.trip_pub = self.create_publisher(DiagnosticStatus, topics.SAFETY_TRIP,
                                              CONTROL_QOS)
        # Odometry stamps come from each robot's own clock: not one system's frames
        self.frames = frames if self.robot.pose_type == 'pose' and stale_frames else None
        if self.frames is not None:
            self.frames.add(self, stale_frames)
        if self.robot.pose_type == 'pose':
            self.create_subscription(PoseStamped, self.robot.pose_topic, self._on_pose,
                                     SENSOR_QOS)
        else:
            self.create_subscription(Odometry, self.robot.pose_topic,
                                     lambda msg: self._on_pose(msg.pose), SENSOR_QOS)
        self.create_subscription(WrenchStamped, self.port.command_topic, self._on_force,
                                 CONTROL_QOS, raw=True)
        if k == 1:
            self.create_subscription(WrenchStamped, topics.OPERATOR_FORCE, self._on_operator,
                                     CONTROL_QOS, raw=True)
        self.safety = EstopListener(self, self._on_estop, wait_for_watchdog=declare(
            self, 'wait_for_watchdog', False, "The stop command from the start until the "
            "safety watchdog's status is heard once (the runner sets it when a watchdog "
            "runs)"))
        self.create_timer(self.period, self._tick, clock=STEADY)
        self.get_logger().info(
            f'{topics.slave_name(k)} is robot {self.robot.body!r} ({self.robot.model}): pose '
            f'{self.robot.pose_topic} ({self.robot.pose_type}), command '
            f'{self.robot.command_topic} ({self.robot.command_type}), every '
            f'{self.period:g} s')

    # --- in --------------------------------------------------------------------------------
    def _on_pose(self, msg: Any) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        values = (p.x, p.y, o.x, o.y, o.z, o.w)
        if not all(math.isfinite(v) for v in values):
            self.rejected += 1
            self.get_logger().warning(f'{self.robot.pose_topic}: non-finite pose ignored',
                                      throttle_duration_sec=5.0)
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec - \
            self.clock.epoch_ns
        heading = quaternion_yaw(o.x, o.y, o.z, o.w)
        centre = np.array([p.x, p.y])
        measured = lookahead_point(centre, heading, self.model.lookahead) \
            if self.robot.model == 'unicycle' else centre
        if not self.filter.update(stamp, measured):
            self.rejected += 1
            return
        self.centre, self.heading = centre, heading
        self.pose_received = time.monotonic()
        if self.stale or self.lost:
            self.stale = self.lost = False
            self.get_logger().info(f'{self.robot.body}: poses coming in')
        if self.frames is not None:
            self.frames.frame(self.slave_id, stamp)

    def frames_lost(self, missed: int) -> None:
        """Its body missed ``missed`` frames the others got: stop the robot now, raise the
        swarm's e-stop, and stand still until its frames come back."""
        self.lost = True
        self.adapter.reset()
        self._send(0.0, 0.0, 0.0)  # the pose is not current: no reference to hold
        reason = f'robot {self.robot.body!r} missed {missed} motion-capture frames'
        self.get_logger().error(f'{reason}: stopped' + (
            f', e-stop raised on {topics.SAFETY_TRIP}' if self.raise_estop else ''))
        if self.raise_estop:
            self.trip = DiagnosticStatus(
                level=DiagnosticStatus.ERROR, name=self.get_name(), message=reason,
                hardware_id=self.robot.body, values=[
                    KeyValue(key='rule', value='pose_stale'),
                    KeyValue(key='slaves', value=str(self.slave_id)),
                    KeyValue(key='wall', value=repr(time.time())),
                    # the run clock [s] of its last state: a resume wants a newer one
                    KeyValue(key='last_state', value=repr(self.published_stamp / 1e9))])
            self.trip_pub.publish(self.trip)

    def _repeat_trip(self) -> None:
        """The trip again every period until the watchdog reports a stop, even once the
        robot's frames are back: the topic is volatile, and a watchdog that matched this
        bridge late (discovery, start-up) must not leave the others stopped by the trip
        and itself running (nothing would resume them)."""
        if self.trip is None:
            return
        if self.safety.watchdog_stopped:
            self.trip = None
        else:
            self.trip_pub.publish(self.trip)

    def _on_force(self, data: bytes) -> None:
        try:
            _t, frame, force = wire.read_wrench_stamped(data)
        except wire.WireError:
            return
        force = force[:self.scenario.dim]
        if topics.parse_slave_frame(frame) == self.slave_id and np.all(np.isfinite(force)):
            self.force, self.force_received = force, time.monotonic()

    def _on_operator(self, data: bytes) -> None:
        try:
            _t, _frame, force = wire.read_wrench_stamped(data)
        except wire.WireError:
            return
        force = force[:self.scenario.dim]
        if not np.all(np.isfinite(force)):
            return
        norm = float(np.linalg.norm(force))
        f_bar = self.scenario.f_bar
        self.operator = force * (f_bar / norm) if norm > f_bar else force
        self.operator_received = time.monotonic()

    def _on_estop(self, stopped: bool) -> None:
        """Act at once, not at the next tick: the stop command goes out now."""
        if stopped:
            self._send(*self._stop_command())

    # --- out -------------------------------------------------------------------------------
    def _stop_command(self) -> tuple[float, float, float]:
        """The e-stop command; with no current pose (frames lost, stale) standing still, not
        a reference held from where the robot was last seen."""
        if self.lost or time.monotonic() - self.pose_received > self.stale_after:
            self.adapter.reset()
            return 0.0, 0.0, 0.0
        return self.adapter.stop(self.centre, self.heading)

    def _tick(self) -> None:
        now = time.monotonic()
        self._repeat_trip()
        if self.tracking_pub is not None and now - self.pose_received <= self.stale_after:
            error = self.adapter.tracking_error(self.centre)
            if math.isfinite(error):
                self.tracking_pub.publish(Float64(data=error))
        if self.safety.stopped:  # the stop command every period until resumed
            self._publish_state()
            self._send(*self._stop_command())
            return
        if self.lost or now - self.pose_received > self.stale_after:
            if not self.stale and not self.lost:
                self.stale = True
                self.get_logger().error(f'{self.robot.body}: no pose for '
                                        f'{self.stale_after:g} s: stale, robot stopped')
            self.adapter.reset()
            self._send(0.0, 0.0, 0.0)
            return
        self._publish_state()
        if now - self.force_received > self.force_timeout:
            self.adapter.reset()  # no law running for this robot: stand still
            self._send(0.0, 0.0, 0.0)
            return
        force = self.force.copy()
        if now - self.operator_received <= self.force_timeout:
            force += self.operator
        vx, vy, w, saturated = self.adapter.command(force, self.centre, self.heading,
                                                    self.period)
        self.commands += 1
        if saturated:
            self.saturated += 1
            self.get_logger().warning(
                f'{self.robot.body}: command at its limit (v_max {self.robot.v_max:g} m/s, '
                f'w_max {self.robot.w_max:g} rad/s): m h\'\' = u does not hold, the guarantee '
                f'is void while it lasts ({self.saturated} of {self.commands} commands)',
                throttle_duration_sec=2.0)
        self._send(vx, vy, w)

    def _publish_state(self) -> None:
        """The state of period k = floor(t / h) on the run clock, when a new pose came:
        every bridge stamps the same grid, so the slaves match neighbours' relays and the
        record aligns as in sim. It goes on during an e-stop (the watchdog's resume needs
        fresh poses)."""
        if self.lost:  # no state from a pose before the loss: a resume wants a new one
            return
        step = self.clock.now_ns() // self.period_ns * self.period_ns
        if self.filter.stamp is not None and self.filter.stamp > self.pose_used and \
                step > self.published_stamp:
            self.published_stamp, self.pose_used = step, self.filter.stamp
            self.pose_ages.append((self.clock.now_ns() - self.filter.stamp) / 1e6)
            if self.robot.model == 'unicycle':  # the look-ahead point, measured
                x, v = self.filter.position, self.filter.velocity
            else:  # the reference the robot tracks
                x, v = self.adapter.state_point(self.centre, self.heading), self.adapter.v
            self.state_pub.publish(self.state_wire.fill(step, x, v))

    def _send(self, vx: float, vy: float, w: float) -> None:
        msg = self.command_type()
        twist = msg.twist if isinstance(msg, TwistStamped) else msg
        if isinstance(msg, TwistStamped):
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = 'base_link'
        twist.linear.x, twist.linear.y, twist.angular.z = float(vx), float(vy), float(w)
        self.command_pub.publish(msg)

    def destroy_node(self) -> None:
        if self.commands:
            limits = ', '.join(f'{k}: {n}' for k, n in self.adapter.limited.items())
            if self.pose_ages:
                ages = np.array(self.pose_ages)
                self.get_logger().info(f'{self.robot.body}: pose age at publication median '
                                       f'{np.median(ages):.1f} ms, p99 '
                                       f'{np.percentile(ages, 99):.1f} ms')
            self.get_logger().info(f'{self.robot.body}: {self.saturated} of {self.commands} '
                                   f'commands saturated ({limits}); {self.rejected} poses '
                                   'rejected')
        super().destroy_node()


def _slaves_argument(argv: list[str]) -> list[int]:
    words = remove_ros_args(argv)[1:]
    for n, word in enumerate(words):
        text = words[n + 1] if word == '--slaves' and n + 1 < len(words) else \
            word.split('=', 1)[1] if word.startswith('--slaves=') else None
        if text is not None:
            try:
                return topics.parse_slave_ids(text)
            except ValueError as exc:
                raise SwarmTeleopError(str(exc)) from None
    raise SwarmTeleopError('robot_bridge needs --slaves IDS (e.g. --slaves 1-4)')


def main(args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    try:
        ids = _slaves_argument(argv)
    except SwarmTeleopError as exc:
        print(f'robot_bridge: error: {exc}', file=sys.stderr)
        return 2
    frames = ProcessFrames()
    return run_nodes(lambda: [RobotBridge(f'bridge_{i}', frames, parameter_overrides=[
        Parameter('slave_id', Parameter.Type.INTEGER, i)]) for i in ids], argv)


if __name__ == '__main__':
    sys.exit(main())
