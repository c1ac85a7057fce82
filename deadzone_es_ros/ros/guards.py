"""Checks on what arrives on a topic: non-finite values, and gaps in publication sequence numbers."""

from __future__ import annotations

import math
import time

from ..core.input_streams import StreamPolicy


class SequenceTracker:
    """Counts the messages of one topic and the gaps in their DDS publication sequence numbers.

    ``gaps`` counts the places where numbers were skipped, ``lost`` the messages skipped.
    A sequence number that goes back (a restarted publisher) starts a new count, it is no gap.
    """

    def __init__(self):
        self.count = 0
        self.gaps = 0
        self.lost = 0
        self.last: int | None = None

    def register(self, sequence: int | None) -> int:
        """One message with ``sequence`` (None or 0: unknown); returns how many were lost before it."""
        self.count += 1
        missing = 0
        if sequence:
            if self.last is not None and sequence > self.last + 1:
                missing = sequence - self.last - 1
                self.gaps += 1
                self.lost += missing
            self.last = sequence
        return missing


def sequence_number(info) -> int | None:
    """The publication sequence number from rclpy's MessageInfo (None when absent)."""
    return info.get("publication_sequence_number") if info else None


class SequenceCheck(SequenceTracker):
    """A :class:`SequenceTracker` that logs each gap on a node's logger."""

    def __init__(self, node, topic: str):
        super().__init__()
        self._logger = node.get_logger()
        self.topic = topic
        self.stream = None       # the input stream (InputGate's ident) of the last message

    def __call__(self, info) -> int:
        """Register one message (``info`` = rclpy MessageInfo); return its index (0-based).

        A message :class:`InputGate` says is of another stream than the last one (a failover to
        another publisher) starts a new count: the numbers it skips were never this stream's, or
        were refused, not lost."""
        sequence = sequence_number(info)
        stream = info.get("input_stream") if isinstance(info, dict) else None
        if stream != self.stream:
            if self.stream is not None:
                self.last = None
            self.stream = stream
        missing = self.register(sequence)
        if missing:
            self._logger.warning(f"{self.topic}: {missing} message(s) missing before #{sequence}")
        return self.count - 1


def within(limit: float):
    """A ``valid`` test for :class:`NanGuard`: finite and ``|v| <= limit`` (a physically plausible
    bound; beyond it a sample is rejected like a non-finite one)."""
    limit = float(limit)

    def valid(value: float) -> bool:
        return math.isfinite(value) and abs(value) <= limit

    return valid


class NanGuard:
    """Rejects non-finite samples (or those ``valid`` refuses, e.g. beyond a plausible bound);
    logs once per burst of bad samples and counts them all."""

    def __init__(self, node, topic: str, action: str, valid=math.isfinite):
        self._logger = node.get_logger()
        self.topic = topic
        self.action = action
        self.valid = valid
        self.rejected = 0
        self._burst = 0

    def accept(self, *values: float) -> bool:
        valid = self.valid
        if all(valid(v) for v in values):
            if self._burst:
                self._logger.warning(f"{self.topic}: finite samples again after {self._burst} rejected")
                self._burst = 0
            return True
        self.rejected += 1
        if self._burst == 0:
            self._logger.error(f"{self.topic}: rejected non-finite or implausible sample {values!r}; {self.action}")
        self._burst += 1
        return False


