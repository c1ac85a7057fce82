"""QoS profiles in the rosbag2 (metadata v9) form: channel ``offered_qos_profiles`` and the
``offered_qos_profiles`` of ``metadata.yaml``.

The graph's own QoS comes from the topology table (:class:`core.topology.QosSpec`);
:func:`spec_profile` turns one into the v9 dict. :func:`qos_profile` builds a dict from
explicit policies (the recorder uses it for what a publisher offers on discovery).
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

import yaml

from ...core import topology
from ...core.topology import QosSpec
from .layout import dump_yaml

#: rmw's RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}
_INFINITE_NS = INFINITE_DURATION["sec"] * 1_000_000_000 + INFINITE_DURATION["nsec"]

#: metadata v8 stored policies as integer enums (rmw_qos_*_policy_e); v9 names them.
_V8_NAMES = {
    "history": {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"},
    "reliability": {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"},
    "durability": {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"},
    "liveliness": {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"},
}


def duration_dict(nanoseconds: int | None) -> dict:
    """{sec, nsec} of a duration; None or ≥ infinity map to RMW_DURATION_INFINITE."""
    if nanoseconds is None or nanoseconds >= _INFINITE_NS:
        return dict(INFINITE_DURATION)
    return {"sec": int(nanoseconds // 1_000_000_000), "nsec": int(nanoseconds % 1_000_000_000)}


def qos_profile(reliability: str = "reliable", durability: str = "volatile", history: str = "keep_last",
                depth: int = 100, deadline_ns: int | None = None, lifespan_ns: int | None = None,
                liveliness: str = "automatic", liveliness_lease_ns: int | None = None,
                avoid_ros_namespace_conventions: bool = False) -> dict:
    """One QoS profile as rosbag2 (metadata v9) serialises it."""
    return {
        "history": history, "depth": int(depth), "reliability": reliability, "durability": durability,
        "deadline": duration_dict(deadline_ns), "lifespan": duration_dict(lifespan_ns),
        "liveliness": liveliness, "liveliness_lease_duration": duration_dict(liveliness_lease_ns),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def spec_profile(spec: QosSpec) -> dict:
    """The v9 dict of a topology QoS description (other policies: rmw defaults)."""
    return qos_profile(reliability=spec.reliability, durability=spec.durability, history=spec.history,
                       depth=spec.depth)


def topic_profiles(topic: str) -> list[dict]:
    """``offered_qos_profiles`` of a graph topic as its publisher offers it (topology table);
    a topic outside the table gets the data-topic QoS."""
    entry = topology.BY_NAME.get(topic)
    return [spec_profile(entry.qos if entry is not None else topology.DATA_QOS)]


#: The graph's data-topic QoS (topology ``DATA_QOS``) as a v9 dict.
DATA_QOS = spec_profile(topology.DATA_QOS)


def dump_qos_profiles(profiles: Iterable[Mapping]) -> str:
    """The YAML text of a QoS list (channel metadata ``offered_qos_profiles``)."""
    return dump_yaml([dict(p) for p in profiles])


def parse_qos_profiles(value: Any) -> list[dict]:
    """QoS list from metadata (v9 list or YAML string; v8 integer enums are named)."""
    if not value:
        return []
    if isinstance(value, (str, bytes)):
        value = yaml.safe_load(value) or []
    profiles = []
    for item in value:
        profile = dict(item)
        for key, names in _V8_NAMES.items():
            if isinstance(profile.get(key), int):
                profile[key] = names.get(profile[key], "unknown")
        profiles.append(profile)
    return profiles


__all__ = ["INFINITE_DURATION", "DATA_QOS", "duration_dict", "qos_profile", "spec_profile", "topic_profiles",
           "dump_qos_profiles", "parse_qos_profiles"]
