"""Topic names shared by every node, tool and test (plain strings: no rclpy here).

Every name is relative: it resolves under the node's namespace (``-r __ns:=/fleet_a``, or the
runner's ``--namespace``), so one namespace places a whole swarm; in the root namespace the
names are ``/slave_1/odom``, ``/world/links``, ... Slave ids in names are 1-based, as in
scenario files.
"""

from __future__ import annotations

import re

CLOCK = 'clock'  # the world's sim time; a node's time source follows it by clock_remap
OPERATOR_FORCE = 'operator/force'
OPERATOR_FEEDBACK = 'operator/feedback'
MASTER_WRENCH_INPUT = 'master/wrench_input'
MASTER_HANDLE_POSE = 'master/handle_pose'
WORLD_LINKS = 'world/links'
WORLD_MARKERS = 'world/markers'
WORLD_STATUS = 'world/status'
# diagnostic_msgs/DiagnosticArray: the world's status for ROS tools (/diagnostics in the root)
DIAGNOSTICS = 'diagnostics'
WORLD_START = 'world/start'  # std_msgs/Empty: a recorder is listening to every topic
# std_msgs/UInt32MultiArray, latched: the 1-based ids of slaves whose process the runner saw end
WORLD_DEAD_SLAVES = 'world/dead_slaves'
# std_msgs/String, latched: the runner's names of every run process that ended, comma-joined
WORLD_DEAD_PROCESSES = 'world/dead_processes'
# the safety layer (safety_watchdog): std_msgs/Bool latched e-stop, its SafetyStatus, the
# operator-force scale (std_msgs/Float64, latched) and the std_srvs/Trigger services
SAFETY_ESTOP = 'safety/estop'
SAFETY_STATUS = 'safety/status'
SAFETY_OPERATOR_SCALE = 'safety/operator_scale'
SAFETY_TRIP = 'safety/trip'  # a stop raised by a node that saw the fault first (a bridge)
SAFETY_STOP = 'safety/stop'
SAFETY_RESUME = 'safety/resume'
OPERATOR_COMMAND = 'cmd_vel'  # geometry_msgs/Twist (or TwistStamped): twist-mode input
OPERATOR_JOY = 'joy'  # sensor_msgs/Joy: joy-mode input
WORLD_FRAME = 'world'
# how world_sim advances time, and how slaves and the bridge follow it
CLOCK_MODES = ('lockstep', 'realtime')
# neighbour status codes in slave_K/controller_state (written by slaves, read by the runner)
NEIGHBOUR_FRESH, NEIGHBOUR_HELD, NEIGHBOUR_LOST = 0, 1, 2


def slave_name(slave_id: int) -> str:
    """Namespace and frame id of a slave (1-based id)."""
    return f'slave_{slave_id}'


def odom(slave_id: int) -> str:
    """Own state of a slave (world -> that slave only)."""
    return f'{slave_name(slave_id)}/odom'


def relay(receiver_id: int, sender_id: int) -> str:
    """Position of ``sender`` relayed to ``receiver`` while they are within range."""
    return f'{slave_name(receiver_id)}/neighbours/{slave_name(sender_id)}/pose'


def relay_drops(receiver_id: int) -> str:
    """Lockstep fault injection: notices (swarm_teleop_interfaces/RelayDropped), stamped with
    the step, of the relays to ``receiver`` the network dropped, so it need not wait for them."""
    return f'{slave_name(receiver_id)}/relay_drops'


def cmd_force(slave_id: int) -> str:
    """Control force of a slave (slave -> world)."""
    return f'{slave_name(slave_id)}/cmd_force'


def joint_states(slave_id: int) -> str:
    """Own state of a joint-space slave (arm) as sensor_msgs/JointState (world -> that slave)."""
    return f'{slave_name(slave_id)}/joint_states'


def relay_joints(receiver_id: int, sender_id: int) -> str:
    """Joint angles of arm ``sender`` relayed to ``receiver`` while within range."""
    return f'{slave_name(receiver_id)}/neighbours/{slave_name(sender_id)}/joint_states'


def joint_command(slave_id: int) -> str:
    """Joint efforts commanded by a joint-space slave (slave -> world)."""
    return f'{slave_name(slave_id)}/joint_command'


def tracking_error(slave_id: int) -> str:
    """A robot's distance to its reference model [m] (std_msgs/Float64, robot bridge -> the
    safety watchdog)."""
    return f'{slave_name(slave_id)}/tracking_error'


def controller_state(slave_id: int) -> str:
    """Monitoring output of a slave's controller."""
    return f'{slave_name(slave_id)}/controller_state'


# -- namespaces: where a swarm's relative names resolve ---------------------------------------
ROOT = '/'
ROSOUT = '/rosout'  # absolute by ROS convention: every node's log, whatever its namespace
_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*$')
NAMESPACE_MAX_LENGTH = 200  # rmw limits a fully qualified name to 255 characters


def namespace(text: str) -> str:
    """A legal ROS namespace, absolute (``fleet_a`` -> ``/fleet_a``; ``''`` and ``/``: the
    root). ValueError says why not: tokens of letters, digits and ``_`` not starting with a
    digit, separated by single ``/``, no trailing ``/``."""
    text = str(text).strip()
    if text in ('', ROOT):
        return ROOT
    full = text if text.startswith('/') else '/' + text
    if full.endswith('/'):
        raise ValueError(f'{text!r} ends with "/"')
    if len(full) > NAMESPACE_MAX_LENGTH:
        raise ValueError(f'{text!r} is longer than {NAMESPACE_MAX_LENGTH} characters')
    for token in full[1:].split('/'):
        if not token:
            raise ValueError(f'{text!r} has an empty part ("//")')
        if not _TOKEN.match(token):
            raise ValueError(f'{text!r}: part {token!r} is not letters, digits and "_" '
                             'starting with a letter or "_"')
    return full


def resolve(ns: str, name: str) -> str:
    """The absolute name of ``name`` in namespace ``ns`` (an absolute ``name`` is kept):
    ``resolve('/fleet_a', 'slave_1/odom')`` -> ``'/fleet_a/slave_1/odom'``."""
    if name.startswith('/'):
        return name
    return f'{ns.rstrip("/")}/{name}'


def relative(ns: str, full: str) -> str | None:
    """``full``'s name relative to namespace ``ns`` (what ``resolve`` made it from), or None
    when it lies outside: ``relative('/fleet_a', '/fleet_a/world/links')`` -> ``'world/links'``."""
    prefix = ns.rstrip('/') + '/'
    return full[len(prefix):] if full.startswith(prefix) and len(full) > len(prefix) else None


def clock_remap(ns: str) -> tuple[str, ...]:
    """The remap that points a node's time source (rclpy's, which subscribes to the absolute
    ``/clock``) at its swarm's clock ``<ns>/clock``; none in the root namespace."""
    return () if ns == ROOT else ('-r', f'/clock:={resolve(ns, CLOCK)}')


def namespace_arguments(ns: str) -> tuple[str, ...]:
    """ROS arguments (after ``--ros-args``) that place a node's names under ``ns``: the node's
    namespace and its time source's clock; none in the root namespace."""
    return () if ns == ROOT else ('-r', f'__ns:={ns}', *clock_remap(ns))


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
    start = previous = 0  # 0: no run yet (ids are 1-based)
    for i in [*ids, 0]:  # the 0 closes the last run
        if start and i == previous + 1:
            previous = i
            continue
        if start:
            parts.append(str(start) if start == previous else f'{start}-{previous}')
        start = previous = i
    return ','.join(parts)
