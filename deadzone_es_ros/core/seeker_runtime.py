"""The extremum seeker's behaviour between its topics, ROS-free: what it publishes on each θ.

:class:`LockstepSeeker` and :class:`RealtimeSeeker` are the two pacings of one
:class:`SeekerRuntime` (chosen once from ``mode``, :data:`SEEKER_PACINGS`); the
``extremum_seeker`` node (:mod:`deadzone_es_ros.ros.nodes.extremum_seeker`) only forwards its
inputs and publishes what this returns.

On each θ(k): every series the topology table has the seeker publish (δ(k+1) first, the
controller waits for it; then δ̂(k+1), J(k), ξ(k), eqs 3.3–3.15) from the fields of
:class:`~.extremum_seeker.SeekerOutput` of the same names (:func:`seeker_series`: a series with
no such field is refused at start-up, never published as zeros). A rejected θ advances the
dither's phase without a sample and holds δ̂ and every other series.

Real time: θ silent for ``stale_periods``·Ts of wall time freezes adaptation until N fresh
samples have refilled the cost window (the policy is the core seeker's,
:meth:`~.extremum_seeker.ExtremumSeeker.theta_silent`); the /theta period jitter is measured
from the reception stamps.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from .config import ExperimentConfig
from .extremum_seeker import ExtremumSeeker, SeekerOutput
from .summary import Histogram
from .topology import published_by

#: The node that publishes the seeker's series (topology.NODES).
SEEKER_NODE = "extremum_seeker"


def seeker_series(topics=None) -> tuple[str, ...]:
    """The series the seeker publishes, in the table's order (δ first); each must be a field of
    :class:`SeekerOutput` (what :meth:`ExtremumSeeker.step` computes): a ValueError naming the
    topic otherwise (a new series topic without the line that computes it)."""
    topics = published_by(SEEKER_NODE) if topics is None else topics
    fields = {f.name for f in dataclasses.fields(SeekerOutput)}
    series = []
    for topic in topics:
        if topic.series is None or topic.series not in fields:
            raise ValueError(f"topic {topic.name} of {SEEKER_NODE} has series {topic.series!r}, which "
                             f"ExtremumSeeker.step does not compute (SeekerOutput has {', '.join(sorted(fields))}): "
                             "add the field to SeekerOutput in core/extremum_seeker.py and the line that "
                             "computes it")
        series.append(topic.series)
    if not series or series[0] != "delta":
        raise ValueError(f"{SEEKER_NODE} must publish /delta first (the controller waits for it)")
    return tuple(series)


class SeekerRuntime:
    """The seeker and what it answers; ``log(level, line)``."""

    lockstep = True
    measures_jitter = False      # whether the node passes each θ's reception stamps (received)

    def __init__(self, config: ExperimentConfig, seeker: ExtremumSeeker,
                 log: Callable[[str, str], None] | None = None, clock_s: Callable[[], float] = time.monotonic):
        self.seeker = seeker
        self.series = seeker_series()
        self.log = log or (lambda level, line: None)
        self.clock_s = clock_s
        self.ready = False
        self.held = {name: 0.0 for name in self.series}    # the last values, held for a rejected θ
        self.last_theta_s: float | None = None
        # real time: |Δt − Ts| between the θ samples as this node's reader received them (its
        # reception stamps): the period jitter where θ is used, 1 µs bins to 100 ms
        self.theta_jitter_us = Histogram(width=1.0, bins=100_000)
        self.period_ns = int(round(config.sample_time * 1e9))
        self._previous: tuple[int | None, int | None, int | None] = (None, None, None)

    def listening(self) -> bool:
        """Whether a θ is handled now (lockstep: only once the node has started)."""
        return self.ready

    def received(self, received_ns: int | None, sequence: int | None, source_ns: int | None) -> None:
        """One θ's reception stamps (its reader's; real time, :attr:`measures_jitter`): the
        interval from the previous θ counts when the two were consecutive publications
        sent about one period apart (their source stamps within Ts/2 of Ts): a lost sample or a
        plant that skipped periods is no jitter, as at its side."""
        if not received_ns:
            return
        previous_received, previous_sequence, previous_source = self._previous
        self._previous = (received_ns, sequence, source_ns)
        if previous_received is None:
            return
        if sequence and sequence != (previous_sequence or 0) + 1:
            return                                  # a sample lost between them
        period = self.period_ns
        if source_ns and previous_source and abs(source_ns - previous_source - period) > period // 2:
            return                                  # the plant skipped periods (a stall of its own)
        self.theta_jitter_us.add(abs(received_ns - previous_received - period) / 1e3)

    def theta(self, value: float | None) -> dict[str, float]:
        """θ(k) (None: rejected by the node's guard): the value of every series to publish."""
        seeker = self.seeker
        self.last_theta_s = self.clock_s()
        if value is not None:
            refilling = seeker.refill > 0
            out = seeker.step(np.array([value]))
            if refilling and seeker.refill == 0:
                self.log("info", "adaptation resumed")
            self.held = values = {name: float(getattr(out, name)[0]) for name in self.series}
            return values
        values = dict(self.held)                         # held J, ξ, …
        values["delta"] = float(seeker.skip()[0])        # hold δ̂, keep the dither phase
        values["delta_hat"] = float(seeker.delta_hat[0])
        return values

    def check_stale(self) -> None:
        """Real time, from a steady timer: θ silent too long freezes adaptation (said once)."""
        if self.last_theta_s is None:
            return
        silent = self.clock_s() - self.last_theta_s
        seeker = self.seeker
        if seeker.theta_silent(silent):
            self.log("warning",
                     f"/theta silent for {silent:.3f} s (> stale_periods x sample_time = "
                     f"{seeker.config.stale_after_s:g} s): adaptation frozen at delta_hat = "
                     f"{float(seeker.delta_hat[0]):.6g} until {seeker.refill} fresh samples have arrived")

    def report(self) -> dict:
        """δ̂ now; the /theta period jitter as received (real time; empty in lockstep)."""
        jitter = self.theta_jitter_us
        return {"delta_hat": float(self.seeker.delta_hat[0]), "theta_receive_jitter_us": jitter.distribution(),
                "theta_receive_jitter_bins": jitter.sparse()}


class LockstepSeeker(SeekerRuntime):
    """Answers θ only once started (its δ(0) is out)."""


class RealtimeSeeker(SeekerRuntime):
    """Answers whatever arrives; measures the /theta period jitter as received."""

    lockstep = False
    measures_jitter = True

    def listening(self) -> bool:
        return True


#: The pacing of each ``mode`` (topology.MODES).
SEEKER_PACINGS = {"lockstep": LockstepSeeker, "realtime": RealtimeSeeker}

__all__ = ["SEEKER_NODE", "seeker_series", "SeekerRuntime", "LockstepSeeker", "RealtimeSeeker", "SEEKER_PACINGS"]
