"""The monitoring messages on the wire: one encoder and one decoder per message, used by every
writer (slave, world) and reader (runner, live view, bag re-analysis).

Standard message types only (a custom interface package would need rosidl generators, which are
not part of the PyPI ROS 2 wheels this project builds with):

- ``/world/links``: sensor_msgs/JointState, each tree link a "joint" between two slaves.
  header.stamp = sim time, frame_id ``world``; name ``1-2`` (1-based ids); position = link
  length |x_i - x_j| [m]; velocity = its rate d|x_i - x_j|/dt [m/s]; effort = the margin
  r - |x_i - x_j| [m] (0: the link is at r; a Foxglove plot reads ``effort[k]``).
- ``/world/status``: diagnostic_msgs/DiagnosticArray with one DiagnosticStatus ``world_sim``:
  header.stamp = sim time, level OK / WARN (missed or late steps, absent slaves, dropped
  relays), the fields of ``WORLD_STATUS_FIELDS`` as key / value (numbers written with repr
  precision), so Foxglove's Diagnostics panel shows it.
- ``/slave_K/controller_state``: sensor_msgs/JointState of named values: header.stamp = the
  step's time t (the state it answers), frame_id ``slave_K``; name ``K, s_norm, theta_norm,
  u_x, u_y[, u_z]`` then ``length_J, status_J`` per initial neighbour J (distance to its held
  position [m], NaN once lost; status 0 fresh, 1 held, 2 lost); position = the values.
  K is ``position[0]``.

Bags recorded before these had headers (labelled std_msgs/Float64MultiArray) still decode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

LINKS_TYPE = 'sensor_msgs/msg/JointState'
STATUS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
CONTROLLER_STATE_TYPE = 'sensor_msgs/msg/JointState'

WORLD_STATUS_FIELDS = ('step', 'sim_time', 'missed_steps', 'step_wall_time', 'absent_slaves',
                       'latency_median_ms', 'latency_p99_ms', 'relays_dropped',
                       'real_time_factor', 'late_steps', 'worst_lateness',
                       'publish_median_ms', 'publish_p99_ms', 'smallest_margin')


@dataclass(frozen=True)
class ControllerState:
    """One slave's step: t [s] (a float: exact to the ns for runs shorter than 2^53 ns, 104
    days), K_i, |s_i|, |theta_i|, u_i, and per neighbour (1-based ids) the distance to its
    held position (NaN once lost) and its status code."""

    t: float
    K: float
    s_norm: float
    theta_norm: float
    force: np.ndarray
    neighbours: Sequence[int]
    links: Sequence[tuple[float, int]]


def controller_state_names(neighbours: Sequence[int], dim: int) -> list[str]:
    """The JointState names of a slave's controller state (neighbours 1-based)."""
    head = ['K', 's_norm', 'theta_norm'] + [f'u_{a}' for a in 'xyz'[:dim]]
    return head + [f'{what}_{j}' for j in neighbours for what in ('length', 'status')]


def controller_state_values(state: ControllerState) -> np.ndarray:
    """The position array, in the order of ``controller_state_names``."""
    tail = [float(v) for length, status in state.links for v in (length, status)]
    return np.array([state.K, state.s_norm, state.theta_norm,
                     *np.asarray(state.force, dtype=float).tolist(), *tail])


def encode_controller_state(state: ControllerState, frame_id: str = '') -> JointState:
    msg = JointState(name=controller_state_names(state.neighbours, len(state.force)),
                     position=controller_state_values(state).tolist())
    _stamp(msg, round(state.t * 1e9), frame_id)
    return msg


def decode_controller_state(msg: JointState | Float64MultiArray) -> ControllerState:
    """The step from its names (also from bags of the earlier labelled Float64MultiArray)."""
    if isinstance(msg, Float64MultiArray):
        return _decode_labelled_controller_state(msg)
    values = dict(zip(msg.name, msg.position))
    neighbours = [int(name[len('length_'):]) for name in msg.name
                  if name.startswith('length_')]
    force = np.array([values[f'u_{a}'] for a in 'xyz' if f'u_{a}' in values])
    return ControllerState(
        t=(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) / 1e9, K=values['K'],
        s_norm=values['s_norm'], theta_norm=values['theta_norm'], force=force,
        neighbours=neighbours,
        links=[(values[f'length_{j}'], int(values[f'status_{j}'])) for j in neighbours])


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


def _stamp(msg, stamp_ns: int, frame_id: str) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.header.frame_id = frame_id


def world_status_level(values: dict[str, float]) -> tuple[bytes, str]:
    """DiagnosticStatus level and message: WARN once a step was missed or late or a relay
    dropped (the counts are cumulative) and while slaves are absent, else OK."""
    problems = [f'{int(values[key])} {what}' for key, what in (
        ('missed_steps', 'missed steps'), ('late_steps', 'late steps'),
        ('absent_slaves', 'absent slaves'), ('relays_dropped', 'relays dropped'))
        if np.isfinite(values.get(key, 0.0)) and values.get(key, 0.0) > 0]
    if problems:
        return DiagnosticStatus.WARN, ', '.join(problems)
    return DiagnosticStatus.OK, 'stepping'


def encode_world_status(values: dict[str, float], stamp_ns: int,
                        frame_id: str = 'world') -> DiagnosticArray:
    level, text = world_status_level(values)
    status = DiagnosticStatus(name='world_sim', hardware_id='swarm', message=text,
                              level=level)
    status.values = [KeyValue(key=name, value=repr(float(values[name])))
                     for name in WORLD_STATUS_FIELDS]
    msg = DiagnosticArray(status=[status])
    _stamp(msg, stamp_ns, frame_id)
    return msg


def decode_world_status(msg: DiagnosticArray | Float64MultiArray) -> dict[str, float]:
    """The status fields; bags recorded before the status had a header (a labelled
    Float64MultiArray) decode too."""
    if isinstance(msg, Float64MultiArray):
        labels = msg.layout.dim[0].label.split(',') if msg.layout.dim else []
        return dict(zip(labels, msg.data))
    values: dict[str, float] = {}
    for status in msg.status[:1]:
        for pair in status.values:
            try:
                values[pair.key] = float(pair.value)
            except ValueError:
                values[pair.key] = float('nan')
    return values


def link_names(edges: Sequence[tuple[int, int]]) -> list[str]:
    """Edges 0-based, named 1-based: ``1-2``."""
    return [f'{i + 1}-{j + 1}' for i, j in edges]


def encode_links(edges: Sequence[tuple[int, int]], lengths: np.ndarray, rates: np.ndarray,
                 radius: float, stamp_ns: int, frame_id: str = 'world') -> JointState:
    """Edges 0-based; lengths and rates one per edge."""
    msg = JointState(name=link_names(edges))
    msg.position = np.asarray(lengths, dtype=float).tolist()
    msg.velocity = np.asarray(rates, dtype=float).tolist()
    msg.effort = (radius - np.asarray(lengths, dtype=float)).tolist()
    _stamp(msg, stamp_ns, frame_id)
    return msg


def decode_links(msg: JointState | Float64MultiArray) -> np.ndarray:
    """(N-1, 3) rows of length, margin, in_range (also from bags recorded before the links
    had a header: Float64MultiArray rows of the same three)."""
    if isinstance(msg, Float64MultiArray):
        return np.array(msg.data).reshape(-1, 3)
    lengths = np.asarray(msg.position, dtype=float)
    margins = np.asarray(msg.effort, dtype=float)
    if margins.shape != lengths.shape:
        margins = np.full(lengths.shape, np.nan)
    return np.column_stack([lengths, margins, (margins > 0).astype(float)])
