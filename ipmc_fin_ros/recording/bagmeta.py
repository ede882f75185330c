"""rosbag2 metadata: offered QoS profiles and the bag information YAML (format version 9)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import yaml

from ipmc_fin_ros import yamlio

BAG_VERSION = 9
# rmw's RMW_DURATION_INFINITE, as rosbag2 writes it
INFINITE_NS = 9223372036 * 1_000_000_000 + 854775807


@dataclass(frozen=True)
class QosSpec:
    """A publisher's offered QoS profile, in rosbag2's vocabulary.

    Attributes
    ----------
    history : str
        ``keep_last``, ``keep_all``, ``system_default`` or ``unknown``.
    depth : int
        History depth [messages].
    reliability : str
        ``reliable``, ``best_effort``, ``system_default`` or ``unknown``.
    durability : str
        ``volatile``, ``transient_local``, ``system_default`` or ``unknown``.
    deadline_ns, lifespan_ns, liveliness_lease_duration_ns : int
        Durations [ns]; 0 means unspecified (rosbag2 writes what rmw reports).
    liveliness : str
        ``automatic``, ``manual_by_topic``, ``system_default`` or ``unknown``.
    avoid_ros_namespace_conventions : bool
        As offered.
    """

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False

    def to_dict(self) -> dict[str, Any]:
        """Return the profile as rosbag2 (version 9) serialises it."""

        def dur(ns: int) -> dict[str, int]:
            return {"sec": int(ns // 1_000_000_000), "nsec": int(ns % 1_000_000_000)}

        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": dur(self.deadline_ns),
            "lifespan": dur(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": dur(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }


def dump_qos_profiles(profiles: list[QosSpec]) -> str:
    """Serialise offered QoS profiles to the YAML string stored in MCAP channel metadata.

    Parameters
    ----------
    profiles : list of QosSpec
        One entry per publisher of the topic.

    Returns
    -------
    str
        YAML sequence of mappings (``""`` when no publisher was known, as rosbag2 does).
    """
    if not profiles:
        return ""
    return str(yaml.safe_dump([p.to_dict() for p in profiles], sort_keys=False)).rstrip("\n")


@dataclass
class TopicInfo:
    """What the bag metadata holds about one topic."""

    name: str
    type: str
    qos_yaml: str
    type_hash: str
    message_count: int = 0


def _qos_list(qos_yaml: str) -> list[Any]:
    return list(yamlio.safe_load(qos_yaml) or []) if qos_yaml else []


def bag_metadata(
    topics: list[TopicInfo],
    start_ns: int,
    end_ns: int,
    relative_file: str,
    ros_distro: str = "kilted",
    custom_data: dict[str, str] | None = None,
) -> dict[str, Any]:
    """Build the ``rosbag2_bagfile_information`` mapping (version 9).

    Parameters
    ----------
    topics : list of TopicInfo
        Recorded topics with their message counts.
    start_ns, end_ns : int
        First and last receive timestamps [ns since epoch].
    relative_file : str
        File name of the MCAP storage file relative to the bag directory.
    ros_distro : str
        Distribution name written into the metadata.
    custom_data : dict, optional
        Free key/value pairs (e.g. ``lost_messages``).

    Returns
    -------
    dict
        Mapping ready for YAML dumping.
    """
    count = sum(t.message_count for t in topics)
    duration = max(0, end_ns - start_ns) if count else 0
    start = start_ns if count else 0
    return {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration)},
        "starting_time": {"nanoseconds_since_epoch": int(start)},
        "message_count": int(count),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": _qos_list(t.qos_yaml),
                    "type_description_hash": t.type_hash,
                },
                "message_count": int(t.message_count),
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [relative_file],
        "files": [
            {
                "path": relative_file,
                "starting_time": {"nanoseconds_since_epoch": int(start)},
                "duration": {"nanoseconds": int(duration)},
                "message_count": int(count),
            }
        ],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ros_distro,
    }


def dump_bag_metadata(info: dict[str, Any]) -> str:
    """Return the ``metadata.yaml`` text of a bag directory."""
    return str(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))


def dump_serialized_metadata(info: dict[str, Any]) -> str:
    """Return the text stored under ``serialized_metadata`` in the MCAP ``rosbag2`` record."""
    return str(yaml.safe_dump(info, sort_keys=False)).rstrip("\n")
