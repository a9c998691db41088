"""QoS profiles in the YAML that rosbag2 (Jazzy, metadata version 9) writes and reads:
policies by name, durations as {sec, nsec} (rosbag2_storage/src/rosbag2_storage/qos.cpp)."""
from __future__ import annotations

import yaml
from rclpy.duration import Duration
from rclpy.qos import QoSProfile

_INFINITE = {"sec": 9223372036, "nsec": 854775807}


def _duration(d: Duration) -> dict[str, int]:
    ns = d.nanoseconds
    if ns == 0:
        return {"sec": 0, "nsec": 0}  # unspecified
    if ns >= 9223372036854775807:
        return dict(_INFINITE)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_dict(qos: QoSProfile) -> dict[str, object]:
    """One profile as rosbag2's version-9 YAML node (keys in its order)."""
    return {
        "history": qos.history.name.lower(),
        "depth": qos.depth,
        "reliability": qos.reliability.name.lower(),
        "durability": qos.durability.name.lower(),
        "deadline": _duration(qos.deadline),
        "lifespan": _duration(qos.lifespan),
        "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": _duration(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": qos.avoid_ros_namespace_conventions,
    }


def qos_list(profiles: list[QoSProfile]) -> list[dict[str, object]]:
    """metadata.yaml's offered_qos_profiles: a YAML list in version 9."""
    return [qos_dict(q) for q in profiles]


def qos_yaml(profiles: list[dict[str, object]]) -> str:
    """The MCAP channel's offered_qos_profiles: the version-9 list, as a YAML string."""
    return yaml.safe_dump(profiles, sort_keys=False)
