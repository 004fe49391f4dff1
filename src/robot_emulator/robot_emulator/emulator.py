"""Emulated hardware on the wall clock: N differential-drive robots and a motion-capture
system (``swarm_teleop_core.emulation``).

- Each robot ``robot_K`` behaves as a Jazzy diff_drive_controller robot: it takes
  geometry_msgs/TwistStamped on its own ``robot_K/cmd_vel`` (reliable), limits and filters its
  wheels, and stops by itself ``cmd_timeout`` (0.5 s) after the last command. Starting pose:
  the scenario's body centre and heading of slave K.
- The motion capture publishes geometry_msgs/PoseStamped per body on
  ``vrpn_mocap/robot_K/pose`` (frame ``world``, best effort, ``mocap_rate`` 100 Hz, stamped
  at publication as vrpn_mocap stamps at receipt) with noise, latency and dropouts, realistic
  by default.
- Faults (``faults`` parameter, or later as the same text on ``emulator/inject_faults``,
  std_msgs/String, reliable: added to those already set; times on the run clock).
- Ground truth, for metrics only (the control path never reads it): geometry_msgs/PoseArray
  on ``emulator/ground_truth`` (reliable; one pose per robot in slave order, stamped with the
  run clock).
"""

from __future__ import annotations

import sys
import time

from geometry_msgs.msg import Pose, PoseArray, PoseStamped, TwistStamped
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from swarm_ros_common import CONTROL_QOS, declare, load_scenario_param, MONITOR_QOS, run_node
from swarm_ros_common.qos import SENSOR_QOS
from std_msgs.msg import String
from swarm_ros_common.runclock import declare_run_clock
from swarm_teleop_core import topics
from swarm_teleop_core.emulation import DiffDriveFleet, DiffDriveParams, FaultInjector, \
    MocapChannel, MocapParams, parse_faults, yaw_quaternion
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_teleop_core.models.unicycle import centre_point

STEADY = Clock(clock_type=ClockType.STEADY_TIME)
GROUND_TRUTH = 'emulator/ground_truth'
INJECT_FAULTS = 'emulator/inject_faults'


def body_name(slave_id: int) -> str:
    return f'robot_{slave_id}'


