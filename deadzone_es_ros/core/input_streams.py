"""Which publisher of one input a real-time node follows: the policy, without ROS.

A node's input (the plant's ``/u``, the controller's ``/measurement`` and ``/delta``, the
seeker's ``/theta``) may be published by more than one process: a restarted controller whose
crashed predecessor discovery still counts, a hot standby, a ``ros2 topic pub`` typed by hand, a
replay left running. rclpy tells a node nothing about which publisher sent a message except its
DDS publication sequence number (each publisher counts its own from 1), so a *stream* is a run of
increasing sequence numbers, and the messages are sorted into streams by their numbers alone.

The rule (issue 21.3): the node keeps following the stream it follows while that stream stays
valid and on time; the messages of any other stream are refused (counted, and the newcomer said
once in the log); it fails over to another stream only when the followed one has delivered no
valid sample for ``stop_s`` (it stopped, or sends only NaN), and only to a stream whose sample is
valid. If the established stream resumes (it had stalled, on a loaded host), it is followed again
at its first valid sample: a stray one is obeyed at most while the established one is silent.
Motor off while no stream is followed is the plant's watchdog's business, not this one's.

Sorting by number: a message continues the stream whose last number is the largest below its
own, if the jump is one that publisher can make in the time since (lost samples: at most
``slack`` + twice its rate so far x the time elapsed); otherwise it begins a new stream. Two streams that interleave
(a stray that began at #1 while the followed is at #500) stay apart. The one ambiguity left: a
second publisher whose numbers lie just above the followed one's (within the jump allowed) is
taken for its continuation; with numbers only, nothing can tell them apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class Stream:
    """One run of increasing publication sequence numbers (one publisher, as far as can be told)."""
    ident: int
    last: int                    # its last sequence number
    heard_at: float              # when it was last heard of (any sample)
    valid_at: float              # when it last sent a valid sample (-inf: never)
    count: int = 0               # messages heard
    first: int = 0               # its first sequence number, and when it was heard
    first_at: float = 0.0
    refused: int = 0             # messages of it refused
    said: bool = False           # the newcomer has been said in the log


@dataclass
class Decision:
    """What to do with one message: ``admit`` it or not; ``event`` for the log (None, "first",
    "newcomer", "failover", "failback"); ``stream`` the message's stream; ``previous`` the one followed before
    a failover (or failback), with ``silent_s`` how long it had delivered no valid sample."""
    admit: bool
    stream: Stream | None
    event: str | None = None
    previous: Stream | None = None
    silent_s: float = 0.0


@dataclass
class StreamPolicy:
    """The follow-the-established-stream rule (see the module docstring). ``decide`` is called
    once per message with its sequence number (None or 0: unknown), the time it is handled and
    whether its sample is valid (finite and plausible)."""
    stop_s: float = 0.1          # the followed stream is lost after this long without a valid sample
    forget_s: float = 5.0        # a stream not followed is forgotten after this long unheard
    max_rate_hz: float = 2000.0  # the fastest a publisher is taken to publish (bounds a loss's jump)
    slack: int = 3               # a jump of this many numbers is always a loss, whatever the time
    streams: list[Stream] = field(default_factory=list)
    followed: Stream | None = None
    previous: Stream | None = None   # the established stream a failover left: followed again if it resumes
    forgotten: list[Stream] = field(default_factory=list)   # streams dropped by the last decide
    _next_ident: int = 1

    def decide(self, sequence: int | None, now: float, valid: bool = True) -> Decision:
        self.forgotten = [s for s in self.streams if s is not self.followed and now - s.heard_at > self.forget_s]
        if self.forgotten:
            self.streams = [s for s in self.streams if s not in self.forgotten]
            if self.previous in self.forgotten:
                self.previous = None
        if not sequence:              # nothing to tell publishers apart by: follow what comes
            return Decision(admit=True, stream=self.followed)
        stream = self._stream_of(sequence, now)
        stream.last, stream.heard_at, stream.count = sequence, now, stream.count + 1
        if valid:
            stream.valid_at = now
        if self.followed is None:
            self.followed = stream
            return Decision(admit=True, stream=stream, event="first")
        if stream is self.followed:
            return Decision(admit=True, stream=stream)
        silent = now - self.followed.valid_at
        if valid and stream is self.previous:      # the established stream is back: a hiccup, not a stop
            left, self.previous, self.followed = self.followed, None, stream
            return Decision(admit=True, stream=stream, event="failback", previous=left, silent_s=silent)
        if valid and silent > self.stop_s:
            if self.previous is None:              # the first failover away from the established one
                self.previous = self.followed
            previous, self.followed = self.followed, stream
            return Decision(admit=True, stream=stream, event="failover", previous=previous, silent_s=silent)
        stream.refused += 1
        event = None
        if not stream.said:
            stream.said = True
            event = "newcomer"
        return Decision(admit=False, stream=stream, event=event)

    def jump_allowed(self, stream: Stream, now: float) -> int:
        """The largest jump of numbers ``stream`` can make by ``now`` (samples lost since it was
        last heard): ``slack`` + twice its own rate so far (``max_rate_hz`` until it has been
        heard over 50 ms) x the time since."""
        span = stream.heard_at - stream.first_at
        rate = (stream.last - stream.first) / span if span > 0.05 else self.max_rate_hz
        return self.slack + math.ceil(2.0 * min(rate, self.max_rate_hz) * max(0.0, now - stream.heard_at))

    def _stream_of(self, sequence: int, now: float) -> Stream:
        best: Stream | None = None
        for s in self.streams:
            if s.last < sequence <= s.last + self.jump_allowed(s, now):
                if best is None or s.last > best.last or (s.last == best.last and s is self.followed):
                    best = s
        if best is None:
            best = Stream(self._next_ident, sequence - 1, now, -math.inf, first=sequence, first_at=now)
            self._next_ident += 1
            self.streams.append(best)
        return best
