"""What a tolerant read or a recovery found: :class:`ReadReport` and :class:`ChunkDamage`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional


@dataclass
class ChunkDamage:
    """A chunk whose contents were not all intact.

    ``offset`` is the chunk record's byte offset; ``messages_salvaged`` the messages kept from
    it (unverified); ``messages_expected`` the count its message index records list, when those
    were intact (None if unknown). ``refused``: the chunk declared more uncompressed bytes than
    the reader's limit and was not decompressed at all (a decompression bomb, or a damaged size).
    """

    offset: int
    problem: str
    messages_salvaged: int = 0
    messages_expected: Optional[int] = None
    refused: bool = False

    @property
    def messages_lost(self) -> Optional[int]:
        if self.messages_expected is None:
            return None
        return max(self.messages_expected - self.messages_salvaged, 0)


@dataclass
class ReadReport:
    """What a tolerant read (or :func:`recover`) found in a file.

    Byte offsets and sizes are in bytes; times in nanoseconds.
    """

    path: str = ""
    file_size: int = 0
    profile: Optional[str] = None
    library: Optional[str] = None
    #: The footer was reached and no problem was found.
    complete: bool = False
    #: Byte offset where the scan stopped before the footer (None: it reached the footer).
    stopped_at: Optional[int] = None
    #: Why the scan ended.
    reason: str = ""
    #: Offset just past the last record read intact.
    bytes_ok: int = 0
    #: Data section fully present (DataEnd record reached).
    data_section_complete: bool = False
    messages_per_topic: Dict[str, int] = field(default_factory=dict)
    schemas: int = 0
    channels: int = 0
    metadata: int = 0
    attachments: int = 0
    #: Messages kept from chunks whose CRC could not be checked or failed.
    unverified_messages: int = 0
    #: Messages dropped because their channel (or its schema) was never found.
    orphan_messages: int = 0
    #: Message count from the Statistics record, when the summary was intact.
    expected_messages: Optional[int] = None
    damaged_chunks: List[ChunkDamage] = field(default_factory=list)
    #: Every problem found, human-readable, in file order.
    problems: List[str] = field(default_factory=list)
    log_time_start: Optional[int] = None
    log_time_end: Optional[int] = None

    @property
    def messages_total(self) -> int:
        return sum(self.messages_per_topic.values())

    @property
    def chunks_refused(self) -> int:
        """Chunks not decompressed because they declared more than the size limit."""
        return sum(1 for d in self.damaged_chunks if d.refused)

    @property
    def bytes_unread(self) -> int:
        """Bytes after the point where the scan stopped (the tail lost to a cut or damage)."""
        return self.file_size - self.bytes_ok if self.stopped_at is not None else 0

    @property
    def messages_known_lost(self) -> Optional[int]:
        """Messages known to be lost (from Statistics or chunk message indexes); None when the
        file holds no count to compare with, as after a crash (then see ``bytes_unread``).
        """
        if self.expected_messages is not None:
            return max(self.expected_messages - self.messages_total, 0)
        lost = [d.messages_lost for d in self.damaged_chunks]
        if lost and all(n is not None for n in lost):
            return sum(lost)
        return None

    def describe(self) -> str:
        """A few lines for logs and the command line."""
        lines = [f'{self.path}: {self.file_size} bytes, '
                 f'{"complete" if self.complete else "INCOMPLETE"}: {self.reason}']
        for topic, n in sorted(self.messages_per_topic.items()):
            lines.append(f"  {topic}: {n} messages")
        lines.append(f"  {self.messages_total} messages, {self.schemas} schemas, "
                     f"{self.channels} channels, {self.metadata} metadata, "
                     f"{self.unverified_messages} unverified, {self.orphan_messages} orphaned")
        if self.chunks_refused:
            lines.append(f"  {self.chunks_refused} chunks refused (over the decompression limit)")
        if self.stopped_at is not None:
            lines.append(f"  stopped at byte {self.stopped_at}; {self.bytes_unread} bytes unread")
        lost = self.messages_known_lost
        if lost is not None:
            lines.append(f"  messages known lost: {lost}")
        lines.extend(f"  problem: {p}" for p in self.problems)
        return "\n".join(lines)
