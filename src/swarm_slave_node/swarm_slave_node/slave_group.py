"""Several slave nodes in one process, as a ROS 2 component container hosts components.

``slave_group --slaves 1-3,7 [--executor events|single] --ros-args -p scenario_file:=F ...``

Each slave is still its own node (``slave_K``) with its own parameters (the ``-p`` and params
file values apply to every slave; a params file may also set one slave's values under its node
name) and its own neighbour-only subscriptions; they share one executor and one DDS
participant, which is what makes dozens of slaves affordable on a few cores.
"""

from __future__ import annotations

import sys

from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args
from swarm_ros_common import run_nodes
from swarm_teleop_core import topics
from swarm_teleop_core.errors import SwarmTeleopError

from .slave import SwarmSlave


def parse_slave_ids(text: str) -> list[int]:
    """``'1-3,7'`` -> ``[1, 2, 3, 7]`` (1-based ids, each once, in the order given)."""
    try:
        return topics.parse_slave_ids(text)
    except ValueError as exc:
        raise SwarmTeleopError(str(exc)) from None


def _slaves_argument(argv: list[str]) -> str:
    words = remove_ros_args(argv)[1:]
    for k, word in enumerate(words):
        if word == '--slaves' and k + 1 < len(words):
            return words[k + 1]
        if word.startswith('--slaves='):
            return word.split('=', 1)[1]
    raise SwarmTeleopError('slave_group needs --slaves IDS (e.g. --slaves 1-6)')


def main(args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    try:
        ids = parse_slave_ids(_slaves_argument(argv))
    except SwarmTeleopError as exc:
        print(f'slave_group: error: {exc}', file=sys.stderr)
        return 2
    return run_nodes(lambda: [SwarmSlave(topics.slave_name(i), parameter_overrides=[
        Parameter('slave_id', Parameter.Type.INTEGER, i)]) for i in ids], argv)


if __name__ == '__main__':
    sys.exit(main())
