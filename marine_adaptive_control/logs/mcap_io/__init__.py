"""MCAP recording and reading for ROS 2 Jazzy, without rosbag2 (and without rclpy).

Files written here are what ``ros2 bag info/play`` (Jazzy) and Foxglove expect: profile ``ros2``,
``ros2msg`` schemas named ``pkg/msg/Type`` holding the complete definition (built from the
package's ``msg_defs/``), ``cdr`` channels with rosbag2's ``offered_qos_profiles`` metadata,
nanosecond log/publish times, and a full summary. Recording is crash-tolerant: data goes to
``<name>.part``, is flushed and fsynced periodically, and :func:`recover` repairs what a kill
leaves behind.

=============================  =================================================================
:func:`schema_text`            ``ros2msg`` schema text of a type, as rosbag2 writes it
:func:`qos_profiles_yaml`      ``offered_qos_profiles`` YAML from dicts or rclpy QoSProfiles
:class:`Ros2McapWriter`        the recorder's file writer (thread-safe, never raises on I/O)
:func:`recover`                repair a truncated/damaged file -> :class:`RecoverReport`
:func:`read_messages`          ``(topic, type, log_ns, publish_ns, cdr)`` in log-time order
:func:`read_summary`           channels, QoS, counts and metadata -> :class:`McapSummary`
:func:`decode`                 CDR bytes -> message object (mcap_ros2, independent of rclpy)
=============================  =================================================================

Only :mod:`mcap` is needed at import time; ``mcap_ros2`` is imported by :func:`decode`, PyYAML
by :meth:`ChannelSummary.qos_profiles`, and ``ament_index_python`` (if present) to find the
installed ``msg_defs``. rclpy is never imported. Command line:
``python -m marine_adaptive_control.logs.mcap_io {info,recover,refresh-msg-defs} ...``.
"""

from .errors import (
    McapDecodeError,
    McapIoError,
    McapLimitError,
    McapReadError,
    McapRecoverError,
    McapWriterError,
    MsgDefinitionError,
    MsgDefinitionNotFoundError,
    QosProfileError,
)
from .msgdefs import (
    PUBLISHED_TYPES,
    default_defs_dir,
    dependency_closure,
    parse_msg_dependencies,
    schema_text,
)
from .qos import normalize_profile, qos_profiles_yaml
from .reader import (
    TOOL_MEMORY_LIMIT_BYTES,
    ChannelSummary,
    McapSummary,
    decode,
    decoder_for,
    read_messages,
    read_summary,
    to_dict,
)
from .recover import RECOVERY_METADATA_NAME, RecoverReport, recover
from .report import ChunkDamage, ReadReport
from .writer import ChannelInfo, Ros2McapWriter

__all__ = [
    "PUBLISHED_TYPES", "RECOVERY_METADATA_NAME", "TOOL_MEMORY_LIMIT_BYTES",
    "ChannelInfo", "ChannelSummary", "ChunkDamage", "McapSummary", "ReadReport", "RecoverReport",
    "Ros2McapWriter",
    "decode", "decoder_for", "default_defs_dir", "dependency_closure", "normalize_profile",
    "parse_msg_dependencies", "qos_profiles_yaml", "read_messages", "read_summary", "recover",
    "schema_text", "to_dict",
    "McapDecodeError", "McapIoError", "McapLimitError", "McapReadError", "McapRecoverError", "McapWriterError",
    "MsgDefinitionError", "MsgDefinitionNotFoundError", "QosProfileError",
]
