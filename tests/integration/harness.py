"""Integration-test harness: real processes from install/, a probe node, waits with deadlines."""

from __future__ import annotations

import itertools
import os
from pathlib import Path
import time
from typing import Any, Callable

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from swarm_bringup.processes import ProcessGroup, ros_environment
from swarm_ros_common import CONTROL_QOS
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

    def start(self, name: str, package: str, exe: str, **params: Any) -> None:
        self.group.start(name, package, exe, params)

    def close(self) -> None:
        self.group.stop(grace=3.0)
        self.probe.close()


def write_scenario(tmp_path: Path, data: dict, name: str = 'scenario.yaml') -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def default_scenario_data() -> dict:
    return yaml.safe_load(DEFAULT_SCENARIO.read_text())
