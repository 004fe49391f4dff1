"""The "Running the nodes by hand" blocks (docs/running.md), run exactly as a reader copies
them (this repository's set-up: ``install/PKG/lib/PKG/EXE``): the design tool, world_sim, six
slave processes and the master bridge, from the repository root with the params files; the
driving block driven by Twist commands; each stopped as Ctrl-C stops it (one SIGINT to the
script's process group), which must leave nothing running.

The blocks read ``ROS_DOMAIN_ID`` and ``TMPDIR`` from the environment (defaults 42 and /tmp):
the test gives its own, nothing in the text is replaced.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import signal
import subprocess
import time

from geometry_msgs.msg import Twist, WrenchStamped
from nav_msgs.msg import Odometry
from swarm_teleop_core import topics
from swarm_teleop_core.scenario import load_scenario
from swarm_teleop_interfaces.msg import ControllerState, TreeLinks

from .harness import DEFAULT_SCENARIO, fresh_domain_id, Probe, ROOT

WORLD = 'install/world_sim_node/lib/world_sim_node/world_sim'


def by_hand_blocks() -> list[str]:
    """The two whole scripts of this set-up in the root namespace: running the nodes, and
    driving them."""
    text = (ROOT / 'docs' / 'running.md').read_text()
    return [b for b in re.findall(r'```bash\n(.*?)```', text, flags=re.S)
            if WORLD in b and 'trap ' in b and '__ns:=' not in b]


def namespaced_block() -> str:
    """The block that starts the first one's swarm under a namespace."""
    text = (ROOT / 'docs' / 'running.md').read_text()
    found = [b for b in re.findall(r'```bash\n(.*?)```', text, flags=re.S) if '__ns:=' in b]
    assert len(found) == 1, found
    return found[0]


def _ctrl_c(proc: subprocess.Popen, timeout: float = 45.0) -> list[int]:
    """What a terminal does on Ctrl-C: SIGINT to the foreground process group (the script's
    own here). Returns the pids still in the group after ``timeout`` (then SIGKILLed)."""
    os.killpg(proc.pid, signal.SIGINT)
    deadline = time.monotonic() + timeout
    left: list[int] = []
    while time.monotonic() < deadline:
        proc.poll()
        left = _group_members(proc.pid)
        if not left:
            break
        time.sleep(0.1)
    if left:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    return left


