"""Which measurement a command answers (issue 21.8): the stamped command of the real-time loop.

A plain ``/u`` (``std_msgs/Float64``) carries no stamp: the plant can only call a u fresh
because it *arrived* after the last measurement was sent. A controller running a whole period
behind — answering measurement(k−1) after measurement(k) went out — then looks on time at
every tick, and its control latency looks like a few hundred µs instead of more than Ts.

In real time the controller therefore also publishes ``/u_stamped`` (``sensor_msgs/JointState``:
``effort[0]`` = u, ``header.stamp`` = the stamp of the ``/measurement`` it answers, copied
verbatim, :data:`NO_MEASUREMENT` for u(0), which answers none), first, then ``/u`` unchanged for
today's users. The plant compares the stamp only with stamps it sent itself, so no clock has to
agree with another host's:

* the stamp of the last measurement sent: a fresh answer (:data:`FRESH`);
* an older one: a stale answer (:data:`STALE`) — applied (it is the controller's newest u, and
  it keeps the watchdog quiet), but the tick counts a late control, although it arrived inside
  the period;
* a newer one, which this plant never sent (the controller answers another plant's
  measurements, or a replay): :data:`UNMATCHED`, applied, never fresh.

While stamped commands arrive the plant ignores plain ``/u`` (the same command, sent twice);
once none has come for ``live_s`` (an older controller, a user's own that only sends ``/u``)
plain ``/u`` is applied again, with today's arrival rule (:meth:`AnswerStamps.follows_stamped`).

ROS-free: :class:`deadzone_es_ros.core.plant_loop.RealtimePacing` holds one
(``tests/test_command_stamp.py``).
"""

from __future__ import annotations

from collections import deque

#: The stamp of u(0), which answers no measurement (the controller's first u closes the loop).
NO_MEASUREMENT = 0
FRESH, STALE, UNMATCHED = "fresh", "stale", "unmatched"
#: Measurements whose (stamp, send time) are kept, for the latency of a stale answer.
SENT_KEPT = 64


class AnswerStamps:
    """The stamps of the measurements this plant sent, and how a stamped command relates to
    them (:meth:`judge`); whether stamped commands are arriving (:meth:`follows_stamped`)."""

    def __init__(self, live_s: float, kept: int = SENT_KEPT):
        if not live_s > 0:
            raise ValueError(f"live_s must be > 0, got {live_s}")
        self.live_ns = int(round(live_s * 1e9))
        self._sent: deque[tuple[int, int]] = deque(maxlen=kept)     # (stamp_ns, sent_ns), oldest first
        self._stamped_at_ns: int | None = None      # arrival of the last stamped command
        self.stamped_seen = False

    @property
    def last_stamp_ns(self) -> int | None:
        """The stamp of the last measurement sent (None: none yet)."""
        return self._sent[-1][0] if self._sent else None

    def sent(self, stamp_ns: int, sent_ns: int) -> None:
        """Measurement stamped ``stamp_ns`` is being published at ``sent_ns`` (monotonic)."""
        self._sent.append((stamp_ns, sent_ns))

    def judge(self, stamp_ns: int) -> tuple[str, int | None]:
        """(:data:`FRESH` | :data:`STALE` | :data:`UNMATCHED`, when the measurement answered was
        sent, or None where it is not known): a command answering the measurement stamped
        ``stamp_ns``. Before any measurement was sent every command is fresh (u(0))."""
        last = self.last_stamp_ns
        if last is None:
            return FRESH, None
        if stamp_ns == last:
            return FRESH, self._sent[-1][1]
        if stamp_ns > last:
            return UNMATCHED, None
        for stamp, sent_ns in reversed(self._sent):
            if stamp == stamp_ns:
                return STALE, sent_ns
        return STALE, None

    def stamped_arrived(self, arrived_ns: int) -> None:
        """A stamped command (valid or not) reached the plant at ``arrived_ns`` (monotonic)."""
        self._stamped_at_ns = arrived_ns
        self.stamped_seen = True

    def follows_stamped(self, now_ns: int) -> bool:
        """Whether a plain u arriving at ``now_ns`` is the duplicate of a stamped one (ignored):
        a stamped command came within ``live_s``. An older controller, or a user's own that
        sends only ``/u``, is followed on ``/u`` as before."""
        at = self._stamped_at_ns
        return at is not None and now_ns - at <= self.live_ns


__all__ = ["NO_MEASUREMENT", "FRESH", "STALE", "UNMATCHED", "SENT_KEPT", "AnswerStamps"]
