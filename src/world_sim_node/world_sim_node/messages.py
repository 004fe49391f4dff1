"""Monitoring messages world_sim publishes, built from arrays (no state, no node); the
control-loop messages go out as CDR bytes (``swarm_ros_common.wire``)."""

from __future__ import annotations

import struct
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
import numpy as np
from std_msgs.msg import ColorRGBA
from swarm_ros_common import stamp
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


_ANGLES = np.linspace(0.0, 2.0 * np.pi, 33)
CIRCLE = np.column_stack([np.cos(_ANGLES), np.sin(_ANGLES), np.zeros_like(_ANGLES)])


def _points(rows: np.ndarray) -> list[Point]:
    """Points from an (m, 3) array (one conversion to floats, not one per component)."""
    return [Point(x=a, y=b, z=c) for a, b, c in rows.tolist()]


def markers(now: Time, s: Scenario, x: np.ndarray, lengths: np.ndarray,
            operator_force: np.ndarray | None = None) -> MarkerArray:
    """The scene of a viewer (RViz, Foxglove): slaves as spheres (slave 1 in yellow) with their
    ids, the communication radius r around each (in the plane z = x_i's z), the tree links
    coloured by margin, and the operator force on slave 1 as an arrow (1 m per f_bar). The
    moving parts come from ``_geometry``, which ``MarkerTemplate`` patches in place."""
    rows, colours = _geometry(s, x, lengths, operator_force)
    points = _points(rows)
    per_slave = 2 + len(CIRCLE)
    out = []
    for i in range(s.n_slaves):
        mine = points[i * per_slave:(i + 1) * per_slave]
        m = _marker(now, 'slaves', i, Marker.SPHERE)
        m.pose.position = mine[0]
        m.scale.x = m.scale.y = m.scale.z = 0.1
        m.color = ColorRGBA(r=1.0, g=0.8, b=0.1, a=1.0) if i == 0 else \
            ColorRGBA(r=0.2, g=0.4, b=1.0, a=1.0)
        out.append(m)
        label = _marker(now, 'ids', i, Marker.TEXT_VIEW_FACING)
        label.pose.position = mine[1]
        label.scale.z = 0.12
        label.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        label.text = str(i + 1)
        out.append(label)
        ring = _marker(now, 'radius', i, Marker.LINE_STRIP)
        ring.scale.x = 0.005
        ring.color = ColorRGBA(r=0.6, g=0.6, b=0.6, a=0.5)
        ring.points = mine[2:]
        out.append(ring)
    ends = 2 * len(s.tree.edges)
    first_end = s.n_slaves * per_slave
    links = _marker(now, 'links', 0, Marker.LINE_LIST)
    links.scale.x = 0.02
    links.points = points[first_end:first_end + ends]
    links.colors = [ColorRGBA(r=r, g=g, b=b, a=a) for r, g, b, a in colours.tolist()]
    out.append(links)
    if operator_force is not None:
        arrow = _marker(now, 'operator_force', 0, Marker.ARROW)
        arrow.points = points[first_end + ends:]
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.02, 0.05, 0.08
        arrow.color = ColorRGBA(r=1.0, g=0.2, b=0.2, a=1.0)
        out.append(arrow)
    return MarkerArray(markers=out)


