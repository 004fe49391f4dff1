"""ROS 2 MCAP files: writing serialized messages with ros2msg schemas, and reading them back.

The files follow the layout rosbag2's MCAP storage writes (profile ``ros2``, schema encoding
``ros2msg``, message encoding ``cdr``), so ``ros2 bag info`` and Foxglove open them.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
import re
import sys
from typing import Any, BinaryIO, Iterator

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

SEPARATOR = '=' * 80
PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
_FIELD = re.compile(r'^\s*([A-Za-z0-9_/]+)(\[[^\]]*\])?\s+[A-Za-z_]')


def _share_dirs() -> list[Path]:
    """Where ``<pkg>/msg/<Type>.msg`` may live: AMENT_PREFIX_PATH, then this Python's prefix."""
    dirs = [Path(p) / 'share' for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
            if p]
    dirs.append(Path(sys.prefix) / 'share')
    return dirs


def _msg_file(package: str, name: str) -> Path:
    for share in _share_dirs():
        candidate = share / package / 'msg' / f'{name}.msg'
        if candidate.is_file():
            return candidate
    module = importlib.import_module(f'{package}.msg')  # the prefix of the Python package
    prefix = Path(module.__file__).resolve().parents[4]
    candidate = prefix / 'share' / package / 'msg' / f'{name}.msg'
    if candidate.is_file():
        return candidate
    raise FileNotFoundError(f'no definition of {package}/msg/{name} found')


def _dependencies(package: str, text: str) -> list[str]:
    deps = []
    for line in text.splitlines():
        line = line.split('#', 1)[0]
        match = _FIELD.match(line)
        tokens = line.split()
        if not match or '=' in tokens[1] or (len(tokens) > 2 and tokens[2].startswith('=')):
            continue  # not a field, or a constant
        field_type = match.group(1)
        base = field_type.split('<=')[0]
        if base in PRIMITIVES or re.match(r'^(w?string)<=\d+$', field_type):
            continue
        if '/' in base:
            parts = base.split('/')
            deps.append(f'{parts[0]}/{parts[-1]}')
        elif base == 'Header':
            deps.append('std_msgs/Header')
        else:
            deps.append(f'{package}/{base}')
    return deps


def message_definition(type_name: str) -> str:
    """Full ros2msg text of ``pkg/msg/Type``: its .msg followed by every nested definition."""
    package, _, name = type_name.split('/')
    main_text = _msg_file(package, name).read_text(encoding='utf-8')
    parts = [main_text.strip()]
    seen = set()
    queue = _dependencies(package, main_text)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dep_package, dep_name = dep.split('/')
        text = _msg_file(dep_package, dep_name).read_text(encoding='utf-8')
        parts.append(f'{SEPARATOR}\nMSG: {dep_package}/{dep_name}\n{text.strip()}')
        queue.extend(_dependencies(dep_package, text))
    return '\n'.join(parts) + '\n'


def message_class(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type``."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


class BagWriter:
    """Append-only ROS 2 MCAP writer; data is flushed chunk by chunk so a crash loses little.

    Chunks are LZ4-compressed (what rosbag2's MCAP storage offers too; every MCAP reader
    decodes it)."""

    def __init__(self, path: str | Path, chunk_size: int = 64 * 1024,
                 compression: CompressionType = CompressionType.LZ4) -> None:
        self.path = Path(path)
        self._file: BinaryIO = open(self.path, 'wb')
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=compression)
        self._writer.start(profile='ros2', library='swarm_bringup')
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self.count = 0
        self.closed = False

    def add_channel(self, topic: str, type_name: str, offered_qos: str = '') -> None:
        """Register a topic before its first message."""
        if topic in self._channels:
            return
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg',
                data=message_definition(type_name).encode('utf-8'))
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata={'offered_qos_profiles': offered_qos})
        self._sequence[topic] = 0

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """One serialized (CDR) message of a registered topic."""
        self._sequence[topic] += 1
        self._writer.add_message(self._channels[topic], log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns,
                                 sequence=self._sequence[topic])
        self.count += 1

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        """Write the summary and footer (idempotent)."""
        if not self.closed:
            self._writer.finish()
            self._file.close()
            self.closed = True


def read_messages(path: str | Path, topics: set[str] | None = None
                  ) -> Iterator[tuple[str, str, int, Any]]:
    """(topic, type, wall_time_ns, message) for every message in recording order (or of
    ``topics`` only: relative names are those of the bag's swarm namespace, its ``run``
    metadata's, the root by default), deserialized with rclpy. Topics are absolute. The wall
    time is the recorder's arrival clock (MCAP publish time; the log time is sim time, for
    viewers). Bags of earlier versions, whose log time was that wall clock too, read the
    same.

    Works on files without a summary (a writer that was killed) by reading sequentially.
    """
    from rclpy.serialization import deserialize_message
    from swarm_teleop_core.topics import resolve, ROOT
    if topics is not None and any(not t.startswith('/') for t in topics):
        namespace = read_metadata(path).get('run', {}).get('namespace') or ROOT
        topics = {resolve(namespace, t) for t in topics}
    classes: dict[str, Any] = {}
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        messages = reader.iter_messages(topics=topics, log_time_order=False)
        for schema, channel, message in messages:
            if schema.name not in classes:
                classes[schema.name] = message_class(schema.name)
            yield (channel.topic, schema.name, message.publish_time,
                   deserialize_message(message.data, classes[schema.name]))


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """Metadata records of a bag, by name."""
    with open(path, 'rb') as stream:
        return {m.name: dict(m.metadata) for m in make_reader(stream).iter_metadata()}
