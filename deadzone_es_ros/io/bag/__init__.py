"""rosbag2 (Jazzy, metadata version 9) bags in MCAP storage, written and read without ROS.

The package by responsibility:

* :mod:`.layout` — bag directory layout, metadata record names, YAML dialect;
* :mod:`.qos` — QoS profiles in the rosbag2 v9 dict form (from ``core.topology.QosSpec``);
* :mod:`.schemas` — ``ros2msg`` schema text and RIHS01 type hashes (rosbags' Jazzy typestore);
* :mod:`.writer` — :class:`BagWriter` (MCAP chunks flushed to the OS every flush period);
* :mod:`.reader` — :class:`BagReader` (readable prefix of truncated files, :class:`Truncation`);
* :mod:`.provenance` — git revision and the ``deadzone_es_ros.run`` record;
* :mod:`deadzone_es_ros.io.recorded_run` — :func:`load_recorded_run` (re-exported here).

Every name other modules import from ``deadzone_es_ros.io.bag`` stays importable from here.
"""

from __future__ import annotations

from ...core.topology import PLANT_OUTPUT_TOPICS
from ..cdr import cdr_float64, clock_stamp_ns
from .errors import BagError
from .layout import (GRAPH_TOPICS, METADATA_VERSION, RECORDING_METADATA_NAME, ROS_DISTRO, ROSBAG2_METADATA_NAME,
                     RUN_METADATA_NAME, dump_yaml, mcap_file_name)
from .provenance import describe_conflicts, git_revision, run_metadata_for, run_metadata_from_nodes
from .qos import (DATA_QOS, INFINITE_DURATION, dump_qos_profiles, duration_dict, parse_qos_profiles,
                  qos_profile, spec_profile, topic_profiles)
from .reader import BagMessage, BagReader, TopicInfo, Truncation, read_float_series
from .schemas import message_definition, type_description_hash
from .writer import BagWriter

_RECORDED_RUN_NAMES = ("RecordedRun", "load_recorded_run", "RUN_SIGNAL_TOPICS")


def __getattr__(name: str):
    # io.recorded_run imports this package's reader, so it is loaded on first use (no cycle).
    if name in _RECORDED_RUN_NAMES:
        from .. import recorded_run

        return getattr(recorded_run, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["RecordedRun", "load_recorded_run", "RUN_SIGNAL_TOPICS", "GRAPH_TOPICS", "PLANT_OUTPUT_TOPICS",
           "RUN_METADATA_NAME", "RECORDING_METADATA_NAME", "ROSBAG2_METADATA_NAME", "METADATA_VERSION",
           "ROS_DISTRO", "BagError", "BagWriter", "BagReader", "BagMessage", "TopicInfo", "Truncation",
           "DATA_QOS", "INFINITE_DURATION", "duration_dict", "qos_profile", "spec_profile", "topic_profiles",
           "dump_qos_profiles", "parse_qos_profiles", "message_definition", "type_description_hash",
           "run_metadata_for", "run_metadata_from_nodes", "describe_conflicts", "git_revision", "cdr_float64", "clock_stamp_ns", "read_float_series",
           "dump_yaml", "mcap_file_name"]
