"""master_bridge as a real process: profile, clipping, non-finite input, timeout, spring."""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Empty
from swarm_ros_common import LATCHED_QOS, stamp, stamp_ns
from swarm_teleop_core import topics

from .harness import DEFAULT_SCENARIO, ROOT


def _force(msg: WrenchStamped) -> np.ndarray:
    return np.array([msg.wrench.force.x, msg.wrench.force.y])


class Ticker:
    """Plays the world's /clock and collects the bridge's answers per tick."""

    def __init__(self, system) -> None:
        self.probe = system.probe
        self.group = system.group
        self.clock = self.probe.publisher(topics.CLOCK, Clock)
        self.forces = self.probe.subscribe(topics.OPERATOR_FORCE, WrenchStamped)
        self.feedback = self.probe.subscribe(topics.OPERATOR_FEEDBACK, WrenchStamped)
        self.t_ns = 0

    def tick(self, before=None) -> np.ndarray:
        """Advance the clock by 20 ms; return the force stamped with the new time."""
        self.t_ns += 20_000_000
        if before is not None:
            before()
        mine = [m for m in self.forces if stamp_ns(m.header.stamp) == self.t_ns]

        def answered() -> bool:
            mine[:] = [m for m in self.forces if stamp_ns(m.header.stamp) == self.t_ns]
            if not mine:
                self.clock.publish(Clock(clock=stamp(self.t_ns)))  # repeated until heard
            return bool(mine)
        self.probe.spin_until(answered, 30, f'the bridge to answer t = {self.t_ns}', self.group)
        return _force(mine[-1])


def test_profile_mode_follows_the_scenario(system) -> None:
    system.start('bridge', 'master_bridge_node', 'master_bridge',
                 params_file=str(ROOT / 'config' / 'params' / 'master_bridge.yaml'),
                 scenario_file=str(DEFAULT_SCENARIO))
    ticker = Ticker(system)
    np.testing.assert_allclose(ticker.tick(), [5.0, 0.0])
    ticker.t_ns = 12_000_000_000
    np.testing.assert_allclose(ticker.tick(), [0.0, 0.0])
    system.probe.spin_until(lambda: any(stamp_ns(m.header.stamp) == 20_000_000
                                        for m in ticker.feedback), 10, 'feedback')
    feedback = [m for m in ticker.feedback if stamp_ns(m.header.stamp) == 20_000_000]
    np.testing.assert_allclose(_force(feedback[0]), [-5.0, 0.0])


def test_topic_mode_clips_ignores_nan_and_times_out(system) -> None:
    system.start('bridge', 'master_bridge_node', 'master_bridge',
                 scenario_file=str(DEFAULT_SCENARIO), mode='topic', input_timeout=0.3)
    ticker = Ticker(system)
    device = system.probe.publisher(topics.MASTER_WRENCH_INPUT, WrenchStamped)

    def send(fx: float, fy: float):
        def publish() -> None:
            msg = WrenchStamped()
            msg.wrench.force.x, msg.wrench.force.y = fx, fy
            device.publish(msg)
        return publish

    # no input yet: f = 0
    np.testing.assert_allclose(ticker.tick(), [0.0, 0.0])
    # 30 x 40 N requested: saturated at f_bar = 5 keeping the direction
    ticker.tick(send(30.0, 40.0))
    system.probe.spin_until(lambda: np.allclose(ticker.tick(), [3.0, 4.0]), 10, 'clipped force')
    # a NaN input is ignored: the last valid input still holds
    ticker.tick(send(float('nan'), 1.0))
    np.testing.assert_allclose(ticker.tick(), [3.0, 4.0])
    # silence longer than input_timeout: f = 0
    holder = {'f': None}

    def zero() -> bool:
        holder['f'] = ticker.tick()
        return np.allclose(holder['f'], 0.0)
    system.probe.spin_until(zero, 10, 'the input to time out')


