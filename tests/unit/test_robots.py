"""The robot path without processes: the robots file (every problem at once), the emulated
hardware (diff_drive_controller behaviour, motion capture), the velocity estimate, the
reference model, the speed-limit check, and the runner's plan and options for
``--plant emulated|robots``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from swarm_bringup.cli import build_parser
from swarm_bringup.launch_plan import launch_plan
from swarm_bringup.runconfig import RunConfig, usage_problem
from swarm_teleop_core.emulation import DiffDriveFleet, DiffDriveParams, MocapChannel, \
    MocapParams, quaternion_yaw, yaw_quaternion
from swarm_teleop_core.errors import ScenarioError, SwarmTeleopError
from swarm_teleop_core.robots import parse_robots, reference_step, VelocityFilter
from swarm_teleop_core.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
UNICYCLES = ROOT / 'config' / 'scenarios' / 'unicycles.yaml'
DEFAULT = ROOT / 'config' / 'scenarios' / 'default.yaml'


def test_robots_file_every_problem_at_once():
    s = load_scenario(UNICYCLES)
    data = {'robots': {1: {'body': 'a', 'command_type': 'wrench'},
                       2: {'body': 'a', 'v_max': 0.5},
                       3: {'pose_topic': '/x'},
                       7: {'body': 'g'}}}
    with pytest.raises(ScenarioError) as err:
        parse_robots(data, s, 'robots.yaml')
    text = str(err.value)
    for expected in ('robots.7: not a slave id', 'robots.1.command_type: must be one of',
                     "robots.2.body: 'a' is also slave 1", 'robots.2.v_max: 0.5 exceeds',
                     'robots.3.body: required', 'robots.4: missing'):
        assert expected in text, text
    assert text.startswith('robots.yaml: ')


def test_robots_file_defaults_from_the_scenario():
    s = load_scenario(UNICYCLES)
    robots = parse_robots({'robots': {k: {'body': f'tb3_{k}'} for k in range(1, 5)}}, s, 'r')
    r = robots[2]
    assert (r.pose_topic, r.command_topic, r.command_type, r.model) == \
        ('vrpn_mocap/tb3_2/pose', 'tb3_2/cmd_vel', 'twist_stamped', 'unicycle')
    assert (r.v_max, r.w_max) == (0.22, 2.84)


def test_diff_drive_stops_half_a_second_after_the_last_command_and_limits_wheels():
    p = DiffDriveParams()
    fleet = DiffDriveFleet(np.zeros((1, 2)), np.zeros(1), p)
    fleet.command(0, 1.0, 0.0, 0.0)  # more than the wheels allow
    t = 0.0
    while t < 0.45:
        fleet.step(0.005, t)
        t += 0.005
    v, w = fleet.body_velocity()
    assert v[0] == pytest.approx(p.wheel_speed_max * p.wheel_radius, rel=1e-3) and w[0] == 0
    while t < 1.5:  # no command since t = 0: stopped after cmd_timeout
        fleet.step(0.005, t)
        t += 0.005
    v, _ = fleet.body_velocity()
    assert abs(v[0]) < 1e-6 and fleet.xy[0, 0] > 0.1 and abs(fleet.xy[0, 1]) < 1e-9


def test_diff_drive_acceleration_is_limited_and_first_order():
    p = DiffDriveParams(wheel_accel_max=10.0)
    fleet = DiffDriveFleet(np.zeros((1, 2)), np.zeros(1), p)
    fleet.command(0, 0.1, 0.0, 0.0)
    fleet.step(0.01, 0.0)
    assert fleet.wheels[0, 0] == pytest.approx(0.1)  # 10 rad/s^2 for 10 ms
    fleet.step(0.01, 0.01)
    assert fleet.wheels[0, 0] < 0.1 / p.wheel_radius  # still rising


def test_mocap_latency_and_dropouts():
    channel = MocapChannel(50, MocapParams(latency=0.02, dropout=0.1), seed=1)
    channel.capture(0.0, np.zeros((50, 2)), np.zeros(50))
    assert channel.due(0.019) == []
    (seen, xy, th), = channel.due(0.02)
    assert 0 < (~seen).sum() < 20 and np.abs(xy).max() < 0.01 and xy.std() > 0
    assert quaternion_yaw(*yaw_quaternion(2.5)) == pytest.approx(2.5)


def test_velocity_filter_and_reference_model():
    f = VelocityFilter(2, tau=0.0)
    assert f.update(0, np.array([0.0, 0.0]))
    assert f.update(10_000_000, np.array([0.01, 0.0]))
    np.testing.assert_allclose(f.velocity, [1.0, 0.0])
    assert not f.update(10_000_000, np.array([0.0, 0.0]))  # not newer
    assert not f.update(20_000_000, np.array([np.nan, 0.0]))
    x, v = reference_step(np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 2.0]), 2.0, 0.1)
    np.testing.assert_allclose(x, [0.1, 0.005])
    np.testing.assert_allclose(v, [1.0, 0.1])


def _config(tmp_path, *argv, scenario=UNICYCLES):
    args = build_parser().parse_args([str(scenario), '--out', str(tmp_path), *argv])
    return RunConfig.from_args(args, environ={'ROS_DOMAIN_ID': '42'})


def test_emulated_plan_has_network_bridges_emulator_and_no_simulator(tmp_path):
    config = _config(tmp_path, '--plant', 'emulated')
    assert config.mode == 'realtime' and config.compute_delay_steps >= 2
    plan = launch_plan(config)
    assert 'world_sim' not in plan.names and plan.world == 'swarm_network'
    assert {'swarm_network', 'robot_emulator', 'robot_bridge', 'master_bridge'} <= \
        set(plan.names)
    assert plan['robot_bridge'].arguments[:2] == ('--slaves', '1-4')
    epochs = {plan[n].parameters['clock_epoch_ns'] for n in
              ('swarm_network', 'robot_emulator', 'robot_bridge')}
    assert len(epochs) == 1


def test_robot_runs_hold_the_bridges_until_the_watchdog_is_heard(tmp_path):
    """With a watchdog the master and robot bridges start stopped (fail-safe start-up); in
    sim the master does not wait (a lockstep run's forces must not depend on discovery), and
    without a watchdog nothing waits for one."""
    def waits(*argv, scenario=UNICYCLES):
        plan = launch_plan(_config(tmp_path, *argv, scenario=scenario))
        return {name: plan[name].parameters.get('wait_for_watchdog', False) for name in
                ('master_bridge', 'robot_bridge') if name in plan.names}
    assert waits('--plant', 'emulated') == {'master_bridge': True, 'robot_bridge': True}
    assert waits('--plant', 'emulated', '--no-safety') == \
        {'master_bridge': False, 'robot_bridge': False}
    assert waits(scenario=DEFAULT) == {'master_bridge': False}
    emulated = launch_plan(_config(tmp_path, '--plant', 'emulated'))
    assert emulated['safety_watchdog'].parameters['silent_until_inputs'] is True
    sim = launch_plan(_config(tmp_path, scenario=DEFAULT))
    assert sim['safety_watchdog'].parameters.get('silent_until_inputs', False) is False


def test_the_watchdog_stops_a_robot_off_its_reference_by_the_smallest_e_max(tmp_path):
    """--plant robots: the watchdog's tracking rule takes the smallest tracking_error (e_max)
    of the holonomic robots; unicycles have none (the rule stays off)."""
    n = load_scenario(DEFAULT).n_slaves
    robots = tmp_path / 'robots.yaml'
    robots.write_text('robots:\n' + ''.join(
        f'  {i}: {{body: cf_{i}, model: point_mass, v_max: 0.5, tracking_error: '
        f'{0.02 * i:g}}}\n' for i in range(1, n + 1)))
    plan = launch_plan(_config(tmp_path, '--plant', 'robots', '--robots', str(robots),
                               scenario=DEFAULT))
    assert plan['safety_watchdog'].parameters['tracking_error'] == pytest.approx(0.02)
    emulated = launch_plan(_config(tmp_path, '--plant', 'emulated'))
    assert 'tracking_error' not in emulated['safety_watchdog'].parameters


def test_plant_options_checked(tmp_path):
    parser = build_parser()
    args = parser.parse_args([str(UNICYCLES), '--out', str(tmp_path), '--plant', 'robots'])
    assert '--robots FILE' in usage_problem(args)
    args = parser.parse_args([str(UNICYCLES), '--out', str(tmp_path), '--plant', 'emulated',
                              '--mode', 'lockstep'])
    assert 'realtime' in usage_problem(args)
    with pytest.raises(SwarmTeleopError, match='model: unicycle'):
        _config(tmp_path, '--plant', 'emulated', scenario=DEFAULT)
    bad = tmp_path / 'robots.yaml'
    bad.write_text('robots: {1: {body: a}}\n')
    with pytest.raises(ScenarioError, match='robots.2: missing'):
        _config(tmp_path, '--plant', 'robots', '--robots', str(bad))


def test_speed_limits_of_a_unicycle_are_the_tighter_of_v_max_and_d_w_max():
    from swarm_teleop_core.limits import speed_limits
    s = load_scenario(UNICYCLES)
    np.testing.assert_allclose(speed_limits(s), [min(0.22, 0.05 * 2.84)] * 4)
    assert np.isinf(speed_limits(load_scenario(DEFAULT))).all()


def test_the_bridges_adapter_table_unicycle_and_holonomic():
    import math
    from robot_bridge.bridge import ADAPTERS, HolonomicAdapter, UnicycleAdapter
    from swarm_teleop_core.models import PointMass, Unicycle
    from swarm_teleop_core.robots import Robot
    assert ADAPTERS == {'unicycle': UnicycleAdapter, 'point_mass': HolonomicAdapter}
    uni = UnicycleAdapter(Unicycle(mass=1.0, lookahead=0.05, v_max=0.22, w_max=2.84),
                          Robot(1, 'a', 'p', 'pose', 'c', 'twist', 'unicycle', 0.22, 2.84, 0))
    vx, vy, w, cut = uni.command(np.array([1.0, 0.0]), np.zeros(2), 0.0, 0.02)
    assert (vx, vy, w, cut) == (pytest.approx(0.02), 0.0, 0.0, False)  # a.e dt, no turn
    robot = Robot(2, 'b', 'p', 'pose', 'c', 'twist', 'point_mass', 0.5, math.inf, 0.0)
    holo = HolonomicAdapter(PointMass(2.0), robot)
    holo.state_point(np.zeros(2), 0.0)
    vx, vy, w, cut = holo.command(np.array([0.0, 2.0]), np.zeros(2), math.pi / 2, 0.1)
    # reference: v = (0, 0.1), x = (0, 0.005); setpoint (0, 0.1 + 2 * 0.005) in the world,
    # which is straight ahead (body x) for a robot facing +y
    assert vx == pytest.approx(0.11) and vy == pytest.approx(0.0, abs=1e-12) and not cut
    _, _, _, cut = holo.command(np.array([0.0, 200.0]), np.zeros(2), 0.0, 0.1)
    assert cut and holo.limited['v'] == 1
    # the tracking error is the robot's distance to its reference (NaN before one)
    x = holo.x.copy()
    assert holo.tracking_error(x + [0.03, 0.04]) == pytest.approx(0.05)
    assert math.isnan(HolonomicAdapter(PointMass(2.0), robot).tracking_error(np.zeros(2)))
    assert not hasattr(uni, 'tracking_error')  # a unicycle's state is measured, not a model


def test_the_bridges_fast_stop_per_plant_and_only_with_a_watchdog(tmp_path):
    """--stale-frames: emulated 5 (the emulator's independent 2 % dropouts), robots 3, set by
    the option; the e-stop is raised only where a watchdog runs to resume it."""
    def bridge(*argv):
        params = launch_plan(_config(tmp_path, *argv))['robot_bridge'].parameters
        return params['stale_frames'], params['raise_estop']
    assert bridge('--plant', 'emulated') == (5, True)
    assert bridge('--plant', 'emulated', '--stale-frames', '3') == (3, True)
    assert bridge('--plant', 'emulated', '--no-safety') == (5, False)
    parser = build_parser()
    for bad, why in ((['--stale-frames', '-1'], 'must be in'),
                     (['--stale-frames', '15'], 'must be in')):
        args = parser.parse_args([str(UNICYCLES), '--out', str(tmp_path), '--plant',
                                  'emulated', *bad])
        with pytest.raises(Exception, match=why):
            RunConfig.from_args(args)
    args = parser.parse_args([str(DEFAULT), '--out', str(tmp_path), '--stale-frames', '3'])
    with pytest.raises(Exception, match='only with --plant emulated or robots'):
        RunConfig.from_args(args)


def test_bodies_are_judged_together_only_within_one_motion_capture_source():
    """A body of another driver, or with another declared latency, arrives on another
    schedule: comparing its frames with the others' would lose it on every frame."""
    from robot_bridge.bridge import ProcessFrames
    from swarm_teleop_core.robots import Robot

    def robot(k, topic, latency=0.02):
        return Robot(k, f'b{k}', topic, 'pose', f'b{k}/cmd_vel', 'twist', 'unicycle', 0.2,
                     2.0, 0, mocap_latency=latency)
    assert ProcessFrames.source_of(robot(1, '/vrpn_mocap/b1/pose')) == ('vrpn_mocap', 0.02)
    assert ProcessFrames.source_of(robot(2, 'vrpn_mocap/b2/pose')) == ('vrpn_mocap', 0.02)
    assert ProcessFrames.source_of(robot(3, '/natnet/b3/pose'))[0] == 'natnet'
    assert ProcessFrames.source_of(robot(4, '/vrpn_mocap/b4/pose', 0.05)) != \
        ProcessFrames.source_of(robot(1, '/vrpn_mocap/b1/pose'))