class RobotEmulator(Node):
    """The robots' physics and the motion capture that sees them."""

    def __init__(self) -> None:
        super().__init__('robot_emulator')
        s = load_scenario_param(self)
        self.clock = declare_run_clock(self)
        models = s.slave_models
        if not all(m.name == 'unicycle' for m in models):
            raise SwarmTeleopError(f'{s.source}: robot_emulator emulates differential-drive '
                                   'robots: every slave must be model: unicycle')
        headings = np.array([m.heading for m in models])
        centres = np.array([centre_point(x, m.heading, m.lookahead)
                            for x, m in zip(s.positions, models)])
        d = DiffDriveParams()
        v_max = min(m.v_max for m in models)
        params = DiffDriveParams(
            wheel_radius=declare(self, 'wheel_radius', d.wheel_radius, 'Wheel radius [m]'),
            wheel_separation=declare(self, 'wheel_separation', d.wheel_separation,
                                     'Distance between the wheels [m]'),
            wheel_speed_max=declare(self, 'wheel_speed_max', v_max / d.wheel_radius,
                                    'Wheel speed limit [rad/s] (default: v_max / radius)'),
            wheel_accel_max=declare(self, 'wheel_accel_max', d.wheel_accel_max,
                                    'Wheel acceleration limit [rad/s^2]'),
            time_constant=declare(self, 'time_constant', d.time_constant,
                                  'First-order wheel response [s]'),
            cmd_timeout=declare(self, 'cmd_timeout', d.cmd_timeout,
                                'Stop after this long without a command [s]'))
        m = MocapParams()
        mocap = MocapParams(
            noise_position=declare(self, 'mocap_noise_position', m.noise_position,
                                   'Motion-capture position noise, standard deviation [m]'),
            noise_heading=declare(self, 'mocap_noise_heading', m.noise_heading,
                                  'Motion-capture heading noise, standard deviation [rad]'),
            latency=declare(self, 'mocap_latency', m.latency,
                            'Motion-capture latency, pose to publication [s]'),
            dropout=declare(self, 'mocap_dropout', m.dropout,
                            'Probability that a body is missing from a frame'))
        for name, value in (('mocap_noise_position', mocap.noise_position),
                            ('mocap_noise_heading', mocap.noise_heading),
                            ('mocap_latency', mocap.latency)):
            if not value >= 0:
                raise SwarmTeleopError(f'parameter {name}: must be >= 0, got {value!r}')
        if not 0 <= mocap.dropout < 1:
            raise SwarmTeleopError(f'parameter mocap_dropout: must be in [0, 1), got '
                                   f'{mocap.dropout!r}')
        rate = declare(self, 'mocap_rate', 100.0, 'Motion-capture frames per second')
        self.substeps = max(1, declare(self, 'physics_substeps', 4, 'Physics steps per frame'))
        seed = declare(self, 'seed', 0, 'Seed of the noise and the dropouts')
        spec = declare(self, 'faults', '',
                       'Injected faults "K:kind:start:duration;..." (kind dropout, frozen, nan '
                       'or stuck_wheel; times in s on the run clock)')
        try:
            faults = parse_faults(spec, s.n_slaves)
        except ValueError as exc:
            raise SwarmTeleopError(f'parameter faults: {exc}') from None
        self.injector = FaultInjector(faults, s.n_slaves)
        self.create_subscription(String, INJECT_FAULTS, self._on_inject, CONTROL_QOS)
        self.n = s.n_slaves
        self.fleet = DiffDriveFleet(centres, headings, params)
        self.mocap = MocapChannel(self.n, mocap, seed)
        self.pose_pubs = [self.create_publisher(
            PoseStamped, f'vrpn_mocap/{body_name(k)}/pose', SENSOR_QOS)
            for k in range(1, self.n + 1)]
        self.truth_pub = self.create_publisher(PoseArray, GROUND_TRUTH, MONITOR_QOS)
        for k in range(1, self.n + 1):
            self.create_subscription(TwistStamped, f'{body_name(k)}/cmd_vel',
                                     lambda msg, i=k - 1: self._on_command(i, msg),
                                     CONTROL_QOS)
        self.started = time.monotonic()
        self.last = self.started
        self.create_timer(1.0 / rate, self._frame, clock=STEADY)
        self.get_logger().info(
            f'{self.n} differential-drive robots; motion capture at {rate:g} Hz, noise '
            f'{mocap.noise_position * 1e3:g} mm / {mocap.noise_heading:g} rad, latency '
            f'{mocap.latency * 1e3:g} ms, dropout {mocap.dropout:.1%}')

    def _on_inject(self, msg: String) -> None:
        try:
            faults = parse_faults(msg.data, self.n)
        except ValueError as exc:
            self.get_logger().error(f'{INJECT_FAULTS}: {exc}: ignored')
            return
        self.injector.faults = self.injector.faults + faults
        self.get_logger().warning(f'{INJECT_FAULTS}: injected {msg.data!r}')

    def _on_command(self, i: int, msg: TwistStamped) -> None:
        v, w = msg.twist.linear.x, msg.twist.angular.z
        if not (np.isfinite(v) and np.isfinite(w)):
            self.get_logger().warning(f'{body_name(i + 1)}/cmd_vel: non-finite command '
                                      'ignored', throttle_duration_sec=5.0)
            return
        self.fleet.command(i, float(v), float(w), time.monotonic() - self.started)

    def _frame(self) -> None:
        now = time.monotonic()
        dt, self.last = now - self.last, now
        t = now - self.started
        t_run = self.clock.now_ns() / 1e9
        self.fleet.stuck = self.injector.stuck(t_run)
        for _ in range(self.substeps):
            self.fleet.step(dt / self.substeps, t)
        self.mocap.capture(t, self.fleet.xy, self.fleet.th,
                           lambda *frame: self.injector.frame(t_run, *frame))
        for seen, xy, th in self.mocap.due(t):
            stamp = self.get_clock().now().to_msg()  # at publication, as vrpn_mocap does
            for i in np.flatnonzero(seen):
                msg = PoseStamped()
                msg.header.stamp = stamp
                msg.header.frame_id = topics.WORLD_FRAME
                msg.pose.position.x, msg.pose.position.y = float(xy[i, 0]), float(xy[i, 1])
                q = yaw_quaternion(float(th[i]))
                o = msg.pose.orientation
                o.x, o.y, o.z, o.w = q
                self.pose_pubs[i].publish(msg)
        truth = PoseArray()
        run_ns = max(self.clock.now_ns(), 0)
        truth.header.stamp.sec, truth.header.stamp.nanosec = divmod(run_ns, 1_000_000_000)
        truth.header.frame_id = topics.WORLD_FRAME
        for (x, y), th in zip(self.fleet.xy, self.fleet.th):
            pose = Pose()
            pose.position.x, pose.position.y = float(x), float(y)
            q = yaw_quaternion(float(th))
            pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
            truth.poses.append(pose)
        self.truth_pub.publish(truth)


def main(args: list[str] | None = None) -> int:
    return run_node(RobotEmulator, args)


if __name__ == '__main__':
    sys.exit(main())
