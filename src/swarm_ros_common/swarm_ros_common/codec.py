"""The monitoring messages on the wire: one encoder and one decoder per message, used by every
writer (slave, world) and reader (runner, live view, bag re-analysis).

The messages are this project's own (``swarm_teleop_interfaces``, each field documented in its
``.msg``):

- ``/world/links``: swarm_teleop_interfaces/TreeLinks, one entry per tree link (1-based ends
  ``slave_i``, ``slave_j``; ``length``, its ``rate``, the ``margin`` r - length), header.stamp =
  sim time, frame_id ``world``;
- ``/world/status``: swarm_teleop_interfaces/WorldStatus, the world's counters (the fields of
  ``WORLD_STATUS_FIELDS``) with a level OK / WARN and a message; the same summary goes to
  ``/diagnostics`` as diagnostic_msgs/DiagnosticArray (``world_diagnostics``) for the generic
  diagnostics tools (Foxglove's Diagnostics panel, rqt_robot_monitor);
- ``/slave_K/controller_state``: swarm_teleop_interfaces/ControllerState, header.stamp = the
  step's time t (the state it answers), frame_id ``slave_K``: K_i, |s_i|, |theta_i|, u_i and
  per initial neighbour J its distance (NaN once lost) and status (0 fresh, 1 held, 2 lost);
- ``/slave_K/relay_drops``: swarm_teleop_interfaces/RelayDropped (lockstep fault injection).

Bags of earlier versions still decode: the decoders also take what those carried
(sensor_msgs/JointState as named floats for the links and controller states,
diagnostic_msgs/DiagnosticArray for the status, and before that labelled
std_msgs/Float64MultiArray).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from swarm_teleop_interfaces.msg import ControllerState as ControllerStateMsg, RelayDropped, \
    TreeLinks, WorldStatus

LINKS_TYPE = 'swarm_teleop_interfaces/msg/TreeLinks'
STATUS_TYPE = 'swarm_teleop_interfaces/msg/WorldStatus'
CONTROLLER_STATE_TYPE = 'swarm_teleop_interfaces/msg/ControllerState'
RELAY_DROPPED_TYPE = 'swarm_teleop_interfaces/msg/RelayDropped'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
SAFETY_STATUS_TYPE = 'swarm_teleop_interfaces/msg/SafetyStatus'

WORLD_STATUS_FIELDS = ('step', 'sim_time', 'missed_steps', 'step_wall_time', 'absent_slaves',
                       'latency_median_ms', 'latency_p99_ms', 'relays_dropped',
                       'real_time_factor', 'late_steps', 'worst_lateness',
                       'publish_median_ms', 'publish_p99_ms', 'smallest_margin')
# the counters among them (unsigned integers in WorldStatus)
WORLD_STATUS_COUNTS = frozenset({'step', 'missed_steps', 'absent_slaves', 'relays_dropped',
                                 'late_steps', 'worst_lateness'})


@dataclass(frozen=True)
class ControllerState:
    """One slave's step: t [s] (a float: exact to the ns for runs shorter than 2^53 ns, 104
    days), K_i, |s_i|, |theta_i|, u_i, and per neighbour (1-based ids) the distance to its
    held position (NaN once lost) and its status code; ``slave_id`` 1-based (0: unknown, in
    bags of versions that did not say)."""

    t: float
    K: float
    s_norm: float
    theta_norm: float
    force: np.ndarray
    neighbours: Sequence[int]
    links: Sequence[tuple[float, int]]
    slave_id: int = 0


def _stamp(msg: Any, stamp_ns: int, frame_id: str) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.header.frame_id = frame_id


def _seconds(msg: Any) -> float:
    return (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) / 1e9


# --- /slave_K/controller_state ---
def encode_controller_state(state: ControllerState, frame_id: str = '') -> ControllerStateMsg:
    msg = ControllerStateMsg(
        slave_id=int(state.slave_id), gain=float(state.K), s_norm=float(state.s_norm),
        theta_norm=float(state.theta_norm),
        force=np.asarray(state.force, dtype=float).tolist(),
        neighbours=[int(j) for j in state.neighbours],
        neighbour_distance=[float(length) for length, _ in state.links],
        neighbour_status=[int(status) for _, status in state.links])
    _stamp(msg, round(state.t * 1e9), frame_id)
    return msg


def decode_controller_state(msg: ControllerStateMsg | JointState | Float64MultiArray
                            ) -> ControllerState:
    """The step (also from the JointState and Float64MultiArray of earlier bags)."""
    if isinstance(msg, JointState):
        return _decode_joint_state_controller_state(msg)
    if isinstance(msg, Float64MultiArray):
        return _decode_labelled_controller_state(msg)
    return ControllerState(
        t=_seconds(msg), K=msg.gain, s_norm=msg.s_norm, theta_norm=msg.theta_norm,
        force=np.array(msg.force, dtype=float), neighbours=[int(j) for j in msg.neighbours],
        links=[(float(d), int(s))
               for d, s in zip(msg.neighbour_distance, msg.neighbour_status)],
        slave_id=int(msg.slave_id))


# --- /world/status and /diagnostics ---
def world_status_level(values: dict[str, float]) -> tuple[int, str]:
    """Level (WorldStatus.OK / WARN, the DiagnosticStatus numbers) and message: WARN once a
    step was missed or late or a relay dropped (the counts are cumulative) and while slaves
    are absent, else OK."""
    problems = [f'{int(values[key])} {what}' for key, what in (
        ('missed_steps', 'missed steps'), ('late_steps', 'late steps'),
        ('absent_slaves', 'absent slaves'), ('relays_dropped', 'relays dropped'))
        if np.isfinite(values.get(key, 0.0)) and values.get(key, 0.0) > 0]
    if problems:
        return WorldStatus.WARN, ', '.join(problems)
    return WorldStatus.OK, 'stepping'


def encode_world_status(values: dict[str, float], stamp_ns: int,
                        frame_id: str = 'world') -> WorldStatus:
    """``values``: every field of ``WORLD_STATUS_FIELDS`` (counts as whole numbers)."""
    level, text = world_status_level(values)
    msg = WorldStatus(level=level, message=text)
    for name in WORLD_STATUS_FIELDS:
        value = values[name]
        setattr(msg, name, int(value) if name in WORLD_STATUS_COUNTS else float(value))
    _stamp(msg, stamp_ns, frame_id)
    return msg


def world_diagnostics(status: WorldStatus, extra: dict[str, Any] | None = None
                      ) -> DiagnosticArray:
    """The world's status as the ROS diagnostics convention has it (``/diagnostics``): one
    DiagnosticStatus ``world_sim``, the fields as key / value (numbers with repr precision),
    then ``extra``'s (counters the status message does not carry, such as ``held_ticks``:
    a key / value list grows without changing a recorded message's layout)."""
    entry = DiagnosticStatus(name='world_sim', hardware_id='swarm', message=status.message,
                             level=bytes([status.level]))
    entry.values = [KeyValue(key=name, value=repr(getattr(status, name)))
                    for name in WORLD_STATUS_FIELDS]
    entry.values += [KeyValue(key=key, value=repr(value))
                     for key, value in (extra or {}).items()]
    msg = DiagnosticArray(status=[entry])
    msg.header = status.header
    return msg


