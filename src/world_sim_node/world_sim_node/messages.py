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


def markers(now: Time, s: Scenario, x: np.ndarray, lengths: np.ndarray) -> MarkerArray:
    """Slaves as spheres (slave 1 in yellow) and the tree links coloured by margin."""
    out = []
    for i in range(s.n_slaves):
        m = Marker()
        m.header.stamp, m.header.frame_id = now, topics.WORLD_FRAME
        m.ns, m.id, m.type, m.action = 'slaves', i, Marker.SPHERE, Marker.ADD
        fill_xyz(m.pose.position, x[i])
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 0.1
        m.color = ColorRGBA(r=1.0, g=0.8, b=0.1, a=1.0) if i == 0 else \
            ColorRGBA(r=0.2, g=0.4, b=1.0, a=1.0)
        out.append(m)
    links = Marker()
    links.header.stamp, links.header.frame_id = now, topics.WORLD_FRAME
    links.ns, links.id, links.type, links.action = 'links', 0, Marker.LINE_LIST, Marker.ADD
    links.pose.orientation.w = 1.0
    links.scale.x = 0.02
    for (i, j), length in zip(s.tree.edges, lengths):
        colour = margin_colour((s.radius - length) / s.radius)
        for k in (i, j):
            p = Point()
            fill_xyz(p, x[k])
            links.points.append(p)
            links.colors.append(colour)
    out.append(links)
    return MarkerArray(markers=out)
