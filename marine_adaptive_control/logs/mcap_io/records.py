"""Low-level, distrustful parsing of MCAP records (shared by the scanner and the reports).

Built on the record classes of :mod:`mcap.records`, but every body must parse *exactly*
(no short reads, no bytes left over), and chunk decompression is streaming and bounded
(:data:`MAX_CHUNK_BYTES`, :func:`decompress`; also used for intact files, because the library's
``zstandard.decompress`` trusts the size a zstd frame declares and its lz4 path has no limit).
Everything here raises ``ValueError`` (or returns a problem string), never anything else.
"""

from __future__ import annotations

import io
import struct
import zlib
from typing import List, Optional, Tuple

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

try:
    import zstandard
except ImportError:  # pragma: no cover
    zstandard = None
try:
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover
    lz4_frame = None

MAGIC = b"\x89MCAP0\r\n"
RECORD_HEADER = struct.Struct("<BQ")  # opcode, body length
#: Largest chunk the log tools decompress, bytes (32 MiB; this package writes 64 KiB chunks, the
#: mcap and rosbag2 writers 1-4 MiB). A chunk that *declares* more is refused without being
#: decompressed; decompression never produces more than ``min(declared size, this) + 1`` bytes,
#: and a chunk that expands past its declared size (a decompression bomb that lies) is refused
#: too. Either way one chunk costs at most about 3x this in memory while it is read
#: (decompressed bytes, record bodies, message payloads), whatever its header claims.
MAX_CHUNK_BYTES = 32 * 2**20
_DECOMPRESS_PIECE = 1 << 20

PARSERS = {
    Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read,
    Opcode.MESSAGE_INDEX: MessageIndex.read,
    Opcode.CHUNK_INDEX: ChunkIndex.read, Opcode.ATTACHMENT: Attachment.read,
    Opcode.ATTACHMENT_INDEX: AttachmentIndex.read, Opcode.STATISTICS: Statistics.read,
    Opcode.METADATA: Metadata.read, Opcode.METADATA_INDEX: MetadataIndex.read,
    Opcode.SUMMARY_OFFSET: SummaryOffset.read, Opcode.DATA_END: DataEnd.read,
}
CHUNK_OPCODES = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE)


def opname(opcode: int) -> str:
    try:
        return Opcode(opcode).name
    except ValueError:
        return f"opcode 0x{opcode:02x}"


class _StrictStream(ReadDataStream):
    """A ReadDataStream over ``body`` that refuses to read past its end (instead of returning
    fewer bytes, or asking BytesIO for an absurd length from a damaged length field).
    """

    def __init__(self, body: bytes) -> None:
        super().__init__(io.BytesIO(body))
        self._size = len(body)

    def read(self, length: int) -> bytes:
        if length < 0 or length > self._size - self.count:
            raise EndOfFile()
        return super().read(length)


_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_MESSAGE_INDEX_HEAD = struct.Struct("<HI")  # channel id, byte length of the entries


def _parse_message(body: bytes) -> Message:
    if len(body) < _MESSAGE_HEAD.size:
        raise ValueError(f"message body of {len(body)} bytes is shorter than 22")
    channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(body)
    return Message(channel_id=channel_id, sequence=sequence, log_time=log_time,
                   publish_time=publish_time, data=body[_MESSAGE_HEAD.size:])


def _parse_message_index(body: bytes) -> MessageIndex:
    if len(body) < _MESSAGE_INDEX_HEAD.size:
        raise ValueError("MESSAGE_INDEX body ends early")
    channel_id, n_bytes = _MESSAGE_INDEX_HEAD.unpack_from(body)
    entries = body[_MESSAGE_INDEX_HEAD.size:]
    if n_bytes != len(entries) or n_bytes % 16:
        raise ValueError(f"MESSAGE_INDEX entries of {n_bytes} bytes in {len(entries)}")
    return MessageIndex(channel_id, list(struct.iter_unpack("<QQ", entries)))


_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression length
_U64 = struct.Struct("<Q")