class InputGate:
    """Decides which messages of one input a node acts on; the thin rclpy adapter of
    :class:`deadzone_es_ros.core.input_streams.StreamPolicy` (real time).

    * Lockstep: only the next publication sequence number of the publisher it follows, so a
      stray or duplicate message (``ros2 topic pub --once /u …``, a replay) never shifts the
      step count: steps are identified by sequence, not by counting arrivals.
    * Real time: the stream it follows, while that stream stays valid and on time (a valid
      sample within ``stop_s``); another publisher's messages are refused and counted, and the
      newcomer is named in the log once. It fails over to another stream only when the followed
      one stopped (a crashed controller's restarted successor, a standby), and says so. Holding
      safe while nothing is followed is the node's own watchdog's business.

    ``admit(info, *values)``: ``values`` are the message's samples; when given, a stream that
    sends only samples ``valid`` refuses (NaN) counts as stopped, and is no failover target.
    Each admitted message's ``info`` (a dict) gets ``input_stream``, the ident of its stream, so
    that :class:`SequenceCheck` counts gaps per stream (a failover is no loss). ``live_s``: how
    long the followed stream may send no valid sample before another one is followed (the
    plant passes its ``command_timeout``); ``hold``: what the node does meanwhile (its words).
    """

    def __init__(self, node, topic: str, lockstep: bool, hold: str, forget_s: float = 5.0,
                 clock=time.monotonic, live_s: float = 0.1, valid=math.isfinite):
        self._node = node
        self.topic = topic
        self.lockstep = lockstep
        self.hold = hold
        self.subscription = None       # set once the node created it
        self.refused = 0
        self.failovers = 0
        self.valid = valid
        self.policy = StreamPolicy(stop_s=live_s, forget_s=forget_s)
        self._clock = clock
        self._wall_offset_s = time.time() - clock()     # reception stamps are system time
        self._last: int | None = None              # lockstep: the last sequence number admitted
        self._names_at_first: set[str] = set()     # the publishers discovery knew of at the first message
        self._unnamed: dict[int, float] = {}       # newcomer streams not yet said -> since when
        self.name_wait_s = 2.0
        self.heard = False                         # a message admitted yet (said once in the log)

    def admit(self, info, *values) -> bool:
        """Whether the node acts on this message (see the class); the first one admitted is said
        in the log, so a restart's rejoining can be read from it (``bench restart``)."""
        admitted = self._admit(info, values)
        if admitted and not self.heard:
            self.heard = True
            self._node.get_logger().info(f"{self.topic}: first message received")
        return admitted

    def _admit(self, info, values) -> bool:
        sequence = sequence_number(info)
        if self.lockstep:
            if sequence and self._last is not None and sequence != self._last + 1:
                self._refuse(f"publication #{sequence} is not the next of the loop (#{self._last + 1}): "
                             "a second publisher or a duplicate; ignored")
                return False
            if sequence:
                self._last = sequence
            return True
        valid = all(self.valid(v) for v in values)
        decision = self.policy.decide(sequence, self._arrival(info), valid)
        logger = self._node.get_logger()
        for gone in self.policy.forgotten:
            if gone.said:
                logger.info(f"{self.topic}: the other publisher has been silent for {self.policy.forget_s:g} s "
                            f"({gone.refused} message(s) of it refused)")
        if decision.event == "first":
            self._names_at_first = set(self._names())
        elif decision.event == "newcomer":
            self._unnamed[decision.stream.ident] = self._clock()
        elif decision.event == "failover":
            self.failovers += 1
            self._unnamed.pop(decision.stream.ident, None)
            logger.warning(f"{self.topic}: the publisher followed sent no valid sample for "
                           f"{decision.silent_s:.3f} s: following the other one now "
                           f"({decision.stream.count} message(s) of it heard)")
        elif decision.event == "failback":
            logger.warning(f"{self.topic}: the publisher followed before is back: following it again")
        if decision.stream is not None and decision.stream.ident in self._unnamed:
            self._say_newcomer(decision.stream.ident)
        if not decision.admit:
            self.refused += 1
            return False
        if decision.stream is not None and isinstance(info, dict):
            info["input_stream"] = decision.stream.ident
        return True

    def _arrival(self, info) -> float:
        """When the message reached this process (the reader's reception stamp, on this gate's
        clock), else now: a node that takes its input late (a stalled loop) must not see the
        followed publisher as silent for it."""
        received = info.get("received_timestamp") if isinstance(info, dict) else None
        if received:
            return received / 1e9 - self._wall_offset_s
        return self._clock()

    def _say_newcomer(self, ident: int) -> None:
        """Name the newcomer once: as soon as discovery knows a publisher it did not know at the
        first message (its node name may come a little after its first messages), or after
        ``name_wait_s`` with all the names known."""
        new = self._new_names()
        if not new and self._clock() - self._unnamed[ident] < self.name_wait_s:
            return
        del self._unnamed[ident]
        names = ", ".join(new or self._names()) or "name not yet discovered"
        self._node.get_logger().warning(f"{self.topic}: another publisher ({names}) is sending: its messages "
                                        "are refused while the one followed stays valid and on time")

    def _new_names(self) -> list[str]:
        return [n for n in self._names() if n not in self._names_at_first]

    def _names(self) -> list[str]:
        """The publishers' node names as discovery knows them (it may not know all yet: rclpy
        then fails to convert the half-known endpoint)."""
        if self.subscription is None:
            return []
        try:
            infos = self._node.get_publishers_info_by_topic(self.subscription.topic_name)
        except (TypeError, RuntimeError):
            return []
        return [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos
                if "_NODE_NAME_UNKNOWN_" not in i.node_name]      # discovery's placeholder: not yet known

    def publisher_names(self) -> str:
        return ", ".join(self._names()) or "names not yet discovered"

    def _refuse(self, why: str) -> None:
        self.refused += 1
        if self.refused == 1 or self.refused % 1000 == 0:
            self._node.get_logger().error(f"{self.topic}: {why}")
