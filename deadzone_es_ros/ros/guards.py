"""Checks on what arrives on a topic: non-finite values, and gaps in publication sequence numbers."""

from __future__ import annotations

import math
import time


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

    def __call__(self, info) -> int:
        """Register one message (``info`` = rclpy MessageInfo); return its index (0-based)."""
        sequence = sequence_number(info)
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
    """Decides which messages of one input a node acts on.

    * Lockstep: only the next publication sequence number of the publisher it follows, so a
      stray or duplicate message (``ros2 topic pub --once /u …``, a replay) never shifts the
      step count: steps are identified by sequence, not by counting arrivals.
    * Real time: only from one live publisher. Two live ones (a stray plant, a replay left
      running) make the node refuse the input and hold safe until one is gone; the publishers
      are named in the log, once. "Live" is read from the sequence numbers: a publisher that
      restarted begins a new sequence and the old one never continues, while two publishers
      interleave theirs. So a crashed publisher that discovery still counts (until its lease
      expires) does not keep its restarted successor out. A new sequence that begins while the
      current one was heard within ``live_s`` is a second publisher from its first message (a
      ``ros2 topic pub --once`` is never obeyed): a restart takes longer. The number where the previous
      sequence stopped is forgotten once it has been silent ``forget_s``: a successor whose
      numbers pass it later is no second publisher.
    """

    def __init__(self, node, topic: str, lockstep: bool, hold: str, forget_s: float = 5.0,
                 clock=time.monotonic, live_s: float = 0.1):
        self._node = node
        self.topic = topic
        self.lockstep = lockstep
        self.hold = hold
        self.subscription = None       # set once the node created it
        self.refused = 0
        self.conflict = False
        self.forget_s = forget_s
        self.live_s = live_s
        self._clock = clock
        self._last: int | None = None
        self._last_at = 0.0                        # when the current sequence was last heard of
        self._switched_from: int | None = None     # where the previous sequence stopped
        self._switched_at = 0.0                    # when the previous sequence was last heard of
        self.heard = False                         # a message admitted yet (said once in the log)

    def admit(self, info) -> bool:
        """Whether the node acts on this message (see the class); the first one admitted is said
        in the log, so a restart's rejoining can be read from it (``bench restart``)."""
        admitted = self._admit(info)
        if admitted and not self.heard:
            self.heard = True
            self._node.get_logger().info(f"{self.topic}: first message received")
        return admitted

    def _admit(self, info) -> bool:
        if self.lockstep:
            sequence = sequence_number(info)
            if sequence and self._last is not None and sequence != self._last + 1:
                self._refuse(f"publication #{sequence} is not the next of the loop (#{self._last + 1}): "
                             "a second publisher or a duplicate; ignored")
                return False
            if sequence:
                self._last = sequence
            return True
        publishers = self.subscription.get_publisher_count() if self.subscription is not None else 1
        sequence = sequence_number(info)
        now = self._clock()
        if self._switched_from is not None and now - self._switched_at > self.forget_s:
            self._switched_from = None             # the previous sequence ended long ago
        if publishers <= 1:
            if self.conflict:
                self.conflict = False
                self._node.get_logger().warning(f"{self.topic}: one publisher again; input accepted")
            self._last, self._last_at, self._switched_from = sequence, now, None
            return True
        if not self.conflict and sequence:
            if self._last is None or sequence > self._last:
                interleaved = self._switched_from is not None and sequence == self._switched_from + 1
                if not interleaved:
                    self._last = sequence
                    self._last_at = now
                    return True
            elif now - self._last_at >= self.live_s:   # a new sequence after a silence: a restart
                self._switched_from, self._switched_at = self._last, self._last_at
                self._last, self._last_at = sequence, now
                return True
            # else a new sequence while the current one was heard just now: a second publisher
        if not self.conflict:
            self.conflict = True
            names = self.publisher_names()
            self._refuse(f"{publishers} publishers ({names}): input refused, {self.hold}, until one is gone")
        else:
            self.refused += 1
        return False

    def publisher_names(self) -> str:
        """The publishers' node names as discovery knows them (it may not know all yet: rclpy
        then fails to convert the half-known endpoint)."""
        try:
            infos = self._node.get_publishers_info_by_topic(self.subscription.topic_name)
        except (TypeError, RuntimeError):
            return "names not yet discovered"
        return ", ".join(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos) or "names not yet discovered"

    def _refuse(self, why: str) -> None:
        self.refused += 1
        if self.refused == 1 or self.refused % 1000 == 0 or self.conflict:
            self._node.get_logger().error(f"{self.topic}: {why}")
