"""world_sim as a real process: range gating, operator force only on slave 1, bad forces."""

from __future__ import annotations

import time

from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from std_msgs.msg import Empty
from swarm_ros_common import codec, LATCHED_QOS, stamp_ns
from swarm_teleop_core import topics
from swarm_teleop_interfaces.msg import TreeLinks, WorldStatus

from .harness import odom_state, TWO_SLAVES, wrench, write_scenario


def _start_world(system, scenario, **params) -> None:
    # slave 1 never answers: after one missed step the world stops waiting for it
    settings = dict(scenario_file=str(scenario), clock_mode='lockstep', step_timeout=0.05,
                    startup_timeout=0.05, absent_after_missed=1, physics='point_mass')
    system.start('world_sim', 'world_sim_node', 'world_sim', **{**settings, **params})


def test_range_gating_stops_and_resumes_relays(system, tmp_path) -> None:
    scenario = write_scenario(tmp_path, TWO_SLAVES)
    probe = system.probe
    target = {'x': 1.6}
    force_pub = probe.publisher(topics.cmd_force(2), WrenchStamped)

    def drive_slave2(msg: Odometry) -> None:  # the probe plays slave 2's controller
        t, x, v = odom_state(msg)
        f = 20.0 * (np.array([target['x'], 0.0]) - x) - 12.0 * v
        force_pub.publish(wrench(t, topics.slave_name(2), f))

    odom2 = probe.subscribe(topics.odom(2), Odometry, drive_slave2)
    to_1 = probe.subscribe(topics.relay(1, 2), PoseStamped)
    to_2 = probe.subscribe(topics.relay(2, 1), PoseStamped)
    links = probe.subscribe(topics.WORLD_LINKS, TreeLinks)
    _start_world(system, scenario, expect_operator=False)

    def link(k: int = -1) -> tuple[int, float, bool]:
        return len(links), links[k].length[0], links[k].margin[0] > 0.0

    probe.spin_until(lambda: len(links) > 0 and not link()[2], 30, 'the link to go out of range',
                     system.group)
    out_count = (len(to_1), len(to_2))
    t_out = odom_state(odom2[-1])[0]
    # stay out of range for a while: nothing may be delivered
    probe.spin_until(lambda: odom_state(odom2[-1])[0] > t_out + 1_000_000_000, 30,
                     'one more second of sim time', system.group)
    assert link()[1] >= 1.0
    late = [stamp_ns(m.header.stamp) for m in to_1[out_count[0]:] + to_2[out_count[1]:]]
    assert all(t < t_out for t in late), 'a relay was delivered while out of range'
    assert all(stamp_ns(m.header.stamp) < t_out for m in to_1[-3:])
    # bring slave 2 back within r: both directions resume
    target['x'] = 0.5
    probe.spin_until(lambda: link()[2], 30, 'the link to come back', system.group)
    probe.spin_until(lambda: len(to_1) > out_count[0] + 3 and len(to_2) > out_count[1] + 3, 30,
                     'relays to resume', system.group)
    p = to_1[-1].pose.position
    assert np.hypot(p.x, p.y) < 1.0


def test_operator_force_moves_only_slave1_and_is_clipped(system, tmp_path) -> None:
    scenario = write_scenario(tmp_path, TWO_SLAVES)
    probe = system.probe
    operator = probe.publisher(topics.OPERATOR_FORCE, WrenchStamped)
    impostor = probe.publisher(topics.cmd_force(2), WrenchStamped)
    bad = probe.publisher(topics.cmd_force(1), WrenchStamped)

    def act(msg: Odometry) -> None:
        t = odom_state(msg)[0]
        impostor.publish(wrench(t, 'operator', [500.0, 500.0]))  # claims to be the operator
        bad.publish(wrench(t, topics.slave_name(1), [float('nan'), 0.0]))
        operator.publish(wrench(t, topics.slave_name(2), [30.0, 40.0]))  # |f| = 50 > f_bar

    odom1 = probe.subscribe(topics.odom(1), Odometry, act)
    odom2 = probe.subscribe(topics.odom(2), Odometry)
    # once slaves 1 and 2 are absent (step 0) only the operator is waited for; a generous
    # step_timeout so that a slow test process never makes the world step without its force
    _start_world(system, scenario, expect_operator=True, step_timeout=5.0)
    probe.spin_until(lambda: len(odom1) > 0 and odom_state(odom1[-1])[0] >= 2_000_000_000, 60,
                     '2 s of sim time', system.group)
    ta, _, va = next(odom_state(m) for m in odom1 if odom_state(m)[0] >= 500_000_000)
    tb, _, vb = odom_state(odom1[-1])
    t2, x2, v2 = odom_state(odom2[-1])
    # slave 1: f clipped to f_bar = 2 along (0.6, 0.8), m_1 = 1 (start-up steps may miss f)
    np.testing.assert_allclose(vb - va, 2.0 * np.array([0.6, 0.8]) * (tb - ta) / 1e9,
                               rtol=1e-9)
    # slave 2: neither the impostor's force nor the operator's reached it
    np.testing.assert_allclose(v2, 0.0, atol=1e-12)
    np.testing.assert_allclose(x2, [0.5, 0.0], atol=1e-12)


