"""Tolerant linear scan of (possibly truncated or damaged) MCAP files.

Used by :func:`recover` and by ``read_messages(..., tolerant=True)``. The scanner reads the file
from the start, record by record, and trusts nothing (see :mod:`.records`):

* a record is read only if its opcode is known and its length fits in the file, and its body
  must parse exactly; a broken frame (unknown opcode, length past the end of the file) ends
  the scan there -- the *first damaged record* -- which after a crash is the cut;
* a record whose frame is intact but whose body does not parse is skipped and reported;
* a chunk declaring more than ``max_chunk_bytes`` (:data:`.records.MAX_CHUNK_BYTES`, 32 MiB)
  uncompressed is refused unread (a decompression bomb), counted and reported; so is one whose
  data expands past the size it declares (decompression stops one byte past it);
* a chunk is decompressed with a bounded streaming decoder and
  checked against its CRC; when
  decompression or the CRC fails, the records that still parse are salvaged and flagged as
  *unverified*, and the scan goes on with the next record (the chunk's frame was intact);
* a chunk cut short by the end of the file (writer killed mid-write) is salvaged the same way;
* the data-section CRC (DataEnd) and the summary CRC (Footer) are checked when present;
* messages whose channel, and channels whose schema, never appeared are dropped and counted.

Only finished files have more to offer: if the file's summary section is intact (footer,
trailing magic and summary CRC check out), it is trusted to repair the data section -- a
broken frame is skipped by resuming at the next chunk or metadata offset of the summary's
indexes instead of stopping, and a message whose channel definition was lost gets the
summary's copy of the channel and schema. Crashed files have no summary; for them the first
broken frame is the end.

Why this is hand-written and not mcap's ``StreamReader`` (which reads every intact file, see
:mod:`.reader`): the library raises at the first damaged byte and cannot resume after a corrupt
record, keep the parseable records of a chunk whose CRC failed, repair the data section from an
intact summary, or say what was lost; and its chunk decompression is unbounded. Only files the
library rejects come here.

Everything found wrong goes into :attr:`ReadReport.problems`; ``complete`` means the footer
was reached and nothing was wrong. The only exception raised is :class:`McapRecoverError`,
when the file cannot be opened or does not start with the MCAP magic.
"""

from __future__ import annotations

import bisect
import io
import os
import struct
import zlib
from typing import IO, Dict, Iterator, List, Optional, Tuple, Union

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
)

from .errors import McapRecoverError
from .records import (
    MAGIC,
    MAX_CHUNK_BYTES,
    PARSERS,
    RECORD_HEADER,
    chunk_refusal,
    decompress,
    opname,
    parse_record,
    read_trusted_summary,
    split_records,
)
from .report import ChunkDamage, ReadReport

__all__ = ["MAGIC", "Scanner", "ReadReport", "ChunkDamage"]

_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression length
#: Schema encodings whose data is text (a damaged one that is not UTF-8 is dropped).
_TEXT_SCHEMA_ENCODINGS = frozenset({"ros2msg", "ros2idl", "ros1msg", "omgidl", "jsonschema"})


