#!/usr/bin/env python3
"""Writes MCAP files covering every option of the MCAP specification, independently of
scanrig: Python's `mcap` writer for each combination of its options (chunked or not; zstd,
lz4 or uncompressed chunks; with or without summary, summary offsets, statistics, chunk and
message indexes, repeated schemas and channels, CRCs), and one file framed by hand with the
same package's record serialisation for what its writer never emits: padding after every
record's known fields, records of unknown opcodes (top level, inside a chunk, in the
summary), and a message outside chunks beside a chunk.

Every file holds the same content: several channels on one schema, a schemaless channel
(schema id 0), an empty message, messages out of log-time order across overlapping small
chunks, and attachments and metadata before, between and after the messages.

Usage: write_mcap_conformance.py OUT_DIR
Prints a JSON manifest: per file its options, the counts a reader must find, and whether its
chunk indexes find every message ("indexed").
"""

import json
import struct
import sys
import zlib
from pathlib import Path

import lz4.frame
from mcap.data_stream import RecordBuilder
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
    Statistics,
)
from mcap.writer import CompressionType, IndexType, Writer

MAGIC = b"\x89MCAP0\r\n"
T0 = 1_700_000_000_000_000_000
SCHEMA_TEXT = b"float64 value\nstring note\n"
MESSAGES = 48

COMPRESSIONS = {
    "none": CompressionType.NONE,
    "lz4": CompressionType.LZ4,
    "zstd": CompressionType.ZSTD,
}

# Writer options per variant, beside the compression. "bare" leaves the summary empty, so
# the footer says there is none.
VARIANTS = {
    "all": {},
    "no_summary_offsets": {"use_summary_offsets": False},
    "no_statistics": {"use_statistics": False},
    "no_message_index": {"index_types": IndexType.ALL & ~IndexType.MESSAGE},
    "no_chunk_index": {"index_types": IndexType.NONE},
    "no_repeats": {"repeat_channels": False, "repeat_schemas": False},
    "no_crcs": {"enable_crcs": False},
    "data_crc": {"enable_data_crcs": True},
    "bare": {
        "index_types": IndexType.NONE,
        "repeat_channels": False,
        "repeat_schemas": False,
        "use_statistics": False,
        "use_summary_offsets": False,
    },
}


def log_time(i):
    """Out of order: each block of six is written newest first, and blocks overlap."""
    block, k = divmod(i, 6)
    return T0 + block * 40_000_000 + (5 - k) * 9_000_000


def payload(i):
    """Bytes of message i; message 7 is empty."""
    if i == 7:
        return b""
    return bytes((i * 31 + j) % 256 for j in range(17 + (i * 13) % 150))


def content():
    """The messages as (topic index, log time, publish time, sequence, data)."""
    return [(i % 3, log_time(i), log_time(i) - 1_000 * i, i, payload(i)) for i in range(MESSAGES)]


TOPICS = [
    ("/conformance/a", "cdr", True, {"qos": "reliable"}),
    ("/conformance/b", "cdr", True, {}),
    ("/conformance/raw", "json", False, {}),
]


def write_with_writer(path, compression, options):
    with open(path, "wb") as stream:
        writer = Writer(stream, chunk_size=700, compression=compression, **options)
        writer.start(profile="conformance", library="write_mcap_conformance.py")
        writer.add_metadata("first", {"where": "before any message"})
        writer.add_attachment(T0, T0 - 5, "before.txt", "text/plain", b"attached first")
        schema = writer.register_schema("conformance_msgs/msg/Reading", "ros2msg", SCHEMA_TEXT)
        ids = [
            writer.register_channel(topic, encoding, schema if schemaful else 0, meta)
            for topic, encoding, schemaful, meta in TOPICS
        ]
        for n, (topic, t, publish, seq, data) in enumerate(content()):
            writer.add_message(ids[topic], t, data, publish, seq)
            if n == MESSAGES // 2:
                writer.add_metadata("middle", {"where": "between messages", "n": str(n)})
                writer.add_attachment(0, t, "middle.bin", "application/octet-stream", bytes(range(256)))
        writer.add_metadata("last", {})
        writer.add_attachment(T0, T0 + 10**9, "after.txt", "text/plain", b"")
        writer.finish()


def framed(record, pad=b""):
    """One record as opcode, length and body, with `pad` after its known fields."""
    builder = RecordBuilder()
    record.write(builder)
    raw = builder.end()
    body = raw[9:] + pad
    return struct.pack("<BQ", raw[0], len(body)) + body


def unknown(opcode, body):
    return struct.pack("<BQ", opcode, len(body)) + body


