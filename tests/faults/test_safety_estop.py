"""The safety layer as real processes: safety_watchdog raises the latched e-stop, the master
bridge obeys it within a period, a hostile false clears nothing, resume needs fresh poses.

The probe plays the plant (states, link table, /clock) and the slaves (commands) with stamps
it chooses, so every rule is tripped by sim time, never by how fast this machine is."""

from __future__ import annotations

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool
from std_srvs.srv import Trigger
from swarm_ros_common import LATCHED_QOS, stamp, stamp_ns
from swarm_teleop_core import topics
from swarm_teleop_interfaces.msg import SafetyStatus, TreeLinks

from tests.integration.harness import TWO_SLAVES, wrench, write_scenario

H = 20_000_000  # ns


class Plant:
    """The probe's stand-in for the world and the slaves, one step per ``step()``."""

    def __init__(self, system) -> None:
        self.probe = probe = system.probe
        self.system = system
        self.k = 0
        self.states = [probe.publisher(topics.odom(i), Odometry) for i in (1, 2)]
        self.commands = [probe.publisher(topics.cmd_force(i), WrenchStamped) for i in (1, 2)]
        self.links = probe.publisher(topics.WORLD_LINKS, TreeLinks)
        self.clock = probe.publisher(topics.CLOCK, Clock)
        self.silent: set[int] = set()  # slaves (1-based) whose state is not published
        self.position_of = {1: [0.0, 0.0], 2: [0.5, 0.0]}
        self.margin = 0.5
        self.send_links = True

    def step(self) -> int:
        t = self.k * H
        for i in (1, 2):
            if i not in self.silent:
                msg = Odometry()
                msg.header.stamp = stamp(t)
                msg.header.frame_id, msg.child_frame_id = 'world', topics.slave_name(i)
                msg.pose.pose.position.x, msg.pose.pose.position.y = self.position_of[i]
                self.states[i - 1].publish(msg)
            self.commands[i - 1].publish(wrench(t, topics.slave_name(i), [0.0, 0.0]))
        links = TreeLinks(radius=1.0, slave_i=[1], slave_j=[2], length=[1.0 - self.margin],
                          rate=[0.0], margin=[self.margin])
        links.header.stamp = stamp(t)
        if self.send_links:
            self.links.publish(links)
        self.clock.publish(Clock(clock=stamp(t)))
        self.k += 1
        self.probe.executor.spin_once(timeout_sec=0.005)
        return t

    def run_until(self, predicate, what: str, steps: int = 2000) -> None:
        for _ in range(steps):
            if predicate():
                return
            self.step()
        raise AssertionError(f'not within {steps} steps: {what}')

    def call(self, service: str) -> Trigger.Response:
        client = self.probe.node.create_client(Trigger, service)
        self.probe.spin_until(client.service_is_ready, 60, service, self.system.group)
        future = client.call_async(Trigger.Request())
        self.run_until(future.done, f'the answer of {service}')
        return future.result()


def _start(system, tmp_path, with_bridge: bool = False) -> tuple[Plant, list, list]:
    data = dict(TWO_SLAVES, operator={'f_bar': 2.0,
                                      'profile': [{'until': 1000.0, 'force': [1.0, 0.0]}]})
    scenario = write_scenario(tmp_path, data)
    system.start('safety_watchdog', 'swarm_safety', 'safety_watchdog',
                 scenario_file=str(scenario), pose_timeout=0.05, command_timeout=0.25,
                 plant_timeout=60.0, pose_startup=0.1)  # the tests' faults come after it
    if with_bridge:
        system.start('master_bridge', 'master_bridge_node', 'master_bridge',
                     scenario_file=str(scenario), mode='profile')
    probe = system.probe
    estop: list[Bool] = []
    probe.node.create_subscription(Bool, topics.SAFETY_ESTOP, estop.append, LATCHED_QOS)
    status: list[SafetyStatus] = []
    probe.node.create_subscription(SafetyStatus, topics.SAFETY_STATUS, status.append,
                                   LATCHED_QOS)
    probe.spin_until(lambda: estop and status, 60, 'the watchdog\'s first e-stop state',
                     system.group)
    assert estop[-1].data is False and status[-1].stopped is False
    return Plant(system), estop, status


