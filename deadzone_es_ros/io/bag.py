"""rosbag2 (Jazzy, metadata version 9) bags in MCAP storage, written and read without ROS.

A bag is a directory ``<name>/`` holding ``metadata.yaml`` and ``<name>_0.mcap``, laid out as
``ros2 bag record -s mcap`` (rosbag2_storage_mcap) writes it, so ``ros2 bag info|play``,
Foxglove, ``mcap`` tools, ``mcap_ros2`` and ``rosbags`` all open it:

* MCAP profile ``ros2``; one schema per type, encoding ``ros2msg``, text = the type's ``.msg``
  file followed by every nested type's ``.msg`` (``====…`` line, ``MSG: pkg/Type``), as
  rosbag2's message-definition cache concatenates them; message encoding ``cdr``.
* Channel metadata ``offered_qos_profiles`` (the v9 YAML list of QoS dicts) and
  ``topic_type_hash`` (``RIHS01_…``); message ``log_time`` = receive time, ``publish_time`` =
  send time, in nanoseconds.
* A ``rosbag2`` metadata record with ``serialized_metadata`` (the bag metadata as YAML) and a
  ``deadzone_es_ros.run`` metadata record with the run's configuration.
* Small chunks, closed and flushed to the OS at least every ``flush_period_s``: if the recorder
  is killed, the file prefix (all but the last ≤ flush period of messages) stays readable.

:class:`BagReader` reads a bag directory or a bare ``.mcap``; on a truncated or corrupt file it
yields the readable prefix and then sets :attr:`BagReader.truncation`.
"""

from __future__ import annotations

import json
import os
import re
import struct
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

import yaml

from ..core.topology import PLANT_OUTPUT_TOPICS, SERIES_TOPICS, TOPICS
from .cdr import cdr_float64, clock_stamp_ns

#: topic -> type of every graph topic (topology table): the recorder's default topic list.
GRAPH_TOPICS: dict[str, str] = {topic.name: topic.type for topic in TOPICS}

RUN_METADATA_NAME = "deadzone_es_ros.run"
RECORDING_METADATA_NAME = "deadzone_es_ros.recording"
ROSBAG2_METADATA_NAME = "rosbag2"
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"

#: rmw's RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}
_INFINITE_NS = INFINITE_DURATION["sec"] * 1_000_000_000 + INFINITE_DURATION["nsec"]

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
               "int32", "uint32", "int64", "uint64", "string", "wstring"}
# Field types in a .msg file ("std_msgs/Header" in "std_msgs/Header header"), as rosbag2 parses them.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_TYPE_NAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")
_DELIMITER = "=" * 80 + "\n"


class _PlainDumper(yaml.SafeDumper):
    """YAML without anchors/aliases (rosbag2's yaml-cpp output has none)."""

    def ignore_aliases(self, data):
        return True


def _dump_yaml(document: Any) -> str:
    return yaml.dump(document, Dumper=_PlainDumper, sort_keys=False, default_flow_style=False)


class BagError(Exception):
    """A bag cannot be written or read; the message names the bag and the problem."""


# --------------------------------------------------------------------------------------------
# QoS profiles in the rosbag2 v9 form
# --------------------------------------------------------------------------------------------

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


#: The graph's data-topic QoS (RELIABLE, KEEP_LAST 100, VOLATILE).
DATA_QOS = qos_profile()

