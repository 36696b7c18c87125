"""Repair of truncated or damaged MCAP files (what ``mcap recover`` does, in Python)."""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Optional, Union

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import Writer

from ... import __version__
from .errors import McapRecoverError
from .report import ReadReport
from .scan import Scanner
from .writer import _COMPRESSION, DEFAULT_CHUNK_SIZE, DEFAULT_COMPRESSION, PART_SUFFIX

#: Name of the Metadata record :func:`recover` adds to describe the repair.
RECOVERY_METADATA_NAME = "marine_adaptive_control.recovery"
_MAX_PROBLEMS_IN_METADATA = 20


@dataclass
class RecoverReport(ReadReport):
    """A :class:`ReadReport` of the damaged source, plus where the repaired copy went."""

    dst: str = ""
    #: Size of the repaired file, bytes.
    bytes_written: int = 0


def _library_string(source_library: Optional[str]) -> str:
    mine = f"recovered by marine_adaptive_control {__version__}"
    return f"{source_library}; {mine}" if source_library else mine


def recover(
    src: Union[str, "os.PathLike[str]"],
    dst: Union[str, "os.PathLike[str]"],
    *,
    keep_unverified: bool = True,
    fallback_profile: str = "ros2",
    compression: Optional[str] = DEFAULT_COMPRESSION,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    add_recovery_metadata: bool = True,
) -> RecoverReport:
    """Copy every intact record of a truncated or damaged MCAP file into a valid, indexed one.

    Typical use: the ``<name>.mcap.part`` left by a recorder killed with SIGKILL (no summary,
    no footer, maybe a half-written chunk). ``src`` is read linearly (see
    :mod:`~marine_adaptive_control.logs.mcap_io.scan` for what is trusted); schemas, channels,
    messages (with their log/publish times and sequence numbers), metadata and attachments that
    are intact are written to ``dst`` with a fresh summary, statistics and indexes. Reading
    stops at the first broken record frame; chunks that fail their CRC or decompression are
    salvaged as far as they parse (``keep_unverified=False`` drops them instead).

    Args:
        src (path):
            Damaged input.
        dst (path):
            Repaired output (written to ``<dst>.part`` — or ``<dst>.recovering``
            when ``<dst>.part`` is the input — then renamed; an existing ``dst`` is replaced). They
            must differ.
        keep_unverified (bool):
            Keep messages from chunks whose integrity could not be confirmed.
        fallback_profile (str):
            MCAP profile when the source header is lost.
        compression (str):
            As for :class:`Ros2McapWriter`.
        chunk_size (int):
            As for :class:`Ros2McapWriter`.
        add_recovery_metadata (bool):
            Add a ``marine_adaptive_control.recovery`` Metadata record describing the repair.

    Returns:
        RecoverReport:
            Messages recovered per topic, bytes, where reading stopped and why, every problem.

    Raises:
        McapRecoverError:
            Only when nothing is readable: missing/unreadable file, empty file, no MCAP magic.
            ``dst`` is then not created. Errors writing ``dst`` (OSError, e.g. ENOSPC) propagate,
            and then neither ``dst`` nor the temporary file is left behind.
    """
    src_path, dst_path = Path(os.fspath(src)), Path(os.fspath(dst))
    try:
        src_mode = os.stat(src_path).st_mode    # before any open: opening a FIFO would block for good
    except OSError:
        src_mode = None                          # missing or unreadable: the scanner says which
    if src_mode is not None and not stat.S_ISREG(src_mode):
        raise McapRecoverError(f"{src}: not a regular file (a FIFO, device or directory); recover reads files")
    if src_path.exists() and dst_path.exists() and os.path.samefile(src_path, dst_path):
        raise ValueError(f"recover() needs a separate output, got {src} twice")
    comp_key = (compression or "none").lower()
    if comp_key not in _COMPRESSION:
        raise ValueError(f"compression must be one of zstd, lz4, none; got {compression!r}")

    report = RecoverReport(path=str(src_path), dst=str(dst_path))
    scanner = Scanner(src_path, keep_unverified=keep_unverified, report=report)
    records = scanner.records()
    try:
        first = next(records, None)  # raises McapRecoverError before dst is touched
    except BaseException:
        records.close()
        raise

    tmp_path = dst_path.with_name(dst_path.name + PART_SUFFIX)
    if tmp_path.resolve() == src_path.resolve():
        # recover(X.mcap.part, X.mcap): the usual temporary name is the input itself
        tmp_path = dst_path.with_name(dst_path.name + ".recovering")
    try:
        f: IO[bytes] = open(tmp_path, "wb")
    except BaseException:
        records.close()
        raise
    try:
        writer = Writer(f, chunk_size=chunk_size, compression=_COMPRESSION[comp_key],
                        enable_crcs=True, enable_data_crcs=True)
        if isinstance(first, Header):
            writer.start(profile=first.profile, library=_library_string(first.library))
        else:
            writer.start(profile=fallback_profile, library=_library_string(None))
        _copy(first, records, writer)
        if add_recovery_metadata:
            writer.add_metadata(RECOVERY_METADATA_NAME, _recovery_metadata(report))
        writer.finish()
        f.flush()
        os.fsync(f.fileno())
        f.close()
        os.replace(tmp_path, dst_path)
    except BaseException:
        records.close()
        try:
            f.close()  # flushes the buffer: on a full disk this raises ENOSPC again
        except OSError:
            pass
        finally:
            tmp_path.unlink(missing_ok=True)  # never leave a partial output behind
        raise
    report.bytes_written = dst_path.stat().st_size
    return report


def _copy(first, records, writer: Writer) -> None:
    """Write the scanned records to ``writer``, renumbering schema and channel ids."""
    schema_ids = {}
    channel_ids = {}

    def put(rec) -> None:
        if isinstance(rec, Schema):
            schema_ids[rec.id] = writer.register_schema(rec.name, rec.encoding, rec.data)
        elif isinstance(rec, Channel):
            channel_ids[rec.id] = writer.register_channel(
                topic=rec.topic, message_encoding=rec.message_encoding,
                schema_id=schema_ids.get(rec.schema_id, 0), metadata=dict(rec.metadata))
        elif isinstance(rec, Message):
            writer.add_message(channel_id=channel_ids[rec.channel_id], log_time=rec.log_time,
                               data=rec.data, publish_time=rec.publish_time,
                               sequence=rec.sequence)
        elif isinstance(rec, Metadata):
            writer.add_metadata(rec.name, dict(rec.metadata))
        elif isinstance(rec, Attachment):
            writer.add_attachment(create_time=rec.create_time, log_time=rec.log_time,
                                  name=rec.name, media_type=rec.media_type, data=rec.data)

    if first is not None and not isinstance(first, Header):
        put(first)
    for rec in records:
        put(rec)


def _recovery_metadata(report: RecoverReport) -> dict:
    problems = report.problems[:_MAX_PROBLEMS_IN_METADATA]
    if len(report.problems) > len(problems):
        problems.append(f"... and {len(report.problems) - len(problems)} more")
    return {
        "source": report.path,
        "source_bytes": str(report.file_size),
        "source_complete": "true" if report.complete else "false",
        "stopped_at": "" if report.stopped_at is None else str(report.stopped_at),
        "reason": report.reason,
        "messages": str(report.messages_total),
        "unverified_messages": str(report.unverified_messages),
        "chunks_refused": str(report.chunks_refused),
        "problems": "\n".join(problems),
    }