def test_a_stale_pose_stops_the_swarm_and_resume_waits_for_fresh_poses(system, tmp_path):
    plant, estop, status = _start(system, tmp_path)
    plant.run_until(lambda: plant.k > 10, 'ten steps')
    assert estop[-1].data is False
    plant.silent.add(2)  # slave 2's motion capture stops
    t_last = (plant.k - 1) * H  # its last pose
    plant.run_until(lambda: estop[-1].data and status[-1].stopped, 'the e-stop')
    last = status[-1]
    assert last.rule == 'pose_stale' and list(last.slaves) == [2]
    # overdue 0.05 s (2.5 periods) after its last pose, then 3 of slave 1's own states
    # after that (t_last + 0.06, 0.08, 0.10): tripped at 0.10 s by the rules
    # (swarm_teleop_core.safety); the node's 10 ms check may come a state later
    assert t_last / 1e9 + 0.10 - 1e-9 <= last.stopped_at <= t_last / 1e9 + 0.12 + 1e-9
    answer = plant.call(topics.SAFETY_RESUME)
    assert not answer.success and 'no fresh pose of slaves 2' in answer.message
    assert estop[-1].data is True
    plant.silent.clear()
    plant.step()
    answer = plant.call(topics.SAFETY_RESUME)
    assert answer.success, answer.message
    plant.run_until(lambda: not estop[-1].data, 'the e-stop to clear')
    assert status[-1].resumes == 1 and status[-1].trips == 1


@pytest.mark.parametrize('fault, rule', [('nan', 'pose_non_finite'), ('margin', 'margin'),
                                         ('at_r', 'link_at_r')])
def test_a_nan_pose_or_a_short_margin_raises_the_estop(system, tmp_path, fault, rule):
    plant, estop, status = _start(system, tmp_path)
    plant.run_until(lambda: plant.k > 5, 'five steps')
    if fault == 'nan':
        plant.position_of[2] = [float('nan'), 0.0]
    else:
        plant.margin = 0.02 if fault == 'margin' else 0.0  # stop below 0.03 r
    plant.run_until(lambda: estop[-1].data and status[-1].stopped, 'the e-stop')
    assert status[-1].rule == rule and 2 in status[-1].slaves


def test_the_bridge_sends_zero_force_on_estop_and_a_hostile_false_clears_nothing(
        system, tmp_path):
    plant, estop, status = _start(system, tmp_path, with_bridge=True)
    probe = system.probe
    forces: dict[int, np.ndarray] = {}
    probe.node.create_subscription(
        WrenchStamped, topics.OPERATOR_FORCE,
        lambda m: forces.__setitem__(stamp_ns(m.header.stamp), np.array(
            [m.wrench.force.x, m.wrench.force.y])), 100)

    def stop_and_wait_for_zero_force() -> int:
        assert plant.call(topics.SAFETY_STOP).success
        plant.run_until(lambda: estop[-1].data and status[-1].stopped, 'the e-stop')
        assert status[-1].rule == 'manual'
        plant.run_until(lambda: forces and not forces[max(forces)].any(), 'a zero force')
        return max(forces)

    def hostile_false_for_20_steps(zero_from: int) -> None:
        hostile = probe.node.create_publisher(Bool, topics.SAFETY_ESTOP, LATCHED_QOS)
        probe.spin_until(lambda: hostile.get_subscription_count() >= 2, 30,
                         'the hostile publisher to match the bridge and the probe')
        for _ in range(20):
            hostile.publish(Bool(data=False))
            plant.step()
        last_tick = (plant.k - 1) * H
        plant.run_until(lambda: last_tick in forces, 'the bridge to answer the last tick')
        later = {t: f for t, f in forces.items() if zero_from <= t <= last_tick}
        assert len(later) >= 20 and all(not f.any() for f in later.values()), later
        probe.node.destroy_publisher(hostile)

    plant.run_until(lambda: any(f[0] == 1.0 for f in forces.values()), 'the operator force')
    # 1. a false from a second publisher while the watchdog runs: it asserts the stop again
    hostile_false_for_20_steps(stop_and_wait_for_zero_force())
    plant.run_until(lambda: estop[-1].data, 'the watchdog to assert the e-stop again')
    assert status[-1].stopped and status[-1].resumes == 0
    assert 'was not sent by this watchdog' in system.group.tail('safety_watchdog', 20)
    # 2. only the resume service ends it
    assert plant.call(topics.SAFETY_RESUME).success
    plant.run_until(lambda: forces[max(forces)][0] == 1.0, 'the operator force back')
    # 3. with the watchdog gone, a false still clears nothing in the bridge (its own latch)
    zero_from = stop_and_wait_for_zero_force()
    watchdog = next(n for n in system.group.nodes if n.name == 'safety_watchdog')
    watchdog.popen.kill()
    watchdog.popen.wait(timeout=30)
    hostile_false_for_20_steps(zero_from)


