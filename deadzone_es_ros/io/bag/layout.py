"""What a bag directory looks like: file naming, metadata record names, the YAML dialect.

A bag is a directory ``<name>/`` holding ``metadata.yaml`` (``rosbag2_bagfile_information``,
version 9) and one MCAP file ``<name>_0.mcap``, as ``ros2 bag record -s mcap`` lays it out.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from ...core.topology import TOPICS

#: topic -> type of every graph topic, derived from the topology table (the recorder's
#: default topic list; kept here for the modules that import it from ``io.bag``).
GRAPH_TOPICS: dict[str, str] = {topic.name: topic.type for topic in TOPICS}

#: MCAP metadata record holding the run's configuration (written by the recorder / tests).
RUN_METADATA_NAME = "deadzone_es_ros.run"
#: MCAP metadata record holding the recorder's reception report (per-topic counts, wall times).
RECORDING_METADATA_NAME = "deadzone_es_ros.recording"
#: MCAP metadata record rosbag2_storage_mcap writes: ``serialized_metadata`` = metadata.yaml.
ROSBAG2_METADATA_NAME = "rosbag2"
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"


def mcap_file_name(bag_dir: Path) -> str:
    """The MCAP file of bag directory ``bag_dir``: ``<name>_0.mcap``."""
    return f"{Path(bag_dir).name}_0.mcap"


class _PlainDumper(getattr(yaml, "CSafeDumper", yaml.SafeDumper)):
    """YAML without anchors/aliases (rosbag2's yaml-cpp output has none); libyaml's emitter where
    PyYAML has it (the same text, ~10x faster: a bag's metadata is written when the recorder stops)."""

    def ignore_aliases(self, data):
        return True


def dump_yaml(document: Any) -> str:
    """Block-style YAML, keys in insertion order, no aliases."""
    return yaml.dump(document, Dumper=_PlainDumper, sort_keys=False, default_flow_style=False)


__all__ = ["GRAPH_TOPICS", "RUN_METADATA_NAME", "RECORDING_METADATA_NAME", "ROSBAG2_METADATA_NAME",
           "METADATA_VERSION", "ROS_DISTRO", "mcap_file_name", "dump_yaml"]