def _parse_chunk(body: bytes) -> Chunk:
    if len(body) < _CHUNK_HEAD.size:
        raise ValueError("CHUNK body ends early")
    start, end, size, crc, comp_len = _CHUNK_HEAD.unpack_from(body)
    comp_end = _CHUNK_HEAD.size + comp_len
    if comp_end + 8 > len(body):
        raise ValueError("CHUNK body ends early")
    compression = body[_CHUNK_HEAD.size:comp_end].decode("utf-8")
    (data_len,) = _U64.unpack_from(body, comp_end)
    if comp_end + 8 + data_len != len(body):
        raise ValueError(f"CHUNK data of {data_len} bytes in a {len(body)}-byte body")
    return Chunk(compression=compression, data=body[comp_end + 8:], message_end_time=end,
                 message_start_time=start, uncompressed_crc=crc, uncompressed_size=size)


_CHUNK_INDEX_HEAD = struct.Struct("<QQQQI")  # start, end, chunk offset, chunk length, n bytes
_CHUNK_INDEX_TAIL = struct.Struct("<QI")     # message index length, compression length


def _parse_chunk_index(body: bytes) -> ChunkIndex:
    head = _CHUNK_INDEX_HEAD
    if len(body) < head.size:
        raise ValueError("CHUNK_INDEX body ends early")
    start, end, offset, length, n_bytes = head.unpack_from(body)
    pos = head.size + n_bytes
    if n_bytes % 10 or pos + _CHUNK_INDEX_TAIL.size > len(body):
        raise ValueError("CHUNK_INDEX body ends early")
    offsets = dict(struct.iter_unpack("<HQ", body[head.size:pos]))
    index_length, comp_len = _CHUNK_INDEX_TAIL.unpack_from(body, pos)
    pos += _CHUNK_INDEX_TAIL.size
    if pos + comp_len + 16 != len(body):
        raise ValueError("CHUNK_INDEX body has the wrong length")
    compression = body[pos:pos + comp_len].decode("utf-8")
    compressed, uncompressed = struct.unpack_from("<QQ", body, pos + comp_len)
    return ChunkIndex(
        message_start_time=start, message_end_time=end, chunk_start_offset=offset,
        chunk_length=length, message_index_offsets=offsets, message_index_length=index_length,
        compression=compression, compressed_size=compressed, uncompressed_size=uncompressed)


def parse_record(opcode: int, body: bytes) -> McapRecord:
    """Parse one record body exactly; raises ValueError if it does not fit its layout."""
    # The most frequent records have simple layouts: parsed directly, for speed.
    if opcode == Opcode.MESSAGE:
        return _parse_message(body)
    if opcode == Opcode.MESSAGE_INDEX:
        return _parse_message_index(body)
    if opcode in (Opcode.CHUNK, Opcode.CHUNK_INDEX):
        try:
            return (_parse_chunk if opcode == Opcode.CHUNK else _parse_chunk_index)(body)
        except UnicodeDecodeError as exc:
            raise ValueError(f"{opname(opcode)}: invalid UTF-8 compression name "
                             f"({exc.reason})") from None
    stream = _StrictStream(body)
    try:
        record = PARSERS[opcode](stream)
    except (EndOfFile, struct.error):
        raise ValueError(f"{opname(opcode)} body ends early") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{opname(opcode)}: invalid UTF-8 string ({exc.reason})") from None
    except ValueError:
        raise
    except Exception as exc:  # whatever else damaged bytes provoke in mcap's record readers
        raise ValueError(f"{opname(opcode)}: {exc!r}") from None
    if stream.count != len(body):
        raise ValueError(f"{opname(opcode)} body has {len(body) - stream.count} unparsed bytes")
    if opcode == Opcode.ATTACHMENT:
        stored = struct.unpack_from("<I", body, len(body) - 4)[0]
        if stored and stored != zlib.crc32(body[:-4]):
            raise ValueError("attachment CRC mismatch")
    return record


def chunk_refusal(size: int, limit: int = MAX_CHUNK_BYTES) -> Optional[str]:
    """Why a chunk declaring ``size`` uncompressed bytes is refused, or None if it is not."""
    if size > limit:
        return (f"declares {size} uncompressed bytes, more than the limit of {limit} "
                "(MAX_CHUNK_BYTES); refused without decompressing")
    return None


