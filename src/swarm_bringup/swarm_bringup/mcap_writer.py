"""A chunked MCAP writer for the recorder's hot path (the MCAP v0 format, written here).

The ``mcap`` package's writer builds several Python objects per message; at 48 slaves the
recorder writes about 250 messages a step and that was a third of its CPU
(bench/results/profile.md). This writer appends a message as one packed header and its bytes
to the open chunk, and keeps the chunk's message index as plain lists. The file is the same
kind the package writes: LZ4-compressed chunks with message indexes, schemas and channels
repeated in the summary, statistics, chunk and metadata indexes, summary offsets and a
footer, so the ``mcap`` reader, ``ros2 bag`` and Foxglove read it (the tests read every file
back with the ``mcap`` reader).
"""

from __future__ import annotations

import struct
from typing import BinaryIO
import zlib

import lz4.frame

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, \
    0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA = 0x07, 0x08, 0x0B, 0x0C
OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0D, 0x0E, 0x0F
# opcode, record length, then the message's channel id, sequence, log time, publish time
_MESSAGE = struct.Struct('<BQHIQQ')
_MESSAGE_FIELDS = _MESSAGE.size - 9


def _string(text: str) -> bytes:
    data = text.encode('utf-8')
    return struct.pack('<I', len(data)) + data


def _string_map(entries: dict[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in sorted(entries.items()))
    return struct.pack('<I', len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack('<BQ', opcode, len(body)) + body


class McapWriter:
    """Writes an MCAP file to ``stream``: ``start``, register schemas and channels, add
    messages and metadata, ``finish`` (the same calls as ``mcap.writer.Writer``)."""

    def __init__(self, stream: BinaryIO, chunk_size: int = 64 * 1024,
                 compression: str = 'lz4') -> None:
        if compression not in ('lz4', ''):
            raise ValueError(f'compression: lz4 or none, got {compression!r}')
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._channel_counts: dict[int, int] = {}
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._message_count = 0
        self._start_time: int | None = None
        self._end_time = 0
        self._new_chunk()

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._index: dict[int, list[int]] = {}  # channel -> log time, offset, log time, ...
        self._chunk_start: int | None = None
        self._chunk_end = 0

    def _write(self, data: bytes) -> int:
        """Append to the file; returns the offset it was written at."""
        offset = self._stream.tell()
        self._stream.write(data)
        return offset

    def start(self, profile: str, library: str) -> None:
        self._write(MAGIC + _record(OP_HEADER, _string(profile) + _string(library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        record = _record(OP_SCHEMA, struct.pack('<H', schema_id) + _string(name)
                         + _string(encoding) + struct.pack('<I', len(data)) + data)
        self._schemas.append(record)
        self._chunk += record  # a reader of a file without summary meets it before messages
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        channel_id = len(self._channels) + 1
        record = _record(OP_CHANNEL, struct.pack('<HH', channel_id, schema_id) + _string(topic)
                         + _string(message_encoding) + _string_map(metadata or {}))
        self._channels.append(record)
        self._channel_counts[channel_id] = 0
        self._chunk += record
        return channel_id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        chunk = self._chunk
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index += (log_time, len(chunk))
        chunk += _MESSAGE.pack(OP_MESSAGE, _MESSAGE_FIELDS + len(data), channel_id,
                               sequence & 0xFFFFFFFF, log_time, publish_time)
        chunk += data
        self._channel_counts[channel_id] += 1
        if self._chunk_start is None or log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        if len(chunk) >= self._chunk_size:
            self._close_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        record = _record(OP_METADATA, _string(name) + _string_map(data))
        offset = self._write(record)
        self._metadata_indexes.append(_record(
            OP_METADATA_INDEX, struct.pack('<QQ', offset, len(record)) + _string(name)))

    def _close_chunk(self) -> None:
        """Write the open chunk and its message indexes; note its chunk index."""
        records = bytes(self._chunk)
        if not records:
            return
        count = sum(len(v) // 2 for v in self._index.values())
        start, end = (self._chunk_start, self._chunk_end) if count else (0, 0)
        packed = lz4.frame.compress(records) if self._compression else records
        chunk = _record(OP_CHUNK, struct.pack('<QQQI', start, end, len(records),
                                              zlib.crc32(records))
                        + _string(self._compression) + struct.pack('<Q', len(packed)) + packed)
        chunk_offset = self._write(chunk)
        index_offsets, index_start = {}, self._stream.tell()
        for channel_id, entries in sorted(self._index.items()):
            body = struct.pack(f'<{len(entries)}Q', *entries)
            index_offsets[channel_id] = self._write(_record(
                OP_MESSAGE_INDEX, struct.pack('<HI', channel_id, len(body)) + body))
        index_length = self._stream.tell() - index_start
        offsets = b''.join(struct.pack('<HQ', c, o) for c, o in index_offsets.items())
        self._chunk_indexes.append(_record(
            OP_CHUNK_INDEX, struct.pack('<QQQQ', start, end, chunk_offset, len(chunk))
            + struct.pack('<I', len(offsets)) + offsets + struct.pack('<Q', index_length)
            + _string(self._compression) + struct.pack('<QQ', len(packed), len(records))))
        if count:
            self._message_count += count
            if self._start_time is None or start < self._start_time:
                self._start_time = start
            self._end_time = max(self._end_time, end)
        self._new_chunk()

    def finish(self) -> None:
        """Close the last chunk; write the data end, the summary and the footer."""
        self._close_chunk()
        self._write(_record(OP_DATA_END, struct.pack('<I', 0)))
        summary_start = self._stream.tell()
        counts = b''.join(struct.pack('<HQ', c, n) for c, n in self._channel_counts.items())
        statistics = _record(OP_STATISTICS, struct.pack(
            '<QHIIIIQQ', self._message_count, len(self._schemas), len(self._channels), 0,
            len(self._metadata_indexes), len(self._chunk_indexes), self._start_time or 0,
            self._end_time) + struct.pack('<I', len(counts)) + counts)
        groups = []
        for opcode, records in ((OP_SCHEMA, self._schemas), (OP_CHANNEL, self._channels),
                                (OP_STATISTICS, [statistics]),
                                (OP_CHUNK_INDEX, self._chunk_indexes),
                                (OP_METADATA_INDEX, self._metadata_indexes)):
            if records:
                data = b''.join(records)
                groups.append((opcode, self._write(data), len(data)))
        offsets_start = self._stream.tell()
        for opcode, start, length in groups:
            self._write(_record(OP_SUMMARY_OFFSET, struct.pack('<BQQ', opcode, start, length)))
        self._write(_record(OP_FOOTER, struct.pack('<QQI', summary_start, offsets_start, 0))
                    + MAGIC)
