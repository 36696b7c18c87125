"""Writing ROS 2 (rosbag2 Jazzy compatible) MCAP files that survive crashes and full disks."""

from __future__ import annotations

import errno
import io
import logging
import operator
import os
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Dict, Optional, Union

from mcap.writer import CompressionType, Writer

from ... import __version__
from .errors import McapWriterError
from .msgdefs import full_name, schema_text
from .qos import qos_profiles_yaml

try:
    import zstandard as _zstandard  # noqa: F401  (only probing availability)
except ImportError:  # pragma: no cover - zstandard comes with mcap on PyPI
    _zstandard = None

_log = logging.getLogger(__name__)

#: Default chunk size, bytes (uncompressed). Chunks also close at every flush.
DEFAULT_CHUNK_SIZE = 64 * 1024
#: ``'zstd'`` if the zstandard module is importable, else ``'none'``.
DEFAULT_COMPRESSION = "zstd" if _zstandard is not None else "none"
#: Default bound on how much log time (or wall time) a crash can lose, seconds.
DEFAULT_FLUSH_PERIOD_S = 0.1
PART_SUFFIX = ".part"

_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
    "": CompressionType.NONE,
}
_UINT64_MAX = 2**64 - 1
# Errors of the output stream that are recorded instead of raised. ValueError covers
# "I/O operation on closed file" from a stream closed underneath the writer.
_IO_ERRORS = (OSError, ValueError)


def _default_library() -> str:
    return f"marine_adaptive_control {__version__}"


@dataclass(frozen=True)
class ChannelInfo:
    """A registered channel: MCAP channel id, topic, ``pkg/msg/Type`` and its QoS YAML."""

    id: int
    topic: str
    type_name: str
    offered_qos_profiles: str