def decode_world_status(msg: WorldStatus | DiagnosticArray | Float64MultiArray
                        ) -> dict[str, float]:
    """The status fields as numbers; the DiagnosticArray of earlier bags (or of
    ``/diagnostics``) and the labelled Float64MultiArray of still earlier ones decode too."""
    if isinstance(msg, DiagnosticArray):
        return _decode_diagnostic_status(msg)
    if isinstance(msg, Float64MultiArray):
        labels = msg.layout.dim[0].label.split(',') if msg.layout.dim else []
        return dict(zip(labels, msg.data))
    return {name: float(getattr(msg, name)) for name in WORLD_STATUS_FIELDS}


# --- /world/links ---
def encode_links(edges: Sequence[tuple[int, int]], lengths: np.ndarray, rates: np.ndarray,
                 radius: float, stamp_ns: int, frame_id: str = 'world') -> TreeLinks:
    """Edges 0-based (the message's ids are 1-based); lengths and rates one per edge."""
    lengths = np.asarray(lengths, dtype=float)
    msg = TreeLinks(radius=float(radius), slave_i=[int(i) + 1 for i, _ in edges],
                    slave_j=[int(j) + 1 for _, j in edges], length=lengths.tolist(),
                    rate=np.asarray(rates, dtype=float).tolist(),
                    margin=(radius - lengths).tolist())
    _stamp(msg, stamp_ns, frame_id)
    return msg


