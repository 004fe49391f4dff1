"""The monitoring arrays on the wire: one encoder and one decoder per message, used by every
writer (slave, world) and reader (runner, bag re-analysis).

``/slave_K/controller_state``, ``/world/status`` and ``/world/links`` are
std_msgs/Float64MultiArray whose layout labels name the fields (a custom interface package
would need rosidl generators, which are not part of the PyPI ROS 2 wheels this project builds
with). The layouts:

- controller_state: dim[0] label ``t,K,s_norm,theta_norm,u_x,u_y[,u_z]`` (size = its field
  count, stride = the whole message), dim[1] label ``neighbours:2,3;length,status(...)``
  (size = neighbour count, stride 2); data = head fields, then (length, status) per neighbour.
- world status: dim[0] label = the comma-separated field names; data = their values.
- world links: dim[0] label ``links:1-2,1-3,...``, dim[1] ``length,margin,in_range``; data =
  one (length, margin, in_range) row per tree edge.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

STATUS_LEGEND = 'length,status(0 fresh 1 held 2 lost)'
WORLD_STATUS_FIELDS = ('step', 'sim_time', 'missed_steps', 'step_wall_time', 'absent_slaves',
                       'latency_median_ms', 'latency_p99_ms', 'relays_dropped',
                       'real_time_factor', 'late_steps', 'worst_lateness')


@dataclass(frozen=True)
class ControllerState:
    """One slave's step: t [s], K_i, |s_i|, |theta_i|, u_i, and per neighbour (1-based ids)
    the distance to its held position (NaN once lost) and its status code."""

    t: float
    K: float
    s_norm: float
    theta_norm: float
    force: np.ndarray
    neighbours: Sequence[int]
    links: Sequence[tuple[float, int]]


def encode_controller_state(state: ControllerState) -> Float64MultiArray:
    head = [state.t, state.K, state.s_norm, state.theta_norm, *np.asarray(state.force).tolist()]
    tail = [float(v) for length, status in state.links for v in (length, status)]
    axes = 'xyz'[:len(state.force)]
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label='t,K,s_norm,theta_norm,' + ','.join(f'u_{a}' for a in axes),
                            size=len(head), stride=len(head) + len(tail)),
        MultiArrayDimension(label='neighbours:' + ','.join(str(j) for j in state.neighbours)
                            + ';' + STATUS_LEGEND, size=len(state.neighbours), stride=2)]
    msg.data = head + tail
    return msg


def decode_controller_state(msg: Float64MultiArray) -> ControllerState:
    head = msg.layout.dim[0].size
    data = list(msg.data)
    label = msg.layout.dim[1].label if len(msg.layout.dim) > 1 else 'neighbours:;'
    ids = label.split(':', 1)[1].split(';', 1)[0]
    neighbours = [int(v) for v in ids.split(',') if v]
    tail = data[head:]
    links = [(tail[2 * k], int(tail[2 * k + 1])) for k in range(len(neighbours))]
    return ControllerState(t=data[0], K=data[1], s_norm=data[2], theta_norm=data[3],
                           force=np.array(data[4:head]), neighbours=neighbours, links=links)


def encode_world_status(values: dict[str, float]) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=','.join(WORLD_STATUS_FIELDS),
                                          size=len(WORLD_STATUS_FIELDS),
                                          stride=len(WORLD_STATUS_FIELDS))]
    msg.data = [float(values[name]) for name in WORLD_STATUS_FIELDS]
    return msg


def decode_world_status(msg: Float64MultiArray) -> dict[str, float]:
    labels = msg.layout.dim[0].label.split(',') if msg.layout.dim else []
    return dict(zip(labels, msg.data))


def encode_links(edges: Sequence[tuple[int, int]], lengths: np.ndarray, radius: float
                 ) -> Float64MultiArray:
    """Edges 0-based; written 1-based in the label."""
    rows = np.column_stack([lengths, radius - lengths, (lengths < radius).astype(float)])
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label='links:' + ','.join(f'{i + 1}-{j + 1}' for i, j in edges),
                            size=len(lengths), stride=rows.size),
        MultiArrayDimension(label='length,margin,in_range', size=3, stride=3)]
    msg.data = rows.ravel().tolist()
    return msg


def decode_links(msg: Float64MultiArray) -> np.ndarray:
    """(N-1, 3) rows of length, margin, in_range."""
    return np.array(msg.data).reshape(-1, 3)