def test_spring_mode_couples_handle_and_slave1(system) -> None:
    system.start('bridge', 'master_bridge_node', 'master_bridge',
                 scenario_file=str(DEFAULT_SCENARIO), mode='spring', spring_stiffness=2.0,
                 spring_damping=1.0, handle_scale=2.0, input_timeout=5.0)
    ticker = Ticker(system)
    handle = system.probe.publisher(topics.MASTER_HANDLE_POSE, PoseStamped)
    slave1 = system.probe.publisher(topics.odom(1), Odometry)

    def inputs() -> None:
        pose = PoseStamped()
        pose.pose.position.x = 0.5  # -> 1.0 m in the slave workspace
        handle.publish(pose)
        odom = Odometry()
        odom.child_frame_id = 'slave_1'
        odom.pose.pose.position.x = 0.25
        odom.twist.twist.linear.y = 0.5
        slave1.publish(odom)

    expected = 2.0 * np.array([0.75, 0.0]) - 1.0 * np.array([0.0, 0.5])
    system.probe.spin_until(lambda: np.allclose(ticker.tick(inputs), expected), 10,
                            'the spring force')


def test_twist_mode_tracks_the_velocity_with_slave_1_and_saturates_at_f_bar(system) -> None:
    """What teleop_twist_keyboard, joystick teleop and Foxglove's teleop panel publish: a
    velocity, tracked with slave 1's (its odometry): f = c v_cmd + k_v (v_cmd - v_1)."""
    from geometry_msgs.msg import Twist
    system.start('bridge', 'master_bridge_node', 'master_bridge',
                 scenario_file=str(DEFAULT_SCENARIO), mode='twist', velocity_gain=4.0,
                 velocity_feedforward=2.0, twist_topic='/teleop/cmd_vel', input_timeout=0.3)
    ticker = Ticker(system)
    device = system.probe.publisher('/teleop/cmd_vel', Twist)
    slave1 = system.probe.publisher(topics.odom(1), Odometry)

    def send(vx: float, vy: float, v1x: float = 0.0):
        def publish() -> None:
            msg = Twist()
            msg.linear.x, msg.linear.y = vx, vy
            device.publish(msg)
            odom = Odometry()
            odom.child_frame_id = 'slave_1'
            odom.twist.twist.linear.x = v1x
            slave1.publish(odom)
        return publish
    np.testing.assert_allclose(ticker.tick(), [0.0, 0.0])
    # at rest: 2 * 0.5 + 4 * 0.5 = 3, 2 * 0.25 + 4 * 0.25 = 1.5
    system.probe.spin_until(lambda: np.allclose(ticker.tick(send(0.5, 0.25)), [3.0, 1.5]), 10,
                            'f = (c + k_v) v at rest')
    # slave 1 at 0.4 m/s along x: 2 * 0.5 + 4 * 0.1 = 1.4
    system.probe.spin_until(lambda: np.allclose(ticker.tick(send(0.5, 0.25, 0.4)), [1.4, 1.5]),
                            10, 'the feedback of the velocity error')
    system.probe.spin_until(lambda: np.allclose(ticker.tick(send(3.0, 4.0)), [3.0, 4.0]), 10,
                            'the force saturated at f_bar = 5')
    system.probe.spin_until(lambda: np.allclose(ticker.tick(), 0.0), 10, 'the input timeout')


def test_twist_mode_follows_twist_stamped_publishers_too(system) -> None:
    """Jazzy's diff_drive_controller and Nav2 publish TwistStamped: ``twist_type: auto``
    subscribes with the type the topic's publishers offer."""
    from geometry_msgs.msg import TwistStamped
    system.start('bridge', 'master_bridge_node', 'master_bridge',
                 scenario_file=str(DEFAULT_SCENARIO), mode='twist', input_timeout=0.3)
    ticker = Ticker(system)
    device = system.probe.publisher(topics.OPERATOR_COMMAND, TwistStamped)

    def send() -> None:
        msg = TwistStamped()
        msg.twist.linear.x, msg.twist.linear.y = 0.2, -0.4
        device.publish(msg)
    system.probe.spin_until(lambda: np.allclose(ticker.tick(send), [1.0, -2.0]), 30,
                            'the stamped command, at 5 N per m/s')
    system.probe.spin_until(lambda: np.allclose(ticker.tick(), 0.0), 10, 'the input timeout')


