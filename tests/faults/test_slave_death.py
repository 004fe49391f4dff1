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
from swarm_teleop_interfaces.msg import ControllerState

from tests.integration.harness import child_pid, DEFAULT_SCENARIO, fresh_domain_id, \
    wait_for_progress


def test_run_goes_on_without_a_dead_slave_and_says_who_died_when(tmp_path: Path) -> None:
    args = [str(executable('swarm_bringup', 'experiment')), str(DEFAULT_SCENARIO), '--out',
            str(tmp_path), '--no-plots', '--duration', '20', '--tolerate-slave-death',
            '--slaves-per-process', '1', '--domain-id', str(fresh_domain_id())]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ros_environment(fresh_domain_id(), dict(os.environ)))
    try:
        seen = wait_for_progress(tmp_path, 1.0, proc)
        os.kill(child_pid(proc.pid, 'slave_id:=6'), signal.SIGKILL)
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
    # the runner tells the world at once: it stops waiting for the dead slave, applies zero
    # force to it and stops relaying its pose (a dead robot transmits nothing) ...
    world = (tmp_path / 'logs' / 'world_sim.log').read_text()
    assert 'slave_6: its process ended (reported by the runner); absent' in world
    assert 'no longer relayed' in world
    # ... so its only neighbour, slave 3, notices the silence and reports the link lost
    reports = [e for e in m['neighbour_reports'] if e['neighbour'] == 'slave_6']
    assert [(e['reporter'], e['status']) for e in reports] == [('slave_3', 'lost')]
    # it died after its last step; the neighbour loses it once hold_time (0.5 s) has passed
    assert death[0]['sim_time'] + 0.5 < reports[0]['sim_time'] < death[0]['sim_time'] + 1.0
    assert death[0]['noticed_at_sim_time'] <= death[0]['sim_time'] + 0.2
    assert 'neighbours reported: slave_3: slave_6 lost at t = ' in stdout
    assert 'link to slave_6 lost' in (tmp_path / 'logs' / 'slave_3.log').read_text()
    assert not [e for e in m['neighbour_reports'] if e['neighbour'] != 'slave_6']


def test_a_restarted_slave_rejoins_with_the_laws_force(system) -> None:
    scenario = load_scenario(DEFAULT_SCENARIO)
    design = make_design(scenario)
    for i in range(1, 7):
        system.start(f'slave_{i}', 'swarm_slave_node', 'slave', slave_id=i,
                     scenario_file=str(DEFAULT_SCENARIO), use_sim_time=True)
    system.start('world_sim', 'world_sim_node', 'world_sim',
                 scenario_file=str(DEFAULT_SCENARIO), expect_operator=False, step_timeout=0.2,
                 absent_after_missed=2, duration=0.0)  # never ends: the restart may be slow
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
    relayed_to_1 = probe.subscribe(topics.relay(1, 2), PoseStamped)
    status_at_1 = {}  # slave 1's view of slave 2: 0 fresh, 1 held, 2 lost

    def keep_status(msg: ControllerState) -> None:
        status_at_1[stamp_ns(msg.header.stamp)] = \
            msg.neighbour_status[list(msg.neighbours).index(2)]

    probe.subscribe(topics.controller_state(1), ControllerState, keep_status)
    # discovery of the world's and the slave's writers can finish at different times on a
    # loaded machine, so wait on every stream; and kill slave 2 once the swarm has nearly
    # synchronised: a dead slave drifts at its last velocity (no force, no damping) and should
    # still be in range of its neighbours when it restarts
    probe.spin_until(lambda: min(len(forces), len(relays), len(status_at_1)) > 30 and states
                     and np.linalg.norm(states[max(states)][1]) < 1e-4, 120,
                     'slave 2 to command and the swarm to settle', system.group)
    victim = next(n for n in system.group.nodes if n.name == 'slave_2')
    os.kill(victim.popen.pid, signal.SIGKILL)
    victim.popen.wait(timeout=10)
    system.group.nodes.remove(victim)  # its death is the point, not a failure
    victim.log.close()
    killed_at = max(states)
    probe.spin_until(lambda: max(states) > killed_at + 1_000_000_000, 60,
                     'the world to go on without slave 2', system.group)
    # the probe's relay stream may lag its odometry stream on a loaded machine: wait until no
    # relay of slave 2 has come for another half second of the world's time
    for _ in range(10):
        heard, mark = len(relayed_to_1), max(states)
        probe.spin_until(lambda: max(states) > mark + 500_000_000, 60,
                         'the world to go on', system.group)
        if len(relayed_to_1) == heard:
            break
    # the world stopped relaying the dead slave's pose; its neighbour saw it held, then lost
    # (measured from its last force: the probe's view of the world may lag the world itself)
    last_force = max(stamp_ns(f.header.stamp) for f in forces)
    silent_from = stamp_ns(relayed_to_1[-1].header.stamp)
    assert last_force <= silent_from <= last_force + 300_000_000
    probe.spin_until(lambda: max(status_at_1) > silent_from + 700_000_000, 60,
                     'slave 1 to pass its hold time', system.group)  # hold_time 0.5 s
    dead_view = [status for t, status in sorted(status_at_1.items()) if t > silent_from]
    assert dead_view[0] == 1.0 and dead_view[-1] == 2.0 and sorted(dead_view) == dead_view
    relayed_before = len(relayed_to_1)
    before = len(forces)
    system.start('slave_2_restarted', 'swarm_slave_node', 'slave', slave_id=2,
                 scenario_file=str(DEFAULT_SCENARIO), use_sim_time=True)
    probe.spin_until(lambda: len(forces) > before + 3, 120, 'the restarted slave to command',
                     system.group)

    # Its first answer may be to a step whose relays went out before it subscribed (it then
    # answers with what it holds): check the first force whose state and every relay the
    # world sent (the force can also reach the probe before the state and relays behind it)
    def complete(msg: WrenchStamped) -> bool:
        t = stamp_ns(msg.header.stamp)
        return t in states and len(relays.get(t, {})) == 3

    probe.spin_until(lambda: any(complete(f) for f in forces[before:]), 60,
                     'a force of the restarted slave with its state and relays', system.group)
    first = next(f for f in forces[before:] if complete(f))
    t = stamp_ns(first.header.stamp)
    x, v = states[t]
    neighbours = np.array([relays[t][j] for j in (1, 4, 5)])
    expected = slave_law(x, v, neighbours, design.gains().slave(1)).force
    got = np.array([first.wrench.force.x, first.wrench.force.y])
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
    # once it publishes again, its pose is relayed again and slave 1 takes it back in its law
    probe.spin_until(lambda: len(relayed_to_1) > relayed_before and
                     any(st == 0.0 for ts, st in status_at_1.items() if ts > t), 60,
                     'slave 1 to hear slave 2 again', system.group)
