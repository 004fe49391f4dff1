"""A slave dies mid-run: the run goes on, neighbours notice; a restarted slave rejoins."""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import subprocess

from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from swarm_bringup.processes import executable, ros_environment
from swarm_ros_common import stamp_ns
from swarm_teleop_core import topics
from swarm_teleop_core.autodesign import make_design
from swarm_teleop_core.law import slave_law
from swarm_teleop_core.scenario import load_scenario

from tests.integration.harness import DEFAULT_SCENARIO, fresh_domain_id
from tests.integration.test_experiment import _child_pid, _wait_for_progress


def test_run_goes_on_without_a_dead_slave_and_says_who_died_when(tmp_path: Path) -> None:
    args = [str(executable('swarm_bringup', 'experiment')), str(DEFAULT_SCENARIO), '--out',
            str(tmp_path), '--no-plots', '--duration', '20', '--tolerate-slave-death',
            '--domain-id', str(fresh_domain_id())]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ros_environment(fresh_domain_id(), dict(os.environ)))
    try:
        seen = _wait_for_progress(tmp_path, 1.0, proc)
        os.kill(_child_pid(proc.pid, 'slave_id:=6'), signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=300)
        stdout = ''.join(seen) + stdout
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert 'slave_6 died' in stderr and 'nodes that died: slave_6 at t = ' in stdout
    m = json.loads((tmp_path / 'metrics.json').read_text())
    assert m['complete'] and m['sim_time'] == 20.0
    death = [e for e in m['events'] if e['event'] == 'node_died']
    assert [e['node'] for e in death] == ['slave_6'] and 0 < death[0]['sim_time'] < 20
    # the world stops waiting for the dead slave and applies zero force to it from then on
    world = (tmp_path / 'logs' / 'world_sim.log').read_text()
    assert 'slave_6: silent for 5 steps' in world


def test_a_restarted_slave_rejoins_with_the_laws_force(system) -> None:
    scenario = load_scenario(DEFAULT_SCENARIO)
    design = make_design(scenario)
    for i in range(1, 7):
        system.start(f'slave_{i}', 'swarm_slave_node', 'slave', slave_id=i,
                     scenario_file=str(DEFAULT_SCENARIO), use_sim_time=True)
    system.start('world_sim', 'world_sim_node', 'world_sim',
                 scenario_file=str(DEFAULT_SCENARIO), expect_operator=False, step_timeout=0.2,
                 absent_after_missed=2)
    probe = system.probe
    states = {}
    relays = {}

    def keep_state(msg: Odometry) -> None:
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        states[stamp_ns(msg.header.stamp)] = (np.array([p.x, p.y]), np.array([v.x, v.y]))

    probe.subscribe(topics.odom(2), Odometry, keep_state)
    for j in (1, 4, 5):
        probe.subscribe(topics.relay(2, j), PoseStamped,
                        lambda m, j=j: relays.setdefault(stamp_ns(m.header.stamp), {}).update(
                            {j: np.array([m.pose.position.x, m.pose.position.y])}))
    forces = probe.subscribe(topics.cmd_force(2), WrenchStamped)
    # discovery of the world's and the slave's writers can finish at different times on a
    # loaded machine: wait until the probe hears all three streams before killing
    probe.spin_until(lambda: len(forces) > 30 and len(states) > 30 and len(relays) > 30, 120,
                     'slave 2 to command and the world to relay its state', system.group)
    victim = next(n for n in system.group.nodes if n.name == 'slave_2')
    os.kill(victim.popen.pid, signal.SIGKILL)
    victim.popen.wait(timeout=10)
    system.group.nodes.remove(victim)  # its death is the point, not a failure
    victim.log.close()
    killed_at = max(states)
    probe.spin_until(lambda: max(states) > killed_at + 1_000_000_000, 60,
                     'the world to go on without slave 2', system.group)
    before = len(forces)
    system.start('slave_2_restarted', 'swarm_slave_node', 'slave', slave_id=2,
                 scenario_file=str(DEFAULT_SCENARIO), use_sim_time=True)
    probe.spin_until(lambda: len(forces) > before + 3, 120, 'the restarted slave to command',
                     system.group)
    first = forces[before]
    t = stamp_ns(first.header.stamp)
    x, v = states[t]
    neighbours = np.array([relays[t][j] for j in (1, 4, 5)])
    expected = slave_law(x, v, neighbours, design.gains().slave(1)).force
    got = np.array([first.wrench.force.x, first.wrench.force.y])
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