def write_by_hand(path):
    """Padding after every record, unknown opcodes everywhere, an lz4 chunk, a message outside
    chunks, and a summary with a chunk index, statistics and repeated records."""
    pad = b"\x00pad\xff"
    schema = Schema(id=1, name="conformance_msgs/msg/Reading", encoding="ros2msg", data=SCHEMA_TEXT)
    channels = [
        Channel(id=i + 1, topic=t, message_encoding=e, schema_id=1 if s else 0, metadata=m)
        for i, (t, e, s, m) in enumerate(TOPICS)
    ]
    messages = [
        Message(channel_id=topic + 1, log_time=t, publish_time=p, sequence=seq, data=d)
        for topic, t, p, seq, d in content()
    ]
    out = bytearray(MAGIC)
    out += framed(Header(profile="conformance", library="write_mcap_conformance.py by hand"), pad)
    out += unknown(0x80, b"a private record the reader must skip")
    out += framed(Metadata(name="first", metadata={"where": "before any message"}), pad)
    out += framed(schema, pad)
    for c in channels:
        out += framed(c, pad)
    # The first message outside any chunk; the rest in one lz4 chunk with an unknown record.
    out += framed(messages[0])
    inner = bytearray(unknown(0xA5, b"inside a chunk"))
    for m in messages[1:]:
        inner += framed(m)
    compressed = lz4.frame.compress(bytes(inner))
    times = [m.log_time for m in messages[1:]]
    chunk = Chunk(
        message_start_time=min(times),
        message_end_time=max(times),
        uncompressed_size=len(inner),
        uncompressed_crc=zlib.crc32(inner),
        compression="lz4",
        data=compressed,
    )
    chunk_start = len(out)
    out += framed(chunk, pad)
    chunk_length = len(out) - chunk_start
    out += framed(Attachment(create_time=T0, log_time=T0 + 3, name="between.txt", media_type="text/plain", data=b"hand"), pad)
    out += framed(Metadata(name="last", metadata={}), pad)
    out += framed(DataEnd(data_section_crc=0), pad)
    summary_start = len(out)
    out += framed(schema, pad)
    for c in channels:
        out += framed(c, pad)
    out += framed(
        ChunkIndex(
            message_start_time=chunk.message_start_time,
            message_end_time=chunk.message_end_time,
            chunk_start_offset=chunk_start,
            chunk_length=chunk_length,
            message_index_offsets={},
            message_index_length=0,
            compression="lz4",
            compressed_size=len(compressed),
            uncompressed_size=len(inner),
        ),
        pad,
    )
    counts = {}
    for m in messages:
        counts[m.channel_id] = counts.get(m.channel_id, 0) + 1
    all_times = [m.log_time for m in messages]
    out += framed(
        Statistics(
            message_count=len(messages),
            schema_count=1,
            channel_count=len(channels),
            attachment_count=1,
            metadata_count=2,
            chunk_count=1,
            message_start_time=min(all_times),
            message_end_time=max(all_times),
            channel_message_counts=counts,
        ),
        pad,
    )
    out += unknown(0xF0, b"an unknown summary record")
    out += framed(Footer(summary_start=summary_start, summary_offset_start=0, summary_crc=0))
    out += MAGIC
    Path(path).write_bytes(bytes(out))


def expected(attachments, metadata):
    per_topic = {}
    for topic, *_ in content():
        name = TOPICS[topic][0]
        per_topic[name] = per_topic.get(name, 0) + 1
    return {
        "messages": MESSAGES,
        "attachments": attachments,
        "metadata": metadata,
        "topics": per_topic,
    }


def main():
    out_dir = Path(sys.argv[1])
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = []
    for variant, options in VARIANTS.items():
        for name, compression in COMPRESSIONS.items():
            path = out_dir / f"{variant}-{name}.mcap"
            write_with_writer(path, compression, options)
            indexed = bool(options.get("index_types", IndexType.ALL) & IndexType.CHUNK)
            manifest.append({"file": str(path), "variant": variant, "compression": name, "indexed": indexed, **expected(3, 3)})
    for variant, options in [("unchunked", {}), ("unchunked_bare", VARIANTS["bare"])]:
        path = out_dir / f"{variant}.mcap"
        write_with_writer(path, CompressionType.NONE, {"use_chunking": False, **options})
        manifest.append({"file": str(path), "variant": variant, "compression": "none", "indexed": False, **expected(3, 3)})
    path = out_dir / "padded_unknown_opcodes-lz4.mcap"
    write_by_hand(path)
    # Its chunk index cannot find the message outside the chunk, so it is read record by record.
    manifest.append({"file": str(path), "variant": "padded_unknown_opcodes", "compression": "lz4", "indexed": False, **expected(1, 2)})
    json.dump(manifest, sys.stdout, indent=1)


if __name__ == "__main__":
    main()
