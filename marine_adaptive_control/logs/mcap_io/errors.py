"""Exception hierarchy of :mod:`marine_adaptive_control.logs.mcap_io`.

Every error raised on purpose is a subclass of :class:`McapIoError` and, where one fits, of the
matching built-in, so callers may catch either::

    McapIoError
    ├── MsgDefinitionError (ValueError)         a .msg text cannot be parsed, or a cycle
    │   └── MsgDefinitionNotFoundError (LookupError)   no .msg file for a type
    ├── QosProfileError (ValueError)            a QoS profile cannot be expressed in rosbag2 YAML
    ├── McapWriterError (ValueError)            Ros2McapWriter misuse (unknown topic, type clash)
    ├── McapReadError                           a file cannot be read in strict mode
    │   ├── McapRecoverError                    nothing at all is readable (no MCAP magic)
    │   └── McapLimitError                      the messages would exceed the memory allowed
    └── McapDecodeError (ValueError)            CDR bytes do not decode with the schema

I/O failures while *recording* are deliberately not raised: see :class:`Ros2McapWriter`.
"""


class McapIoError(Exception):
    """Base class of every error raised on purpose by :mod:`marine_adaptive_control.logs.mcap_io`."""


class MsgDefinitionError(McapIoError, ValueError):
    """A ``.msg`` definition cannot be parsed, or its dependencies form a cycle."""


class MsgDefinitionNotFoundError(MsgDefinitionError, LookupError):
    """No ``.msg`` file for a type in the definitions directory."""


class QosProfileError(McapIoError, ValueError):
    """A QoS profile has an unknown key or a value rosbag2's YAML form cannot express."""


class McapWriterError(McapIoError, ValueError):
    """:class:`Ros2McapWriter` was used wrongly (unknown channel, a topic re-added with another
    type, bad arguments). Never raised for I/O failures during recording.
    """


class McapReadError(McapIoError):
    """A file cannot be read in strict (non-tolerant) mode: not MCAP, no summary, damaged."""


class McapRecoverError(McapReadError):
    """Nothing at all is readable (missing or empty file, no MCAP magic): raised by
    :func:`recover` and by tolerant reads, which otherwise report damage instead of raising.
    """


class McapLimitError(McapReadError):
    """Reading into memory would hold more message bytes than the caller allowed (``max_bytes``
    of :func:`read_messages`): the log is too large for an in-memory tool (or a decompression
    bomb made of many chunks under the per-chunk limit).
    """


class McapDecodeError(McapIoError, ValueError):
    """CDR bytes cannot be decoded with the ``ros2msg`` schema of their type."""