def test_joy_mode_maps_axes_and_moves_only_with_the_deadman_held(system) -> None:
    from sensor_msgs.msg import Joy
    system.start('bridge', 'master_bridge_node', 'master_bridge',
                 params_file=str(ROOT / 'config' / 'params' / 'master_bridge.yaml'),
                 scenario_file=str(DEFAULT_SCENARIO), mode='joy', enable_turbo_button=2,
                 input_timeout=0.3)
    ticker = Ticker(system)
    joy = system.probe.publisher(topics.OPERATOR_JOY, Joy)

    def send(axes, buttons):
        return lambda: joy.publish(Joy(axes=axes, buttons=buttons))
    # axis 1 -> x, axis 0 -> y; 0.5 m/s at full deflection, 5 N per m/s
    system.probe.spin_until(
        lambda: np.allclose(ticker.tick(send([0.4, 1.0], [1, 0, 0])), [2.5, 1.0]), 30,
        'the deadman held: the sticks command')
    # turbo: 1 m/s at full deflection -> 5 N, and 2 N along y: saturated at f_bar keeping
    # the direction
    expected = 5.0 * np.array([5.0, 2.0]) / np.hypot(5.0, 2.0)
    system.probe.spin_until(
        lambda: np.allclose(ticker.tick(send([0.4, 1.0], [0, 0, 1])), expected), 10, 'turbo')
    # released with the stick still deflected: zero at once, not after the timeout
    system.probe.spin_until(
        lambda: np.allclose(ticker.tick(send([0.4, 1.0], [0, 0, 0])), 0.0), 10,
        'the deadman released')
    system.probe.spin_until(
        lambda: np.allclose(ticker.tick(send([0.4, 1.0], [1, 0, 0])), [2.5, 1.0]), 10,
        'held again')
    system.probe.spin_until(lambda: np.allclose(ticker.tick(), 0.0), 10, 'the input timeout')


def test_a_bad_joy_mapping_is_refused_with_the_parameter_named(tmp_path) -> None:
    import subprocess
    from swarm_bringup.processes import executable
    done = subprocess.run([str(executable('master_bridge_node', 'master_bridge')), '--ros-args',
                           '-p', f'scenario_file:={DEFAULT_SCENARIO}', '-p', 'mode:=joy',
                           '-p', 'enable_button:=-1', '-p', 'enable_turbo_button:=-1'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert 'enable_button: require_enable_button needs an enable' in done.stderr
    assert 'Traceback' not in done.stderr


def test_a_plant_s_profile_plays_from_the_start_signal(system) -> None:
    """profile_from_start (robot plants, whose run clock counts from the nodes' start): no
    force before /world/start, then the profile from its t = 0 (5 N until 10 s) on the first
    tick after it, whatever the run clock reads."""
    system.start('bridge', 'master_bridge_node', 'master_bridge',
                 params_file=str(ROOT / 'config' / 'params' / 'master_bridge.yaml'),
                 scenario_file=str(DEFAULT_SCENARIO), profile_from_start=True)
    ticker = Ticker(system)
    ticker.t_ns = 5_000_000_000  # the profile pushes at 5 s: not before the start signal
    np.testing.assert_allclose(ticker.tick(), [0.0, 0.0])
    ticker.t_ns = 20_000_000_000  # the profile would be over at 20 s: not from the start
    np.testing.assert_allclose(ticker.tick(), [0.0, 0.0])
    start = system.probe.node.create_publisher(Empty, topics.WORLD_START, LATCHED_QOS)
    start.publish(Empty())
    system.probe.spin_until(lambda: np.allclose(ticker.tick(), [5.0, 0.0]), 30,
                            'the profile from the start signal', system.group)