def _mocap_pose(t_ns: int, position):
    """A motion-capture frame of a body at ``position``, heading 0, stamped ``t_ns``."""
    from geometry_msgs.msg import PoseStamped
    msg = PoseStamped()
    msg.header.stamp = stamp(t_ns)
    msg.header.frame_id = 'world'
    msg.pose.position.x, msg.pose.position.y = position
    msg.pose.orientation.w = 1.0
    return msg


def _forces_of(probe) -> dict[int, np.ndarray]:
    forces: dict[int, np.ndarray] = {}
    probe.node.create_subscription(
        WrenchStamped, topics.OPERATOR_FORCE,
        lambda m: forces.__setitem__(stamp_ns(m.header.stamp), np.array(
            [m.wrench.force.x, m.wrench.force.y])), 100)
    return forces


def test_a_bridge_that_waits_for_the_watchdog_pushes_only_once_it_is_heard(system, tmp_path):
    """Fail-safe start-up (``wait_for_watchdog``): no watchdog yet, so zero force for many
    ticks; the watchdog comes up, not stopped, and the operator's force goes out."""
    data = dict(TWO_SLAVES, operator={'f_bar': 2.0,
                                      'profile': [{'until': 1000.0, 'force': [1.0, 0.0]}]})
    scenario = write_scenario(tmp_path, data)
    system.start('master_bridge', 'master_bridge_node', 'master_bridge',
                 scenario_file=str(scenario), mode='profile', wait_for_watchdog=True)
    probe = system.probe
    forces = _forces_of(probe)
    plant = Plant(system)
    plant.run_until(lambda: len(forces) >= 30, '30 forces of the bridge')
    assert not any(f.any() for f in forces.values()), 'a force before the watchdog was heard'
    system.start('safety_watchdog', 'swarm_safety', 'safety_watchdog',
                 scenario_file=str(scenario), pose_timeout=0.05, command_timeout=0.25,
                 plant_timeout=60.0)
    plant.run_until(lambda: forces[max(forces)][0] == 1.0, 'the operator force', steps=20000)


def test_a_bridge_started_after_a_stop_obeys_it_from_its_first_force(system, tmp_path):
    """The watchdog stopped before the bridge came up: with ``wait_for_watchdog`` every
    force the bridge ever sends is zero, however late it matches the latched topics; the
    resume then lets the operator's force through."""
    plant, estop, status = _start(system, tmp_path)
    assert plant.call(topics.SAFETY_STOP).success
    plant.run_until(lambda: estop[-1].data and status[-1].stopped, 'the e-stop')
    scenario = tmp_path / 'scenario.yaml'
    system.start('master_bridge', 'master_bridge_node', 'master_bridge',
                 scenario_file=str(scenario), mode='profile', wait_for_watchdog=True)
    forces = _forces_of(system.probe)
    plant.run_until(lambda: len(forces) >= 30, '30 forces of the bridge')
    assert not any(f.any() for f in forces.values()), 'a force while stopped'
    assert plant.call(topics.SAFETY_RESUME).success
    plant.run_until(lambda: forces[max(forces)][0] == 1.0, 'the operator force back')


def test_a_node_that_matches_after_a_resume_is_replayed_no_stale_stop(system, tmp_path):
    """The e-stop topic keeps its latest value only: a reader that matches after a stop and
    its resume (with room for a history of 10) is replayed ``false`` alone, never the stop's
    ``true``, which an EstopListener would obey after the resumed status, for good (a bridge
    started after a stop was held so in CI); the status keeps its history."""
    plant, estop, status = _start(system, tmp_path)
    assert plant.call(topics.SAFETY_STOP).success
    plant.run_until(lambda: estop[-1].data and status[-1].stopped, 'the e-stop')
    assert plant.call(topics.SAFETY_RESUME).success
    plant.run_until(lambda: not estop[-1].data and status[-1].resumes == 1, 'the resume')
    history = QoSProfile(depth=10, reliability=LATCHED_QOS.reliability,
                         durability=LATCHED_QOS.durability)
    late_estop: list[Bool] = []
    late_status: list[SafetyStatus] = []
    node = system.probe.node
    node.create_subscription(Bool, topics.SAFETY_ESTOP, late_estop.append, history)
    node.create_subscription(SafetyStatus, topics.SAFETY_STATUS, late_status.append, history)
    plant.run_until(lambda: late_estop and any(s.stopped for s in late_status) and
                    late_status[-1].resumes == 1, 'the replayed history')
    for _ in range(25):  # whatever else the replay brings
        plant.step()
    assert [m.data for m in late_estop] == [False]


