"""The control-loop messages as CDR bytes: pre-serialized templates patched in place, and
direct reads of the few fields a node needs (the standard types of the control loop and this
project's own monitoring messages, ``swarm_teleop_interfaces``).

rclpy converts every Python message to C and back, which costs more than the DDS write itself
on the hot path (Odometry: about 30 us per publish against 8 us for its bytes, see
bench/results/runtime.md). The world, the slaves and the recorder therefore publish and read
states, relays, forces and /clock as serialized CDR (``publish(bytes)``, ``raw=True``
subscriptions). The bytes are exactly what rclpy would produce: the templates come from
``serialize_message`` and the tests check every read against ``deserialize_message``.

CDR layout (little-endian XCDR1 as Fast DDS writes it for ROS 2): a 4-byte encapsulation
header, then fields aligned to their size relative to the end of that header; strings are a
uint32 length (including the NUL) followed by the bytes.
"""

from __future__ import annotations

import struct
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from swarm_teleop_interfaces.msg import ControllerState, RelayDropped, TreeLinks

_ORIGIN = 4  # CDR alignment counts from the end of the encapsulation header
_STAMP = struct.Struct('<iI')
_XYZ = struct.Struct('<3d')


class WireError(ValueError):
    """Bytes that are not the expected message."""


def _align(offset: int, size: int) -> int:
    return _ORIGIN + -(-(offset - _ORIGIN) // size) * size


def _string(buf: bytes, offset: int) -> tuple[str, int]:
    """A CDR string at ``offset``: (text, offset after it)."""
    offset = _align(offset, 4)
    if offset + 4 > len(buf):
        raise WireError('truncated string')
    (length,) = struct.unpack_from('<I', buf, offset)
    end = offset + 4 + length
    if length < 1 or end > len(buf):
        raise WireError('bad string length')
    return buf[offset + 4:end - 1].decode('utf-8', 'replace'), end


def _header(buf: bytes) -> tuple[int, str, int]:
    """std_msgs/Header at the start: (stamp ns, frame_id, offset after it)."""
    if len(buf) < 16 or buf[0] != 0 or buf[1] != 1:
        raise WireError('not little-endian CDR')
    sec, nanosec = _STAMP.unpack_from(buf, _ORIGIN)
    frame, offset = _string(buf, _ORIGIN + 8)
    return sec * 1_000_000_000 + nanosec, frame, offset


def _xyz(buf: bytes, offset: int) -> tuple[np.ndarray, int]:
    offset = _align(offset, 8)
    if offset + 24 > len(buf):
        raise WireError('truncated vector')
    return np.array(_XYZ.unpack_from(buf, offset)), offset + 24


def read_odometry(buf: bytes) -> tuple[int, str, np.ndarray, np.ndarray]:
    """nav_msgs/Odometry: (stamp ns, child_frame_id, position xyz, linear velocity xyz)."""
    stamp, _frame, offset = _header(buf)
    child, offset = _string(buf, offset)
    position, offset = _xyz(buf, offset)
    # orientation (4 doubles) and the pose covariance (36) come before the twist
    velocity, _ = _xyz(buf, _align(offset, 8) + 8 * (4 + 36))
    return stamp, child, position, velocity


def read_pose_stamped(buf: bytes) -> tuple[int, str, np.ndarray]:
    """geometry_msgs/PoseStamped: (stamp ns, frame_id, position xyz)."""
    stamp, frame, offset = _header(buf)
    position, _ = _xyz(buf, offset)
    return stamp, frame, position


def read_wrench_stamped(buf: bytes) -> tuple[int, str, np.ndarray]:
    """geometry_msgs/WrenchStamped: (stamp ns, frame_id, force xyz)."""
    stamp, frame, offset = _header(buf)
    force, _ = _xyz(buf, offset)
    return stamp, frame, force


def _doubles(buf: bytes, offset: int) -> tuple[np.ndarray, int]:
    """A CDR sequence<float64> at ``offset``: (values, offset after it)."""
    offset = _align(offset, 4)
    if offset + 4 > len(buf):
        raise WireError('truncated sequence')
    (count,) = struct.unpack_from('<I', buf, offset)
    offset = _align(offset + 4, 8) if count else offset + 4
    end = offset + 8 * count
    if end > len(buf):
        raise WireError('bad sequence length')
    return np.frombuffer(buf, dtype='<f8', count=count, offset=offset).copy(), end


def read_joint_state(buf: bytes) -> tuple[int, str, np.ndarray, np.ndarray, np.ndarray]:
    """sensor_msgs/JointState: (stamp ns, frame_id, position, velocity, effort); the names
    are skipped (a port knows its joints' order)."""
    stamp, frame, offset = _header(buf)
    offset = _align(offset, 4)
    if offset + 4 > len(buf):
        raise WireError('truncated names')
    (names,) = struct.unpack_from('<I', buf, offset)
    offset += 4
    for _ in range(names):
        _name, offset = _string(buf, offset)
    position, offset = _doubles(buf, offset)
    velocity, offset = _doubles(buf, offset)
    effort, _ = _doubles(buf, offset)
    return stamp, frame, position, velocity, effort


def read_relay_dropped(buf: bytes) -> tuple[int, int, int]:
    """swarm_teleop_interfaces/RelayDropped: (stamp ns of the step, sender id, receiver id)."""
    stamp, _frame, offset = _header(buf)
    offset = _align(offset, 4)
    if offset + 8 > len(buf):
        raise WireError('truncated relay-drop notice')
    sender, receiver = struct.unpack_from('<II', buf, offset)
    return stamp, sender, receiver


def read_stamp(buf: bytes) -> int:
    """The time [ns] a message starts with: rosgraph_msgs/Clock, or the header stamp of any
    message that begins with std_msgs/Header."""
    if len(buf) < 12 or buf[0] != 0 or buf[1] != 1:
        raise WireError('not little-endian CDR')
    sec, nanosec = _STAMP.unpack_from(buf, _ORIGIN)
    return sec * 1_000_000_000 + nanosec


class Template:
    """A serialized message whose stamp and vectors are rewritten in place.

    ``vectors`` name the Point/Vector3 fields to patch (dotted paths); their offsets are
    found by serializing the prototype with marker values, so any frame_id works.
    """

    def __init__(self, prototype: Any, vectors: tuple[str, ...] = (),
                 stamp: str = 'header.stamp') -> None:
        markers = {}
        for k, path in enumerate(vectors):
            target = _field(prototype, path)
            values = tuple(float(f'{k + 1}.{c + 1}e-301') for c in range(3))
            target.x, target.y, target.z = values
            markers[path] = struct.pack('<3d', *values)
        stamp_msg = _field(prototype, stamp)
        stamp_msg.sec, stamp_msg.nanosec = 1_234_567_891, 987_654_321
        self.buffer = bytearray(serialize_message(prototype))
        self.stamp_at = self._find(_STAMP.pack(1_234_567_891, 987_654_321))
        self.vector_at = [self._find(markers[path]) for path in vectors]
        for at in self.vector_at:
            _XYZ.pack_into(self.buffer, at, 0.0, 0.0, 0.0)

    def _find(self, pattern: bytes) -> int:
        at = self.buffer.find(pattern)
        if at < 0 or self.buffer.find(pattern, at + 1) >= 0:
            raise WireError('template field not found once')
        return at

    def fill(self, stamp_ns: int, *vectors: np.ndarray) -> bytes:
        """The message stamped ``stamp_ns`` with the given vectors (missing components: 0)."""
        buf = self.buffer
        _STAMP.pack_into(buf, self.stamp_at, stamp_ns // 1_000_000_000,
                         stamp_ns % 1_000_000_000)
        for at, v in zip(self.vector_at, vectors):
            _XYZ.pack_into(buf, at, *_padded(v))
        return bytes(buf)


def _padded(v: np.ndarray) -> tuple[float, float, float]:
    n = len(v)
    return (float(v[0]) if n > 0 else 0.0, float(v[1]) if n > 1 else 0.0,
            float(v[2]) if n > 2 else 0.0)


def _field(msg: Any, path: str) -> Any:
    for name in path.split('.'):
        msg = getattr(msg, name)
    return msg


def odometry_template(frame_id: str, child_frame_id: str) -> Template:
    """Odometry with identity orientation: ``fill(t, position, velocity)``."""
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = frame_id, child_frame_id
    msg.pose.pose.orientation.w = 1.0
    return Template(msg, ('pose.pose.position', 'twist.twist.linear'))


def pose_template(frame_id: str) -> Template:
    """PoseStamped with identity orientation: ``fill(t, position)``."""
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.pose.orientation.w = 1.0
    return Template(msg, ('pose.position',))


def wrench_template(frame_id: str) -> Template:
    """WrenchStamped: ``fill(t, force)`` (zero torque)."""
    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    return Template(msg, ('wrench.force',))


def clock_template() -> Template:
    """rosgraph_msgs/Clock: ``fill(t)``."""
    return Template(Clock(clock=Time()), stamp='clock')


class JointStateTemplate:
    """A sensor_msgs/JointState with fixed names whose float64 arrays (``arrays``, each one
    value per name) are rewritten in place: ``fill(t, *values)``. An arm's state, relays and
    command (``ports``)."""

    def __init__(self, names: list[str], frame_id: str,
                 arrays: tuple[str, ...] = ('position',)) -> None:
        count = len(names)
        markers = [np.array([float(f'{k + 1}.{e + 1:04d}e-300') for e in range(count)])
                   for k in range(len(arrays))]
        msg = JointState(name=list(names))
        for field, values in zip(arrays, markers):
            setattr(msg, field, values.tolist())
        msg.header.frame_id = frame_id
        self.template = Template(msg)
        self.count = count
        buf = self.template.buffer
        self.array_at = []
        for values in markers:
            at = buf.find(values.astype('<f8').tobytes()) if count else len(buf)
            if at < 0:
                raise WireError('template array not found')
            self.array_at.append(at)

    def fill(self, stamp_ns: int, *arrays: np.ndarray) -> bytes:
        buf = self.template.buffer
        for at, values in zip(self.array_at, arrays):
            buf[at:at + 8 * self.count] = np.asarray(values, dtype='<f8').tobytes()
        return self.template.fill(stamp_ns)


_PATTERNS = (0x11, 0x22, 0x44, 0x88)  # a byte value each, in every byte of the field
_KINDS = {'f8': np.dtype('<f8'), 'u4': np.dtype('<u4'), 'u1': np.dtype('u1')}


class FieldTemplate:
    """A serialized message whose stamp and named fields (float64 / uint32 / uint8 scalars, or
    arrays of them whose lengths the prototype fixes) are rewritten in place:
    ``fill(t, *values)``, one value (scalar or array) per field, in the order given.

    Each field's bytes are found by serializing the prototype with the field set to each of
    ``_PATTERNS`` and keeping the bytes that followed the pattern every time: no layout is
    written by hand. (Fast CDR leaves alignment padding uninitialised, so bytes that merely
    differ between two serializations are not enough.)
    """

    def __init__(self, prototype: Any, fields: tuple[tuple[str, str], ...]) -> None:
        self.fields: list[tuple[int, bool, struct.Struct]] = []
        for path, kind in fields:
            dtype = _KINDS[kind]
            owner, _, name = path.rpartition('.')
            target = _field(prototype, owner) if owner else prototype
            original = getattr(target, name)
            scalar = isinstance(original, (int, float))
            count = 1 if scalar else len(original)
            found = None
            for pattern in _PATTERNS:
                values = np.frombuffer(bytes([pattern]) * dtype.itemsize * count, dtype=dtype)
                setattr(target, name, values[0].item() if scalar else values.tolist())
                image = np.frombuffer(serialize_message(prototype), dtype=np.uint8) == pattern
                found = image if found is None else found & image
            setattr(target, name, original)
            changed = np.flatnonzero(found)
            size = dtype.itemsize * count
            if len(changed) != size or (size and changed[-1] - changed[0] + 1 != size):
                raise WireError(f'template field {path} not found')
            self.fields.append((int(changed[0]) if size else 0, scalar,
                                struct.Struct('<' + dtype.char * count)))
        self.template = Template(prototype)

    def fill(self, stamp_ns: int, *values: Any) -> bytes:
        buf = self.template.buffer
        try:  # numpy arrays as their bytes, anything else (scalars, short lists) by struct
            for (at, scalar, packer), value in zip(self.fields, values):
                if scalar:
                    packer.pack_into(buf, at, value)
                elif isinstance(value, np.ndarray):
                    data = value.astype(packer.format[1], copy=False).tobytes()
                    if len(data) != packer.size:
                        raise struct.error(f'{len(value)} values for '
                                           f'{len(packer.format) - 1}')
                    buf[at:at + packer.size] = data
                else:
                    packer.pack_into(buf, at, *value)
        except struct.error as exc:
            raise WireError(f'a value does not fit its template field ({exc})') from None
        return self.template.fill(stamp_ns)


def links_template(edges: list[tuple[int, int]], radius: float,
                   frame_id: str) -> FieldTemplate:
    """``/world/links`` (TreeLinks, edges 0-based): ``fill(t, lengths, rates, margins)``."""
    zeros = [0.0] * len(edges)
    msg = TreeLinks(radius=float(radius), slave_i=[int(i) + 1 for i, _ in edges],
                    slave_j=[int(j) + 1 for _, j in edges], length=zeros, rate=zeros,
                    margin=zeros)
    msg.header.frame_id = frame_id
    return FieldTemplate(msg, (('length', 'f8'), ('rate', 'f8'), ('margin', 'f8')))


def controller_state_template(slave_id: int, neighbours: list[int], dim: int,
                              frame_id: str) -> FieldTemplate:
    """``/slave_K/controller_state`` (neighbours 1-based): ``fill(t, K, s_norm, theta_norm,
    force, distances, statuses)``."""
    count = len(neighbours)
    msg = ControllerState(slave_id=int(slave_id), force=[0.0] * dim,
                          neighbours=[int(j) for j in neighbours],
                          neighbour_distance=[0.0] * count, neighbour_status=[0] * count)
    msg.header.frame_id = frame_id
    return FieldTemplate(msg, (('gain', 'f8'), ('s_norm', 'f8'), ('theta_norm', 'f8'),
                               ('force', 'f8'), ('neighbour_distance', 'f8'),
                               ('neighbour_status', 'u1')))


def relay_dropped_template(receiver_id: int, sender_id: int, frame_id: str) -> Template:
    """``/slave_K/relay_drops`` for one directed link (1-based ids): ``fill(t)``."""
    msg = RelayDropped(sender=int(sender_id), receiver=int(receiver_id))
    msg.header.frame_id = frame_id
    return Template(msg)
