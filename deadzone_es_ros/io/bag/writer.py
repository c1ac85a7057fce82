"""Write a rosbag2 (Jazzy, metadata v9) bag directory with one MCAP file, without ROS.

The layout is what ``ros2 bag record -s mcap`` (rosbag2_storage_mcap) writes, so
``ros2 bag info|play``, Foxglove, ``mcap`` tools, ``mcap_ros2`` and ``rosbags`` all open it:

* MCAP profile ``ros2``; one schema per type, encoding ``ros2msg`` (:mod:`.schemas`);
  message encoding ``cdr``.
* Channel metadata ``offered_qos_profiles`` (the v9 YAML list of QoS dicts, :mod:`.qos`) and
  ``topic_type_hash`` (``RIHS01_…``); message ``log_time`` = receive time, ``publish_time`` =
  send time, in nanoseconds.
* A ``rosbag2`` metadata record with ``serialized_metadata`` (the bag metadata as YAML) and a
  ``deadzone_es_ros.run`` metadata record with the run's configuration.
* Small chunks, closed and flushed to the OS at least every ``flush_period_s``: if the recorder
  is killed, the file prefix (all but the last ≤ flush period of messages) stays readable.
"""

from __future__ import annotations

import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

from ..atomic_file import replaced_atomically
from .errors import BagError
from .layout import (METADATA_VERSION, ROS_DISTRO, ROSBAG2_METADATA_NAME, RUN_METADATA_NAME, dump_yaml,
                     mcap_file_name)
from .qos import dump_qos_profiles, topic_profiles
from .schemas import message_definition, type_description_hash


#: mcap (Python) releases whose private chunk-closing method :func:`chunk_closer` was written and
#: tested against. This is the package's one use of mcap's private API.
SUPPORTED_MCAP = ("1.",)
_PRIVATE_FINALIZE = "_Writer__finalize_chunk"


def mcap_version() -> str:
    try:
        from importlib.metadata import version

        return version("mcap")
    except Exception:  # noqa: BLE001 - not installed as a distribution
        return "unknown"


def mcap_private_problems() -> list[str]:
    """What of mcap's private API :func:`chunk_closer` uses is missing or changed (empty: all there)."""
    from mcap.writer import Writer

    problems = []
    if not mcap_version().startswith(SUPPORTED_MCAP):
        problems.append(f"mcap {mcap_version()} is not one of {SUPPORTED_MCAP}")
    if not callable(getattr(Writer, _PRIVATE_FINALIZE, None)):
        problems.append(f"mcap.writer.Writer has no {_PRIVATE_FINALIZE} (the method that closes the open chunk)")
    return problems


def chunk_closer(writer):
    """``close()`` of the open chunk of an mcap ``Writer`` (so that a flush leaves every message
    but the last flush period's readable after a SIGKILL), or None on an mcap this module does
    not know (chunks then close at ``chunk_size`` only: a killed recorder loses more)."""
    if not mcap_version().startswith(SUPPORTED_MCAP):
        return None
    return getattr(writer, _PRIVATE_FINALIZE, None)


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

        from ... import __version__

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
                           f"deadzone_es_ros {__version__} io.bag; mcap python {getattr(mcap, '__version__', '?')}")
        self._finalize_chunk = chunk_closer(self._writer)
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
            profiles = [dict(p) for p in (qos_profiles if qos_profiles is not None else topic_profiles(name))]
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
            try:
                self._writer.add_metadata(name, data)
                self._stream.flush()
            except OSError as exc:
                raise BagError(f"writing to bag '{self.path}' failed: {exc.strerror or exc}") from None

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
        """Finish the MCAP file (summary, indexes) and write ``metadata.yaml``; returns the metadata.
        A disk that fails meanwhile (full, gone) raises :class:`BagError`; the file is closed as it
        is then, and its flushed chunks stay readable."""
        with self._lock:
            if self.closed:
                return self.bag_metadata()
            info = self.bag_metadata()
            serialized = dump_yaml(info)
            try:
                self._writer.add_metadata(ROSBAG2_METADATA_NAME, {"serialized_metadata": serialized,
                                                                  "ROS_DISTRO": ROS_DISTRO})
                self._writer.finish()
                self._stream.close()
            except OSError as exc:
                self.closed = True
                try:
                    self._stream.close()
                except OSError:
                    pass
                raise BagError(f"closing bag '{self.path}' failed: {exc.strerror or exc}") from None
            self.closed = True
        try:
            with replaced_atomically(str(self.path / "metadata.yaml")) as tmp:
                Path(tmp).write_text(dump_yaml({"rosbag2_bagfile_information": info}), encoding="utf-8")
        except OSError as exc:
            raise BagError(f"writing '{self.path / 'metadata.yaml'}' failed: {exc.strerror or exc}") from None
        return info

    def abandon(self) -> None:
        """After a write failed (a full disk): close the file as it is, writing nothing more. The
        chunks flushed before stay readable (:class:`BagReader` reports the truncation)."""
        with self._lock:
            self.closed = True
            try:
                self._stream.close()
            except OSError:
                pass

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["BagWriter"]