def decompress(compression: str, data: bytes, size: int,
               limit: int = MAX_CHUNK_BYTES) -> Tuple[bytes, Optional[str], bool]:
    """Decompress a chunk's data as far as possible: ``(bytes, problem or None, overrun)``.

    At most ``min(size, limit)`` bytes are returned, and at most one byte more is ever produced
    (streaming decompressors with a maximum output size). ``overrun`` is True when the data
    expands past the declared ``size`` (a lying header: callers refuse the chunk). Callers
    refuse a chunk with ``size > limit`` beforehand (:func:`chunk_refusal`).
    """
    cap = max(0, min(size, limit))
    if compression == "":
        out, problem = data, None
    elif compression == "zstd":
        if zstandard is None:
            return b"", False, "zstd chunk but the zstandard module is missing"
        pieces, n, problem = [], 0, None
        try:
            reader = zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=False)
            while n <= cap:
                piece = reader.read(min(_DECOMPRESS_PIECE, cap + 1 - n))
                if not piece:
                    break
                pieces.append(piece)
                n += len(piece)
        except Exception as exc:  # zstandard.ZstdError, or anything a hostile frame provokes
            problem = f"zstd decompression failed after {n} bytes: {exc}"
        out = b"".join(pieces)
    elif compression == "lz4":
        if lz4_frame is None:
            return b"", False, "lz4 chunk but the lz4 module is missing"
        try:
            out = lz4_frame.LZ4FrameDecompressor().decompress(data, max_length=cap + 1)
            problem = None
        except Exception as exc:  # lz4 raises RuntimeError for damaged frames
            return b"", False, f"lz4 decompression failed: {exc}"
    else:
        return b"", False, f"unsupported compression {compression!r}"
    if len(out) > cap:
        return b"", (f'{compression or "uncompressed"} data expands past the {size} bytes the '
                     'chunk declares; refused (decompression stopped there)'), True
    return out, problem, False


def split_records(data: bytes, allowed=CHUNK_OPCODES, *,
                  truncated: bool = False) -> Tuple[List[Tuple[int, McapRecord]], Optional[str]]:
    """Consecutive records in ``data`` (a chunk's content, or a summary section):
    ``([(offset, record)], problem or None)``.

    Stops at the first record that does not parse or whose opcode is not in ``allowed``. With
    ``truncated`` (data cut short), an incomplete last record is expected and not a problem.
    """
    records: List[Tuple[int, McapRecord]] = []
    pos = 0
    while pos < len(data):
        if len(data) - pos < RECORD_HEADER.size:
            return records, None if truncated else f"{len(data) - pos} stray bytes at +{pos}"
        opcode, length = RECORD_HEADER.unpack_from(data, pos)
        if opcode not in allowed:
            return records, f"unexpected {opname(opcode)} record at +{pos}"
        if length > len(data) - pos - RECORD_HEADER.size:
            return records, None if truncated else f"{opname(opcode)} at +{pos} runs past the end"
        start = pos + RECORD_HEADER.size
        try:
            records.append((pos, parse_record(opcode, data[start:start + length])))
        except ValueError as exc:
            return records, f"damaged record at +{pos}: {exc}"
        pos = start + length
    return records, None


FOOTER_RECORD_SIZE = RECORD_HEADER.size + 20  # opcode, length, summary_start, offset_start, crc


def read_trusted_summary(f, size: int) -> Optional[Tuple[Footer, List[McapRecord]]]:
    """The summary records of a seekable file, only if footer, trailing magic and summary CRC
    are all intact (so they can be trusted to repair the data section); else None.

    Leaves the stream position undefined (callers seek back).
    """
    if size < 2 * len(MAGIC) + FOOTER_RECORD_SIZE:
        return None
    footer_pos = size - len(MAGIC) - FOOTER_RECORD_SIZE
    f.seek(footer_pos)
    tail = f.read(FOOTER_RECORD_SIZE + len(MAGIC))
    if len(tail) != FOOTER_RECORD_SIZE + len(MAGIC) or tail[-len(MAGIC):] != MAGIC:
        return None
    opcode, length = RECORD_HEADER.unpack_from(tail)
    if opcode != Opcode.FOOTER or length != 20:
        return None
    footer = parse_record(opcode, tail[RECORD_HEADER.size:FOOTER_RECORD_SIZE])
    start = footer.summary_start
    if footer.summary_crc == 0 or not len(MAGIC) < start <= footer_pos:
        return None
    f.seek(start)
    section = f.read(footer_pos - start)
    crc = zlib.crc32(tail[:RECORD_HEADER.size + 16], zlib.crc32(section))
    if len(section) != footer_pos - start or crc != footer.summary_crc:
        return None
    records, problem = split_records(section, allowed=tuple(PARSERS))
    if problem is not None:
        return None
    return footer, [rec for _, rec in records]
