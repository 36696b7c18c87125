"""The ``offered_qos_profiles`` channel metadata of rosbag2 Jazzy MCAP files.

rosbag2 Jazzy (``rosbag2_storage/qos.cpp``, version 9) stores, per topic, a YAML **list** with one
map per recorded publisher, every map holding all nine keys, the policies as strings::

    - history: keep_last
      depth: 10
      reliability: reliable
      durability: transient_local
      deadline:
        sec: 9223372036
        nsec: 854775807
      lifespan: {sec, nsec}
      liveliness: automatic
      liveliness_lease_duration: {sec, nsec}
      avoid_ros_namespace_conventions: false

A map instead of a list, or a missing key, makes ``ros2 bag`` throw. The text is produced here
by hand in yaml-cpp's block style (no PyYAML, so no ``&id001`` anchors and no key sorting).
rclpy is never imported: ``QoSProfile`` objects are read through their attributes.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Dict, Iterable, List, Tuple

from .errors import QosProfileError

#: rmw's "infinite" duration as rosbag2 writes it: RMW_DURATION_INFINITE = 2**63 - 1 ns.
INFINITE_SEC = 9223372036
INFINITE_NSEC = 854775807
INFINITE_NS = 2**63 - 1

#: The nine keys, in the order rosbag2 writes them.
QOS_KEYS = (
    "history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
    "liveliness_lease_duration", "avoid_ros_namespace_conventions",
)
_DURATION_KEYS = ("deadline", "lifespan", "liveliness_lease_duration")

# Policy names (rmw_qos_*_policy_to_str) by rmw enum value (the values of rclpy's enums).
_POLICY_NAMES: Dict[str, Dict[int, str]] = {
    "history": {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"},
    "reliability": {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown",
                    4: "best_available"},
    "durability": {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown",
                   4: "best_available"},
    "liveliness": {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown",
                   5: "best_available"},
}

#: What a default rclpy/rclcpp publisher reports through ``get_publishers_info_by_topic``:
#: used for keys a dict leaves out.
DEFAULT_PROFILE: Dict[str, Any] = {
    "history": "keep_last",
    "depth": 10,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": None,
    "lifespan": None,
    "liveliness": "automatic",
    "liveliness_lease_duration": None,
    "avoid_ros_namespace_conventions": False,
}


def _policy(key: str, value: Any) -> str:
    names = _POLICY_NAMES[key]
    if isinstance(value, str):
        name = value.strip().lower()
        if name in names.values():
            return name
        raise QosProfileError(f"{key}: unknown policy {value!r}; expected one of "
                              f"{sorted(names.values())}")
    if hasattr(value, "name") and isinstance(value.name, str):  # rclpy enum
        return _policy(key, value.name)
    if isinstance(value, int) and not isinstance(value, bool) and value in names:
        return names[value]
    raise QosProfileError(f"{key}: cannot interpret {value!r} as a policy")


def _duration(key: str, value: Any) -> Tuple[int, int]:
    """``(sec, nsec)`` of a duration given as None/'infinite', ``{sec, nsec}``, an rclpy
    ``Duration`` (``.nanoseconds``), or an int of nanoseconds.
    """
    if value is None or (isinstance(value, str) and value.strip().lower() == "infinite"):
        return INFINITE_SEC, INFINITE_NSEC
    if isinstance(value, Mapping):
        try:
            sec, nsec = int(value["sec"]), int(value["nsec"])
        except (KeyError, TypeError, ValueError):
            raise QosProfileError(f"{key}: expected {{sec, nsec}}, got {value!r}") from None
    else:
        ns = getattr(value, "nanoseconds", value)
        if isinstance(ns, bool) or not isinstance(ns, int):
            raise QosProfileError(f"{key}: expected a duration, got {value!r}")
        if ns >= INFINITE_NS:
            return INFINITE_SEC, INFINITE_NSEC
        sec, nsec = divmod(ns, 1_000_000_000)
    if sec < 0 or not 0 <= nsec < 1_000_000_000:
        raise QosProfileError(f"{key}: negative or malformed duration {value!r}")
    return sec, nsec


def normalize_profile(profile: Any) -> Dict[str, Any]:
    """One profile as the plain dict rosbag2 writes: the nine keys, policies as strings,
    durations as ``{'sec': int, 'nsec': int}``.

    ``profile`` is a mapping (missing keys take :data:`DEFAULT_PROFILE`; unknown keys raise
    :class:`QosProfileError`), an rclpy ``QoSProfile``, or anything with a ``qos_profile``
    attribute (an rclpy ``TopicEndpointInfo`` from ``get_publishers_info_by_topic``).
    """
    if not isinstance(profile, Mapping) and hasattr(profile, "qos_profile"):
        profile = profile.qos_profile
    if isinstance(profile, Mapping):
        unknown = set(profile) - set(QOS_KEYS)
        if unknown:
            raise QosProfileError(f"unknown QoS keys {sorted(unknown)}; known: {QOS_KEYS}")
        source = {**DEFAULT_PROFILE, **profile}
    elif all(hasattr(profile, k) for k in QOS_KEYS):
        source = {k: getattr(profile, k) for k in QOS_KEYS}
    else:
        raise QosProfileError(f"not a QoS profile: {profile!r}")
    out: Dict[str, Any] = {}
    for key in QOS_KEYS:
        value = source[key]
        if key in _POLICY_NAMES:
            out[key] = _policy(key, value)
        elif key in _DURATION_KEYS:
            sec, nsec = _duration(key, value)
            out[key] = {"sec": sec, "nsec": nsec}
        elif key == "depth":
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise QosProfileError(f"depth must be an int >= 0, got {value!r}")
            out[key] = value
        else:
            if not isinstance(value, bool):
                raise QosProfileError(f"{key} must be a bool, got {value!r}")
            out[key] = value
    return out


def qos_profiles_yaml(profiles: Any) -> str:
    """The ``offered_qos_profiles`` YAML text for a topic.

    Args:
        profiles (profile or iterable of profiles):
            One item per publisher; each a dict, an rclpy ``QoSProfile`` or ``TopicEndpointInfo``
            (see :func:`normalize_profile`). A single profile is treated as a list of one.

    Returns:
        str:
            A YAML block sequence (``[]`` for no publishers) with every key of every item.
    """
    if isinstance(profiles, (str, bytes)):
        raise QosProfileError("profiles must be dicts or QoSProfile objects, not text")
    if isinstance(profiles, Mapping) or not isinstance(profiles, Iterable):
        profiles = [profiles]
    items = [normalize_profile(p) for p in profiles]
    if not items:
        return "[]"
    lines: List[str] = []
    for item in items:
        for i, key in enumerate(QOS_KEYS):
            lead = "- " if i == 0 else "  "
            value = item[key]
            if isinstance(value, dict):
                lines.append(f"{lead}{key}:")
                lines.append(f'    sec: {value["sec"]}')
                lines.append(f'    nsec: {value["nsec"]}')
            elif isinstance(value, bool):
                lines.append(f'{lead}{key}: {"true" if value else "false"}')
            else:
                lines.append(f"{lead}{key}: {value}")
    return "\n".join(lines)
