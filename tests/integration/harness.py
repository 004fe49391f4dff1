"""Integration-test harness: real processes from install/, a probe node, waits with deadlines."""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path
import re
import subprocess
import time
from typing import Any, Callable

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from swarm_bringup.processes import executable, ProcessGroup, ros_environment
from swarm_ros_common import CONTROL_QOS, stamp_ns
import yaml

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SCENARIO = ROOT / 'config' / 'scenarios' / 'default.yaml'
_BASE_DOMAIN = int(os.environ.get('ROS_DOMAIN_ID', '30'))
_counter = itertools.count()


def fresh_domain_id() -> int:
    """A domain id of its own for each test (1..100), offset from the run's ROS_DOMAIN_ID."""
    return 1 + (_BASE_DOMAIN + 7 * next(_counter)) % 100


class Probe:
    """A test-side node in its own context: subscribe, publish, wait with deadlines."""

    def __init__(self, domain_id: int) -> None:
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node('test_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.inbox: dict[str, list[Any]] = {}

    def subscribe(self, topic: str, msg_type: Any,
                  callback: Callable[[Any], None] | None = None) -> list[Any]:
        box = self.inbox.setdefault(topic, [])

        def on_message(msg: Any) -> None:
            box.append(msg)
            if callback is not None:
                callback(msg)
        self.node.create_subscription(msg_type, topic, on_message, CONTROL_QOS)
        return box

    def publisher(self, topic: str, msg_type: Any):
        return self.node.create_publisher(msg_type, topic, CONTROL_QOS)

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str,
                   group: ProcessGroup | None = None) -> None:
        """Spin until ``predicate()``; fail after ``timeout`` s or if a process died."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')
            if group is not None:
                dead = [(n, rc) for n, rc in group.exited() if rc != 0]
                if dead:
                    name, rc = dead[0]
                    raise AssertionError(f'{name} died (exit {rc}) while waiting for {what}:\n'
                                         f'{group.tail(name, 20)}')
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class System:
    """Processes of one test plus its probe; everything is stopped in ``close``."""

    def __init__(self, tmp_path: Path) -> None:
        self.domain_id = fresh_domain_id()
        self.tmp_path = tmp_path
        self.group = ProcessGroup(ros_environment(self.domain_id), tmp_path)
        self.probe = Probe(self.domain_id)

    def start(self, name: str, package: str, exe: str, *arguments: str, **params: Any) -> None:
        self.group.start(name, package, exe, params, arguments)

    def close(self) -> None:
        self.group.stop(grace=3.0)
        self.probe.close()


def write_scenario(tmp_path: Path, data: dict, name: str = 'scenario.yaml') -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def default_scenario_data() -> dict:
    return yaml.safe_load(DEFAULT_SCENARIO.read_text())


# --- shared by the process tests ----------------------------------------------------------
TWO_SLAVES = {
    'name': 'two', 'dim': 2, 'radius': 1.0, 'epsilon': 0.2,
    'slaves': [{'mass': 1.0, 'position': [0.0, 0.0]}, {'mass': 2.0, 'position': [0.5, 0.0]}],
    'tree': [[1, 2]],
    'operator': {'f_bar': 2.0, 'profile': [{'until': 1.0, 'force': [0.0, 0.0]}]},
    'control': {'period': 0.02, 'design': 'auto'},
    'sim': {'duration': 100.0, 'timestep': 0.001},
}


def wrench(t_ns: int, frame: str, force) -> WrenchStamped:
    """A planar force stamped t_ns."""
    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.header.frame_id = frame
    msg.wrench.force.x, msg.wrench.force.y = (float(v) for v in force)
    return msg


def odom_state(msg: Odometry) -> tuple[int, np.ndarray, np.ndarray]:
    """(stamp, planar position, planar velocity) of an Odometry message."""
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    return stamp_ns(msg.header.stamp), np.array([p.x, p.y]), np.array([v.x, v.y])


def start_runner(out: Path, scenario: Path = DEFAULT_SCENARIO, *extra: str
                 ) -> subprocess.Popen:
    """The runner as a child process with piped output (for progress and signals)."""
    args = [str(executable('swarm_bringup', 'experiment')), str(scenario), '--out', str(out),
            '--domain-id', str(fresh_domain_id()), '--no-plots', *extra]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ros_environment(fresh_domain_id(), dict(os.environ)))


def wait_for_progress(out: Path, sim_time: float, proc: subprocess.Popen,
                      timeout: float = 120) -> list[str]:
    """Read the runner's progress lines until its sim time passes ``sim_time``."""
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError(f'runner ended before t = {sim_time}: {seen[-5:]} '
                                 f'{proc.stderr.read()}')
        seen.append(line)
        match = re.match(r'^t = +([0-9.]+) /', line)
        if match and float(match.group(1)) > sim_time:
            return seen
    raise AssertionError(f'no progress to t = {sim_time} s within {timeout} s: {seen[-5:]}')


def child_pid(parent: int, needle: str) -> int:
    """Pid of the child of ``parent`` whose command line contains ``needle``."""
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
            cmdline = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
        except OSError:
            continue
        ppid = int(stat.rsplit(')', 1)[1].split()[1])
        if ppid == parent and needle in cmdline:
            return int(entry.name)
    raise AssertionError(f'no child of {parent} runs {needle}')


def run_experiment(out: Path, *extra: str, duration: float | None = None) -> dict:
    """The runner on the default scenario; its metrics.json."""
    args = [str(executable('swarm_bringup', 'experiment')), str(DEFAULT_SCENARIO),
            '--out', str(out), '--domain-id', str(fresh_domain_id()), *extra]
    if duration is not None:
        args += ['--duration', str(duration)]
    env = ros_environment(fresh_domain_id(), dict(os.environ))
    done = subprocess.run(args, capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    return json.loads((out / 'metrics.json').read_text())
