"""rclpy QoS profiles from the topology table's QoS descriptions."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..core.topology import BY_NAME, QosSpec

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}
_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}


def qos_profile(spec: QosSpec, depth: int | None = None) -> QoSProfile:
    """The rclpy profile of ``spec``; ``depth`` overrides the history depth (a reader's depth
    is local and not part of QoS matching, so a recorder may keep more)."""
    return QoSProfile(reliability=_RELIABILITY[spec.reliability], durability=_DURABILITY[spec.durability],
                      history=_HISTORY[spec.history], depth=spec.depth if depth is None else depth)


def topic_qos(topic: str, depth: int | None = None) -> QoSProfile:
    """The profile of a graph topic of the topology table."""
    return qos_profile(BY_NAME[topic].qos, depth)


def command_reader_qos(topic: str, mode: str) -> QoSProfile:
    """The QoS of the plant's reader of its command ``topic`` (/u). Lockstep: the table's
    (reliable: every u is a step). Real time: best effort, a command buffer as a robot driver
    has: the newest u counts. A reliable reader delivers in order, so one sample lost to the
    plant (seen around a SIGSTOP/SIGCONT of the plant, with UDP as with shared memory, with
    rclpy's own executor too) held back every later u until the writer's repair, longer than
    this robot takes to fall. The controller's writer stays reliable: the recorder's reader
    still gets every u."""
    qos = topic_qos(topic)
    if mode == "realtime":
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    return qos
