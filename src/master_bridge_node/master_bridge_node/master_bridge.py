"""Master bridge: operator input -> bounded force f on the informed slave (slave 1).

Modes:
- ``profile``: the scenario's piecewise-constant force segments, evaluated at sim time;
- ``topic``: geometry_msgs/WrenchStamped on ``wrench_topic`` (default ``/master/wrench_input``):
  the force itself, from a haptic master device's driver (the path for a force device);
- ``twist``: geometry_msgs/Twist, or TwistStamped (``twist_type``: ``auto`` follows whichever
  the publishers offer), on ``twist_topic`` (default ``/cmd_vel``: what teleop_twist_keyboard,
  teleop_twist_joy, Nav2, Foxglove's Teleop panel and this package's ``teleop_keyboard``
  publish): the linear velocity v_cmd, tracked with slave 1 (below);
- ``joy``: sensor_msgs/Joy on ``joy_topic`` (default ``/joy``, what the ``joy`` node publishes),
  mapped as teleop_twist_joy maps it (``axis_linear.*``, ``scale_linear.*``, an
  ``enable_button`` deadman, ``enable_turbo_button``) to v_cmd, tracked the same way;
- ``spring``: f = k_s (p_handle - x_1) - b_s xdot_1, a virtual spring-damper between the master
  handle pose (``/master/handle_pose``, scaled and offset into the slave workspace) and slave 1.

Velocity tracking (twist, joy): f = sat_{f_bar}(c v_cmd + k_v (v_cmd - v_1)), v_1 slave 1's
velocity from its state topic, k_v = ``velocity_gain``, c = ``velocity_feedforward`` (default:
f_bar over the steady-state speed of the design in ``design_file``;
``operator_input.tracking_force``), so the swarm moves at the commanded speed up to the
design's limit.

|f| <= f_bar always (saturated, direction kept); non-finite input is ignored with a warning;
input older than ``input_timeout`` wall seconds gives f = 0, and so does releasing the joy
deadman. The force is published once per tick of /clock (so it is stamped with the step it
belongs to) and fed back as -f. While the safety layer's e-stop (``safety/estop``) is raised
the force is zero, and below its warning margin it is scaled down (``safety/operator_scale``;
any scale in [0, 1] keeps |f| <= f_bar).
"""

from __future__ import annotations

import math
import sys
import time

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Joy
from std_msgs.msg import Empty
from swarm_ros_common import CONTROL_QOS, declare, LATCHED_QOS, load_scenario_param, \
    MONITOR_QOS, run_node, vector, wire
from swarm_ros_common.safety import EstopListener
from swarm_teleop_core import topics
from swarm_teleop_core.errors import SwarmTeleopError
from swarm_ros_common.ports import slave_port
from swarm_teleop_core.design import load_design_file
from swarm_teleop_core.operator_input import feedforward_gain, joy_velocity, JoyMapping, \
    tracking_force
from swarm_teleop_core.world.inbox import clip_force

MODES = ('profile', 'topic', 'twist', 'joy', 'spring')
TWIST_TYPES = {'Twist': Twist, 'TwistStamped': TwistStamped}