class Scanner:
    """Linear, validating reader of an MCAP file; fills a :class:`ReadReport` as it goes.

    Iterate :meth:`records` to get the intact ``Header``, ``Schema``, ``Channel``, ``Message``,
    ``Metadata`` and ``Attachment`` records in file order (schemas before the channels that
    use them, channels before their messages; the summary's repeats left out). The
    ``schemas`` and ``channels`` dicts (by id) hold what was accepted so far.

    Args:
        source (path or binary stream):
            The file; a stream is read from its beginning.
        keep_unverified (bool):
            False drops everything inside chunks whose integrity is in doubt.
        max_chunk_bytes (int):
            Chunks declaring more uncompressed bytes are refused (counted in the report, contents
            dropped); none is ever decompressed past this (see :data:`.records.MAX_CHUNK_BYTES`).
        report (ReadReport, optional):
            An existing (sub)class instance to fill.
    """

    def __init__(self, source: Union[str, "os.PathLike[str]", IO[bytes]], *,
                 keep_unverified: bool = True, report: Optional[ReadReport] = None,
                 max_chunk_bytes: int = MAX_CHUNK_BYTES) -> None:
        self._source = source
        self.keep_unverified = keep_unverified
        self.max_chunk_bytes = int(max_chunk_bytes)
        self.report = report if report is not None else ReadReport()
        if not self.report.path and not hasattr(source, "read"):
            self.report.path = os.fspath(source)
        self.schemas: Dict[int, Schema] = {}
        self.channels: Dict[int, Channel] = {}
        self._pending_damage: Optional[ChunkDamage] = None
        # From an intact summary section only (see the module docstring).
        self._summary_schemas: Dict[int, Schema] = {}
        self._summary_channels: Dict[int, Channel] = {}
        self._resume_offsets: List[int] = []

    # --- bookkeeping ------------------------------------------------------------------------
    def _problem(self, text: str) -> None:
        self.report.problems.append(text)

    def _accept_schema(self, schema: Schema, where: str) -> bool:
        if schema.id == 0:
            self._problem(f"schema with reserved id 0 at {where} ignored")
            return False
        known = self.schemas.get(schema.id)
        if known is not None:
            if known != schema:
                self._problem(f"schema id {schema.id} redefined at {where}; first kept")
            return False
        self.schemas[schema.id] = schema
        self.report.schemas += 1
        return True

    def _accept_channel(self, channel: Channel, where: str) -> bool:
        if channel.schema_id != 0 and channel.schema_id not in self.schemas:
            self._problem(f"channel {channel.topic!r} at {where} refers to missing schema "
                          f"{channel.schema_id}; dropped")
            return False
        known = self.channels.get(channel.id)
        if known is not None:
            if known != channel:
                self._problem(f"channel id {channel.id} redefined at {where}; first kept")
            return False
        self.channels[channel.id] = channel
        self.report.channels += 1
        self.report.messages_per_topic.setdefault(channel.topic, 0)
        return True

    def _adopt_summary_channel(self, channel_id: int) -> List[McapRecord]:
        """Records that define channel ``channel_id`` from the trusted summary, or []."""
        channel = self._summary_channels.get(channel_id)
        if channel is None:
            return []
        out: List[McapRecord] = []
        if channel.schema_id != 0 and channel.schema_id not in self.schemas:
            schema = self._summary_schemas.get(channel.schema_id)
            if schema is None or not self._accept_schema(schema, "the summary section"):
                return []
            out.append(schema)
        if not self._accept_channel(channel, "the summary section"):
            return out
        self._problem(f"definition of channel {channel.id} ({channel.topic!r}) lost from the "
                      "data section; taken from the summary section")
        return out + [channel]

    def _message_records(self, message: Message) -> List[McapRecord]:
        """``[message]`` (preceded by any definitions it needed) if it can be kept, else []."""
        out: List[McapRecord] = []
        channel = self.channels.get(message.channel_id)
        if channel is None:
            out = self._adopt_summary_channel(message.channel_id)
            channel = self.channels.get(message.channel_id)
            if channel is None:
                self.report.orphan_messages += 1
                return out
        r = self.report
        r.messages_per_topic[channel.topic] += 1
        t = message.log_time
        r.log_time_start = t if r.log_time_start is None else min(r.log_time_start, t)
        r.log_time_end = t if r.log_time_end is None else max(r.log_time_end, t)
        out.append(message)
        return out

    def _inner(self, records: List[Tuple[int, McapRecord]], base: int,
               verified: bool) -> Iterator[McapRecord]:
        kept = 0
        for offset, rec in records:
            where = f"chunk {base} +{offset}"
            if not verified and not isinstance(rec, Message):
                rec = self._check_unverified_definition(rec, where)
                if rec is None:
                    continue
            if isinstance(rec, Schema):
                if self._accept_schema(rec, where):
                    yield rec
            elif isinstance(rec, Channel):
                if self._accept_channel(rec, where):
                    yield rec
            else:
                out = self._message_records(rec)
                if out and isinstance(out[-1], Message):
                    kept += 1
                    if not verified:
                        self.report.unverified_messages += 1
                yield from out
        if self._pending_damage is not None:
            self._pending_damage.messages_salvaged = kept

    def _check_unverified_definition(self, rec, where: str):
        """A schema or channel from a damaged chunk: the trusted summary's copy if there is
        one, the record itself if it looks sound, or None to drop it.
        """
        trusted = (self._summary_schemas if isinstance(rec, Schema)
                   else self._summary_channels).get(rec.id)
        if trusted is not None:
            if trusted != rec:
                self._problem(f"{type(rec).__name__.lower()} {rec.id} at {where} is damaged; "
                              "the copy in the summary section is used")
            return trusted
        if isinstance(rec, Schema) and rec.encoding in _TEXT_SCHEMA_ENCODINGS:
            try:
                rec.data.decode("utf-8")
            except UnicodeDecodeError:
                self._problem(f"schema {rec.id} ({rec.name!r}) at {where} is damaged "
                              "(not UTF-8); dropped")
                return None
        return rec

    def _chunk(self, chunk: Chunk, offset: int, truncated: bool) -> Iterator[McapRecord]:
        refusal = chunk_refusal(chunk.uncompressed_size, self.max_chunk_bytes)
        if refusal is None:
            data, problem, overrun = decompress(chunk.compression, chunk.data,
                                                chunk.uncompressed_size, self.max_chunk_bytes)
            refusal = problem if overrun else None
        if refusal is not None:
            damage = ChunkDamage(offset=offset, problem=refusal, refused=True)
            self.report.damaged_chunks.append(damage)
            self._pending_damage = damage
            self._problem(f"chunk at byte {offset}: {refusal}")
            return
        if problem is None and not truncated:
            if len(data) != chunk.uncompressed_size:
                problem = (f"decompressed {len(data)} bytes, header says "
                           f"{chunk.uncompressed_size}")
            elif chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
                problem = "CRC mismatch"
        records, inner_problem = split_records(data, truncated=truncated or problem is not None)
        if truncated:
            problem = f'chunk cut short by the end of the file{"; " + problem if problem else ""}'
        if inner_problem is not None:
            problem = f"{problem}; {inner_problem}" if problem else inner_problem
        if problem is None:
            yield from self._inner(records, offset, verified=True)
            return
        damage = ChunkDamage(offset=offset, problem=problem)
        self.report.damaged_chunks.append(damage)
        self._pending_damage = damage
        if self.keep_unverified:
            yield from self._inner(records, offset, verified=False)
            self._problem(f"chunk at byte {offset}: {problem}; kept "
                          f"{damage.messages_salvaged} unverified messages")
        else:
            self._problem(f"chunk at byte {offset}: {problem}; its contents were dropped")

    def _salvage_cut_chunk(self, body: bytes, offset: int) -> Iterator[McapRecord]:
        """The start of a chunk record cut off by the end of the file."""
        if len(body) < _CHUNK_HEAD.size:
            return
        start, end, size, crc, comp_len = _CHUNK_HEAD.unpack_from(body)
        comp_end = _CHUNK_HEAD.size + comp_len
        if comp_len > 16 or len(body) < comp_end + 8:
            return
        try:
            compression = body[_CHUNK_HEAD.size:comp_end].decode("utf-8")
        except UnicodeDecodeError:
            return
        chunk = Chunk(compression=compression, data=body[comp_end + 8:], message_end_time=end,
                      message_start_time=start, uncompressed_crc=crc, uncompressed_size=size)
        yield from self._chunk(chunk, offset, truncated=True)

    def _load_trusted_summary(self, f: IO[bytes], size: int) -> None:
        try:
            found = read_trusted_summary(f, size) if f.seekable() else None
        except (OSError, ValueError):
            found = None
        if found is None:
            return
        footer, records = found
        offsets = []
        for rec in records:
            if isinstance(rec, Schema):
                self._summary_schemas.setdefault(rec.id, rec)
            elif isinstance(rec, Channel):
                self._summary_channels.setdefault(rec.id, rec)
            elif isinstance(rec, ChunkIndex):
                offsets.append(rec.chunk_start_offset)
            elif isinstance(rec, (MetadataIndex, AttachmentIndex)):
                offsets.append(rec.offset)
            elif isinstance(rec, Statistics):
                self.report.expected_messages = rec.message_count
        self._resume_offsets = sorted(o for o in set(offsets)
                                      if len(MAGIC) < o < footer.summary_start)

    def _resume_after(self, pos: int) -> Optional[int]:
        i = bisect.bisect_right(self._resume_offsets, pos)
        return self._resume_offsets[i] if i < len(self._resume_offsets) else None

    # --- the scan ---------------------------------------------------------------------------
    def records(self) -> Iterator[McapRecord]:
        """Yield intact records; see the class docstring. Raises only McapRecoverError."""
        if hasattr(self._source, "read"):
            yield from self._scan(self._source)
            return
        try:
            f = open(self._source, "rb")
        except OSError as exc:
            raise McapRecoverError(f"cannot open {self._source}: {exc}") from exc
        with f:
            yield from self._scan(f)

    def _scan(self, f: IO[bytes]) -> Iterator[McapRecord]:
        r = self.report
        try:
            f.seek(0, io.SEEK_END)
            size = f.tell()
            f.seek(0)
            magic = f.read(len(MAGIC))
        except (OSError, ValueError) as exc:
            raise McapRecoverError(f'cannot read {r.path or "stream"}: {exc}') from exc
        r.file_size = size
        if magic != MAGIC:
            raise McapRecoverError(
                f'{r.path or "stream"} is not MCAP: {size} bytes, starts with {magic[:8]!r}')
        self._load_trusted_summary(f, size)
        pos = len(MAGIC)
        f.seek(pos)
        r.bytes_ok = pos
        data_crc = zlib.crc32(magic)
        summary_start: Optional[int] = None  # offset just past DataEnd
        summary_crc = 0

        while True:
            if pos == size:
                r.stopped_at = pos
                r.reason = f"end of file at byte {pos} before the footer (writer did not finish)"
                self._problem(r.reason)
                return
            available = size - pos - RECORD_HEADER.size
            opcode = length = None
            if available < 0:
                frame_problem = f"record header cut off at byte {pos}"
            else:
                header = f.read(RECORD_HEADER.size)
                opcode, length = RECORD_HEADER.unpack(header)
                frame_problem = None
                if opcode not in PARSERS:
                    frame_problem = f"unknown {opname(opcode)} at byte {pos}: damaged data"
                elif pos == len(MAGIC) and opcode != Opcode.HEADER:
                    frame_problem = f"first record is {opname(opcode)}, not HEADER"
                elif length > available:
                    frame_problem = (f"{opname(opcode)} record at byte {pos} needs {length} "
                                     f"bytes, only {available} left (file cut short?)")
            if frame_problem is not None:
                resume = self._resume_after(pos)
                if resume is not None:
                    self._problem(f"{frame_problem}; resumed at byte {resume} (summary index)")
                    pos = resume
                    f.seek(pos)
                    continue
                if opcode == Opcode.CHUNK and summary_start is None and length > available:
                    yield from self._salvage_cut_chunk(f.read(available), pos)
                r.stopped_at, r.reason = pos, frame_problem
                self._problem(frame_problem)
                return

            body = f.read(length)
            next_pos = pos + RECORD_HEADER.size + length
            crc_before_record = data_crc
            if summary_start is None:
                data_crc = zlib.crc32(body, zlib.crc32(header, data_crc))
            elif opcode != Opcode.FOOTER:
                summary_crc = zlib.crc32(body, zlib.crc32(header, summary_crc))
            try:
                rec = parse_record(opcode, body)
            except ValueError as exc:
                resume = self._resume_after(pos)
                if resume is not None and resume < next_pos:
                    next_pos = resume
                self._problem(f'skipped damaged {opname(opcode)} record at byte {pos}: {exc}'
                              f'{"; resumed at byte %d" % next_pos if resume == next_pos else ""}')
                pos = next_pos
                f.seek(pos)
                continue
            if not isinstance(rec, MessageIndex):
                self._pending_damage = None
            where = f"byte {pos}"

            if isinstance(rec, Footer):
                if summary_start is None:
                    self._problem(f"footer at {where} without a DataEnd record")
                elif rec.summary_crc:
                    # The summary CRC covers the summary records and the footer's first fields.
                    crc = zlib.crc32(header + body[:16], summary_crc)
                    if crc != rec.summary_crc:
                        self._problem("summary section CRC mismatch (the summary is rebuilt)")
                r.bytes_ok = next_pos
                if f.read(len(MAGIC)) != MAGIC:
                    self._problem("trailing magic missing or damaged")
                r.reason = "footer reached"
                r.complete = not r.problems
                return
            if isinstance(rec, Header):
                if r.profile is None and pos == len(MAGIC):
                    r.profile, r.library = rec.profile, rec.library
                    yield rec
                else:
                    self._problem(f"extra HEADER record at {where} ignored")
            elif isinstance(rec, Schema):
                if self._accept_schema(rec, where):
                    yield rec
            elif isinstance(rec, Channel):
                if self._accept_channel(rec, where):
                    yield rec
            elif isinstance(rec, Message):
                if summary_start is not None:
                    self._problem(f"MESSAGE record in the summary section at {where} ignored")
                else:
                    yield from self._message_records(rec)
            elif isinstance(rec, Chunk):
                if summary_start is not None:
                    self._problem(f"CHUNK record in the summary section at {where} ignored")
                else:
                    yield from self._chunk(rec, pos, truncated=False)
            elif isinstance(rec, MessageIndex):
                if self._pending_damage is not None:
                    d = self._pending_damage
                    d.messages_expected = (d.messages_expected or 0) + len(rec.records)
            elif isinstance(rec, Metadata):
                r.metadata += 1
                yield rec
            elif isinstance(rec, Attachment):
                r.attachments += 1
                yield rec
            elif isinstance(rec, Statistics):
                r.expected_messages = rec.message_count
            elif isinstance(rec, DataEnd):
                if summary_start is not None:
                    self._problem(f"second DATA_END at {where}")
                else:
                    # The data-section CRC covers every byte before the DataEnd record.
                    if rec.data_section_crc and rec.data_section_crc != crc_before_record:
                        self._problem("data section CRC mismatch: a record outside the chunk "
                                      "CRCs (metadata, index, chunk header) is damaged")
                    summary_start = next_pos
                    r.data_section_complete = True
            # ChunkIndex, MetadataIndex, AttachmentIndex, SummaryOffset: rebuilt by writers.
            pos = next_pos
            r.bytes_ok = pos
