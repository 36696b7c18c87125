"""Reading recorded MCAP files back: messages, summary, and CDR decoding for reports.

Intact files are read by the ``mcap`` library's own readers (``StreamReader`` for messages, with
every CRC checked; ``make_reader`` for the summary), with chunk decompression bounded by
:data:`~.records.MAX_CHUNK_BYTES`; a file they reject is handed to the salvaging
:class:`~.scan.Scanner` in tolerant mode (see docs/guides/log-tools.md).
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass, field, fields
from typing import Any, Dict, Generator, Iterable, List, Optional, Tuple, Union

import yaml
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader, breakup_chunk

from .errors import McapDecodeError, McapLimitError, McapReadError, MsgDefinitionError
from .msgdefs import full_name, schema_text
from .records import chunk_refusal, decompress, read_trusted_summary
from .report import ReadReport
from .scan import Scanner

PathLike = Union[str, "os.PathLike[str]"]
#: ``max_bytes`` of the tools that hold a whole log in memory (``replay``, the log report):
#: 192 MiB of messages (hours of this package's topics); peak RSS stays near 110 MB + this.
TOOL_MEMORY_LIMIT_BYTES = 192 * 2**20
#: What one held message costs besides its payload (tuple, bytes and int objects), bytes.
MESSAGE_OVERHEAD_BYTES = 200
#: One message: ``(topic, type_name, log_time_ns, publish_time_ns, cdr_bytes)``.
MessageTuple = Tuple[str, str, int, int, bytes]


@dataclass(frozen=True)
class ChannelSummary:
    """One channel: MCAP id, topic, type (schema name, ``pkg/msg/Type``), encodings, the raw
    ``offered_qos_profiles`` YAML text ('' if absent), all metadata, and its message count.
    """

    id: int
    topic: str
    type_name: str
    schema_encoding: str
    message_encoding: str
    offered_qos_profiles: str
    metadata: Dict[str, str]
    message_count: int

    def qos_profiles(self) -> List[Dict[str, Any]]:
        """``offered_qos_profiles`` parsed with ``yaml.safe_load`` (PyYAML needed)."""
        return yaml.safe_load(self.offered_qos_profiles) if self.offered_qos_profiles else []


@dataclass
class McapSummary:
    """What a file holds. Times in nanoseconds.

    ``from_index`` is True when this came from the file's own summary section, False when it
    was rebuilt by a tolerant scan of a damaged file (then ``report`` says what was wrong).
    """

    path: str
    profile: str
    library: str
    channels: Dict[str, ChannelSummary]
    message_count: int
    message_start_time: int
    message_end_time: int
    chunk_count: int
    metadata: List[Tuple[str, Dict[str, str]]] = field(default_factory=list)
    from_index: bool = True
    report: Optional[ReadReport] = None

    def metadata_dict(self, name: str) -> Optional[Dict[str, str]]:
        """The first metadata record called ``name``, or None."""
        return next((data for n, data in self.metadata if n == name), None)


def _channel_summary(channel: Channel, schema: Optional[Schema], count: int) -> ChannelSummary:
    return ChannelSummary(
        id=channel.id, topic=channel.topic,
        type_name=schema.name if schema is not None else "",
        schema_encoding=schema.encoding if schema is not None else "",
        message_encoding=channel.message_encoding,
        offered_qos_profiles=channel.metadata.get("offered_qos_profiles", ""),
        metadata=dict(channel.metadata), message_count=count)


def read_summary(path: PathLike, *, tolerant: bool = False) -> McapSummary:
    """Channels (type, QoS, counts), statistics and metadata records of an MCAP file.

    Strict mode reads the summary section and raises :class:`McapReadError` if the file has
    none (unfinished ``.part`` file) or is damaged. ``tolerant=True`` falls back to a linear
    scan in that case (``from_index`` False, ``report`` set); it raises only
    :class:`McapRecoverError` (a McapReadError) when nothing is readable.
    """
    try:
        return _read_indexed_summary(path)
    except McapReadError:
        if not tolerant:
            raise
    return _scan_summary(path)


def _read_indexed_summary(path: PathLike) -> McapSummary:
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            header = reader.get_header()
            summary = reader.get_summary()
            if summary is None:
                raise McapReadError(f"{path} has no summary section")
            metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    except McapReadError:
        raise
    except Exception as exc:  # any failure of the mcap reader on a damaged file
        raise McapReadError(f"{path}: cannot read the summary ({exc!r})") from exc
    stats = summary.statistics
    counts = dict(stats.channel_message_counts) if stats is not None else {}
    channels = {
        ch.topic: _channel_summary(ch, summary.schemas.get(ch.schema_id), counts.get(ch.id, 0))
        for ch in summary.channels.values()
    }
    return McapSummary(
        path=os.fspath(path), profile=header.profile, library=header.library, channels=channels,
        message_count=stats.message_count if stats is not None else sum(counts.values()),
        message_start_time=stats.message_start_time if stats is not None else 0,
        message_end_time=stats.message_end_time if stats is not None else 0,
        chunk_count=stats.chunk_count if stats is not None else len(summary.chunk_indexes),
        metadata=metadata, from_index=True)


def _scan_summary(path: PathLike) -> McapSummary:
    scanner = Scanner(path)
    metadata = []
    for rec in scanner.records():
        if isinstance(rec, Metadata):
            metadata.append((rec.name, dict(rec.metadata)))
    r = scanner.report
    channels = {
        ch.topic: _channel_summary(ch, scanner.schemas.get(ch.schema_id),
                                   r.messages_per_topic.get(ch.topic, 0))
        for ch in scanner.channels.values()
    }
    return McapSummary(
        path=os.fspath(path), profile=r.profile or "", library=r.library or "",
        channels=channels, message_count=r.messages_total,
        message_start_time=r.log_time_start or 0, message_end_time=r.log_time_end or 0,
        chunk_count=0, metadata=metadata, from_index=False, report=r)


def _topic_filter(topics: Union[None, str, Iterable[str]]) -> Optional[frozenset]:
    if topics is None:
        return None
    return frozenset([topics] if isinstance(topics, str) else topics)


def read_messages(
    path: PathLike,
    topics: Union[None, str, Iterable[str]] = None,
    *,
    tolerant: bool = False,
    report: Optional[ReadReport] = None,
    max_bytes: Optional[int] = None,
) -> Generator[MessageTuple, None, ReadReport]:
    """Yield ``(topic, type_name, log_time_ns, publish_time_ns, cdr_bytes)`` in log-time order.

    Args:
        path (path):
            An MCAP file.
        topics (str or iterable of str, optional):
            Only these topics (default all).
        tolerant (bool):
            The file is first read by mcap's own ``StreamReader`` (every CRC checked, chunks
            decompressed within :data:`~.records.MAX_CHUNK_BYTES`; see :func:`_read_verified`).
            False: any damage raises :class:`McapReadError` before a message is yielded. True: a
            damaged file is then scanned linearly by the salvaging :class:`~.scan.Scanner` (it may
            be a crashed ``.part`` file), every intact message is yielded and what was lost is
            recorded in the report; only :class:`McapRecoverError` is raised, when nothing is
            readable. Both hold the selected messages in memory to sort them.
        report (ReadReport, optional):
            Filled in while reading (counts, problems); the generator also returns it
            (``StopIteration.value``).
        max_bytes (int, optional):
            Most message bytes to hold (payload + :data:`MESSAGE_OVERHEAD_BYTES` each); beyond it
            :class:`McapLimitError` is raised, in both modes, before anything is yielded. Default:
            no limit (see :data:`TOOL_MEMORY_LIMIT_BYTES`).
    """
    wanted = _topic_filter(topics)
    report = report if report is not None else ReadReport()
    if not report.path:
        report.path = os.fspath(path)
    budget = _Budget(path, max_bytes)
    try:
        verified = ReadReport(path=report.path)
        selected = _read_verified(path, wanted, verified, budget)
    except McapLimitError:
        raise
    except McapReadError as exc:
        if not tolerant:
            report.problems.append(str(exc))
            raise
        selected = _scan_messages(path, wanted, report, _Budget(path, max_bytes))
    else:
        for f in fields(ReadReport):
            setattr(report, f.name, getattr(verified, f.name))
    selected.sort(key=lambda m: m[2])  # stable: file order among equal log times
    yield from selected
    return report


class _Budget:
    """Counts the bytes held; raises McapLimitError past ``max_bytes`` (None: no limit)."""

    def __init__(self, path: PathLike, max_bytes: Optional[int]) -> None:
        self.path, self.max_bytes, self.held = path, max_bytes, 0

    def take(self, data: bytes) -> None:
        if self.max_bytes is None:
            return
        self.held += len(data) + MESSAGE_OVERHEAD_BYTES
        if self.held > self.max_bytes:
            raise McapLimitError(
                f"{self.path}: its messages need more than {self.max_bytes} bytes of memory "
                "(the in-memory limit of this tool); read a part of it (topics) or raise the limit")


def _scan_messages(path: PathLike, wanted: Optional[frozenset],
                   report: ReadReport, budget: _Budget) -> List[MessageTuple]:
    """Every intact message of a damaged file, by the salvaging :class:`Scanner`."""
    scanner = Scanner(path, report=report)
    selected = []
    for rec in scanner.records():
        if isinstance(rec, Message):
            channel = scanner.channels[rec.channel_id]
            if wanted is None or channel.topic in wanted:
                budget.take(rec.data)
                schema = scanner.schemas.get(channel.schema_id)
                selected.append((channel.topic, schema.name if schema else "",
                                 rec.log_time, rec.publish_time, rec.data))
    return selected


def _read_verified(path: PathLike, wanted: Optional[frozenset],
                   report: ReadReport, budget: _Budget) -> List[MessageTuple]:
    """The messages of an intact, finished file, read by mcap's :class:`StreamReader`.

    The library checks the magic, the record framing, the chunk CRCs and the data-section CRC
    and stops at a cut; the summary CRC is checked here (:func:`read_trusted_summary`). Chunks
    are not decompressed by the library (its ``zstandard.decompress`` trusts the frame's own
    content size, and its lz4 path has no limit at all -- a decompression bomb): they are
    refused beyond :data:`~.records.MAX_CHUNK_BYTES` or decompressed by the bounded
    :func:`~.records.decompress`, then split into records by the library's ``breakup_chunk``
    (which verifies the CRC). Raises :class:`McapReadError` on any damage.
    """
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    selected: List[MessageTuple] = []

    def take(rec) -> None:
        # Anything the scanner would report (a redefined id, a channel without its schema) is
        # damage here: the scanner then reads the file and says what it kept.
        if isinstance(rec, Schema):
            if schemas.setdefault(rec.id, rec) != rec or rec.id == 0:
                raise McapReadError(f"schema id {rec.id} redefined or reserved")
        elif isinstance(rec, Channel):
            if rec.schema_id != 0 and rec.schema_id not in schemas:
                raise McapReadError(f"channel {rec.topic!r} refers to missing schema {rec.schema_id}")
            if rec.id not in channels:
                report.channels += 1
                report.messages_per_topic.setdefault(rec.topic, 0)
            if channels.setdefault(rec.id, rec) != rec:
                raise McapReadError(f"channel id {rec.id} redefined")
        elif isinstance(rec, Message):
            channel = channels.get(rec.channel_id)
            if channel is None:
                raise McapReadError(f"message on unknown channel {rec.channel_id}")
            report.messages_per_topic[channel.topic] += 1
            t = rec.log_time
            report.log_time_start = t if report.log_time_start is None else min(report.log_time_start, t)
            report.log_time_end = t if report.log_time_end is None else max(report.log_time_end, t)
            if wanted is None or channel.topic in wanted:
                budget.take(rec.data)
                schema = schemas.get(channel.schema_id)
                selected.append((channel.topic, schema.name if schema is not None else "",
                                 rec.log_time, rec.publish_time, rec.data))

    try:
        with open(path, "rb") as f:
            report.file_size = size = os.fstat(f.fileno()).st_size
            footer = None
            for rec in StreamReader(f, emit_chunks=True, validate_crcs=True,
                                    record_size_limit=size).records:
                if isinstance(rec, Header):
                    report.profile, report.library = rec.profile, rec.library
                elif isinstance(rec, Chunk):
                    refusal = chunk_refusal(rec.uncompressed_size)
                    if refusal is not None:
                        raise McapReadError(f"a chunk {refusal}")
                    data, problem, _ = decompress(rec.compression, rec.data,
                                                  rec.uncompressed_size)
                    if problem is None and len(data) != rec.uncompressed_size:
                        problem = (f"decompressed {len(data)} bytes, header says "
                                   f"{rec.uncompressed_size}")
                    if problem is not None:
                        raise McapReadError(f"a chunk: {problem}")
                    plain = Chunk(compression="", data=data,
                                  message_start_time=rec.message_start_time,
                                  message_end_time=rec.message_end_time,
                                  uncompressed_crc=rec.uncompressed_crc,
                                  uncompressed_size=rec.uncompressed_size)
                    for inner in breakup_chunk(plain, validate_crc=True):
                        take(inner)
                elif isinstance(rec, Metadata):
                    report.metadata += 1
                elif isinstance(rec, Statistics):
                    report.expected_messages = rec.message_count
                elif isinstance(rec, Footer):
                    footer = rec
                elif isinstance(rec, DataEnd):
                    report.data_section_complete = True
                else:
                    take(rec)
            if footer is not None and footer.summary_start and footer.summary_crc:
                if read_trusted_summary(f, size) is None:
                    raise McapReadError("summary section CRC mismatch")
    except McapLimitError:
        raise
    except McapReadError as exc:
        raise McapReadError(f"{path}: {exc}") from exc
    except Exception as exc:  # any failure of the mcap reader on a damaged or cut file
        raise McapReadError(f"{path}: {exc!r} (try tolerant=True or recover())") from exc
    report.schemas = len(schemas)
    report.bytes_ok = size
    report.complete = True
    report.reason = "footer reached; chunk, data and summary CRCs verified"
    return selected


# --- decoding -----------------------------------------------------------------------------
_decoders: Dict[Tuple[str, Optional[str], Optional[str]], Any] = {}
_decoders_lock = threading.Lock()


def decoder_for(type_name: str, *, schema: Union[None, str, bytes] = None,
                defs_dir: Optional[PathLike] = None):
    """A function ``cdr_bytes -> message object`` for ``type_name`` (cached).

    Built by ``mcap_ros2``'s :class:`~mcap_ros2.decoder.DecoderFactory` from ``schema`` (the
    ``ros2msg`` text stored in a file) or, by default, from :func:`schema_text` of the
    package's ``msg_defs``. Independent of rclpy. The objects have the message's fields as
    attributes (arrays as lists, nested messages as objects).
    """
    from mcap_ros2.decoder import DecoderFactory  # only needed for decoding

    name = full_name(type_name)
    if isinstance(schema, bytes):
        schema = schema.decode("utf-8")
    key = (name, schema, None if defs_dir is None else os.fspath(defs_dir))
    with _decoders_lock:
        decoder = _decoders.get(key)
        if decoder is None:
            text = schema if schema is not None else schema_text(name, defs_dir)
            record = Schema(id=1, name=name, encoding="ros2msg", data=text.encode("utf-8"))
            try:
                decoder = DecoderFactory().decoder_for("cdr", record)
            except MsgDefinitionError:
                raise
            except Exception as exc:
                raise McapDecodeError(f"cannot build a decoder for {name}: {exc!r}") from exc
            _decoders[key] = decoder
    return decoder


def decode(type_name: str, cdr_bytes: bytes, *, schema: Union[None, str, bytes] = None,
           defs_dir: Optional[PathLike] = None) -> Any:
    """Decode CDR bytes (with the 4-byte encapsulation header) of ``type_name``.

    See :func:`decoder_for`; raises :class:`McapDecodeError` if the bytes do not decode.
    """
    decoder = decoder_for(type_name, schema=schema, defs_dir=defs_dir)
    try:
        return decoder(bytes(cdr_bytes))
    except Exception as exc:
        raise McapDecodeError(f"{type_name}: {exc!r}") from exc


def to_dict(message: Any) -> Any:
    """A decoded message as plain dicts and lists (for JSON/YAML reports)."""
    slots = getattr(type(message), "__slots__", None)
    if slots:
        return {name: to_dict(getattr(message, name)) for name in slots}
    if isinstance(message, (list, tuple)):
        return [to_dict(v) for v in message]
    return message