class MasterBridge(Node):
    """Bounded operator force for slave 1."""

    def __init__(self) -> None:
        super().__init__('master_bridge')
        self.scenario = s = load_scenario_param(self)
        self.mode = declare(self, 'mode', 'profile', ' | '.join(MODES))
        self.input_timeout = declare(self, 'input_timeout', 0.5,
                                     'Wall seconds after which operator input is stale (f = 0)')
        self.spring_stiffness = declare(self, 'spring_stiffness', 10.0,
                                        'spring mode: k_s [N/m]')
        self.spring_damping = declare(self, 'spring_damping', 2.0,
                                      'spring mode: b_s [N s/m] on slave 1 velocity')
        self.handle_scale = declare(self, 'handle_scale', 1.0,
                                    'spring mode: slave-workspace metres per handle metre')
        offset = declare(self, 'handle_offset', [0.0, 0.0, 0.0],
                         'spring mode: handle origin in the slave workspace')
        self.wrench_topic = declare(self, 'wrench_topic', topics.MASTER_WRENCH_INPUT,
                                    'topic mode: the geometry_msgs/WrenchStamped force input '
                                    '(a haptic master device)')
        self.twist_topic = declare(self, 'twist_topic', topics.OPERATOR_COMMAND,
                                   'twist mode: the geometry_msgs/Twist or TwistStamped topic')
        self.twist_type = declare(self, 'twist_type', 'auto',
                                  'twist mode: Twist | TwistStamped | auto (the type the '
                                  "topic's first publishers offer)")
        self.velocity_gain = declare(self, 'velocity_gain', 5.0,
                                     'twist and joy modes: k_v [N s/m], the force per m/s of '
                                     "velocity error between the command and slave 1's "
                                     'velocity (then saturated at f_bar)')
        feedforward = declare(self, 'velocity_feedforward', -1.0,
                              'twist and joy modes: c [N s/m], the force per m/s of command '
                              'that keeps the swarm travelling; negative: f_bar over the '
                              "steady-state speed of design_file's design (0 without one)")
        self.design_file = declare(self, 'design_file', '',
                                   'twist and joy modes: the design (design --json), whose '
                                   'steady-state speed gives velocity_feedforward')
        self.joy_topic = declare(self, 'joy_topic', topics.OPERATOR_JOY,
                                 'joy mode: the sensor_msgs/Joy topic (the joy node)')
        self.joy = self._declare_joy_mapping()
        self.tick_source = declare(self, 'tick_source', 'clock',
                                   'clock: one force per /clock tick; timer: own wall timer')
        self.profile_from_start = declare(
            self, 'profile_from_start', False,
            'profile mode: play the profile from the first tick after the start signal '
            '(/world/start), zero force before it: for a run clock that counts from the '
            "nodes' start (robot plants), not from the start like a simulator's")
        self.profile_start_ns: int | None = None  # the tick the profile's t = 0 falls on
        self.start_heard = False  # the start signal came; t = 0 is fixed at the next tick
        if self.mode not in MODES:
            raise SwarmTeleopError(f'parameter mode: must be one of {", ".join(MODES)}, '
                                   f'got {self.mode!r}')
        if self.tick_source not in ('clock', 'timer'):
            raise SwarmTeleopError(f'parameter tick_source: must be clock or timer, got '
                                   f'{self.tick_source!r}')
        if len(offset) != 3:
            raise SwarmTeleopError('parameter handle_offset: must have 3 numbers')
        if self.twist_type not in ('auto', *TWIST_TYPES):
            raise SwarmTeleopError(f'parameter twist_type: must be auto, Twist or '
                                   f'TwistStamped, got {self.twist_type!r}')
        problems = self.joy.check()
        if problems and self.mode == 'joy':
            raise SwarmTeleopError('parameter ' + '; '.join(problems))
        if not (math.isfinite(self.velocity_gain) and self.velocity_gain >= 0.0):
            raise SwarmTeleopError('parameter velocity_gain: must be a finite number >= 0, '
                                   f'got {self.velocity_gain!r}')
        self.speed_limit = math.nan  # the design's steady-state speed at f_bar
        if self.mode in ('twist', 'joy') and self.design_file:
            following = load_design_file(self.design_file).following or {}
            limit = following.get('steady_state_speed')  # None: NaN in the file
            self.speed_limit = math.nan if limit is None else float(limit)
        self.feedforward = float(feedforward) if feedforward >= 0.0 else \
            feedforward_gain(s.f_bar, self.speed_limit)
        self.handle_offset = np.array(offset[:s.dim], dtype=float)
        self.input: tuple[float, np.ndarray] | None = None  # (wall receipt time, vector)
        self.slave1: tuple[np.ndarray, np.ndarray] | None = None
        self.slave1_velocity = np.array(s.velocities[0], dtype=float)  # until its state comes
        self.slave1_received: float | None = None  # wall time of slave 1's last state
        self.last_tick = -1
        self.last_force: np.ndarray | None = None

        self.force_wire = wire.wrench_template(topics.slave_name(1))  # CDR bytes, see wire
        self.force_pub = self.create_publisher(WrenchStamped, topics.OPERATOR_FORCE, CONTROL_QOS)
        self.feedback_pub = self.create_publisher(WrenchStamped, topics.OPERATOR_FEEDBACK,
                                                  MONITOR_QOS)
        self.safety = EstopListener(self, wait_for_watchdog=declare(
            self, 'wait_for_watchdog', False, "Zero force from the start until the safety "
            "watchdog's status is heard once (the runner sets it when a watchdog runs)"))
        self.twist_sub = None
        if self.mode == 'topic':
            self.create_subscription(WrenchStamped, self.wrench_topic, self._on_wrench,
                                     CONTROL_QOS)
        elif self.mode == 'twist':
            self.twist_sub_type = self.twist_type
            if self.twist_type == 'auto':  # a steady timer: it runs before /clock does too
                self.create_timer(0.25, self._follow_twist_type,
                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
            else:
                self._subscribe_twist(self.twist_type)
        elif self.mode == 'joy':
            self.create_subscription(Joy, self.joy_topic, self._on_joy, CONTROL_QOS)
        if self.mode in ('twist', 'joy'):  # slave 1's velocity, whatever its model's topic
            self.port = slave_port(s, 1)
            self.create_subscription(self.port.state_type, self.port.state_topic,
                                     self._on_state, CONTROL_QOS, raw=True)
        elif self.mode == 'spring':
            self.create_subscription(PoseStamped, topics.MASTER_HANDLE_POSE, self._on_handle,
                                     CONTROL_QOS)
            self.create_subscription(Odometry, topics.odom(1), self._on_slave1, CONTROL_QOS)
        if self.mode == 'profile' and self.profile_from_start:
            self.create_subscription(Empty, topics.WORLD_START, self._on_start, LATCHED_QOS)
        if self.tick_source == 'clock':
            self.create_subscription(ClockMsg, topics.CLOCK, self._on_clock, CONTROL_QOS,
                                     raw=True)
        else:
            self.create_timer(s.period, self._on_timer)
        self.get_logger().info(f'{self.mode} mode, f_bar = {s.f_bar:g}{self._input_summary()}')

    def _declare_joy_mapping(self) -> JoyMapping:
        """teleop_twist_joy's parameters (its names; linear components only: a point mass
        has no heading). Defaults: left stick (axes 1 and 0) for x and y, button 0 to enable.
        """
        axis = tuple(declare(self, f'axis_linear.{c}', default, f'joy mode: axis of the {c} '
                             'command (-1: none)') for c, default in zip('xyz', (1, 0, -1)))
        scale = tuple(declare(self, f'scale_linear.{c}', 0.5, f'joy mode: {c} velocity at '
                              'full deflection [m/s]') for c in 'xyz')
        turbo = tuple(declare(self, f'scale_linear_turbo.{c}', 1.0, f'joy mode: {c} velocity '
                              'at full deflection with the turbo button [m/s]') for c in 'xyz')
        return JoyMapping(
            axis=axis, scale=scale, turbo_scale=turbo,
            enable_button=declare(self, 'enable_button', 0,
                                  'joy mode: deadman button (held: the stick commands)'),
            turbo_button=declare(self, 'enable_turbo_button', -1,
                                 'joy mode: turbo button (-1: none)'),
            require_enable=declare(self, 'require_enable_button', True,
                                   'joy mode: only move while the enable button is held'))

    def _input_summary(self) -> str:
        tracking = (f", tracked with slave 1's velocity: k_v = {self.velocity_gain:g} N s/m, "
                    f'c = {self.feedforward:.4g} N s/m'
                    + (f', limit {self.speed_limit:.3g} {self.scenario.unit}/s'
                       if math.isfinite(self.speed_limit)
                       else '')) if self.mode in ('twist', 'joy') else ''
        if self.mode == 'twist':
            return f', {self.twist_type} on {self.twist_topic}{tracking}'
        if self.mode == 'joy':
            return (f', {self.joy_topic}: axes {list(self.joy.axis)}, enable button '
                    f'{self.joy.enable_button}{tracking}')
        if self.mode == 'topic':
            return f', force from {self.wrench_topic}'
        return ''

    def _subscribe_twist(self, type_name: str) -> None:
        self.twist_sub_type = type_name
        callback = self._on_twist if type_name == 'Twist' else self._on_twist_stamped
        self.twist_sub = self.create_subscription(TWIST_TYPES[type_name], self.twist_topic,
                                                  callback, CONTROL_QOS)

    def _follow_twist_type(self) -> None:
        """``twist_type: auto``: subscribe, once, with the type the topic's first publishers
        offer (a ROS topic has one type per participant, so the choice is final; Jazzy's
        controllers and Nav2 moved to TwistStamped, most teleops publish Twist)."""
        offered = {info.topic_type.rsplit('/', 1)[-1]
                   for info in self.get_publishers_info_by_topic(self.twist_topic)}
        offered &= set(TWIST_TYPES)
        if self.twist_sub is None and offered:
            type_name = 'Twist' if 'Twist' in offered else 'TwistStamped'
            self._subscribe_twist(type_name)
            self.get_logger().info(f'{self.twist_topic}: following {type_name} commands')
        elif self.twist_sub is not None and offered - {self.twist_sub_type}:
            self.get_logger().warning(f'{self.twist_topic} now has a {offered.pop()} publisher; '
                                      f'this bridge follows {self.twist_sub_type} commands only '
                                      '(set twist_type, or restart it)',
                                      throttle_duration_sec=10.0)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        self._store_input(vector(msg.wrench.force, self.scenario.dim), 'wrench input')

    def _on_twist(self, msg: Twist) -> None:
        self._store_input(vector(msg.linear, self.scenario.dim), 'twist input')

    def _on_twist_stamped(self, msg: TwistStamped) -> None:
        self._on_twist(msg.twist)

    def _on_joy(self, msg: Joy) -> None:
        velocity = joy_velocity(self.joy, msg.axes, msg.buttons)[:self.scenario.dim]
        self._store_input(velocity, 'joy input')  # zero at once when the deadman is released

    def _on_handle(self, msg: PoseStamped) -> None:
        self._store_input(vector(msg.pose.position, self.scenario.dim), 'handle pose')

    def _store_input(self, value: np.ndarray, what: str) -> None:
        if not np.all(np.isfinite(value)):
            self.get_logger().warning(f'{what}: ignored a non-finite value',
                                      throttle_duration_sec=5.0)
            return
        self.input = (time.monotonic(), value)

    def _on_state(self, data: bytes) -> None:
        try:
            _t, _frame, _x, v = self.port.read_state(data)
        except wire.WireError:
            return
        v = np.asarray(v, dtype=float)[:self.scenario.dim]
        if v.shape == (self.scenario.dim,) and np.all(np.isfinite(v)):
            self.slave1_velocity = v
            self.slave1_received = time.monotonic()

    def _on_slave1(self, msg: Odometry) -> None:
        d = self.scenario.dim
        self.slave1 = (vector(msg.pose.pose.position, d), vector(msg.twist.twist.linear, d))

    def _fresh_input(self) -> np.ndarray | None:
        if self.input is None or time.monotonic() - self.input[0] > self.input_timeout:
            return None
        return self.input[1]

    def operator_force(self, t: float) -> np.ndarray:
        """Unclipped force requested by the operator at sim time t."""
        zero = np.zeros(self.scenario.dim)
        if self.mode == 'profile':
            if not self.profile_from_start:
                return self.scenario.operator_force(t)
            since = t - self.profile_start_ns / 1e9 if self.profile_start_ns is not None \
                else -math.inf
            if since < -1e-9:  # before the profile's t = 0 (a profile covers t < 0 too)
                return zero
            return self.scenario.operator_force(since)
        value = self._fresh_input()
        if value is None:
            return zero
        if self.mode == 'topic':
            return value
        if self.mode in ('twist', 'joy'):
            if self.slave1_received is not None and \
                    time.monotonic() - self.slave1_received > self.input_timeout:
                self.get_logger().warning(  # tracking a stale velocity would run away
                    f"no state of slave 1 for {self.input_timeout:g} s: f = 0 until it "
                    'comes back', throttle_duration_sec=5.0)
                return zero
            return tracking_force(value, self.slave1_velocity, self.velocity_gain,
                                  self.feedforward, np.inf)  # saturated by _publish
        if self.slave1 is None:
            return zero
        x1, v1 = self.slave1
        target = self.handle_scale * value + self.handle_offset
        return self.spring_stiffness * (target - x1) - self.spring_damping * v1

    def _on_clock(self, data: bytes) -> None:
        t_ns = wire.read_stamp(data)
        if t_ns < self.last_tick:
            return
        if t_ns == self.last_tick and self.last_force is not None:
            self._send(t_ns, self.last_force)  # the world re-sent this step: answer again
            return
        self.last_tick = t_ns
        self._publish(t_ns)

    def _on_start(self, _msg: Empty) -> None:
        """The start signal: the profile's t = 0 is fixed at the next tick (``_publish``)."""
        if self.profile_start_ns is None:
            self.start_heard = True

    def _fix_profile_start(self, t_ns: int) -> None:
        """The profile's t = 0: the period after the first tick that comes after the start
        signal. The tick of the period the signal was sent in may still be on its way when
        the signal arrives, so "the tick after the last one seen" could fall before the
        signal; the run's window (``swarm_bringup.rundata.run_window``) starts at the first
        period at or after it, so the profile never starts before the window does (at most a
        period after it)."""
        h = int(round(self.scenario.period * 1e9))
        self.profile_start_ns = (max(t_ns, -1) // h + 1) * h
        self.start_heard = False
        self.get_logger().info(f'start signal: the profile starts at t = '
                               f'{self.profile_start_ns / 1e9:.3f} s')

    def _on_timer(self) -> None:
        self._publish(self.get_clock().now().nanoseconds)

    def _publish(self, t_ns: int) -> None:
        if self.start_heard:
            self._fix_profile_start(t_ns)
        requested = self.operator_force(t_ns / 1e9)
        force = clip_force(requested, self.scenario.f_bar) * self.safety.factor()
        if np.linalg.norm(requested) > self.scenario.f_bar and \
                self.mode not in ('twist', 'joy'):  # tracking saturates while it accelerates
            self.get_logger().warning(
                f'|f| = {np.linalg.norm(requested):.4g} saturated at f_bar = '
                f'{self.scenario.f_bar:g}', throttle_duration_sec=5.0)
        self.last_force = force
        self._send(t_ns, force)

    def _send(self, t_ns: int, force: np.ndarray) -> None:
        self.force_pub.publish(self.force_wire.fill(t_ns, force))
        self.feedback_pub.publish(self.force_wire.fill(t_ns, -force))


def main(args: list[str] | None = None) -> int:
    return run_node(MasterBridge, args)


if __name__ == '__main__':
    sys.exit(main())
