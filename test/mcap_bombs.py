"""Decompression-bomb MCAP files for the log tools' memory-limit tests.

:func:`write_bomb` writes a *finished*, well-formed MCAP file (header, one ``ros2msg`` schema and a
``cdr`` channel in the data section, ``n_chunks`` zstd chunks, a summary with statistics and chunk
indexes, footer) whose every chunk expands to ``expanded`` bytes (default 1 GiB): records of
``std_msgs/msg/Float64`` messages padded with zeros, 1 MiB each, which zstd shrinks about
32 000-fold. The compressed chunk is built once, streaming (never 1 GiB in memory), and cached per
process. ``declared`` is what each chunk header and chunk index claim as the uncompressed size:
the truth by default, or a lie (too small, too large). Nothing here uses the package's code.
"""

from __future__ import annotations

import struct
import zlib
from functools import lru_cache

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Schema,
    Statistics,
)

GIB = 1 << 30
MESSAGE_BYTES = 1 << 20            # one message record, header included
MAGIC = b"\x89MCAP0\r\n"
SCHEMA_ID, CHANNEL_ID = 1, 1
TOPIC = "/bomb"


def _message_record(seq: int) -> bytes:
    body_len = MESSAGE_BYTES - 9
    head = struct.pack("<BQHIQQ", 0x05, body_len, CHANNEL_ID, seq, 10**9 + seq, 10**9 + seq)
    cdr = b"\x00\x01\x00\x00" + struct.pack("<d", 1.0)
    return head + cdr + bytes(body_len - 22 - len(cdr))


@lru_cache(maxsize=4)
def compressed_chunk_data(expanded: int = GIB) -> tuple:
    """``(zstd bytes, crc32 of the expansion)``: ``expanded // MESSAGE_BYTES`` message records."""
    if expanded % MESSAGE_BYTES:
        raise ValueError("expanded must be a multiple of 1 MiB")
    cobj = zstandard.ZstdCompressor(level=3, write_content_size=False).compressobj()
    out, crc = [], 0
    for seq in range(expanded // MESSAGE_BYTES):
        record = _message_record(seq)
        crc = zlib.crc32(record, crc)
        out.append(cobj.compress(record))
    out.append(cobj.flush())
    return b"".join(out), crc


def _record(rec) -> bytes:
    builder = RecordBuilder()
    rec.write(builder)
    return builder.end()


def write_bomb(path, *, n_chunks: int = 1, expanded: int = GIB, declared: int = None,
               finished: bool = True) -> int:
    """Write the bomb file (see the module docstring); returns its size in bytes.

    ``finished=False`` stops after the chunks, as a killed recorder's ``.part`` file does.
    """
    data, crc = compressed_chunk_data(expanded)
    size = expanded if declared is None else declared
    n_msgs = expanded // MESSAGE_BYTES
    parts = [MAGIC, _record(Header(profile="ros2", library="bomb"))]
    schema = Schema(id=SCHEMA_ID, name="std_msgs/msg/Float64", encoding="ros2msg",
                    data=b"float64 data\n")
    channel = Channel(id=CHANNEL_ID, topic=TOPIC, message_encoding="cdr", schema_id=SCHEMA_ID,
                      metadata={})
    parts += [_record(schema), _record(channel)]
    indexes = []
    for _ in range(n_chunks):
        offset = sum(map(len, parts))
        chunk = _record(Chunk(compression="zstd", data=data, message_start_time=10**9,
                              message_end_time=10**9 + n_msgs - 1, uncompressed_crc=crc,
                              uncompressed_size=size))
        parts.append(chunk)
        indexes.append(ChunkIndex(
            message_start_time=10**9, message_end_time=10**9 + n_msgs - 1,
            chunk_start_offset=offset, chunk_length=len(chunk), message_index_offsets={},
            message_index_length=0, compression="zstd", compressed_size=len(data),
            uncompressed_size=size))
    if not finished:
        blob = b"".join(parts)
        with open(path, "wb") as f:
            f.write(blob)
        return len(blob)
    data_crc = zlib.crc32(b"".join(parts))
    parts.append(_record(DataEnd(data_section_crc=data_crc)))
    summary_start = sum(map(len, parts))
    summary = [_record(schema), _record(channel), _record(Statistics(
        message_count=n_msgs * n_chunks, schema_count=1, channel_count=1, attachment_count=0,
        metadata_count=0, chunk_count=n_chunks, message_start_time=10**9,
        message_end_time=10**9 + n_msgs - 1, channel_message_counts={CHANNEL_ID: n_msgs * n_chunks}))]
    summary += [_record(i) for i in indexes]
    section = b"".join(summary)
    footer_head = struct.pack("<BQQQ", 0x02, 20, summary_start, 0)
    summary_crc = zlib.crc32(footer_head, zlib.crc32(section))
    parts += [section, _record(Footer(summary_start=summary_start, summary_offset_start=0,
                                      summary_crc=summary_crc)), MAGIC]
    blob = b"".join(parts)
    with open(path, "wb") as f:
        f.write(blob)
    return len(blob)
