"""Read a rosbag2/MCAP bag directory or a bare ``.mcap`` without ROS, tolerating truncation.

:class:`BagReader` reads in file order (= receive order). On a truncated or corrupt file it
yields the readable prefix and then sets :attr:`BagReader.truncation`.
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

import yaml

from ..cdr import CdrError, cdr_float64
from .errors import BagError
from .layout import RECORDING_METADATA_NAME, RUN_METADATA_NAME
from .qos import parse_qos_profiles


@dataclass
class TopicInfo:
    name: str
    type: str
    count: int
    qos_profiles: list[dict]
    type_hash: str
    definition: str
    first_log_time: int | None = None     # [ns] of the first and last readable message
    last_log_time: int | None = None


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
    _bag: Any = field(default=None, repr=False)       # the bag's path, for error messages

    def decode(self) -> Any:
        """The message object; :class:`BagError` naming the bag and topic if the data does not
        decode as the channel's schema."""
        try:
            return self._decoder(self.data)
        except Exception as exc:  # noqa: BLE001 - any decoding failure means "this message is corrupt"
            raise BagError(f"bag '{self._bag}': a {self.type or 'message'} on {self.topic} cannot be decoded "
                           f"({type(exc).__name__}: {' '.join(str(exc).split())})") from None

    def float64(self) -> float:
        """``data`` of a std_msgs/msg/Float64 message (:func:`cdr_float64`); :class:`BagError`
        naming the bag and topic for a payload that is not one."""
        try:
            return cdr_float64(self.data)
        except CdrError as exc:
            raise BagError(f"bag '{self._bag}': a message on {self.topic} is not a std_msgs/msg/Float64 "
                           f"({exc})") from None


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
        self.warning: str | None = None      # something the reader worked around (said once by the verbs)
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
        self._spans: dict[int, list[int]] = {}        # channel -> [first, last] log time [ns]
        self._scanned = False

    def _find_mcap(self) -> Path:
        meta = self.path / "metadata.yaml"
        if meta.is_file():
            try:
                document = yaml.safe_load(meta.read_text(encoding="utf-8"))
                self.metadata = _bagfile_information(document)
                files = self.metadata["relative_file_paths"]
            except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
                found = sorted(self.path.glob("*.mcap"))
                reason = " ".join(str(exc).split())
                if len(found) != 1:
                    raise BagError(f"bag '{self.path}': metadata.yaml is unreadable ({reason})") from None
                # the .mcap holds everything metadata.yaml repeats: read it alone
                self.metadata = None
                self.warning = f"metadata.yaml is unreadable ({reason}); read '{found[0].name}' alone"
                return found[0]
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
        self._spans = {}
        for record in self._records():
            if isinstance(record, Message):
                channel = self._channels.get(record.channel_id)
                if channel is None:
                    self._truncated(f"message on unknown channel {record.channel_id}")
                    return
                self._counts[record.channel_id] = self._counts.get(record.channel_id, 0) + 1
                span = self._spans.get(record.channel_id)
                if span is None:
                    self._spans[record.channel_id] = [record.log_time, record.log_time]
                else:
                    span[1] = record.log_time
                if wanted is not None and channel.topic not in wanted:
                    continue
                schema = self._schemas.get(channel.schema_id)
                yield BagMessage(channel.topic, schema.name if schema else "", record.log_time,
                                 record.publish_time, record.sequence, record.data,
                                 self._decoder(channel), self.path)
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
        """Topics with their types, readable message counts, log-time spans, QoS and type hash
        (from the last full pass over the file: no second pass after one)."""
        self.scan()
        result = {}
        for cid, channel in self._channels.items():
            schema = self._schemas.get(channel.schema_id)
            first, last = self._spans.get(cid, (None, None))
            result[channel.topic] = TopicInfo(
                channel.topic, schema.name if schema else "", self._counts.get(cid, 0),
                parse_qos_profiles(channel.metadata.get("offered_qos_profiles", "")),
                channel.metadata.get("topic_type_hash", ""),
                schema.data.decode("utf-8") if schema else "", first, last)
        return result

    def metadata_record(self, name: str) -> dict[str, str] | None:
        self.scan()
        return self._metadata_records.get(name)

    def run_metadata(self) -> dict | None:
        """The ``deadzone_es_ros.run`` record, values decoded from JSON (None if absent)."""
        record = self.metadata_record(RUN_METADATA_NAME)
        if record is None:
            return None
        run = {key: _json_or_text(value) for key, value in record.items()}
        for key, kinds, expected in _RUN_FIELDS:
            value = run.get(key)
            if value is not None and not isinstance(value, kinds):
                raise BagError(f"bag '{self.path}': the '{RUN_METADATA_NAME}' record's '{key}' must be "
                               f"{expected}, got {_shown(value)}")
        return run

    def recording_metadata(self) -> dict | None:
        record = self.metadata_record(RECORDING_METADATA_NAME)
        if record is None:
            return None
        return {key: _json_or_text(value) for key, value in record.items()}


#: (field, accepted types, description) of the ``deadzone_es_ros.run`` record's fields that the
#: verbs read; a field may be absent or null.
_RUN_FIELDS = (
    ("parameters", dict, "a map of parameter names to values"),
    ("namespace", str, "a ROS namespace (a string)"),
    ("mode", str, "a string"),
    ("model", str, "a string"),
)


def _shown(value: Any) -> str:
    text = " ".join(repr(value).split())
    return f"{type(value).__name__} {text if len(text) <= 60 else text[:57] + '...'}"


def _bagfile_information(document: Any) -> dict:
    """The ``rosbag2_bagfile_information`` map of a parsed metadata.yaml, its fields the reader
    uses type-checked (ValueError/KeyError naming the field otherwise)."""
    if not isinstance(document, dict):
        raise ValueError(f"expected a map, got {_shown(document)}")
    info = document["rosbag2_bagfile_information"]
    if not isinstance(info, dict):
        raise ValueError(f"rosbag2_bagfile_information: expected a map, got {_shown(info)}")
    files = info["relative_file_paths"]
    if not isinstance(files, list) or not all(isinstance(name, str) and name for name in files):
        raise ValueError(f"relative_file_paths: expected a list of file names, got {_shown(files)}")
    storage = info.get("storage_identifier")
    if storage is not None and not isinstance(storage, str):
        raise ValueError(f"storage_identifier: expected a string, got {_shown(storage)}")
    return info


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
        series[message.topic].append(message.float64())
    return series


__all__ = ["TopicInfo", "BagMessage", "Truncation", "BagReader", "read_float_series"]