def test_a_watchdog_silent_until_its_inputs_came_holds_a_waiting_bridge(system, tmp_path):
    """``silent_until_inputs`` (robots): no status while slave 2's pose or the link table
    has not come, so a bridge that waits for the watchdog sends only zero force; once both
    came the status goes out, not stopped, and the operator's force with it."""
    data = dict(TWO_SLAVES, operator={'f_bar': 2.0,
                                      'profile': [{'until': 1000.0, 'force': [1.0, 0.0]}]})
    scenario = write_scenario(tmp_path, data)
    system.start('safety_watchdog', 'swarm_safety', 'safety_watchdog',
                 scenario_file=str(scenario), pose_timeout=0.05, command_timeout=0.25,
                 plant_timeout=60.0, pose_startup=1000.0, silent_until_inputs=True)
    system.start('master_bridge', 'master_bridge_node', 'master_bridge',
                 scenario_file=str(scenario), mode='profile', wait_for_watchdog=True)
    probe = system.probe
    status: list[SafetyStatus] = []
    probe.node.create_subscription(SafetyStatus, topics.SAFETY_STATUS, status.append,
                                   LATCHED_QOS)
    forces = _forces_of(probe)
    plant = Plant(system)
    plant.silent.add(2)
    plant.send_links = False
    plant.run_until(lambda: len(forces) >= 30, '30 forces of the bridge')
    plant.silent.clear()  # slave 2's poses, still no link table
    plant.run_until(lambda: len(forces) >= 60, '30 more forces')
    assert not status, status[-1]
    assert not any(f.any() for f in forces.values()), 'a force before the watchdog reported'
    plant.send_links = True
    plant.run_until(lambda: status, 'the status once every input came')
    assert not status[-1].stopped, status[-1].reason
    plant.run_until(lambda: forces[max(forces)][0] == 1.0, 'the operator force')


def test_a_holonomic_robot_off_its_reference_stops_the_swarm_on_tracking(system, tmp_path):
    """Two holonomic robots under a robot bridge (reference model m x'' = u streamed as a
    setpoint) whose bodies do not move (the probe's motion capture holds them): slave 1,
    pushed, runs away from its robot, and its bridge's ``slave_1/tracking_error`` grows past
    the e_max of 0.05 m, where the watchdog stops the swarm on ``tracking`` naming slave 1;
    slave 2, not pushed, stays on its reference."""
    import time

    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Float64

    scenario = write_scenario(tmp_path, TWO_SLAVES)
    robots = tmp_path / 'robots.yaml'
    robots.write_text('robots:\n' + ''.join(
        f'  {i}: {{body: b{i}, pose_topic: mocap/b{i}, command_topic: b{i}/cmd_vel, '
        f'command_type: twist, model: point_mass, v_max: 1.0, tracking_error: 0.05}}\n'
        for i in (1, 2)))
    system.start('robot_bridge', 'robot_bridge', 'robot_bridge', '--slaves', '1-2',
                 scenario_file=str(scenario), robots_file=str(robots))
    system.start('safety_watchdog', 'swarm_safety', 'safety_watchdog',
                 scenario_file=str(scenario), pose_timeout=5.0, command_timeout=5.0,
                 plant_timeout=60.0, tracking_error=0.05,
                 duration=0.0)  # the bridges' run clock starts at 1970 here: no end
    probe = system.probe
    errors: dict[int, list[float]] = {1: [], 2: []}
    for i in (1, 2):
        probe.node.create_subscription(Float64, topics.tracking_error(i),
                                       lambda m, i=i: errors[i].append(m.data), 100)
    status: list[SafetyStatus] = []
    probe.node.create_subscription(SafetyStatus, topics.SAFETY_STATUS, status.append,
                                   LATCHED_QOS)
    poses = [probe.publisher(f'mocap/b{i}', PoseStamped) for i in (1, 2)]
    forces = [probe.publisher(topics.cmd_force(i), WrenchStamped) for i in (1, 2)]
    links = probe.publisher(topics.WORLD_LINKS, TreeLinks)
    where = TWO_SLAVES['slaves']

    def feed() -> bool:
        t = time.time_ns()
        for i in (0, 1):
            poses[i].publish(_mocap_pose(t, where[i]['position']))
            forces[i].publish(wrench(t, topics.slave_name(i + 1), [0.5, 0.0] if i == 0
                                     else [0.0, 0.0]))
        table = TreeLinks(radius=1.0, slave_i=[1], slave_j=[2], length=[0.5], rate=[0.0],
                          margin=[0.5])
        table.header.stamp = stamp(t)
        links.publish(table)
        return bool(status) and status[-1].stopped

    try:
        probe.spin_until(feed, 120, 'the e-stop on tracking', system.group)
    except AssertionError as exc:
        raise AssertionError(f'{exc}: tracking errors {errors[1][-3:]}, {errors[2][-3:]}; '
                             f'status {status[-1:]}') from None
    last = status[-1]
    assert (last.rule, list(last.slaves)) == ('tracking', [1]), last
    assert max(errors[1]) > 0.05 and max(errors[2]) < 0.01, (errors[1][-3:], errors[2][-3:])