def decode_links(msg: TreeLinks | JointState | Float64MultiArray) -> np.ndarray:
    """(N-1, 3) rows of length, margin, in_range (also from the JointState and the
    Float64MultiArray rows of earlier bags)."""
    if isinstance(msg, Float64MultiArray):
        return np.array(msg.data).reshape(-1, 3)
    if isinstance(msg, JointState):
        lengths, margins = msg.position, msg.effort
    else:
        lengths, margins = msg.length, msg.margin
    lengths = np.asarray(lengths, dtype=float)
    margins = np.asarray(margins, dtype=float)
    if margins.shape != lengths.shape:
        margins = np.full(lengths.shape, np.nan)
    return np.column_stack([lengths, margins, (margins > 0).astype(float)])


def link_names(edges: Sequence[tuple[int, int]]) -> list[str]:
    """Edges 0-based, named 1-based: ``1-2``."""
    return [f'{i + 1}-{j + 1}' for i, j in edges]


# --- /slave_K/relay_drops ---
def encode_relay_dropped(receiver_id: int, sender_id: int, stamp_ns: int,
                         frame_id: str = 'world') -> RelayDropped:
    """Step ``stamp_ns``'s relay of ``sender_id``'s position to ``receiver_id`` (1-based) was
    dropped."""
    msg = RelayDropped(sender=int(sender_id), receiver=int(receiver_id))
    _stamp(msg, stamp_ns, frame_id)
    return msg


# --- what earlier versions recorded ---
def _decode_joint_state_controller_state(msg: JointState) -> ControllerState:
    """A controller state as named floats: ``K, s_norm, theta_norm, u_x, u_y[, u_z]`` then
    ``length_J, status_J`` per neighbour J, the values in ``position``."""
    values = dict(zip(msg.name, msg.position))
    neighbours = [int(name[len('length_'):]) for name in msg.name
                  if name.startswith('length_')]
    force = np.array([values[f'u_{a}'] for a in 'xyz' if f'u_{a}' in values])
    frame = msg.header.frame_id
    slave_id = int(frame[len('slave_'):]) if frame.startswith('slave_') and \
        frame[len('slave_'):].isdigit() else 0
    return ControllerState(
        t=_seconds(msg), K=values['K'], s_norm=values['s_norm'],
        theta_norm=values['theta_norm'], force=force, neighbours=neighbours,
        links=[(values[f'length_{j}'], int(values[f'status_{j}'])) for j in neighbours],
        slave_id=slave_id)


def _decode_labelled_controller_state(msg: Float64MultiArray) -> ControllerState:
    head = msg.layout.dim[0].size
    data = list(msg.data)
    label = msg.layout.dim[1].label if len(msg.layout.dim) > 1 else 'neighbours:;'
    ids = label.split(':', 1)[1].split(';', 1)[0]
    neighbours = [int(v) for v in ids.split(',') if v]
    tail = data[head:]
    links = [(tail[2 * k], int(tail[2 * k + 1])) for k in range(len(neighbours))]
    return ControllerState(t=data[0], K=data[1], s_norm=data[2], theta_norm=data[3],
                           force=np.array(data[4:head]), neighbours=neighbours, links=links)


def _decode_diagnostic_status(msg: DiagnosticArray) -> dict[str, float]:
    values: dict[str, float] = {}
    for status in msg.status[:1]:
        for pair in status.values:
            try:
                values[pair.key] = float(pair.value)
            except ValueError:
                values[pair.key] = float('nan')
    return values