@pytest.mark.parametrize('field, value, message', [
    ('clock_mode', 'sometimes', 'clock_mode: must be one of lockstep, realtime'),
    ('physics', 'bullet', 'physics: must be one of mujoco, point_mass'),
])
def test_bad_parameters_exit_2_with_reason(system, tmp_path, field, value, message) -> None:
    scenario = write_scenario(tmp_path, TWO_SLAVES)
    system.start('world_sim', 'world_sim_node', 'world_sim',
                 scenario_file=str(scenario), **{field: value})
    node = system.group.nodes[0]
    assert node.popen.wait(timeout=30) == 2
    log = system.group.tail('world_sim', 5)
    assert message in log and 'Traceback' not in log


def test_bad_scenario_exits_2(system, tmp_path) -> None:
    data = dict(TWO_SLAVES, radius=-1.0)
    scenario = write_scenario(tmp_path, data)
    system.start('world_sim', 'world_sim_node', 'world_sim', scenario_file=str(scenario))
    assert system.group.nodes[0].popen.wait(timeout=30) == 2
    log = system.group.tail('world_sim', 5)
    assert 'radius: must be positive' in log and 'Traceback' not in log


def test_step_0_waits_for_the_recorders_start_signal(system, tmp_path) -> None:
    scenario = write_scenario(tmp_path, TWO_SLAVES)
    system.start('world_sim', 'world_sim_node', 'world_sim', scenario_file=str(scenario),
                 clock_mode='lockstep', startup_timeout=60.0, expect_operator=False,
                 wait_for_start_signal=True, physics='point_mass')
    probe = system.probe
    states = [probe.subscribe(topics.odom(i), Odometry) for i in (1, 2)]
    probe.spin_until(lambda: probe.node.count_publishers(topics.odom(2)) > 0, 60,
                     'world_sim to come up', system.group)
    # subscribed and matched, but no signal: for a second (a negative check) nothing steps
    quiet_until = time.monotonic() + 1.0
    while time.monotonic() < quiet_until:
        probe.executor.spin_once(timeout_sec=0.05)
    assert states == [[], []]
    probe.node.create_publisher(Empty, topics.WORLD_START, LATCHED_QOS).publish(Empty())
    probe.spin_until(lambda: all(states), 30, 'step 0 after the start signal', system.group)
    assert stamp_ns(states[0][0].header.stamp) == 0


@pytest.mark.parametrize('answering', [(1, 2), (2,)], ids=['every slave answers',
                                                           'slave 1 is silent'])
def test_realtime_monitoring_goes_out_once_per_step_after_the_answers_or_the_next_states(
        system, tmp_path, answering) -> None:
    """Realtime: /world/links and /world/status of a step go out once every slave answered
    it, or, when one did not, after the next step's states; either way exactly once per
    step, in order, with the step's own stamp, the last step included."""
    scenario = write_scenario(tmp_path, TWO_SLAVES)
    probe = system.probe
    forces = {i: probe.publisher(topics.cmd_force(i), WrenchStamped) for i in answering}

    def answer(i: int):
        return lambda msg: forces[i].publish(wrench(odom_state(msg)[0], topics.slave_name(i),
                                                    [0.0, 0.0]))

    for i in (1, 2):
        probe.subscribe(topics.odom(i), Odometry, answer(i) if i in answering else None)
    links = probe.subscribe(topics.WORLD_LINKS, TreeLinks)
    status = probe.subscribe(topics.WORLD_STATUS, WorldStatus)
    # a slow pace (0.25 real-time): a busy machine must not make the steps overload
    system.start('world_sim', 'world_sim_node', 'world_sim', scenario_file=str(scenario),
                 clock_mode='realtime', physics='point_mass', real_time_factor=0.25,
                 on_overload='warn', duration=1.0, exit_at_end=True, linger=0.5,
                 min_subscribers=1)
    probe.spin_until(lambda: len(status) > 0 and codec.decode_world_status(
        status[-1])['sim_time'] >= 1.0 - 1e-9 and len(links) >= 51, 60,
        'the last step\'s monitoring', system.group)
    steps = [round(stamp_ns(m.header.stamp) / 20_000_000) for m in links]
    assert steps == list(range(51)), 'each step\'s /world/links exactly once, in order'
    assert [codec.decode_world_status(m)['step'] for m in status] == list(range(51))
    assert [stamp_ns(m.header.stamp) for m in status] == [k * 20_000_000 for k in range(51)]