def test_a_robot_that_misses_three_frames_is_stopped_by_its_bridge_and_stops_the_swarm(
        system, tmp_path):
    """Two holonomic robots under one robot bridge process, fed by the probe's motion
    capture (frames of both bodies stamped alike every 10 ms, on the probe's own grid, so
    nothing depends on this machine's speed). Robot 2's frames stop: on robot 1's fourth
    frame after robot 2's last (robot 2 then missed 3), bridge_2 commands zero and raises
    the e-stop on ``safety/trip``; the watchdog, whose own pose rule waits 5 s here, latches
    it as ``pose_stale`` naming slave 2, and robot 1's bridge, pushed until then, holds its
    reference (the same setpoint every period: the reference no longer moves)."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PoseStamped, Twist

    scenario = write_scenario(tmp_path, TWO_SLAVES)
    robots = tmp_path / 'robots.yaml'
    robots.write_text('robots:\n' + ''.join(
        f'  {i}: {{body: b{i}, pose_topic: mocap/b{i}, command_topic: b{i}/cmd_vel, '
        f'command_type: twist, model: point_mass, v_max: 1.0}}\n' for i in (1, 2)))
    system.start('robot_bridge', 'robot_bridge', 'robot_bridge', '--slaves', '1-2',
                 scenario_file=str(scenario), robots_file=str(robots), stale_after=30.0,
                 force_timeout=30.0, raise_estop=True)
    system.start('safety_watchdog', 'swarm_safety', 'safety_watchdog',
                 scenario_file=str(scenario), pose_timeout=5.0, command_timeout=30.0,
                 plant_timeout=60.0, time_base='wall', duration=0.0,
                 silent_until_inputs=True)  # its status says it has every robot's state
    probe = system.probe
    status: list[SafetyStatus] = []
    probe.node.create_subscription(SafetyStatus, topics.SAFETY_STATUS, status.append,
                                   LATCHED_QOS)
    trips: list[DiagnosticStatus] = []
    probe.node.create_subscription(DiagnosticStatus, topics.SAFETY_TRIP, trips.append, 10)
    commands: dict[int, list[Twist]] = {1: [], 2: []}
    for i in (1, 2):
        probe.node.create_subscription(Twist, f'b{i}/cmd_vel',
                                       lambda m, i=i: commands[i].append(m), 100)
    poses = [probe.publisher(f'mocap/b{i}', PoseStamped) for i in (1, 2)]
    forces = [probe.publisher(topics.cmd_force(i), WrenchStamped) for i in (1, 2)]
    links = probe.publisher(topics.WORLD_LINKS, TreeLinks)
    where = TWO_SLAVES['slaves']
    frame = {'k': 0, 'lost_after': None}
    import time
    base = time.time_ns() + 600 * 10**9  # after the bridges' run-clock epoch (their start)

    def feed(bodies=(0, 1)) -> None:
        t = base + frame['k'] * 10_000_000
        frame['k'] += 1
        for i in bodies:
            poses[i].publish(_mocap_pose(t, where[i]['position']))
        for i in (0, 1):
            forces[i].publish(wrench(t, topics.slave_name(i + 1), [0.2 - 0.2 * i, 0.0]))
        table = TreeLinks(radius=1.0, slave_i=[1], slave_j=[2], length=[0.5], rate=[0.0],
                          margin=[0.5])
        table.header.stamp = stamp(t)
        links.publish(table)
        probe.executor.spin_once(timeout_sec=0.01)

    def running() -> bool:
        feed()
        return bool(status) and not status[-1].stopped and len(commands[2]) > 5

    probe.spin_until(running, 120, 'both robots commanded, the watchdog running',
                     system.group)
    assert not trips, trips  # two bodies that both get their frames: no loss
    last_frame = frame['k'] - 1  # robot 2's last frame
    commands[2].clear()

    def tripped() -> bool:
        if len(trips) == 0:
            feed((0,))
        return bool(trips) and bool(status) and status[-1].stopped

    probe.spin_until(tripped, 60, 'the trip of robot 2 and the watchdog\'s stop',
                     system.group)
    trip = trips[0]
    values = {kv.key: kv.value for kv in trip.values}
    assert trip.level == DiagnosticStatus.ERROR and trip.name == 'bridge_2', trip
    assert (values['rule'], values['slaves']) == ('pose_stale', '2'), values
    assert 'missed 3 motion-capture frames' in trip.message, trip.message
    assert frame['k'] - 1 - last_frame >= 4  # robot 1's 4th frame after robot 2's last
    last = status[-1]
    assert (last.rule, list(last.slaves)) == ('pose_stale', [2]), last
    assert 'bridge_2' in last.reason and 'missed 3' in last.reason, last.reason
    assert abs(last.stopped_at_wall - float(values['wall'])) < 1e-6  # the bridge's trip time
    pushed = [c.linear.x for c in commands[1]]
    for i in (1, 2):
        commands[i].clear()
    probe.spin_until(lambda: len(commands[2]) >= 5 and len(commands[1]) >= 5, 30,
                     'stop commands', system.group)
    zero = [(c.linear.x, c.linear.y, c.angular.z) for c in commands[2][-3:]]
    assert zero == [(0.0, 0.0, 0.0)] * 3, zero
    held = [(c.linear.x, c.linear.y) for c in commands[1][-3:]]
    assert len(set(held)) == 1 and max(pushed) > 0, (held, pushed[-3:])
    # a resume while robot 2 is still lost is refused naming it (its last state is younger
    # than the watchdog's 5 s here: the bridge's report holds it), one after its frames
    # are back granted
    client = probe.node.create_client(Trigger, topics.SAFETY_RESUME)
    probe.spin_until(client.service_is_ready, 60, 'the resume service', system.group)

    def resume(bodies) -> Trigger.Response:
        future = client.call_async(Trigger.Request())
        probe.spin_until(lambda: feed(bodies) or future.done(), 60, 'the resume answer',
                         system.group)
        return future.result()

    refused = resume((0,))
    assert not refused.success and 'no fresh pose of slaves 2 ' in refused.message, refused
    for _ in range(5):
        feed()
    answer = resume((0, 1))
    assert answer.success, answer.message


def test_a_start_signal_before_any_state_counts_the_run_from_the_first_state(
        system, tmp_path):
    """Robot plants (``duration_from_start``): the start signal may come before the
    watchdog has any state, so before it knows the time on the stamps' clock. The run's end
    is then counted from the first state (here at t = 5 s), not from t = 0, where the
    watchdog took the run for over, judged nothing and, silent until its inputs came,
    held every waiting bridge for good."""
    from std_msgs.msg import Empty
    scenario = write_scenario(tmp_path, TWO_SLAVES)
    probe = system.probe
    start = probe.node.create_publisher(Empty, topics.WORLD_START, LATCHED_QOS)
    start.publish(Empty())
    system.start('safety_watchdog', 'swarm_safety', 'safety_watchdog',
                 scenario_file=str(scenario), pose_timeout=0.05, command_timeout=0.25,
                 plant_timeout=60.0, duration=1.0, duration_from_start=True,
                 silent_until_inputs=True)
    status: list[SafetyStatus] = []
    probe.node.create_subscription(SafetyStatus, topics.SAFETY_STATUS, status.append,
                                   LATCHED_QOS)
    probe.spin_until(lambda: start.get_subscription_count() >= 1, 60,
                     'the watchdog to match the start signal', system.group)
    plant = Plant(system)
    plant.k = 250  # the plant's clock at 5 s
    plant.run_until(lambda: status, 'the status once every input came')
    assert not status[-1].stopped, status[-1].reason
    import re

    def ends() -> list[str]:
        return re.findall(r'the run ends at t = ([0-9.]+) s',
                          system.group.tail('safety_watchdog', 20))
    probe.spin_until(ends, 30, "the watchdog's end of the run in its log", system.group)
    assert float(ends()[0]) >= 6.0 - 1e-9, ends()  # the first state (>= 5 s) + 1 s
