"""Two swarms in one ROS domain, each under its own namespace: no cross-talk."""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from swarm_bringup.bag import read_messages
from swarm_bringup.processes import executable, ros_environment
from swarm_teleop_core import topics
from swarm_teleop_core.controllers import swarm_controller
from swarm_teleop_core.design import Design
from swarm_teleop_core.scenario import load_scenario
from swarm_teleop_core.simulate import simulate

from .harness import default_scenario_data, DEFAULT_SCENARIO, fresh_domain_id, write_scenario

DURATION = 2.0


def _context(domain: int, ns: str) -> rclpy.Context:
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO,
               args=['--ros-args', *topics.namespace_arguments(ns)])
    return context


def test_a_namespaced_time_source_follows_its_own_swarm_s_clock() -> None:
    """rclpy's time source subscribes to the absolute /clock: the runner's remap points it at
    <ns>/clock, so a node with use_sim_time in /fleet_a reads the /fleet_a world's time and
    never another swarm's (nor a root world's)."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    domain = fresh_domain_id()
    mine, other = _context(domain, '/fleet_a'), _context(domain, '/')
    try:
        node = Node('sim_timed', context=mine,
                    parameter_overrides=[Parameter('use_sim_time', value=True)])
        world = Node('world', context=mine)
        ours = world.create_publisher(Clock, topics.CLOCK, 10)  # as world_sim publishes it
        stranger = Node('world', context=other)
        theirs = stranger.create_publisher(Clock, topics.CLOCK, 10)  # resolves to /clock
        assert (ours.topic_name, theirs.topic_name) == ('/fleet_a/clock', '/clock')
        executor = SingleThreadedExecutor(context=mine)
        executor.add_node(node)
        seen = set()
        deadline = time.monotonic() + 20.0
        while node.get_clock().now().nanoseconds != 5_000_000_000:
            assert time.monotonic() < deadline, f'the node never read its clock: {seen}'
            ours.publish(Clock(clock=rclpy.time.Time(seconds=5).to_msg()))
            theirs.publish(Clock(clock=rclpy.time.Time(seconds=999).to_msg()))
            executor.spin_once(timeout_sec=0.05)
            seen.add(node.get_clock().now().nanoseconds)
        for _ in range(20):  # and it stays there, with the other clock still ticking
            theirs.publish(Clock(clock=rclpy.time.Time(seconds=999).to_msg()))
            executor.spin_once(timeout_sec=0.02)
            seen.add(node.get_clock().now().nanoseconds)
        assert seen <= {0, 5_000_000_000}
        executor.remove_node(node)
        for n in (node, world, stranger):
            n.destroy_node()
    finally:
        rclpy.try_shutdown(context=mine)
        rclpy.try_shutdown(context=other)


def _offline(scenario_file: Path, design_file: Path) -> np.ndarray:
    scenario = load_scenario(scenario_file).with_duration(DURATION)
    design = Design.from_dict(json.loads(design_file.read_text()))
    controller = swarm_controller('tree_connectivity', design, scenario.tree,
                                  scenario.positions)
    return simulate(scenario, controller, duration=DURATION).x[-1]


def test_two_swarms_share_a_domain_without_cross_talk(tmp_path: Path) -> None:
    """Two lockstep runners in one domain, /fleet_a pushed along +x and /fleet_b along -x:
    both finish; each bag holds its own swarm's topics only, its clock ticked once per step
    of its own world, and each swarm ends where the offline loop of its own scenario does
    (the two differ by far more than the tolerance, so a mix would show)."""
    pulled = default_scenario_data()
    for segment in pulled['operator']['profile']:
        segment['force'] = [-v for v in segment['force']]
    scenarios = {'fleet_a': DEFAULT_SCENARIO, 'fleet_b': write_scenario(tmp_path, pulled)}
    domain = fresh_domain_id()
    env = ros_environment(domain, dict(os.environ))
    runs = {ns: subprocess.Popen(
        [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out',
         str(tmp_path / ns), '--namespace', f'/{ns}', '--domain-id', str(domain),
         '--duration', str(DURATION), '--no-plots'],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        for ns, scenario in scenarios.items()}
    errors = {ns: run.communicate(timeout=300)[1] for ns, run in runs.items()}
    for ns, run in runs.items():
        assert run.returncode == 0, f'{ns}: {errors[ns][-3000:]}'
    finals = {}
    steps = int(round(DURATION / 0.02)) + 1
    for ns, scenario in scenarios.items():
        out = tmp_path / ns
        m = json.loads((out / 'metrics.json').read_text())
        assert m['namespace'] == f'/{ns}' and m['complete'] and m['connectivity_preserved']
        assert m['samples'] == steps and m['missed_steps'] == 0
        clock, logs, names = [], [], set()
        for topic, _type, _wall, msg in read_messages(out / 'run.mcap'):
            names.add(topic)
            if topic == f'/{ns}/clock':
                clock.append(msg.clock.sec * 10**9 + msg.clock.nanosec)
            elif topic == topics.ROSOUT:
                logs.append(msg.name)
        assert {n for n in names if not n.startswith(f'/{ns}/')} <= {topics.ROSOUT}, names
        assert f'/{ns}/slave_6/odom' in names and f'/{ns}/world/links' in names
        # one world: its steps in order, each of them (a step the world re-sends while it waits
        # for its slaves repeats its clock); another world's clock would make it go back
        assert clock == sorted(clock), 'the clock went back: another swarm\'s clock'
        assert sorted(set(clock)) == [k * 20_000_000 for k in range(steps)]
        assert logs and all(name.startswith(f'{ns}.') for name in logs)
        world_log = (out / 'logs' / 'world_sim.log').read_text()
        assert 'publishers' not in world_log and f'[{ns}.world_sim]' in world_log
        finals[ns] = np.array(m['final_positions'])
        offline = _offline(scenario, out / 'design.json')
        assert np.abs(finals[ns] - offline).max() < 0.02, ns
    assert np.abs(finals['fleet_a'] - finals['fleet_b']).max() > 0.3
