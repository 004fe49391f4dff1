"""Topic names shared by every node, tool and test (plain strings: no rclpy here).

Slave ids in names are 1-based, as in scenario files.
"""

from __future__ import annotations

CLOCK = '/clock'
OPERATOR_FORCE = '/operator/force'
OPERATOR_FEEDBACK = '/operator/feedback'
MASTER_WRENCH_INPUT = '/master/wrench_input'
MASTER_HANDLE_POSE = '/master/handle_pose'
WORLD_LINKS = '/world/links'
WORLD_MARKERS = '/world/markers'
WORLD_STATUS = '/world/status'
WORLD_START = '/world/start'  # std_msgs/Empty: a recorder is listening to every topic
WORLD_FRAME = 'world'
# how world_sim advances time, and how slaves and the bridge follow it
CLOCK_MODES = ('lockstep', 'realtime')
# frame_id of a lockstep "dropped" notice: world_sim sends it, stamped with the step, in place of
# a relay its fault injection dropped (delay 0), so the receiver need not wait for it
DROPPED_FRAME = 'dropped'
# neighbour status codes in /slave_K/controller_state (written by slaves, read by the runner)
NEIGHBOUR_FRESH, NEIGHBOUR_HELD, NEIGHBOUR_LOST = 0, 1, 2


def slave_name(slave_id: int) -> str:
    """Namespace and frame id of a slave (1-based id)."""
    return f'slave_{slave_id}'


def odom(slave_id: int) -> str:
    """Own state of a slave (world -> that slave only)."""
    return f'/{slave_name(slave_id)}/odom'


def relay(receiver_id: int, sender_id: int) -> str:
    """Position of ``sender`` relayed to ``receiver`` while they are within range."""
    return f'/{slave_name(receiver_id)}/neighbours/{slave_name(sender_id)}/pose'


def cmd_force(slave_id: int) -> str:
    """Control force of a slave (slave -> world)."""
    return f'/{slave_name(slave_id)}/cmd_force'


def controller_state(slave_id: int) -> str:
    """Monitoring output of a slave's controller."""
    return f'/{slave_name(slave_id)}/controller_state'


def parse_slave_frame(frame_id: str) -> int | None:
    """1-based id from a frame id 'slave_K', or None."""
    prefix = 'slave_'
    if frame_id.startswith(prefix) and frame_id[len(prefix):].isdigit():
        return int(frame_id[len(prefix):])
    return None