def _geometry(s: Scenario, x: np.ndarray, lengths: np.ndarray,
              operator_force: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """What changes between two scenes: every moving point, (m, 3), in the order of
    ``markers``' fields (per slave its position, its label's, its ring's 33; the link ends;
    the arrow's two), and the link ends' colours, (2 E, 4)."""
    n, dim = s.n_slaves, s.dim
    xyz = np.zeros((n, 3))
    xyz[:, :dim] = x
    labels = xyz.copy()
    labels[:, :2] += 0.08
    rings = xyz[:, None, :] + s.radius * CIRCLE[None, :, :]
    per_slave = np.concatenate([xyz[:, None, :], labels[:, None, :], rings], axis=1)
    ends = xyz[np.asarray(s.tree.edges, dtype=int).reshape(-1)]
    parts = [per_slave.reshape(-1, 3), ends.reshape(-1, 3)]
    if operator_force is not None:
        tip = np.zeros(3)
        tip[:dim] = x[0] + np.asarray(operator_force) / s.f_bar
        parts.append(np.array([xyz[0], tip]))
    colours = np.array([[c.r, c.g, c.b, c.a] for length in lengths
                        for c in [margin_colour((s.radius - length) / s.radius)] * 2],
                       dtype=np.float32).reshape(-1, 4)
    return np.concatenate(parts), colours


class MarkerTemplate:
    """``/world/markers`` as CDR bytes: the scene of ``markers`` serialized once (with and
    without the operator's arrow), then its stamps, points and link colours rewritten in
    place. Building 150 Marker messages and converting them cost the world a tenth to a third
    of its CPU at 48 slaves (bench/bench_profile.py, bench_runtime.py --ab)."""

    def __init__(self, s: Scenario) -> None:
        self.scenario = s
        self.layouts: dict[bool, tuple[bytearray, np.ndarray, np.ndarray, np.ndarray]] = {}

    def _layout(self, with_arrow: bool) -> tuple[bytearray, np.ndarray, np.ndarray, np.ndarray]:
        """The serialized prototype and the byte positions of its stamps, points, colours,
        found by writing a distinct bit pattern into each and searching for it in order."""
        from rclpy.serialization import serialize_message
        s = self.scenario
        x = np.zeros((s.n_slaves, s.dim))
        msg = markers(stamp(0), s, x, np.zeros(len(s.tree.edges)),
                      np.zeros(s.dim) if with_arrow else None)
        tags = iter(range(1, 1 << 30))
        stamps, points, colours = [], [], []
        for m in msg.markers:  # fresh objects: markers shares the stamp and colours
            m.header.stamp = Time(sec=0x5EC00000 + next(tags), nanosec=0x3B9A0000)
            stamps.append(struct.pack('<iI', m.header.stamp.sec, m.header.stamp.nanosec))
            if m.type in (Marker.SPHERE, Marker.TEXT_VIEW_FACING):
                m.pose.position = Point(**_tags(tags, 'xyz', _tag_double))
                found = [m.pose.position]
            else:
                m.points = found = [Point(**_tags(tags, 'xyz', _tag_double)) for _ in m.points]
            points += [struct.pack('<3d', p.x, p.y, p.z) for p in found]
            m.colors = [ColorRGBA(**_tags(tags, 'rgba', _tag_float)) for _ in m.colors]
            colours += [struct.pack('<4f', c.r, c.g, c.b, c.a) for c in m.colors]
        buf = bytearray(serialize_message(msg))
        return (buf, _positions(buf, stamps, 8), _positions(buf, points, 24),
                _positions(buf, colours, 16))

    def fill(self, now_ns: int, x: np.ndarray, lengths: np.ndarray,
             operator_force: np.ndarray | None = None) -> bytes:
        """The scene ``markers`` would build, serialized."""
        with_arrow = operator_force is not None
        if with_arrow not in self.layouts:
            self.layouts[with_arrow] = self._layout(with_arrow)
        buf, at_stamps, at_points, at_colours = self.layouts[with_arrow]
        points, colours = _geometry(self.scenario, x, lengths, operator_force)
        view = np.frombuffer(buf, dtype=np.uint8)
        stamp_bytes = np.frombuffer(struct.pack('<iI', now_ns // 1_000_000_000,
                                                now_ns % 1_000_000_000), dtype=np.uint8)
        view[at_stamps] = stamp_bytes
        view[at_points] = points.astype('<f8').view(np.uint8).reshape(len(points), 24)
        view[at_colours] = colours.astype('<f4').view(np.uint8).reshape(len(colours), 16)
        return bytes(buf)


def _tags(tags: Any, names: str, kind: Any) -> dict[str, float]:
    return {name: kind(next(tags)) for name in names}


def _tag_double(k: int) -> float:
    """A double no message field holds by chance (a subnormal with a fixed high pattern)."""
    return struct.unpack('<d', struct.pack('<Q', 0x000A_5A5A_0000_0000 + k))[0]


def _tag_float(k: int) -> float:
    """The float32 counterpart of ``_tag_double``."""
    return struct.unpack('<f', struct.pack('<I', 0x005A_0000 + k))[0]


def _positions(buf: bytearray, patterns: list[bytes], size: int) -> np.ndarray:
    """(len(patterns), size) byte positions of each pattern, searched for in order."""
    found, at = [], 0
    for pattern in patterns:
        at = buf.find(pattern, at)
        if at < 0:
            raise ValueError('marker template: a field was not found')
        found.append(np.arange(at, at + size))
        at += size
    return np.array(found, dtype=np.intp).reshape(len(patterns), size)
