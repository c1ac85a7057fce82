"""The few CDR fields read without a decoder: the double of std_msgs/Float64, a leading stamp."""

from __future__ import annotations

import struct


class CdrError(ValueError):
    """A payload too short (or otherwise unfit) for the field read from it."""


def cdr_float64(data: bytes) -> float:
    """``data`` of a serialized std_msgs/msg/Float64: 4-byte CDR encapsulation header (byte 1
    says little/big endian), then the double. :class:`CdrError` for a payload too short."""
    try:
        return struct.unpack_from("<d" if data[1] else ">d", data, 4)[0]
    except (struct.error, IndexError):
        raise CdrError(f"a std_msgs/msg/Float64 payload of {len(data)} bytes (expected 12)") from None


def clock_stamp_ns(data: bytes) -> int:
    """Time (ns) leading a serialized message: rosgraph_msgs/msg/Clock, or a header stamp
    (sensor_msgs/msg/JointState). :class:`CdrError` for a payload too short."""
    try:
        sec, nanosec = struct.unpack_from("<iI" if data[1] else ">iI", data, 4)
    except (struct.error, IndexError):
        raise CdrError(f"a payload of {len(data)} bytes has no leading time stamp (expected >= 12)") from None
    return sec * 1_000_000_000 + nanosec


__all__ = ["CdrError", "cdr_float64", "clock_stamp_ns"]
