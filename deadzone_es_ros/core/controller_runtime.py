"""The controller's behaviour between its topics, ROS-free: when u(k) is computed and published.

:class:`LockstepController` and :class:`RealtimeController` are the two pacings of one
:class:`ControllerRuntime` (chosen once from ``mode``, :data:`CONTROLLER_PACINGS`); the
``controller`` node (:mod:`deadzone_es_ros.ros.nodes.controller`) only forwards its inputs.

Lockstep: u(k) = D̂_δ(k)(−K x̂(k|k−1)) (eqs 2.2, 4.13) is published as soon as δ(k) is held and
measurement(k−1) is processed; measurement(k) advances x̂ to x̂(k+1|k). Real time: each
measurement updates x̂, then u is computed with the latest δ and published; a measurement older
than half a period when it is handled may have a backlog behind it (this process was
stalled): the queued ones are taken first (``take_backlog``), each updating the estimate, and
only the newest is answered.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Callable

import numpy as np

from .command_stamp import NO_MEASUREMENT
from .config import ExperimentConfig
from .lqg import LqgController
from .summary import Histogram


class ControllerRuntime:
    """The LQG + dead-zone inverse and what it answers. ``publish(u, excitation)`` sends one
    step's u(k) (first: the plant waits for it) and r¹(k)."""

    lockstep = True

    def __init__(self, config: ExperimentConfig, controller: LqgController,
                 publish: Callable[[float, float], None]):
        self.controller = controller
        self.outputs = controller.design.C.shape[0]
        self.publish = publish
        self.ready = False
        self.k = 0                       # index of the next u to publish
        self.u_last = np.zeros(1)        # the u command fed to the filter's update
        self.delta_latest: np.ndarray | None = None    # last valid δ
        # real time: the stamp of the measurement the u being published answers (the node's
        # /u_stamped; NO_MEASUREMENT for u(0), core.command_stamp)
        self.answers_ns = NO_MEASUREMENT
        self.backlog_skipped = 0         # real time: measurements taken in a catch-up and not answered
        # real time: measurement received (its reader's stamp) → u published, 1 µs bins to 100 ms
        self.answer_us = Histogram(width=1.0, bins=100_000)

    def publish_u(self, delta: np.ndarray) -> None:
        u = self.controller.command(delta)
        self.u_last = u
        self.k += 1
        self.publish(float(u[0]), float(self.controller.last_excitation))

    def update(self, y: np.ndarray | None, u_applied: float) -> None:
        """measurement(k): x̂ → x̂(k+1|k) (None: a rejected sample, the filter update is skipped)."""
        if y is not None:
            self.controller.update(y, self.u_last, np.array([u_applied]))

    def start(self) -> None:
        self.ready = True
        self.try_publish()

    def report(self) -> dict:
        return {"published_u": self.k, "answer_us": self.answer_us.distribution(),
                "backlog_skipped": self.backlog_skipped}


class LockstepController(ControllerRuntime):
    """u(k) once δ(k) is here and measurement(k−1) is processed."""

    def __init__(self, config, controller, publish, **_):
        super().__init__(config, controller, publish)
        self.measured = 0                # measurements processed (must be == k before u(k))
        self.deltas: deque[np.ndarray] = deque()   # δ(k), δ(k+1), … not used yet

    def try_publish(self) -> None:
        while self.ready and self.deltas and self.measured == self.k:
            self.publish_u(self.deltas.popleft())

    def delta(self, value: float | None) -> None:
        """δ(k+1) arrived (None: rejected, the last valid δ stands in for it)."""
        if value is not None:
            self.delta_latest = np.array([value])
        if self.delta_latest is None:
            self.delta_latest = np.zeros(1)
        self.deltas.append(self.delta_latest.copy())
        self.try_publish()

    def measurement(self, y, u_applied: float, stamp_ns: int, received_ns: int | None) -> None:
        self.update(y, u_applied)
        self.measured += 1
        self.try_publish()


class RealtimeController(ControllerRuntime):
    """Answers the newest measurement with the latest δ, whoever else is up (starts without
    compensation, δ = 0, until the seeker speaks)."""

    lockstep = False

    def __init__(self, config, controller, publish, take_backlog: Callable[[], int] = lambda: 0,
                 wall_clock_ns: Callable[[], int] = time.time_ns, answered: Callable[[], object] = lambda: None):
        super().__init__(config, controller, publish)
        self.delta_latest = np.zeros(1)
        self.take_backlog = take_backlog
        self.wall_clock_ns = wall_clock_ns
        self.answered = answered          # after each answer (the node's garbage collection)
        # The stamp only decides whether to look for a backlog (a clock offset between hosts, or a
        # replay's old stamps, makes it look more or less often); what is answered is the newest held.
        self.stale_after_ns = int(round(config.sample_time * 1e9)) // 2
        self._catching_up = False

    def try_publish(self) -> None:
        """Only u(0), which starts the plant's clock; later u answer measurements."""
        if self.ready and self.k == 0 and self.delta_latest is not None:
            self.publish_u(self.delta_latest)

    def delta(self, value: float | None) -> None:
        if value is not None:
            self.delta_latest = np.array([value])
        self.try_publish()

    def measurement(self, y, u_applied: float, stamp_ns: int, received_ns: int | None) -> None:
        """Update x̂; answer (unless taken in a catch-up); ``stamp_ns``: the plant's stamp (system
        clock; the answer carries it back, :attr:`answers_ns`), ``received_ns``: when this
        process received it (system clock, or None)."""
        self.update(y, u_applied)
        self.answers_ns = stamp_ns       # after a catch-up: the newest measurement taken
        if self._catching_up:
            self.backlog_skipped += 1
            return
        if self.wall_clock_ns() - stamp_ns > self.stale_after_ns:
            self._catching_up = True
            try:             # the measurements queued behind this one update the estimate, in order
                self.take_backlog()
            finally:
                self._catching_up = False
        self.publish_u(self.delta_latest)
        if received_ns:      # the controller's share of the control latency (system clock)
            self.answer_us.add((self.wall_clock_ns() - received_ns) / 1e3)
        self.answered()      # u is out; the next measurement is a period away


#: The pacing of each ``mode`` (topology.MODES).
CONTROLLER_PACINGS = {"lockstep": LockstepController, "realtime": RealtimeController}

__all__ = ["ControllerRuntime", "LockstepController", "RealtimeController", "CONTROLLER_PACINGS"]
