"""The operator's warning while a loop falls behind (issue 21.8): the rate of late controls over
a sliding window of ticks, with hysteresis.

A late control is a tick at which the plant found no fresh answer to its last measurement and
applied the previous u again. A count in the final statistics says nothing to an operator while
it happens; this says it twice — once when the late fraction over the last ``window`` ticks
reaches ``warn_fraction``, once when it has fallen back to ``recover_fraction`` or below — and
never per tick, so a loop that keeps falling behind does not flood the log.
"""

from __future__ import annotations

from collections import deque


class LateControlRate:
    """Late controls over the last ``window`` ticks; :meth:`tick` returns ``"behind"`` when the
    fraction reaches ``warn_fraction``, ``"recovered"`` when it is back at or below
    ``recover_fraction``, else None."""

    def __init__(self, window: int = 100, warn_fraction: float = 0.1, recover_fraction: float = 0.02):
        if window < 1:
            raise ValueError(f"window must be at least 1 tick, not {window}")
        if not 0.0 <= recover_fraction < warn_fraction <= 1.0:
            raise ValueError(f"need 0 <= recover_fraction ({recover_fraction}) < warn_fraction "
                             f"({warn_fraction}) <= 1")
        self.window = window
        self._warn = warn_fraction * window
        self._recover = recover_fraction * window
        self._ticks: deque[bool] = deque(maxlen=window)
        self.late_in_window = 0
        self.behind = False
        self.warnings = 0          # times the loop was said to fall behind

    def tick(self, late: bool) -> str | None:
        if len(self._ticks) == self.window:
            self.late_in_window -= self._ticks[0]
        self._ticks.append(late)
        self.late_in_window += late
        if not self.behind and len(self._ticks) == self.window and self.late_in_window >= self._warn:
            self.behind = True
            self.warnings += 1
            return "behind"
        if self.behind and self.late_in_window <= self._recover:
            self.behind = False
            return "recovered"
        return None

    @property
    def fraction(self) -> float:
        return self.late_in_window / max(1, len(self._ticks))


__all__ = ["LateControlRate"]
