"""Monitoring messages world_sim publishes, built from arrays (no state, no node); the
control-loop messages go out as CDR bytes (``swarm_ros_common.wire``)."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
import numpy as np
from std_msgs.msg import ColorRGBA
from swarm_ros_common import fill_xyz
from swarm_teleop_core import topics
from swarm_teleop_core.scenario import Scenario
from visualization_msgs.msg import Marker, MarkerArray


def margin_colour(fraction: float) -> ColorRGBA:
    """Green with a wide margin, red near r, grey once out of range."""
    if fraction <= 0:
        return ColorRGBA(r=0.5, g=0.5, b=0.5, a=1.0)
    c = float(np.clip(fraction / 0.5, 0.0, 1.0))
    return ColorRGBA(r=1.0 - c, g=c, b=0.0, a=1.0)


def _marker(now: Time, ns: str, marker_id: int, kind: int) -> Marker:
    m = Marker()
    m.header.stamp, m.header.frame_id = now, topics.WORLD_FRAME
    m.ns, m.id, m.type, m.action = ns, marker_id, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    return m


def _point(values: np.ndarray) -> Point:
    p = Point()
    fill_xyz(p, values)
    return p


_ANGLES = np.linspace(0.0, 2.0 * np.pi, 33)
CIRCLE = np.column_stack([np.cos(_ANGLES), np.sin(_ANGLES), np.zeros_like(_ANGLES)])


def _points(rows: np.ndarray) -> list[Point]:
    """Points from an (m, 3) array (one conversion to floats, not one per component)."""
    return [Point(x=a, y=b, z=c) for a, b, c in rows.tolist()]


def markers(now: Time, s: Scenario, x: np.ndarray, lengths: np.ndarray,
            operator_force: np.ndarray | None = None) -> MarkerArray:
    """The scene of a viewer (RViz, Foxglove): slaves as spheres (slave 1 in yellow) with their
    ids, the communication radius r around each, the tree links coloured by margin, and the
    operator force on slave 1 as an arrow (1 m per f_bar)."""
    out = []
    for i in range(s.n_slaves):
        m = _marker(now, 'slaves', i, Marker.SPHERE)
        fill_xyz(m.pose.position, x[i])
        m.scale.x = m.scale.y = m.scale.z = 0.1
        m.color = ColorRGBA(r=1.0, g=0.8, b=0.1, a=1.0) if i == 0 else \
            ColorRGBA(r=0.2, g=0.4, b=1.0, a=1.0)
        out.append(m)
        label = _marker(now, 'ids', i, Marker.TEXT_VIEW_FACING)
        fill_xyz(label.pose.position, np.r_[x[i][:2] + 0.08, x[i][2:3] if s.dim > 2 else 0.0])
        label.scale.z = 0.12
        label.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        label.text = str(i + 1)
        out.append(label)
        ring = _marker(now, 'radius', i, Marker.LINE_STRIP)  # in the plane z = x_i's z
        ring.scale.x = 0.005
        ring.color = ColorRGBA(r=0.6, g=0.6, b=0.6, a=0.5)
        centre = np.r_[x[i], np.zeros(3)][:3]
        ring.points = _points(centre + s.radius * CIRCLE)
        out.append(ring)
    links = _marker(now, 'links', 0, Marker.LINE_LIST)
    links.scale.x = 0.02
    ends = np.zeros((2 * len(s.tree.edges), 3))  # i, j of each edge in turn
    ends[:, :s.dim] = x[np.asarray(s.tree.edges, dtype=int).reshape(-1)]
    links.points = _points(ends)
    links.colors = [colour for length in lengths
                    for colour in [margin_colour((s.radius - length) / s.radius)] * 2]
    out.append(links)
    if operator_force is not None:
        arrow = _marker(now, 'operator_force', 0, Marker.ARROW)
        arrow.points = [_point(x[0]), _point(x[0] + operator_force / s.f_bar)]
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.02, 0.05, 0.08
        arrow.color = ColorRGBA(r=1.0, g=0.2, b=0.2, a=1.0)
        out.append(arrow)
    return MarkerArray(markers=out)
