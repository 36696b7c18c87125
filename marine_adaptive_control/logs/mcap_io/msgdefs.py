r"""``.msg`` definitions and the ``ros2msg`` schema text rosbag2 writes into MCAP files.

The package keeps verbatim copies of the ROS 2 Jazzy ``.msg`` files of every type it publishes
(and of their dependencies) in ``msg_defs/<pkg>/msg/<Type>.msg``, so a recording carries complete
message definitions without needing a ROS install at recording or reading time (rclpy message
classes carry no definition text).

Schema text layout (rosbag2 Jazzy, ``LocalMessageDefinitionSource::get_full_text``)::

    <root .msg text, verbatim>
    \n================================================================================\n
    MSG: pkg/Type\n
    <that dependency's .msg text, verbatim>
    ... one block per dependency, depth first, each type once

The dependencies of one definition are visited in sorted (byte-wise) order, as rosbag2 keeps
them in a ``std::set``; the ``MSG:`` names are ``pkg/Type`` with no ``/msg/`` (Foxglove rejects
``MSG: std_msgs/msg/Header``).
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import Dict, List, Optional, Tuple, Union

from ...runs.package_data import data_dir
from .errors import MsgDefinitionError, MsgDefinitionNotFoundError

PathLike = Union[str, "os.PathLike[str]"]

#: Every message type the package publishes, as ``pkg/msg/Type``.
PUBLISHED_TYPES: Tuple[str, ...] = (
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/AccelStamped",
    "sensor_msgs/msg/JointState",
    "sensor_msgs/msg/Imu",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/TwistStamped",
    "geometry_msgs/msg/WrenchStamped",
    "std_msgs/msg/Float64MultiArray",
    "std_msgs/msg/Float64",
    "rosgraph_msgs/msg/Clock",
    "diagnostic_msgs/msg/DiagnosticArray",
)

#: Field types that are not messages (rosidl primitive types).
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})

#: Line of exactly 80 '=' that separates definitions in ``ros2msg`` schema text.
SEPARATOR = "=" * 80

#: Same bound as rosbag2 (ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH).
MAX_DEPTH = 50

PACKAGE_NAME = "marine_adaptive_control"
#: ``msg_defs/`` of the source tree: <repo>/marine_adaptive_control/logs/mcap_io/msgdefs.py -> <repo>.
SOURCE_DEFS_DIR = Path(__file__).resolve().parents[3] / "msg_defs"

_NAME = r"[A-Za-z][A-Za-z0-9_]*"
# A field type token: base type (Type, pkg/Type or pkg/msg/Type), an optional string bound
# (string<=10) and an optional array suffix ([], [N], [<=N]).
_TYPE_TOKEN = re.compile(
    rf"^(?P<base>{_NAME}(?:/{_NAME}){{0,2}})"
    r"(?:<=(?P<string_bound>[0-9]+))?"
    r"(?:\[(?P<array>(?:<=)?[0-9]*)\])?$"
)
_FIELD_NAME = re.compile(rf"^(?P<name>{_NAME})(?P<rest>.*)$", re.DOTALL)
_RESOURCE = re.compile(rf"^({_NAME})/(?:msg/)?({_NAME})$")


def split_type_name(type_name: str) -> Tuple[str, str]:
    """``'nav_msgs/msg/Odometry'`` or ``'nav_msgs/Odometry'`` -> ``('nav_msgs', 'Odometry')``."""
    match = _RESOURCE.match(type_name)
    if match is None:
        raise MsgDefinitionError(
            f"type name {type_name!r} is not of the form pkg/msg/Type or pkg/Type")
    return match.group(1), match.group(2)


def short_name(type_name: str) -> str:
    """The ``pkg/Type`` form used on ``MSG:`` lines (no ``/msg/``)."""
    pkg, name = split_type_name(type_name)
    return f"{pkg}/{name}"


def full_name(type_name: str) -> str:
    """The ``pkg/msg/Type`` form used as MCAP schema name and ROS topic type."""
    pkg, name = split_type_name(type_name)
    return f"{pkg}/msg/{name}"


def default_defs_dir() -> Path:
    """The package's ``msg_defs`` directory.

    ``<share of marine_adaptive_control>/msg_defs`` when the package is installed and found
    through the ament index (``AMENT_PREFIX_PATH``), else the copy shipped inside a pip-installed
    package, else ``msg_defs/`` of the source tree next to the package directory
    (:func:`marine_adaptive_control.runs.package_data.data_dir`).
    """
    return data_dir("msg_defs")


def msg_file(type_name: str, defs_dir: Optional[PathLike] = None) -> Path:
    """Path of ``<defs_dir>/<pkg>/msg/<Type>.msg`` (it may not exist)."""
    pkg, name = split_type_name(type_name)
    root = Path(defs_dir) if defs_dir is not None else default_defs_dir()
    return root / pkg / "msg" / f"{name}.msg"


def read_msg_text(type_name: str, defs_dir: Optional[PathLike] = None) -> str:
    """The ``.msg`` text of ``type_name``, verbatim (no newline translation)."""
    path = msg_file(type_name, defs_dir)
    try:
        with open(path, encoding="utf-8", newline="") as f:
            return f.read()
    except FileNotFoundError:
        raise MsgDefinitionNotFoundError(
            f"no definition for {type_name}: {path} does not exist") from None
    except UnicodeDecodeError as exc:
        raise MsgDefinitionError(f"{path} is not UTF-8: {exc}") from None


def parse_msg_dependencies(text: str, package: str) -> Tuple[str, ...]:
    """The message types a ``.msg`` text refers to, as sorted, unique ``pkg/Type`` names.

    ``package`` is the package the text belongs to: a type without a package means a type of
    the same package, except ``Header``, which means ``std_msgs/Header``. Comments, blank lines,
    constants (``int32 X=1``, primitive types only), default values, array suffixes (``[]``,
    ``[N]``, ``[<=N]``) and string bounds (``string<=N``) are understood.

    Raises :class:`MsgDefinitionError` for a line that is not ``<type> <name> ...``.
    """
    deps = set()
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split(None, 1)
        type_match = _TYPE_TOKEN.match(parts[0])
        name_match = _FIELD_NAME.match(parts[1]) if len(parts) == 2 else None
        if type_match is None or name_match is None:
            raise MsgDefinitionError(
                f'{package}: line {lineno} is not "<type> <name>": {raw!r}')
        base = type_match.group("base")
        is_constant = name_match.group("rest").lstrip().startswith("=")
        if type_match.group("string_bound") is not None and base not in ("string", "wstring"):
            raise MsgDefinitionError(f"{package}: line {lineno}: only strings take a <= bound")
        if base in PRIMITIVE_TYPES:
            continue
        if is_constant:
            raise MsgDefinitionError(
                f"{package}: line {lineno}: constant of non-primitive type {base!r}")
        if base == "Header":
            deps.add("std_msgs/Header")
        elif "/" not in base:
            deps.add(f"{package}/{base}")
        else:
            deps.add(short_name(base))
    return tuple(sorted(deps))


def _load_all(type_name: str, defs_dir: Optional[PathLike]) -> List[Tuple[str, str]]:
    """Depth-first list of ``(pkg/Type, text)``: the root first, then each dependency once."""
    root = short_name(type_name)
    order: List[Tuple[str, str]] = []
    seen = {root}
    cache: Dict[str, str] = {}

    def text_of(name: str) -> str:
        if name not in cache:
            cache[name] = read_msg_text(name, defs_dir)
        return cache[name]

    def visit(name: str, stack: Tuple[str, ...]) -> None:
        if len(stack) > MAX_DEPTH:
            raise MsgDefinitionError(f"reached max depth {MAX_DEPTH} resolving {type_name}")
        text = text_of(name)
        order.append((name, text))
        for dep in parse_msg_dependencies(text, name.split("/")[0]):
            if dep in stack or dep == root:
                raise MsgDefinitionError(f'cyclic definition: {" -> ".join(stack + (dep,))}')
            if dep not in seen:
                seen.add(dep)
                visit(dep, stack + (dep,))

    visit(root, (root,))
    return order


def dependency_closure(type_name: str, defs_dir: Optional[PathLike] = None) -> Tuple[str, ...]:
    """``type_name`` (as ``pkg/Type``) and every type it needs, in schema-text order."""
    return tuple(name for name, _ in _load_all(type_name, defs_dir))


def schema_text(type_name: str, defs_dir: Optional[PathLike] = None) -> str:
    r"""The ``ros2msg`` schema data of ``type_name`` exactly as rosbag2 Jazzy writes it.

    Args:
        type_name (str):
            ``'nav_msgs/msg/Odometry'`` (or ``'nav_msgs/Odometry'``).
        defs_dir (path, optional):
            Root of a ``<pkg>/msg/<Type>.msg`` tree; default :func:`default_defs_dir`.

    Returns:
        str:
            Root text verbatim, then per dependency ``"\n" + "="*80 + "\nMSG: pkg/Type\n" + text``.
            Encode as UTF-8 for the MCAP Schema record.
    """
    blocks = _load_all(type_name, defs_dir)
    pieces = [blocks[0][1]]
    for name, text in blocks[1:]:
        pieces.append(f"\n{SEPARATOR}\nMSG: {name}\n{text}")
    return "".join(pieces)


def find_installed_msg(type_name: str) -> Optional[Path]:
    """The ``.msg`` file of ``type_name`` in the ROS install in use, or ``None``.

    Looks in ``<share of pkg>/msg`` via the ament index, then in ``<sys.prefix>/share/<pkg>/msg``
    (where the PyPI Jazzy wheels put them in a venv without ``AMENT_PREFIX_PATH``).
    """
    pkg, name = split_type_name(type_name)
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory(pkg)))
    except (ImportError, LookupError, OSError, ValueError):
        pass
    candidates.append(Path(sys.prefix) / "share" / pkg)
    for share in candidates:
        path = share / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    return None


def copy_installed_defs(dest_dir: PathLike, types=PUBLISHED_TYPES) -> List[Path]:
    """Copy the installed ``.msg`` files of ``types`` and all their dependencies, byte for byte,
    into ``dest_dir/<pkg>/msg/`` (maintenance helper that made ``msg_defs/``). Returns the paths.
    """
    written: List[Path] = []
    pending = [short_name(t) for t in types]
    done = set()
    while pending:
        name = pending.pop()
        if name in done:
            continue
        done.add(name)
        src = find_installed_msg(name)
        if src is None:
            raise MsgDefinitionNotFoundError(f"{name} is not installed (ament index, sys.prefix)")
        data = src.read_bytes()
        dst = msg_file(name, dest_dir)
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_bytes(data)
        written.append(dst)
        pending.extend(parse_msg_dependencies(data.decode("utf-8"), name.split("/")[0]))
    return sorted(written)
