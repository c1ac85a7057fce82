"""The few CDR fields read without a decoder: the double of std_msgs/Float64, a leading stamp."""

from __future__ import annotations

import struct


def cdr_float64(data: bytes) -> float:
    """``data`` of a serialized std_msgs/msg/Float64: 4-byte CDR encapsulation header (byte 1
    says little/big endian), then the double."""
    return struct.unpack_from("<d" if data[1] else ">d", data, 4)[0]


def clock_stamp_ns(data: bytes) -> int:
    """Time (ns) leading a serialized message: rosgraph_msgs/msg/Clock, or a header stamp
    (sensor_msgs/msg/JointState)."""
    sec, nanosec = struct.unpack_from("<iI" if data[1] else ">iI", data, 4)
    return sec * 1_000_000_000 + nanosec