_V8_NAMES = {
    "history": {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"},
    "reliability": {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"},
    "durability": {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"},
    "liveliness": {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"},
}


def dump_qos_profiles(profiles: Iterable[Mapping]) -> str:
    """The YAML text of a QoS list (channel metadata ``offered_qos_profiles``)."""
    return _dump_yaml([dict(p) for p in profiles])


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


# --------------------------------------------------------------------------------------------
# Message definitions and type hashes from the installed interface packages
# --------------------------------------------------------------------------------------------

def _share_roots() -> list[Path]:
    roots = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    roots += [Path(sys.prefix) / "share", Path(sys.base_prefix) / "share", Path("/opt/ros") / ROS_DISTRO / "share"]
    return roots


def _interface_file(package: str, kind: str, name: str, suffix: str) -> Path | None:
    for root in _share_roots():
        candidate = root / package / kind / f"{name}{suffix}"
        if candidate.is_file():
            return candidate
    return None


def _split_type(type_name: str) -> tuple[str, str, str]:
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise BagError(f"message type '{type_name}' is not of the form pkg/msg/Type")
    return match.group(1), match.group(2) or "msg", match.group(3)


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of a type, nested definitions appended as rosbag2 does."""
    seen: set[str] = set()

    def load(name: str) -> tuple[str, list[str]]:
        package, kind, short = _split_type(name)
        path = _interface_file(package, kind, short, ".msg")
        if path is None:
            raise BagError(f"no message definition for '{name}' (looked for share/{package}/{kind}/"
                           f"{short}.msg under {', '.join(str(r) for r in _share_roots())})")
        text = path.read_text(encoding="utf-8")
        deps = set()
        for field_type in _FIELD_TYPE.findall(text):
            if field_type in _PRIMITIVES:
                continue
            deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
        return text, sorted(deps)

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"message definition of '{type_name}' nests too deeply")
        text, deps = load(name)
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                text += "\n" + _DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
        return text

    return append(type_name, 50)


def type_description_hash(type_name: str) -> str:
    """RIHS01 hash of a type from its installed type-description JSON ('' if not installed)."""
    package, kind, short = _split_type(type_name)
    path = _interface_file(package, kind, short, ".json")
    if path is None:
        return ""
    try:
        description = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return ""
    full_name = f"{package}/{kind}/{short}"
    for entry in description.get("type_hashes", []):
        if entry.get("type_name") == full_name:
            return str(entry.get("hash_string", ""))
    return ""


# --------------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------------

def git_revision(directory: str | os.PathLike | None = None) -> str:
    """``git rev-parse HEAD`` of the package checkout, or 'unknown'."""
    import subprocess

    where = directory or Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True,
                             timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    revision = out.stdout.strip()
    return revision if out.returncode == 0 and revision else "unknown"


def mcap_file_name(bag_dir: Path) -> str:
    return f"{bag_dir.name}_0.mcap"


@dataclass
class _Topic:
    name: str
    type: str
    qos_profiles: list[dict]
    type_hash: str
    channel_id: int
    serialization_format: str = "cdr"
    count: int = 0


class BagWriter:
    """Write a rosbag2 bag directory with one MCAP file.

    ``add_topic`` registers a topic (schema + channel); ``write`` appends one serialized
    message; ``close`` writes the summary, indexes, the ``rosbag2`` record and
    ``metadata.yaml``. Chunks are closed after ``chunk_size`` bytes or ``flush_period_s``
    seconds, whichever comes first, and flushed to the OS.
    """

    def __init__(self, path: str | os.PathLike, chunk_size: int = 64 * 1024, flush_period_s: float = 0.5,
                 library: str | None = None):
        from mcap.writer import CompressionType, Writer

        from .. import __version__

        self.path = Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f"bag '{self.path}' already exists; choose another bag path")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self.file_name = mcap_file_name(self.path)
            self._stream = open(self.path / self.file_name, "wb")
        except OSError as exc:
            raise BagError(f"cannot create bag '{self.path}': {exc.strerror or exc}") from None
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=CompressionType.NONE)
        import mcap

        self._writer.start(profile="ros2", library=library or
                           f"deadzone_es_ros {__version__} bag.py; mcap python {getattr(mcap, '__version__', '?')}")
        self._finalize_chunk = getattr(self._writer, "_Writer__finalize_chunk", None)
        self._lock = threading.Lock()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self.flush_period_s = flush_period_s
        self._last_flush = time.monotonic()
        self.message_count = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.closed = False

    @property
    def topics(self) -> dict[str, _Topic]:
        return dict(self._topics)

    def has_topic(self, name: str) -> bool:
        return name in self._topics

    def add_topic(self, name: str, type_name: str, qos_profiles: Iterable[Mapping] | None = None,
                  type_hash: str | None = None, definition: str | None = None) -> None:
        """Register a topic: its schema (``ros2msg`` text) and channel (QoS, type hash)."""
        with self._lock:
            if name in self._topics:
                return
            if type_name not in self._schemas:
                text = definition if definition is not None else message_definition(type_name)
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding="ros2msg", data=text.encode("utf-8"))
            profiles = [dict(p) for p in (qos_profiles if qos_profiles is not None else [DATA_QOS])]
            digest = type_hash if type_hash is not None else type_description_hash(type_name)
            channel_id = self._writer.register_channel(
                topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
                metadata={"offered_qos_profiles": dump_qos_profiles(profiles), "topic_type_hash": digest})
            self._topics[name] = _Topic(name, type_name, profiles, digest, channel_id)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
              sequence: int = 0) -> None:
        """Append one serialized (CDR) message; ``log_time`` = receive, ``publish_time`` = send."""
        with self._lock:
            entry = self._topics.get(topic)
            if entry is None:
                raise BagError(f"topic '{topic}' was not added to bag '{self.path}'")
            log_time_ns = int(log_time_ns)
            self._writer.add_message(channel_id=entry.channel_id, log_time=log_time_ns, data=bytes(data),
                                     publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                                     sequence=int(sequence) & 0xFFFFFFFF)
            entry.count += 1
            self.message_count += 1
            self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
            self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)
            if time.monotonic() - self._last_flush >= self.flush_period_s:
                self._flush_locked()

    def flush(self) -> None:
        """Close the open chunk and hand the bytes to the OS (survives a SIGKILL of this process)."""
        with self._lock:
            self._flush_locked()

    def _flush_locked(self) -> None:
        if self.closed:
            return
        if self._finalize_chunk is not None:
            self._finalize_chunk()
        self._stream.flush()
        self._last_flush = time.monotonic()

    def add_metadata(self, name: str, values: Mapping[str, Any]) -> None:
        """An MCAP metadata record; non-string values are stored as JSON."""
        data = {str(k): v if isinstance(v, str) else json.dumps(v, sort_keys=True) for k, v in values.items()}
        with self._lock:
            self._writer.add_metadata(name, data)
            self._stream.flush()

    def set_run_metadata(self, values: Mapping[str, Any]) -> None:
        """The ``deadzone_es_ros.run`` record (configuration, model, mode, seed, versions)."""
        self.add_metadata(RUN_METADATA_NAME, {k: json.dumps(v, sort_keys=True) for k, v in values.items()})

    def bag_metadata(self) -> dict:
        """``rosbag2_bagfile_information`` (v9) for what has been written so far."""
        start = self.start_ns or 0
        duration = (self.end_ns - self.start_ns) if self.start_ns is not None else 0
        return {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": int(duration)},
            "starting_time": {"nanoseconds_since_epoch": int(start)},
            "message_count": int(self.message_count),
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": t.serialization_format,
                                    "offered_qos_profiles": [dict(p) for p in t.qos_profiles],
                                    "type_description_hash": t.type_hash},
                 "message_count": int(t.count)}
                for t in self._topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": int(start)},
                       "duration": {"nanoseconds": int(duration)}, "message_count": int(self.message_count)}],
            "custom_data": None,
            "ros_distro": ROS_DISTRO,
        }

    def close(self) -> dict:
        """Finish the MCAP file (summary, indexes) and write ``metadata.yaml``; returns the metadata."""
        with self._lock:
            if self.closed:
                return self.bag_metadata()
            info = self.bag_metadata()
            serialized = _dump_yaml(info)
            self._writer.add_metadata(ROSBAG2_METADATA_NAME, {"serialized_metadata": serialized,
                                                              "ROS_DISTRO": ROS_DISTRO})
            self._writer.finish()
            self._stream.close()
            self.closed = True
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(_dump_yaml({"rosbag2_bagfile_information": info}), encoding="utf-8")
        tmp.replace(self.path / "metadata.yaml")
        return info

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def run_metadata_for(parameters: Mapping[str, Any], mode: str, **extra: Any) -> dict:
    """The run-metadata record for a configuration (flat parameter map) and a mode."""
    from .. import __version__

    record = {
        "parameters": dict(parameters),
        "model": parameters.get("plant.model", parameters.get("model")),
        "mode": mode,
        "seed": parameters.get("seed"),
        "package_version": __version__,
        "git_revision": git_revision(),
    }
    record.update(extra)
    return record


# --------------------------------------------------------------------------------------------
# Reader
# --------------------------------------------------------------------------------------------

@dataclass
class TopicInfo:
    name: str
    type: str
    count: int
    qos_profiles: list[dict]
    type_hash: str
    definition: str


@dataclass
class BagMessage:
    """One recorded message: raw CDR ``data``; :meth:`decode` gives the message object."""

    topic: str
    type: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes
    _decoder: Any = field(default=None, repr=False)

    def decode(self) -> Any:
        return self._decoder(self.data)


@dataclass
class Truncation:
    """The bag ends early: ``messages`` were read before ``reason``."""

    messages: int
    reason: str

    def __str__(self) -> str:
        return f"truncated after {self.messages} messages ({self.reason})"


class BagReader:
    """Read a bag directory (``metadata.yaml`` + ``.mcap``) or a bare ``.mcap`` in file order.

    A directory without ``metadata.yaml`` (recorder killed) is read from its ``.mcap``. Iterating
    :meth:`messages` stops at the first unreadable record; :attr:`truncation` then says how many
    messages were read and why. A file without a footer (not closed) counts as truncated.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"bag '{self.path}' does not exist")
        self.metadata: dict | None = None
        if self.path.is_dir():
            self.mcap_path = self._find_mcap()
        else:
            self.mcap_path = self.path
        self.truncation: Truncation | None = None
        self._schemas: dict[int, Any] = {}
        self._channels: dict[int, Any] = {}
        self._decoders: dict[int, Any] = {}
        self._metadata_records: dict[str, dict[str, str]] = {}
        self._counts: dict[int, int] = {}
        self._scanned = False

    def _find_mcap(self) -> Path:
        meta = self.path / "metadata.yaml"
        if meta.is_file():
            try:
                document = yaml.safe_load(meta.read_text(encoding="utf-8"))
                self.metadata = document["rosbag2_bagfile_information"]
                files = self.metadata["relative_file_paths"]
            except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
                raise BagError(f"bag '{self.path}': metadata.yaml is unreadable ({exc})") from None
            if self.metadata.get("storage_identifier") != "mcap":
                raise BagError(f"bag '{self.path}': storage '{self.metadata.get('storage_identifier')}' "
                               "is not mcap")
            if len(files) != 1:
                raise BagError(f"bag '{self.path}': split bags ({len(files)} files) are not supported")
            candidate = self.path / Path(files[0]).name
            if not candidate.is_file():
                raise BagError(f"bag '{self.path}': file '{candidate.name}' listed in metadata.yaml is missing")
            return candidate
        found = sorted(self.path.glob("*.mcap"))
        if not found:
            raise BagError(f"'{self.path}' is not a bag: no metadata.yaml and no .mcap file")
        return found[0]

    # -- iteration -------------------------------------------------------------------------
    def _records(self) -> Iterator[Any]:
        from mcap.records import Footer
        from mcap.stream_reader import StreamReader

        footer_seen = False
        try:
            with open(self.mcap_path, "rb") as handle:
                reader = StreamReader(handle, skip_magic=False, emit_chunks=False, validate_crcs=True)
                for record in reader.records:
                    if isinstance(record, Footer):
                        footer_seen = True
                    yield record
        except Exception as exc:  # noqa: BLE001 - any decoding failure means "the rest is unreadable"
            self._truncated(_unreadable_reason(exc))
            return
        if not footer_seen:
            self._truncated("file ends without an MCAP footer: the recording was not closed")

    def _truncated(self, reason: str) -> None:
        self.truncation = Truncation(sum(self._counts.values()), reason)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Yield messages (file order = receive order) of ``topics`` (all when None)."""
        from mcap.records import Channel, Message, Metadata, Schema

        wanted = set(topics) if topics is not None else None
        self.truncation = None
        self._counts = {}
        for record in self._records():
            if isinstance(record, Message):
                channel = self._channels.get(record.channel_id)
                if channel is None:
                    self._truncated(f"message on unknown channel {record.channel_id}")
                    return
                self._counts[record.channel_id] = self._counts.get(record.channel_id, 0) + 1
                if wanted is not None and channel.topic not in wanted:
                    continue
                schema = self._schemas.get(channel.schema_id)
                yield BagMessage(channel.topic, schema.name if schema else "", record.log_time,
                                 record.publish_time, record.sequence, record.data,
                                 self._decoder(channel))
            elif isinstance(record, Schema):
                self._schemas[record.id] = record
            elif isinstance(record, Channel):
                self._channels[record.id] = record
            elif isinstance(record, Metadata):
                self._metadata_records[record.name] = dict(record.metadata)
        self._scanned = True

    def _decoder(self, channel) -> Any:
        decoder = self._decoders.get(channel.id)
        if decoder is None:
            from mcap_ros2.decoder import DecoderFactory

            decoder = DecoderFactory().decoder_for(channel.message_encoding, self._schemas.get(channel.schema_id))
            if decoder is None:
                raise BagError(f"bag '{self.path}': cannot decode topic '{channel.topic}' "
                               f"(encoding '{channel.message_encoding}')")
            self._decoders[channel.id] = decoder
        return decoder

    def scan(self) -> "BagReader":
        """Read the whole file once (counts, metadata records, truncation)."""
        if not self._scanned:
            for _ in self.messages():
                pass
            self._scanned = True
        return self

    # -- summary views -----------------------------------------------------------------------
    def topics(self) -> dict[str, TopicInfo]:
        """Topics with their types, readable message counts, QoS and type hash."""
        self.scan()
        result = {}
        for cid, channel in self._channels.items():
            schema = self._schemas.get(channel.schema_id)
            result[channel.topic] = TopicInfo(
                channel.topic, schema.name if schema else "", self._counts.get(cid, 0),
                parse_qos_profiles(channel.metadata.get("offered_qos_profiles", "")),
                channel.metadata.get("topic_type_hash", ""),
                schema.data.decode("utf-8") if schema else "")
        return result

    def metadata_record(self, name: str) -> dict[str, str] | None:
        self.scan()
        return self._metadata_records.get(name)

    def run_metadata(self) -> dict | None:
        """The ``deadzone_es_ros.run`` record, values decoded from JSON (None if absent)."""
        record = self.metadata_record(RUN_METADATA_NAME)
        if record is None:
            return None
        return {key: _json_or_text(value) for key, value in record.items()}

    def recording_metadata(self) -> dict | None:
        record = self.metadata_record(RECORDING_METADATA_NAME)
        if record is None:
            return None
        return {key: _json_or_text(value) for key, value in record.items()}


def _unreadable_reason(exc: Exception) -> str:
    from mcap.exceptions import EndOfFile
    from mcap.stream_reader import CRCValidationError

    if isinstance(exc, (EndOfFile, struct.error)):
        return "the file ends inside a record: the recording was interrupted"
    if isinstance(exc, CRCValidationError):
        return f"corrupt data: {exc}"
    return f"unreadable record: {type(exc).__name__}: {exc}"


def _json_or_text(value: str) -> Any:
    try:
        return json.loads(value)
    except ValueError:
        return value


def read_float_series(reader: BagReader, topics: Iterable[str]) -> dict[str, list[float]]:
    """``data`` of std_msgs/Float64 topics in arrival order (the n-th message is step n)."""
    wanted = list(topics)
    series: dict[str, list[float]] = {topic: [] for topic in wanted}
    for message in reader.messages(wanted):
        series[message.topic].append(cdr_float64(message.data))
    return series


@dataclass
class RecordedRun:
    """The loop signals of a recorded run, step-indexed (n-th message = step n), and its settings."""

    bag: Path
    config: Any                      # the ExperimentConfig the run was recorded with
    signals: dict[str, Any]          # theta, u, delta, delta_hat, cost, gradient -> numpy arrays
    steps: int
    sample_time: float
    cost_window: int
    es_start_step: int
    true_dead_zone: float | None
    model: str | None
    mode: str | None
    run_metadata: dict | None
    wall_time_s: float | None
    truncation: Truncation | None

    @property
    def time(self):
        import numpy as np

        return np.arange(self.steps) * self.sample_time

    def __getitem__(self, name: str):
        return self.signals[name]


RUN_SIGNAL_TOPICS = SERIES_TOPICS


def load_recorded_run(path: str | os.PathLike) -> RecordedRun:
    """Read a bag's loop signals and the settings the summary needs from its run metadata.

    Sample time, cost window N and ES start step come from the ``deadzone_es_ros.run``
    record's parameters (``sample_time``, ``extremum_seeker.cost_window``,
    ``extremum_seeker.start_time``). The series are cut to the shortest recorded one, so a
    truncated bag gives its readable prefix (``truncation`` says so).
    """
    import numpy as np

    from ..core.config import ConfigError, build_config

    reader = BagReader(path)
    series = read_float_series(reader, RUN_SIGNAL_TOPICS.values())
    truncation = reader.truncation
    run = reader.run_metadata()
    if run is None:
        raise BagError(f"bag '{reader.path}' has no '{RUN_METADATA_NAME}' metadata record "
                       "(record it with 'deadzone-es run --record' or the recorder's run_metadata parameter)")
    params = run.get("parameters") or {}
    try:
        config = build_config(params)
    except ConfigError as exc:
        raise BagError(f"bag '{reader.path}': the run metadata's parameters are invalid: {exc}") from None
    if not series["/theta"]:
        raise BagError(f"bag '{reader.path}' has no /theta samples"
                       + (f" ({truncation})" if truncation else ""))
    steps = min(len(series[topic]) for topic in ("/theta", "/delta_hat", "/cost", "/gradient"))
    signals = {}
    for name, topic in RUN_SIGNAL_TOPICS.items():
        values = np.asarray(series[topic][:steps], dtype=float)
        if len(values) < steps:          # /u or /delta not recorded: pad so shapes agree
            values = np.concatenate([values, np.full(steps - len(values), np.nan)])
        signals[name] = values
    # wall_time_s: the wall-clock span of the /theta samples, the definition `deadzone-es run` uses.
    recording = reader.recording_metadata() or {}
    theta_stats = (recording.get("topics") or {}).get("/theta") or {}
    first, last = theta_stats.get("first_wall_ns"), theta_stats.get("last_wall_ns")
    wall = (last - first) / 1e9 if first is not None and last is not None else None
    return RecordedRun(reader.path, config, signals, steps, config.sample_time, config.seeker.cost_window,
                       config.seeker.start_step, config.plant.true_dead_zone, config.plant.model, run.get("mode"), run,
                       wall, truncation)


__all__ = ["RecordedRun", "load_recorded_run", "GRAPH_TOPICS", "PLANT_OUTPUT_TOPICS", "RUN_METADATA_NAME", "RECORDING_METADATA_NAME", "BagError",
           "BagWriter", "BagReader", "BagMessage", "TopicInfo", "Truncation", "DATA_QOS", "qos_profile",
           "dump_qos_profiles", "parse_qos_profiles", "message_definition", "type_description_hash",
           "run_metadata_for", "git_revision", "cdr_float64", "clock_stamp_ns", "read_float_series"]