class Ros2McapWriter:
    """Records serialized ROS 2 messages to an MCAP file for ``ros2 bag`` (Jazzy) and Foxglove.

    The file has profile ``ros2``; one ``ros2msg`` schema per type (see :func:`schema_text`),
    ``cdr`` channels whose metadata holds ``offered_qos_profiles``; chunk, data-section and
    summary CRCs, and the full summary (schemas, channels, statistics, chunk/message/metadata
    indexes) on :meth:`close`.

    **Crash safety.** Data goes to ``<path>.part``; :meth:`close` finishes the file and renames
    it to ``path``, so a file named ``path`` is always complete. :meth:`flush` closes the open
    chunk, flushes and ``os.fsync`` s: a kill (SIGKILL, power loss) then loses only what came
    after the last flush, and :func:`recover` turns the ``.part`` file into a valid one.
    ``write`` flushes by itself once ``flush_period_s`` of log time **or** of wall time has
    passed since the last flush, which bounds the loss to about one flush period of messages.

    **I/O errors never raise out of** :meth:`write`, :meth:`flush`, :meth:`add_metadata`,
    :meth:`add_channel` **or** :meth:`close`. The first ``OSError`` (ENOSPC, EIO, EFBIG, ...)
    is kept in :attr:`error`, logged once, and the writer becomes *failed*: every later message
    is refused (``write`` returns False) and counted in :attr:`dropped`, as are the messages
    written since the last successful flush (they may not have reached the disk). ``close``
    then leaves the ``.part`` file for :func:`recover`. A failed recorder should report
    :attr:`error` and may start a new file. Programming errors (unknown topic, wrong types, a
    topic re-added with another type) do raise :class:`McapWriterError`, and so does the
    constructor when ``path`` names no file or a directory; it raises ``OSError`` (e.g.
    ``FileExistsError``, ``PermissionError``) when the file cannot be created.

    All methods are thread-safe (one re-entrant lock), so subscription callbacks of a
    multi-threaded executor may write concurrently.

    Args:
        path (str, path-like, or binary stream):
            Final file name (``.part`` is appended while writing), or an open binary stream
            (then nothing is renamed, the stream is not closed, and fsync is done only when the
            stream has a ``fileno()``).
        chunk_size (int):
            Uncompressed bytes after which a chunk is closed even between flushes.
        compression ({'zstd', 'lz4', 'none'}):
            Chunk compression; default 'zstd' when zstandard is installed.
        flush_period_s (float or None):
            Automatic flush period (log time or wall time), seconds; 0 flushes after every
            message, None disables automatic flushing.
        profile (str):
            MCAP header profile.
        library (str):
            MCAP header library; defaults to ``"marine_adaptive_control <version>"``.
        defs_dir (path, optional):
            ``.msg`` tree for the schemas; default the package's ``msg_defs``.
        overwrite (bool):
            Replace an existing ``path`` / ``<path>.part``; by default that raises
            ``FileExistsError`` (a leftover ``.part`` is crash evidence worth recovering): the
            ``.part`` file is created exclusively (``O_EXCL``), and :meth:`close` does not replace
            a ``path`` that appeared while recording (the data then stay in ``.part``).
        fsync (bool):
            Call ``os.fsync`` in every flush (the point of flushing; turn off only for tests).
        flush_on_log_time (bool):
            Count ``flush_period_s`` in log time as well as wall time (default); False counts wall time
            only, for simulated time running faster than real time (the recorder in lockstep).
    """

    def __init__(
        self,
        path: Union[str, "os.PathLike[str]", IO[bytes]],
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: Optional[str] = DEFAULT_COMPRESSION,
        flush_period_s: Optional[float] = DEFAULT_FLUSH_PERIOD_S,
        profile: str = "ros2",
        library: Optional[str] = None,
        defs_dir: Optional[Union[str, "os.PathLike[str]"]] = None,
        overwrite: bool = False,
        fsync: bool = True,
        flush_on_log_time: bool = True,
    ) -> None:
        comp_key = (compression or "none").lower()
        if comp_key not in _COMPRESSION:
            raise McapWriterError(
                f"compression must be one of zstd, lz4, none; got {compression!r}")
        if flush_period_s is not None and not flush_period_s >= 0:
            raise McapWriterError(f"flush_period_s must be >= 0 or None, got {flush_period_s!r}")
        if int(chunk_size) <= 0:
            raise McapWriterError(f"chunk_size must be > 0, got {chunk_size!r}")

        self._lock = threading.RLock()
        self._defs_dir = defs_dir
        self._fsync = bool(fsync)
        self._flush_period_ns = (None if flush_period_s is None
                                 else int(round(flush_period_s * 1e9)))
        self._flush_period_s = flush_period_s
        # False: flush by wall time only. In simulated time a lockstep run goes ≈ 30x faster than real
        # time, so a log-time period of 0.1 s would fsync 300 times a second and starve the recorder.
        self._flush_on_log_time = bool(flush_on_log_time)

        if hasattr(path, "write"):
            self._path: Optional[Path] = None
            self._part_path: Optional[Path] = None
            self._stream: IO[bytes] = path  # type: ignore[assignment]
            if isinstance(path, io.RawIOBase):  # buffered here, so that flush() reaches it
                self._stream = io.BufferedWriter(path)
            self._owns_stream = False
        else:
            self._path = Path(os.fspath(path))
            if not os.fspath(path) or self._path.name in ("", ".", ".."):
                raise McapWriterError(f"output path {os.fspath(path)!r} names no file")
            if self._path.is_dir():
                raise McapWriterError(f"output {self._path} is a directory, not a file name")
            self._part_path = self._path.with_name(self._path.name + PART_SUFFIX)
            if not overwrite and self._path.exists():
                raise FileExistsError(errno.EEXIST, "refusing to overwrite", str(self._path))
            # 'xb' creates the .part file exclusively (O_CREAT | O_EXCL): no check-then-open race
            # with another recorder; close() renames it without replacing a file made meanwhile.
            self._stream = open(self._part_path, "wb" if overwrite else "xb")
            self._owns_stream = True
        self._overwrite = bool(overwrite)
        try:
            self._fd: Optional[int] = self._stream.fileno()
        except (AttributeError, OSError, ValueError):
            self._fd = None

        self._channels: Dict[str, ChannelInfo] = {}
        self._channels_by_id: Dict[int, ChannelInfo] = {}
        self._schema_ids: Dict[str, int] = {}
        self._sequence: Dict[int, int] = {}
        self._written: Dict[str, int] = {}
        self._unconfirmed: Dict[str, int] = {}
        self._dropped = 0
        self._error: Optional[BaseException] = None
        self._closed = False
        self._result_path: Optional[Path] = None
        self._last_flush_log_ns: Optional[int] = None
        self._last_flush_wall = time.monotonic()

        try:
            if not hasattr(Writer, "flush"):
                raise McapWriterError("mcap >= 1.6.0 is needed (Writer.flush)")
            self._mcap = Writer(
                self._stream,
                chunk_size=int(chunk_size),
                compression=_COMPRESSION[comp_key],
                enable_crcs=True,       # chunk and summary CRCs
                enable_data_crcs=True,  # data-section CRC: metadata and indexes are covered too
            )
            self._mcap.start(profile=profile, library=library or _default_library())
            # The header reaches the disk at once: even an immediate kill leaves an MCAP file.
            self._mcap.flush()
            self._sync()
        except Exception:
            if self._owns_stream:
                self._stream.close()
                self._part_path.unlink(missing_ok=True)
            raise

    # --- state -------------------------------------------------------------------------------
    @property
    def path(self) -> Optional[Path]:
        """Final file name (None when writing to a caller's stream)."""
        return self._path

    @property
    def part_path(self) -> Optional[Path]:
        """``<path>.part``, where the data is until :meth:`close` renames it."""
        return self._part_path

    @property
    def error(self) -> Optional[BaseException]:
        """The first I/O error, or None. Once set, the writer refuses further data."""
        return self._error

    @property
    def failed(self) -> bool:
        return self._error is not None

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def dropped(self) -> int:
        """Messages lost to an I/O error: refused after it, or unconfirmed when it happened."""
        with self._lock:
            return self._dropped

    @property
    def messages_written(self) -> Dict[str, int]:
        """Per topic, messages handed to the file and not known to be lost (a copy)."""
        with self._lock:
            return dict(self._written)

    @property
    def channels(self) -> Dict[str, ChannelInfo]:
        with self._lock:
            return dict(self._channels)

    # --- channels and data --------------------------------------------------------------------
    def add_channel(self, topic: str, type_name: str, qos_profiles: Any,
                    *, type_hash: str = "") -> int:
        """Register ``topic`` with type ``type_name`` (``pkg/msg/Type``); returns the channel id.

        ``qos_profiles`` are the publishers' offered profiles: a list of dicts / rclpy
        ``QoSProfile`` / ``TopicEndpointInfo`` (see :func:`qos_profiles_yaml`), or ready YAML
        text. The schema of each type is registered once. Adding a topic again with the same
        type returns its id; with another type it raises :class:`McapWriterError`. On a
        closed or failed writer the channel gets an id but nothing reaches the file.
        ``type_hash`` (``RIHS01_...``), if given, is stored as ``topic_type_hash``.
        """
        if not isinstance(topic, str) or not topic:
            raise McapWriterError(f"topic must be a non-empty str, got {topic!r}")
        type_name = full_name(type_name)
        qos_yaml = (qos_profiles if isinstance(qos_profiles, str)
                    else qos_profiles_yaml(qos_profiles))
        with self._lock:
            known = self._channels.get(topic)
            if known is not None:
                if known.type_name != type_name:
                    raise McapWriterError(
                        f"{topic} already recorded as {known.type_name}, not {type_name}")
                return known.id
            schema_data = None
            if type_name not in self._schema_ids:  # also validates the type name and msg_defs
                schema_data = schema_text(type_name, self._defs_dir).encode("utf-8")
            metadata = {"offered_qos_profiles": qos_yaml}
            if type_hash:
                metadata["topic_type_hash"] = type_hash
            channel_id = len(self._channels) + 1
            if not self.failed and not self._closed:
                try:
                    if schema_data is not None:
                        self._schema_ids[type_name] = self._mcap.register_schema(
                            name=type_name, encoding="ros2msg", data=schema_data)
                    channel_id = self._mcap.register_channel(
                        topic=topic, message_encoding="cdr",
                        schema_id=self._schema_ids[type_name], metadata=metadata)
                except _IO_ERRORS as exc:
                    self._fail(exc)
            info = ChannelInfo(channel_id, topic, type_name, qos_yaml)
            self._channels[topic] = info
            self._channels_by_id[channel_id] = info
            self._sequence[channel_id] = 0
            self._written.setdefault(topic, 0)
            return channel_id

    def write(self, channel: Union[int, str], cdr_bytes: Union[bytes, bytearray, memoryview],
              log_time_ns: int, publish_time_ns: Optional[int] = None) -> bool:
        """Append one serialized message; returns True if accepted, False if dropped.

        Args:
            channel (int or str):
                Channel id from :meth:`add_channel`, or its topic.
            cdr_bytes (bytes-like):
                CDR data including the 4-byte encapsulation header, as returned by
                ``rclpy.serialization.serialize_message`` or a ``raw=True`` subscription.
            log_time_ns (int):
                Receive time, nanoseconds (ROS clock; sim time under ``use_sim_time``).
            publish_time_ns (int):
                Publish time, nanoseconds; defaults to ``log_time_ns``.

        A message is dropped (and counted in :attr:`dropped`) when the writer is closed or
        failed; I/O errors are recorded, never raised (see the class docstring).
        """
        info = self._resolve(channel)
        if not isinstance(cdr_bytes, (bytes, bytearray, memoryview)):
            raise McapWriterError(f"cdr_bytes must be bytes-like, got {type(cdr_bytes).__name__}")
        log_time = self._check_time("log_time_ns", log_time_ns)
        publish_time = (log_time if publish_time_ns is None
                        else self._check_time("publish_time_ns", publish_time_ns))
        data = bytes(cdr_bytes)
        with self._lock:
            if self._closed or self.failed:
                self._dropped += 1
                return False
            try:
                self._mcap.add_message(channel_id=info.id, log_time=log_time, data=data,
                                       publish_time=publish_time,
                                       sequence=self._sequence[info.id] & 0xFFFFFFFF)
            except _IO_ERRORS as exc:
                self._dropped += 1
                self._fail(exc)
                return False
            self._sequence[info.id] += 1
            self._written[info.topic] += 1
            self._unconfirmed[info.topic] = self._unconfirmed.get(info.topic, 0) + 1
            if self._flush_due(log_time):
                return self._flush_locked(log_time)
            return True

    def add_metadata(self, name: str, data: Mapping) -> bool:
        """Add an MCAP Metadata record ``name`` with ``data`` (str -> str); flushes.

        Use it for run information (vehicle, true parameters, gains, package version). Avoid
        the name ``rosbag2``, which ``ros2 bag`` parses. Returns False if the writer is closed
        or failed.
        """
        if not isinstance(name, str) or not name:
            raise McapWriterError(f"metadata name must be a non-empty str, got {name!r}")
        if not isinstance(data, Mapping) or not all(
                isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
            raise McapWriterError("metadata must map str to str")
        with self._lock:
            if self._closed or self.failed:
                return False
            try:
                self._mcap.add_metadata(name, dict(data))
            except _IO_ERRORS as exc:
                self._fail(exc)
                return False
            return self._flush_locked(None)

    def flush(self) -> bool:
        """Close the open chunk, flush and fsync. Returns False if closed or failed."""
        with self._lock:
            if self._closed or self.failed:
                return False
            return self._flush_locked(None)

    def close(self) -> Optional[Path]:
        """Finish the file (summary, indexes, footer), fsync, and rename ``.part`` to ``path``.

        Safe to call more than once. Returns the path that holds the data: ``path`` on
        success, the ``.part`` file if an I/O error happened (run :func:`recover` on it),
        None for a caller's stream.
        """
        with self._lock:
            if self._closed:
                return self._result_path
            self._closed = True
            if not self.failed:
                try:
                    self._mcap.finish()
                    self._stream.flush()
                    self._sync()
                    self._unconfirmed.clear()
                except _IO_ERRORS as exc:
                    self._fail(exc)
            if self._owns_stream:
                try:
                    self._stream.close()
                except _IO_ERRORS as exc:
                    if not self.failed:
                        self._fail(exc)
                if self.failed:
                    self._result_path = self._part_path
                else:
                    try:
                        self._rename_part()
                        self._sync_dir(self._path.parent)
                        self._result_path = self._path
                    except OSError as exc:
                        self._fail(exc)
                        self._result_path = self._part_path
            return self._result_path

    def _rename_part(self) -> None:
        """``<path>.part`` -> ``path``; without ``overwrite`` never replacing an existing ``path``
        (a hard link fails with EEXIST atomically; filesystems without links fall back to a
        checked rename).
        """
        if self._overwrite:
            os.replace(self._part_path, self._path)
            return
        try:
            os.link(self._part_path, self._path)
        except FileExistsError:
            raise
        except OSError as err:  # no hard links here (EPERM, ENOTSUP, EXDEV, ...)
            if self._path.exists():
                raise FileExistsError(errno.EEXIST, "refusing to overwrite", str(self._path)) from err
            os.replace(self._part_path, self._path)
            return
        os.unlink(self._part_path)

    def __enter__(self) -> 'Ros2McapWriter':
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # --- internals ----------------------------------------------------------------------------
    def _resolve(self, channel: Union[int, str]) -> ChannelInfo:
        with self._lock:
            info = (self._channels.get(channel) if isinstance(channel, str)
                    else self._channels_by_id.get(channel))
        if info is None:
            raise McapWriterError(f"unknown channel {channel!r}; call add_channel() first")
        return info

    @staticmethod
    def _check_time(what: str, value: Any) -> int:
        try:
            t = operator.index(value)
        except TypeError:
            raise McapWriterError(f"{what} must be an int of nanoseconds, got {value!r}") from None
        if not 0 <= t <= _UINT64_MAX:
            raise McapWriterError(f"{what} = {t} is outside uint64")
        return t

    def _flush_due(self, log_time: int) -> bool:
        if self._flush_period_ns is None:
            return False
        if self._last_flush_log_ns is None:
            self._last_flush_log_ns = log_time  # the first message starts the log-time clock
        log_elapsed = log_time - self._last_flush_log_ns
        wall_elapsed = time.monotonic() - self._last_flush_wall
        # A backward jump of log time (sim restarted) also flushes, and restarts the clock.
        return ((self._flush_on_log_time and (log_elapsed >= self._flush_period_ns or log_elapsed < 0))
                or wall_elapsed >= self._flush_period_s)

    def _flush_locked(self, log_time: Optional[int]) -> bool:
        try:
            self._mcap.flush()
            self._sync()
        except _IO_ERRORS as exc:
            self._fail(exc)
            return False
        self._unconfirmed.clear()
        self._last_flush_wall = time.monotonic()
        if log_time is not None:
            self._last_flush_log_ns = log_time
        return True

    def _sync(self) -> None:
        if self._fsync and self._fd is not None:
            os.fsync(self._fd)

    @staticmethod
    def _sync_dir(directory: Path) -> None:
        """Fsync a directory so a rename survives power loss (best effort, POSIX only)."""
        try:
            fd = os.open(directory, os.O_RDONLY)
        except OSError:
            return
        try:
            os.fsync(fd)
        except OSError:
            pass
        finally:
            os.close(fd)

    def _fail(self, exc: BaseException) -> None:
        """Latch the first I/O error; messages not yet confirmed on disk count as dropped."""
        if self._error is None:
            self._error = exc
            where = self._part_path if self._part_path is not None else "stream"
            _log.error("MCAP recording to %s failed, dropping further messages: %r", where, exc)
        for topic, n in self._unconfirmed.items():
            self._written[topic] -= n
            self._dropped += n
        self._unconfirmed.clear()
