"""The recorder's MCAP writer: every file reads back with the ``mcap`` package's readers,
with the summary (seeking) and without it (streaming, as after a crash), CRCs checked."""

from __future__ import annotations

import io

from hypothesis import given, settings, strategies as st
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader, NonSeekingReader, SeekingReader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk, StreamReader
import pytest
from swarm_bringup.mcap_writer import McapWriter

messages = st.lists(st.tuples(st.integers(0, 2), st.integers(0, 2**40), st.binary(max_size=300)),
                    max_size=200)


def _write(records, chunk_size=1024, compression='lz4', metadata=None) -> bytes:
    stream = io.BytesIO()
    writer = McapWriter(stream, chunk_size=chunk_size, compression=compression)
    writer.start('ros2', 'test')
    schema = writer.register_schema('std_msgs/msg/String', 'ros2msg', b'string data\n')
    channels = [writer.register_channel(f'/topic_{k}', 'cdr', schema, {'k': str(k)})
                for k in range(3)]
    for sequence, (k, t, data) in enumerate(records):
        writer.add_message(channels[k], log_time=t, data=data, publish_time=t + 1,
                           sequence=sequence)
    for name, values in (metadata or {}).items():
        writer.add_metadata(name, values)
    writer.finish()
    return stream.getvalue()


@settings(max_examples=60, deadline=None)
@given(messages, st.sampled_from([64, 1024, 1 << 20]), st.sampled_from(['lz4', '']))
def test_every_message_reads_back_in_file_order_and_by_log_time(
        records, chunk_size, compression):
    data = _write(records, chunk_size, compression)
    expected = [(f'/topic_{k}', t, t + 1, seq, payload)
                for seq, (k, t, payload) in enumerate(records)]
    for reader in (SeekingReader(io.BytesIO(data), validate_crcs=True),
                   NonSeekingReader(io.BytesIO(data), validate_crcs=True)):
        got = [(c.topic, m.log_time, m.publish_time, m.sequence, m.data)
               for _, c, m in reader.iter_messages(log_time_order=False)]
        assert got == expected
    by_time = [(m.log_time, m.data) for _, _, m in
               SeekingReader(io.BytesIO(data)).iter_messages(log_time_order=True)]
    assert [t for t, _ in by_time] == sorted(t for _, t, _ in records)


@settings(max_examples=30, deadline=None)
@given(messages)
def test_the_summary_counts_what_was_written(records):
    summary = make_reader(io.BytesIO(_write(records, chunk_size=256))).get_summary()
    stats = summary.statistics
    assert stats.message_count == len(records)
    assert stats.schema_count == 1 and stats.channel_count == 3
    for k in range(3):
        assert stats.channel_message_counts.get(k + 1, 0) == sum(r[0] == k for r in records)
    if records:
        assert stats.message_start_time == min(t for _, t, _ in records)
        assert stats.message_end_time == max(t for _, t, _ in records)
    assert {c.topic: c.metadata for c in summary.channels.values()} == \
        {f'/topic_{k}': {'k': str(k)} for k in range(3)}
    assert summary.schemas[1].name == 'std_msgs/msg/String'
    assert len(summary.chunk_indexes) == stats.chunk_count


def test_metadata_and_header_are_the_ros2_profile():
    data = _write([(0, 5, b'x')], metadata={'rosbag2': {'a': '1'}, 'run': {'b': '2'}})
    reader = make_reader(io.BytesIO(data))
    assert reader.get_header().profile == 'ros2'
    assert {m.name: m.metadata for m in reader.iter_metadata()} == \
        {'rosbag2': {'a': '1'}, 'run': {'b': '2'}}


def test_a_file_cut_short_keeps_its_complete_chunks():
    """A killed recorder leaves no summary: the chunks written until then are whole records
    whose contents check against their CRCs."""
    records = [(k % 3, k, bytes([k % 256]) * 50) for k in range(100)]
    data = _write(records, chunk_size=512)
    indexes = make_reader(io.BytesIO(data)).get_summary().chunk_indexes
    cut = data[:indexes[2].chunk_start_offset]  # the third chunk was never written
    chunks = []
    try:
        for record in StreamReader(io.BytesIO(cut), emit_chunks=True).records:
            if isinstance(record, Chunk):
                chunks.append(record)
    except EndOfFile:
        pass
    assert [(c.message_start_time, c.message_end_time) for c in chunks] == \
        [(i.message_start_time, i.message_end_time) for i in indexes[:2]]
    times = [r.log_time for c in chunks for r in breakup_chunk(c, validate_crc=True)
             if isinstance(r, Message)]
    assert times == list(range(len(times))) and len(times) > 2


def test_an_unknown_compression_is_refused():
    with pytest.raises(ValueError, match='compression: lz4 or none'):
        McapWriter(io.BytesIO(), compression='zstd')