def _group_members(pgid: int) -> list[int]:
    members = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / 'stat').read_text().rsplit(')', 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != 'Z':
                members.append(int(entry.name))
    return members


def _start(block: str, tmp_path: Path, domain: int, name: str) -> tuple[subprocess.Popen, Path]:
    assert 'ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}' in block
    assert 'D=$(mktemp -d)/design.json' in block
    assert 'ros2 ' not in block and '/tmp' not in block  # no shared fixed file
    log_path = tmp_path / f'{name}.log'
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'ROS_DOMAIN_ID': str(domain), 'TMPDIR': str(tmp_path)}
    with log_path.open('w') as log:  # its own process group, as a terminal's foreground job
        proc = subprocess.Popen(['bash', '-c', block], cwd=ROOT, env=env,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    return proc, log_path


def test_the_readme_has_the_two_by_hand_blocks() -> None:
    blocks = by_hand_blocks()
    assert len(blocks) == 2
    assert "trap 'kill 0' EXIT" in blocks[0] and "trap 'kill 0' EXIT" in blocks[1]
    assert '--realtime' in blocks[1] and 'clock_mode:=realtime' in blocks[1] and \
        'mode:=twist' in blocks[1] and 'duration:=0.0' in blocks[1]
    assert '-p mode:=twist -p design_file:=$D' in blocks[1]  # the bridge tracks with it


def test_the_readmes_by_hand_commands_bring_up_a_swarm_that_steps_and_keeps_its_links(
        tmp_path: Path) -> None:
    domain = fresh_domain_id()
    scenario = load_scenario(DEFAULT_SCENARIO)
    probe = Probe(domain)
    links = probe.subscribe(topics.WORLD_LINKS, TreeLinks)
    states = {i: probe.subscribe(topics.controller_state(i), ControllerState)
              for i in range(1, scenario.n_slaves + 1)}
    proc, log_path = _start(by_hand_blocks()[0], tmp_path, domain, 'by_hand')

    def stepped(sim_seconds: float) -> bool:
        if proc.poll() is not None:
            raise AssertionError(f'the block ended (exit {proc.returncode}):\n'
                                 f'{log_path.read_text()[-3000:]}')
        return bool(links) and links[-1].header.stamp.sec >= sim_seconds and \
            all(states.values())

    try:
        probe.spin_until(lambda: stepped(3), 240, '3 s of sim time from the by-hand system')
    finally:
        left = _ctrl_c(proc)
        probe.close()
    assert not left, f'Ctrl-C left processes running: {left}'
    made = list(tmp_path.glob('*/design.json'))  # mktemp -d under the test's TMPDIR
    assert len(made) == 1, made
    design = json.loads(made[0].read_text())
    assert design['feasible'] and len(design['B']) == scenario.n_slaves
    assert [(i - 1, j - 1) for i, j in zip(links[-1].slave_i, links[-1].slave_j)] == \
        list(scenario.tree.edges)
    assert all(min(m.margin) > 0.0 for m in links), 'a link reached r'
    assert all(states[i][-1].slave_id == i and states[i][-1].gain > 0 for i in states)
    log = log_path.read_text()
    assert 'Traceback' not in log and 'FATAL' not in log, log[-3000:]  # a clean shutdown


def test_the_readmes_driving_block_follows_twist_commands_and_ctrl_c_ends_it(
        tmp_path: Path) -> None:
    domain = fresh_domain_id()
    probe = Probe(domain)
    forces = probe.subscribe(topics.OPERATOR_FORCE, WrenchStamped)
    links = probe.subscribe(topics.WORLD_LINKS, TreeLinks)
    odom = probe.subscribe(topics.odom(1), Odometry)
    command = probe.publisher(topics.OPERATOR_COMMAND, Twist)
    push = Twist()
    push.linear.x = 1.0
    proc, log_path = _start(by_hand_blocks()[1], tmp_path, domain, 'driving')
    sent = [0.0]

    def driven(sim_seconds: float) -> bool:
        if proc.poll() is not None:
            raise AssertionError(f'the block ended (exit {proc.returncode}):\n'
                                 f'{log_path.read_text()[-3000:]}')
        if time.monotonic() - sent[0] > 0.05:
            command.publish(push)
            sent[0] = time.monotonic()
        pushing = [f for f in forces if f.wrench.force.x > 4.9]
        return bool(pushing) and bool(odom) and \
            odom[-1].header.stamp.sec >= pushing[0].header.stamp.sec + sim_seconds
    try:
        probe.spin_until(lambda: driven(3), 240, '3 s of driving the by-hand system')
        start = next(m for m in odom if m.header.stamp.sec >= 1)
    finally:
        left = _ctrl_c(proc)
        probe.close()
    assert not left, f'Ctrl-C left processes running: {left}'
    assert all(abs(f.wrench.force.x) <= 5.0 + 1e-9 for f in forces)  # 5 N per m/s, f_bar 5
    moved = odom[-1].pose.pose.position.x - start.pose.pose.position.x
    assert moved > 0.02, moved  # slave 1 went where it was pushed
    assert all(min(m.margin) > 0.0 for m in links), 'a link reached r'
    log = log_path.read_text()
    assert 'Traceback' not in log and 'FATAL' not in log, log[-3000:]


def test_the_namespaced_block_places_the_whole_swarm_under_its_namespace(
        tmp_path: Path) -> None:
    """Every node of the block in /fleet_a: the swarm steps there (the bridge's force, ticked
    by /fleet_a/clock, reaches the world) and nothing is published under the root names."""
    block = namespaced_block()
    assert 'NS=/fleet_a' in block and block.count('-r __ns:=$NS -r /clock:=$NS/clock') == 3
    domain = fresh_domain_id()
    scenario = load_scenario(DEFAULT_SCENARIO)
    probe = Probe(domain)
    ns = '/fleet_a'
    links = probe.subscribe(topics.resolve(ns, topics.WORLD_LINKS), TreeLinks)
    forces = probe.subscribe(topics.resolve(ns, topics.OPERATOR_FORCE), WrenchStamped)
    states = {i: probe.subscribe(topics.resolve(ns, topics.controller_state(i)),
                                 ControllerState)
              for i in range(1, scenario.n_slaves + 1)}
    strays = [probe.subscribe(topics.WORLD_LINKS, TreeLinks),
              probe.subscribe(topics.controller_state(1), ControllerState)]
    strays.append(probe.subscribe(topics.OPERATOR_FORCE, WrenchStamped))
    nodes = {('world_sim', ns), ('master_bridge', ns), ('slave_3', ns)}
    proc, log_path = _start(block, tmp_path, domain, 'namespaced')

    def stepped(sim_seconds: float) -> bool:
        if proc.poll() is not None:
            raise AssertionError(f'the block ended (exit {proc.returncode}):\n'
                                 f'{log_path.read_text()[-3000:]}')
        return bool(links) and links[-1].header.stamp.sec >= sim_seconds and \
            all(states.values()) and bool(forces) and \
            nodes <= set(probe.node.get_node_names_and_namespaces())

    try:
        probe.spin_until(lambda: stepped(2), 240, '2 s of sim time from the /fleet_a swarm, '
                         'its nodes in the graph')
        graph = dict(probe.node.get_topic_names_and_types())
        rooted = [n for n in graph if n.startswith(('/slave_', '/world/', '/operator/', '/clock'))
                  and probe.node.count_publishers(n) > 0]
    finally:
        left = _ctrl_c(proc)
        probe.close()
    assert not left, f'Ctrl-C left processes running: {left}'
    assert not any(strays), 'a topic was published under its root name'
    mine = {n for n in graph if n.startswith(ns + '/')}
    assert topics.resolve(ns, topics.odom(6)) in mine and topics.resolve(ns, topics.CLOCK) in mine
    assert not rooted, f'published under root names: {rooted}'
    assert all(min(m.margin) > 0.0 for m in links), 'a link reached r'
    log = log_path.read_text()
    assert 'Traceback' not in log and 'FATAL' not in log, log[-3000:]
