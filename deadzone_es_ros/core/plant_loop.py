"""The plant loop: any :class:`~.driver.PlantDriver` behind one safety layer, on one of two pacings.

ROS-free (no rclpy): the plant node (:mod:`deadzone_es_ros.ros.nodes.plant`) only wires it to
its topics. Tests drive it with a fake driver, fake outputs and an injected clock
(``tests/test_plant_loop.py``).

**The safety layer** (:class:`PlantLoop`), the same for the simulated WHEEL and for a robot:

* watchdog — no valid u for ``command_timeout`` (real time): the command becomes
  :meth:`PlantLoop.motor_off_command` until u returns, said once each way: once the controller
  has been in charge, the fallback stabiliser's u (``plant.on_command_loss: fallback``, the
  default: :class:`~.fallback.FallbackStabiliser`, the LQG of §4.3 without compensation, whose
  filter follows every real-time tick, predict-only on a tick the driver failed), else u = 0
  (motor off; before the first u, and with ``plant.on_command_loss: motor_off``);
* stamped commands — real time: a u on ``/u_stamped`` carries the stamp of the measurement it
  answers; it is fresh only if that is the last measurement sent, an answer to an older one is
  applied but its tick is a late control (:mod:`~.command_stamp`); plain ``/u`` (an older
  controller, a user's own) is fresh when it arrived after the last measurement, and is ignored
  while stamped commands arrive;
* late-control rate — real time: the fraction of ticks without a fresh u over the last
  ``plant.late_window`` s (:class:`~.late_rate.LateControlRate`): a warning when it reaches
  ``plant.late_warn_fraction``, a line when it is back at ``plant.late_recover_fraction``;
* saturation — the command is clipped to ±``actuator_limit`` before the driver sees it;
* tilt stop — |θ(k)| beyond ``tilt_limit`` (or θ not finite): the sample is delivered, the
  outputs are flushed and :class:`TiltStop` (exit status 3) ends the run;
* stall policy — a tick a whole period or more late skips the periods it missed (counted in
  ``missed_steps``), never replaying them with a stale u; the plant's own absence is not
  counted as the controller's silence (:func:`silence_start_after_stall`);
* statistics — late controls (a tick without a fresh u), control latency (measurement sent →
  u received; for a stamped u, from the measurement it answers), stale and unmatched answers,
  tick lateness against t_0 + k Ts, send-period jitter, driver errors.

**Hooks** (methods a subclass or the lead's safety additions override; each is called from
exactly one place): :meth:`PlantLoop.motor_off_command` (what the watchdog applies while u is
missing: 0 here, a fallback stabiliser there), :meth:`PlantLoop.late_control` (a tick without a
fresh u), :meth:`PlantLoop.stalled` (a tick that skipped periods), :meth:`PlantLoop.driver_failed`
(a :class:`~.driver.DriverError`), :meth:`PlantLoop.check_tilt`.

**Pacing**, chosen once from ``mode`` (:data:`PACINGS`): :class:`LockstepPacing` steps once per
u and publishes /clock (simulated time, t_k = k·round(Ts·1e9) ns); :class:`RealtimePacing` steps
at absolute deadlines of a schedule (:class:`deadzone_es_ros.ros.realtime.PeriodicSchedule`
in the node, a fake one in tests), applying the latest valid u.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Callable, Protocol

from .command_stamp import FRESH, STALE, AnswerStamps
from .config import ExperimentConfig
from .driver import DriverError, DriverSample, PlantDriver
from .fallback import FallbackStabiliser
from .late_rate import LateControlRate
from .summary import Histogram

TILT_EXIT_STATUS = 3
#: Real time: late controls and stalls whose times the report keeps (the counts go on).
EVENTS_KEPT = 1000


class TiltStop(Exception):
    """|θ| beyond ``tilt_limit``: the run ends with exit status 3."""

    status = TILT_EXIT_STATUS


class PlantOutputs(Protocol):
    """What the loop publishes through (the node's publishers; a list in tests)."""

    def publish_measurement(self, y: tuple[float, ...], u_applied: float, stamp_ns: int) -> None:
        """y(k) + [u_applied], stamped ``stamp_ns`` (ROS time: simulated t_k in lockstep, the
        deadline on the system clock in real time)."""

    def publish_theta(self, theta: float) -> None: ...

    def publish_clock(self, k: int) -> None:
        """Lockstep: simulated time t_k."""

    def prepare_messages(self) -> None:
        """Real time, between two steps: build the next step's messages."""

    def flush(self) -> None:
        """Before a stop: let what was published reach its readers."""


def silence_start_after_stall(silence_start_s: float, last_u_s: float | None, away_s: float, now_s: float) -> float:
    """When the controller's silence counts from, once the plant resumes after a stall of its own
    that skipped ``away_s`` of periods: from its last u (or from when the plant began asking, if
    later), moved on by the time the plant was away, never beyond now. The plant's absence is no
    silence of the controller's, but what came before it still counts: a plant that keeps missing
    a period now and then (a loaded host) still trips its watchdog when the controller is gone."""
    start = silence_start_s if last_u_s is None else max(last_u_s, silence_start_s)
    return min(start + away_s, now_s)


class PlantLoop:
    """The safety layer around one driver, and the statistics (see the module docstring)."""

    def __init__(self, config: ExperimentConfig, driver: PlantDriver, outputs: PlantOutputs,
                 log: Callable[[str, str], None] | None = None):
        params = config.parameters
        self.driver = driver
        self.outputs = outputs
        self.log = log or (lambda level, line: None)       # log(level, line), level info|warning|error
        self.names = list(driver.output_names) + ["u_applied"]
        self.steps = config.steps
        self.sample_time = config.sample_time
        self.step_ns = int(round(config.sample_time * 1e9))
        self.tilt_limit = config.plant.tilt_limit
        self.actuator_limit = config.plant.actuator_limit
        self.command_timeout = params["command_timeout"]
        self.config = config
        self.on_command_loss = params["plant.on_command_loss"]
        self.fallback: FallbackStabiliser | None = None       # real time only (arm_realtime)
        self.late_rate: LateControlRate | None = None         # real time only (arm_realtime)
        self.u_ever = False        # a valid u has come once: the controller has been in charge
        self.fallback_takeovers = 0
        self.fallback_ticks = 0
        self.late_warnings = 0
        self.stale_answers = 0     # real time: stamped u answering an older measurement than the last sent
        self.unmatched_answers = 0     # ... a measurement this plant never sent
        self.plain_u_ignored = 0   # ... plain /u while stamped commands arrive (the same u twice)
        self.k = 0                 # samples published
        self.running = False
        # the command and what on_u shares with the real-time loop thread (under lock)
        self.lock = threading.Lock()
        self.u_last = 0.0          # last valid u (applied when a u is rejected / missing)
        self.u_fresh = False       # a new u arrived since the last real-time tick
        self.last_u_s: float | None = None     # monotonic time of the last valid u (real time)
        self.last_publish_ns: int | None = None
        self.asking_since_s = 0.0  # the loop started or resumed after a stall of its own
        self.motor_off = False
        # statistics
        self.late_controls = 0
        self.missed_steps = 0
        self.watchdog_trips = 0
        self.driver_failures = 0
        self.late_at_ns: list[int] = []
        self.stalls_at: list[tuple[int, int]] = []
        self.latencies_us = Histogram(width=10.0, bins=10_000)     # 10 µs bins to 100 ms: fixed memory
        self.lateness_us = Histogram(width=1.0, bins=100_000)      # tick vs its deadline t0 + k Ts, 1 µs bins
        self.send_jitter_us = Histogram(width=1.0, bins=100_000)   # |Δt − Ts| of the /measurement publications
        self._driver_failing = False
        self._fallback_since = 0   # fallback_ticks when the fallback last took over
        self._fallback_u = 0.0     # u_fb(k) = −K x̂(k|k−1), computed after step k−1 (x̂(0|−1) = 0)

    def arm_realtime(self) -> None:
        """Real time (the pacing calls it once): the fallback stabiliser (``plant.on_command_loss:
        fallback``) and the late-control rate. Lockstep has neither: no watchdog, no wall time,
        its steps bit for bit the offline simulator's."""
        params = self.config.parameters
        if self.on_command_loss == "fallback" and self.fallback is None:
            from .loop import build_design         # the controller's design (§4.3), on controller.design_model
            self.fallback = FallbackStabiliser(build_design(self.config))
        window = max(1, int(round(params["plant.late_window"] / self.sample_time)))
        self.late_rate = LateControlRate(window, params["plant.late_warn_fraction"],
                                         params["plant.late_recover_fraction"])

    # -- the safety layer ------------------------------------------------------------------
    def saturate(self, u: float) -> float:
        """u clipped to ±``actuator_limit`` (NaN never gets here: the node's guard rejects it)."""
        limit = self.actuator_limit
        return min(max(u, -limit), limit)

    def fallback_in_charge(self) -> bool:
        """The watchdog's command is the fallback stabiliser's: armed, and the controller has
        been in charge once (before the first u the motor stays off)."""
        return self.fallback is not None and self.u_ever

    def motor_off_command(self, now_s: float) -> float:
        """Hook: the command while no valid u has come for ``command_timeout``: the fallback
        stabiliser's u_fb(k) = −K x̂(k|k−1) (eq 4.13, δ = 0) where it is in charge, else 0 (motor off)."""
        if self.fallback_in_charge():
            self.fallback_ticks += 1
            return self._fallback_u
        return 0.0

    def late_control(self, now_ns: int) -> None:
        """Hook: a real-time tick without a fresh u (the controller missed this period)."""
        self.late_controls += 1
        if len(self.late_at_ns) < EVENTS_KEPT:
            self.late_at_ns.append(now_ns)

    def watchdog(self, now: float) -> float:
        """The u to apply now: the latest valid one, or :meth:`motor_off_command` after
        ``command_timeout`` without one."""
        with self.lock:
            fresh, last_u_s, u_last = self.u_fresh, self.last_u_s, self.u_last
            self.u_fresh = False
        if self.k > 0:
            if not fresh:
                self.late_control(round(now * 1e9))
            if self.late_rate is not None:
                self._watch_late_rate(not fresh)
        # the controller's silence counts from its last u, or from when the plant (re)started asking
        timed_out = last_u_s is None or now - max(last_u_s, self.asking_since_s) > self.command_timeout
        if timed_out and not self.motor_off:
            self.motor_off = True
            silent = "no valid u" if last_u_s is None else f"no valid u for {now - last_u_s:.3f} s"
            if self.fallback_in_charge():
                self.watchdog_trips += last_u_s is not None
                self.fallback_takeovers += 1
                self._fallback_since = self.fallback_ticks
                self.log("warning", f"controller silent ({silent}, command_timeout {self.command_timeout:g} s): "
                                    "fallback stabiliser in charge (LQG without compensation) until u returns")
            elif last_u_s is not None:
                self.watchdog_trips += 1
                self.log("error", f"{silent} (> command_timeout "
                                  f"{self.command_timeout:g} s): motor off (u = 0) until u returns")
        elif not timed_out and self.motor_off:
            self.motor_off = False
            if self.fallback_in_charge() and self.fallback_takeovers:
                held = self.fallback_ticks - self._fallback_since
                self.log("info", f"u is back: applying it (the fallback stabiliser held the robot for {held} "
                                 f"ticks, {held * self.sample_time:.2f} s)")
            else:
                self.log("info", "u is back: applying it")
        return self.motor_off_command(now) if timed_out else u_last

    def _watch_late_rate(self, late: bool) -> None:
        """One real-time tick for the late-control rate: said when the loop falls behind and
        when it recovers (:class:`~.late_rate.LateControlRate`), never per tick."""
        rate = self.late_rate
        event = rate.tick(late)
        if event is None:
            return
        seconds = rate.window * self.sample_time
        if event == "behind":
            self.late_warnings += 1
            stale = (f"; {self.stale_answers} u answered an older measurement than the last (/u_stamped)"
                     if self.stale_answers else "")
            self.log("warning", f"falling behind: {rate.late_in_window} of the last {rate.window} ticks "
                                f"({seconds:g} s) had no fresh u (late controls: the last u applied again); "
                                f"{self.late_controls} in all{stale}")
        else:
            self.log("info", f"caught up: {rate.late_in_window} late controls in the last {rate.window} ticks "
                             f"({seconds:g} s); {self.late_controls} in all")

    def stalled(self, tick) -> None:
        """Hook: the tick skipped ``tick.missed`` periods (this process was away): counted, never replayed."""
        self.missed_steps += tick.missed
        if len(self.stalls_at) < EVENTS_KEPT:
            self.stalls_at.append((tick.now_ns, tick.missed))
        if tick.missed >= 10:
            self.log("warning", f"stalled for {tick.missed} periods: skipped to now (never replayed with a "
                                f"stale u); {self.missed_steps} steps missed in all")

    def driver_failed(self, exc: DriverError) -> None:
        """Hook: the driver's link failed for this step: counted, nothing published; said once
        per run of failures."""
        self.driver_failures += 1
        if not self._driver_failing:
            self._driver_failing = True
            self.log("error", f"driver: {exc}; nothing published for this step (watchdog and tilt stop "
                              "stay in charge)")

    def check_tilt(self, theta: float, k: int) -> None:
        """|θ(k)| beyond ``tilt_limit`` (or non-finite): stop, with θ(k) delivered, status 3."""
        if math.isfinite(theta) and abs(theta) <= self.tilt_limit:
            return
        self.running = False
        self.log("error", f"tilt limit exceeded: |theta| = {abs(theta):.4g} rad > tilt_limit {self.tilt_limit:g} "
                          f"at step {k}; stopping the plant")
        self.outputs.flush()
        raise TiltStop("tilt limit exceeded")

    def complete(self) -> bool:
        """The run has its ``simulation.t_end`` of samples: stop stepping (said once)."""
        if self.k < self.steps:
            return False
        if self.running:
            self.running = False
            self.log("info", f"experiment complete after {self.k} steps")
        return True

    def apply(self, u: float) -> DriverSample | None:
        """The driver's step with the saturated u; None if its link failed (counted; the
        fallback stabiliser, real time, then predicts from the input sent)."""
        sent = self.saturate(u)
        try:
            sample = self.driver.step(sent)
        except DriverError as exc:
            self.driver_failed(exc)
            if self.fallback is not None:
                self.fallback.predict(sent)
                self._fallback_u = self.fallback.command()
            return None
        self._driver_failing = False
        return sample

    def follow(self, sample: DriverSample, u: float) -> None:
        """Real time, after step k's publication (off the path from the deadline to it): the
        fallback stabiliser's filter takes y(k) and the input applied, and its next command
        u_fb(k+1) = −K x̂(k+1|k) is ready for the watchdog."""
        fallback = self.fallback
        if fallback is not None:
            fallback.observe(sample.y, self.applied_input(sample, u))
            self._fallback_u = fallback.command()

    def next_sample(self, u: float) -> tuple[int, DriverSample] | None:
        """Step k of the run with u: (k, the driver's sample), k counted as published; None once
        the run is complete or when the driver's link failed this step (counted)."""
        if self.complete():
            return None
        sample = self.apply(u)
        if sample is None:
            return None
        k = self.k
        self.k = k + 1
        return k, sample

    def applied_input(self, sample: DriverSample, u: float) -> float:
        """What /measurement reports as applied: the hardware's value, or the command actually
        sent after the safety layer where the hardware does not know it."""
        return self.saturate(u) if sample.u_applied is None else sample.u_applied

    # -- report --------------------------------------------------------------------------------
    def report(self) -> dict:
        return {"ticks": self.k, "late_controls": self.late_controls, "missed_steps": self.missed_steps,
                "watchdog_trips": self.watchdog_trips, "driver_failures": self.driver_failures,
                "control_latency_us": self.latencies_us.percentiles()}

    def realtime_report(self) -> dict:
        """Real time: distributions (p50 … p99.9, max, and the histogram's non-empty bins) of the
        control latency, of each tick's lateness against t_0 + k Ts and of the send period jitter
        |Δt − Ts| of /measurement."""
        return {"on_command_loss": self.on_command_loss, "fallback_takeovers": self.fallback_takeovers,
                "fallback_ticks": self.fallback_ticks, "late_warnings": self.late_warnings,
                "stale_answers": self.stale_answers, "unmatched_answers": self.unmatched_answers,
                "plain_u_ignored": self.plain_u_ignored,
                "control_latency_us": self.latencies_us.distribution(),
                "tick_lateness_us": self.lateness_us.distribution(),
                "send_period_jitter_us": self.send_jitter_us.distribution(),
                "histograms": {"control_latency_us": self.latencies_us.sparse(),
                               "tick_lateness_us": self.lateness_us.sparse(),
                               "send_period_jitter_us": self.send_jitter_us.sparse()},
                "late_at_ns": self.late_at_ns, "stalls_at": self.stalls_at}


class LockstepPacing:
    """One step per u (the next of the controller's publications), in simulated time: θ(k),
    measurement(k) stamped t_k, then /clock(t_{k+1}). No watchdog (there is no wall time): a
    rejected u is replaced by the last valid one."""

    mode = "lockstep"
    lockstep = True            # publishes /clock, waits for its peers, one step per message
    takes_commands = False     # the executor delivers /u

    def __init__(self, loop: PlantLoop):
        self.loop = loop

    def command(self, u: float | None, arrived_ns: int | None = None) -> None:
        """A u arrived (None: rejected by the node's guard): step with it, or with the last valid u."""
        loop = self.loop
        if u is not None:
            loop.u_last = u
            loop.u_fresh = True
        if loop.running:
            self.step(loop.u_last)

    def start(self) -> None:
        """The peers are matched: /clock(0), and step on u(0) if it came while matching."""
        loop = self.loop
        loop.running = True
        loop.outputs.publish_clock(0)
        if loop.u_fresh:
            self.step(loop.u_last)

    def step(self, u: float) -> None:
        loop = self.loop
        stepped = loop.next_sample(u)
        if stepped is None:
            return
        k, sample = stepped
        outputs = loop.outputs
        # The critical path first: θ → seeker → δ → controller is two hops, the measurement the
        # controller also needs is one.
        outputs.publish_theta(sample.theta)
        outputs.publish_measurement(sample.y, loop.applied_input(sample, u), k * loop.step_ns)
        loop.check_tilt(sample.theta, k)
        if loop.k < loop.steps:
            outputs.publish_clock(loop.k)
        else:
            loop.complete()

    def stop(self) -> None:
        pass


class RealtimePacing:
    """Steps at the absolute deadlines of ``schedule`` (``wait(should_stop) -> Tick | None``;
    a tick has ``index``, ``deadline_ns``, ``now_ns``, ``missed``, ``late_ns``), on its own
    thread (:meth:`run`), whatever the others do, applying the latest valid u (the watchdog's).
    Commands are taken by ``take_commands()`` just before each tick applies one, as a robot
    driver reads its command buffer on its own clock. Stamps are the deadlines
    (CLOCK_MONOTONIC)."""

    mode = "realtime"
    lockstep = False
    takes_commands = True      # the loop thread takes /u_stamped and /u itself (take_commands) just before a tick

    def __init__(self, loop: PlantLoop, clock_ns: Callable[[], int] = time.monotonic_ns,
                 wall_clock_ns: Callable[[], int] = time.time_ns):
        self.loop = loop
        self.clock_ns = clock_ns
        self.wall_clock_ns = wall_clock_ns
        self._wall_offset_ns = wall_clock_ns() - clock_ns()
        self.take_commands: Callable[[], int] = lambda: 0
        self.between_steps: Callable[[], None] = lambda: None     # GC safe point, in the node
        self._u_seen = False
        self.stamps = AnswerStamps(live_s=max(loop.command_timeout, 0.1))   # the input gate's liveness
        self.stop_event = threading.Event()
        loop.arm_realtime()

    def command(self, u: float | None, arrived_ns: int | None = None) -> None:
        """A plain /u (None: rejected, the last valid u stays) that reached this process at
        ``arrived_ns`` (CLOCK_MONOTONIC): the control latency and the watchdog count from there.
        It carries no stamp: fresh if it arrived after the last measurement was sent. Ignored
        while stamped commands arrive (:meth:`command_stamped`: the same u, sent twice)."""
        loop = self.loop
        if arrived_ns is None:
            arrived_ns = self.clock_ns()
        with loop.lock:
            if self.stamps.follows_stamped(arrived_ns):
                loop.plain_u_ignored += 1
                return
        if u is None:
            return
        self._closed()
        with loop.lock:
            self._take(u, arrived_ns)
            published = loop.last_publish_ns
            # fresh: the answer to the last measurement (it arrived after that was sent)
            if published is not None and arrived_ns >= published and not loop.u_fresh and loop.running:
                loop.latencies_us.add((arrived_ns - published) / 1e3)
                loop.u_fresh = True
            elif published is None:
                loop.u_fresh = True

    def command_stamped(self, u: float | None, stamp_ns: int, arrived_ns: int | None = None) -> None:
        """A /u_stamped command (None: rejected, the last valid u stays): u answering the
        measurement stamped ``stamp_ns``, reached this process at ``arrived_ns`` (CLOCK_MONOTONIC).
        Fresh only if it answers the last measurement sent; an answer to an older one is applied
        but the tick counts a late control (:class:`~.command_stamp.AnswerStamps`). The control
        latency counts from the measurement it answers."""
        loop = self.loop
        if arrived_ns is None:
            arrived_ns = self.clock_ns()
        with loop.lock:
            first = not self.stamps.stamped_seen
            self.stamps.stamped_arrived(arrived_ns)
        if first:
            loop.log("info", "stamped commands (/u_stamped) arrive: lateness counts from the measurement "
                             "each answers; plain /u is ignored while they do")
        if u is None:
            return
        self._closed()
        with loop.lock:
            verdict, sent_ns = self.stamps.judge(stamp_ns)
            if verdict == FRESH or not loop.u_fresh:
                self._take(u, arrived_ns)
            else:              # the answer to the last measurement is held: an older one never replaces it
                loop.last_u_s = arrived_ns / 1e9
            if sent_ns is not None and loop.running and (verdict != FRESH or not loop.u_fresh):
                loop.latencies_us.add((arrived_ns - sent_ns) / 1e3)
            if verdict == FRESH:
                loop.u_fresh = True
            elif verdict == STALE:
                loop.stale_answers += 1
            else:
                loop.unmatched_answers += 1
        if verdict not in (FRESH, STALE) and loop.unmatched_answers == 1:
            loop.log("warning", "/u_stamped answers a measurement this plant never sent (stamped after its "
                                "last one): is the controller following another plant? Applied, counted late")

    def _closed(self) -> None:
        """A valid u came: the controller is (or has been) in charge."""
        if not self._u_seen:
            self._u_seen = True
            self.loop.log("info", "first u received: the loop is closed")
        self.loop.u_ever = True

    def _take(self, u: float, arrived_ns: int) -> None:
        """(under the loop's lock) u is the command to apply; the watchdog counts from its arrival."""
        loop = self.loop
        loop.u_last = u
        loop.last_u_s = arrived_ns / 1e9

    def start(self) -> None:
        self.loop.running = True

    def stop(self) -> None:
        self.stop_event.set()

    def run(self, schedule) -> None:
        """The loop thread: one step per deadline until the run is complete, :meth:`stop` or a
        :class:`TiltStop` (raised to the caller)."""
        loop = self.loop
        stopping = self.stop_event.is_set
        should_stop = lambda: stopping() or not loop.running     # noqa: E731
        self._prepare()
        while not should_stop():
            tick = schedule.wait(should_stop)
            if tick is None:
                break
            self.tick(tick)
            self.between_steps()       # long before the next deadline: GC, the next messages
            self._prepare()

    def _prepare(self) -> None:
        prepare = getattr(self.loop.driver, "prepare", None)
        if prepare is not None:
            prepare()
        self.loop.outputs.prepare_messages()
        self._wall_offset_ns = self.wall_clock_ns() - self.clock_ns()     # stamps: the deadline in ROS time

    def tick(self, tick) -> None:
        """Step k at its deadline: apply u(k) (the watchdog's, saturated), publish
        measurement(k) stamped with the deadline and θ(k); |θ| beyond ``tilt_limit`` ends the run.
        A tick that skipped periods (a stall) moves the watchdog's silence on by them first and
        is counted (:meth:`PlantLoop.stalled`) after its publication."""
        loop = self.loop
        if loop.k == 0:            # the controller's silence counts from the first tick
            loop.asking_since_s = tick.now_ns / 1e9
        elif tick.missed:
            # the plant itself was away (a stall of this process): the controller answers
            # measurements, so the periods skipped are no silence of its own
            with loop.lock:
                last_u_s = loop.last_u_s
            loop.asking_since_s = silence_start_after_stall(
                loop.asking_since_s, last_u_s, tick.missed * loop.sample_time, tick.now_ns / 1e9)
        try:
            self._step(tick)
        finally:
            if tick.missed:        # after the publication: bookkeeping, logs
                loop.stalled(tick)

    def _step(self, tick) -> None:
        loop = self.loop
        self.take_commands()
        u = loop.watchdog(tick.now_ns / 1e9)
        stepped = loop.next_sample(u)
        if stepped is None:
            return
        k, sample = stepped
        sent_ns = self.clock_ns()
        stamp_ns = tick.deadline_ns + self._wall_offset_ns
        with loop.lock:
            previous, loop.last_publish_ns = loop.last_publish_ns, sent_ns
            self.stamps.sent(stamp_ns, sent_ns)
        outputs = loop.outputs
        # the controller answers the measurement: first; stamped with the deadline in ROS time
        outputs.publish_measurement(sample.y, loop.applied_input(sample, u), stamp_ns)
        outputs.publish_theta(sample.theta)
        loop.follow(sample, u)
        loop.lateness_us.add(tick.late_ns / 1e3)
        if previous is not None and not tick.missed:
            loop.send_jitter_us.add(abs(sent_ns - previous - loop.step_ns) / 1e3)
        loop.check_tilt(sample.theta, k)


#: The pacing of each ``mode`` (topology.MODES).
PACINGS = {"lockstep": LockstepPacing, "realtime": RealtimePacing}


__all__ = ["TILT_EXIT_STATUS", "EVENTS_KEPT", "TiltStop", "PlantOutputs", "silence_start_after_stall", "PlantLoop",
           "LockstepPacing", "RealtimePacing", "PACINGS"]
