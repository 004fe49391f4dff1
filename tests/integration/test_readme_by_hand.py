"""The README's "Running the nodes by hand" block, run as written: the design tool, world_sim,
six slave processes and the master bridge, from the repository root with the params files.

``ros2 run PKG EXE`` is a shell function here that starts ``install/PKG/lib/PKG/EXE`` (the
PyPI set-up has no ros2 CLI); the block's domain id and /tmp/ are replaced by the test's own.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import signal
import subprocess
import time

from sensor_msgs.msg import JointState
from swarm_teleop_core import topics
from swarm_teleop_core.scenario import load_scenario

from .harness import DEFAULT_SCENARIO, fresh_domain_id, Probe, ROOT

ROS2_RUN = ('ros2() { [ "$1" = run ] || { echo "only ros2 run here" >&2; return 2; }; '
            'local package=$2 exe=$3; shift 3; "install/$package/lib/$package/$exe" "$@"; }\n')


def by_hand_block() -> str:
    text = (ROOT / 'README.md').read_text()
    section = text.split('## Running the nodes by hand', 1)[1]
    return re.search(r'```bash\n(.*?)```', section, flags=re.S).group(1)


def _stop(proc: subprocess.Popen) -> None:
    """SIGTERM to the block's process group (a non-interactive shell's background jobs ignore
    SIGINT), and wait until every process of it has ended; SIGKILL after 30 s."""
    deadline = time.monotonic() + 30
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        while time.monotonic() < deadline:
            proc.poll()
            os.killpg(proc.pid, 0)  # raises once the group is empty
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=10)


def test_the_readmes_by_hand_commands_bring_up_a_swarm_that_steps_and_keeps_its_links(
        tmp_path: Path) -> None:
    block = by_hand_block()
    assert 'ROS_DOMAIN_ID=42' in block and '/tmp/design.json' in block
    domain = fresh_domain_id()
    script = block.replace('ROS_DOMAIN_ID=42', f'ROS_DOMAIN_ID={domain}') \
        .replace('/tmp/', f'{tmp_path}/')
    log_path = tmp_path / 'by_hand.log'
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    scenario = load_scenario(DEFAULT_SCENARIO)
    probe = Probe(domain)
    links = probe.subscribe(topics.WORLD_LINKS, JointState)
    states = {i: probe.subscribe(topics.controller_state(i), JointState)
              for i in range(1, scenario.n_slaves + 1)}
    with log_path.open('w') as log:
        proc = subprocess.Popen(['bash', '-c', ROS2_RUN + script], cwd=ROOT, env=env,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    def stepped(sim_seconds: float) -> bool:
        if proc.poll() is not None:
            raise AssertionError(f'the block ended (exit {proc.returncode}):\n'
                                 f'{log_path.read_text()[-3000:]}')
        return bool(links) and links[-1].header.stamp.sec >= sim_seconds and \
            all(states.values())

    try:
        probe.spin_until(lambda: stepped(3), 240, '3 s of sim time from the by-hand system')
    finally:
        _stop(proc)
        probe.close()
    design = json.loads((tmp_path / 'design.json').read_text())
    assert design['feasible'] and len(design['B']) == scenario.n_slaves
    assert links[-1].name == [f'{i + 1}-{j + 1}' for i, j in scenario.tree.edges]
    assert all(min(m.effort) > 0.0 for m in links), 'a link reached r'
    assert all(states[i][-1].name[0] == 'K' and states[i][-1].position[0] > 0 for i in states)
    log = log_path.read_text()
    assert 'Traceback' not in log and 'FATAL' not in log, log[-3000:]  # a clean shutdown
