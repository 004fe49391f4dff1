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
DIAGNOSTICS = '/diagnostics'  # diagnostic_msgs/DiagnosticArray: the world's status, for ROS tools
WORLD_START = '/world/start'  # std_msgs/Empty: a recorder is listening to every topic
# std_msgs/UInt32MultiArray, latched: the 1-based ids of slaves whose process the runner saw end
WORLD_DEAD_SLAVES = '/world/dead_slaves'
OPERATOR_COMMAND = '/cmd_vel'  # geometry_msgs/Twist (or TwistStamped): twist-mode input
OPERATOR_JOY = '/joy'  # sensor_msgs/Joy: joy-mode input
WORLD_FRAME = 'world'
# how world_sim advances time, and how slaves and the bridge follow it
CLOCK_MODES = ('lockstep', 'realtime')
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


def relay_drops(receiver_id: int) -> str:
    """Lockstep fault injection: notices (swarm_teleop_interfaces/RelayDropped), stamped with
    the step, of the relays to ``receiver`` the network dropped, so it need not wait for them."""
    return f'/{slave_name(receiver_id)}/relay_drops'


def cmd_force(slave_id: int) -> str:
    """Control force of a slave (slave -> world)."""
    return f'/{slave_name(slave_id)}/cmd_force'


def joint_states(slave_id: int) -> str:
    """Own state of a joint-space slave (arm) as sensor_msgs/JointState (world -> that slave)."""
    return f'/{slave_name(slave_id)}/joint_states'


def relay_joints(receiver_id: int, sender_id: int) -> str:
    """Joint angles of arm ``sender`` relayed to ``receiver`` while within range."""
    return f'/{slave_name(receiver_id)}/neighbours/{slave_name(sender_id)}/joint_states'


def joint_command(slave_id: int) -> str:
    """Joint efforts commanded by a joint-space slave (slave -> world)."""
    return f'/{slave_name(slave_id)}/joint_command'


def controller_state(slave_id: int) -> str:
    """Monitoring output of a slave's controller."""
    return f'/{slave_name(slave_id)}/controller_state'


def parse_slave_frame(frame_id: str) -> int | None:
    """1-based id from a frame id 'slave_K', or None."""
    prefix = 'slave_'
    if frame_id.startswith(prefix) and frame_id[len(prefix):].isdigit():
        return int(frame_id[len(prefix):])
    return None


def parse_slave_ids(text: str, what: str = '--slaves') -> list[int]:
    """``'1-3,7'`` -> ``[1, 2, 3, 7]`` (1-based ids, each once, in the order given); errors
    start with ``what``."""
    ids: list[int] = []
    for part in (p.strip() for p in str(text).split(',')):
        low, dash, high = part.partition('-')
        if not low.isdigit() or (dash and not high.isdigit()):
            raise ValueError(f'{what}: {part!r} is not an id or a range like 2-5')
        span = range(int(low), int(high if dash else low) + 1)
        if not span:
            raise ValueError(f'{what}: empty range {part!r}')
        ids += [i for i in span if i not in ids]
    if not ids or min(ids) < 1:
        raise ValueError(f'{what}: ids are 1-based')
    return ids


def format_slave_ids(ids: list[int]) -> str:
    """``[1, 2, 3, 7]`` -> ``'1-3,7'`` (runs of consecutive ids as ranges, in the order
    given); ``parse_slave_ids`` reads it back."""
    parts: list[str] = []
    start = previous = None
    for i in list(ids) + [None]:
        if start is not None and i == previous + 1:
            previous = i
            continue
        if start is not None:
            parts.append(str(start) if start == previous else f'{start}-{previous}')
        start = previous = i
    return ','.join(parts)
