"""The real-time schedule and configure_realtime's reporting, with a fake clock, sleep and OS.

No wall-clock duration, spacing or rate is asserted anywhere: time here is the fake clock's.
"""

import errno

import numpy as np
import pytest

from deadzone_es_ros.ros.realtime import (AnswerCollector, GcSafePoint, PeriodicSchedule, absolute_sleeper,
                                          configure_realtime, silence_start_after_stall)

MS = 1_000_000


class FakeClock:
    """Nanoseconds that move only when the schedule sleeps or waits (or a test jumps them)."""

    def __init__(self, start=0, wake_delay=0, spin_step=1_000):
        self.now = start
        self.wake_delay = wake_delay          # how late each sleep returns
        self.spin_step = spin_step            # time one final-wait iteration takes
        self.sleeps = []                      # absolute targets asked for

    def __call__(self):
        return self.now

    def sleep_until(self, target):
        self.sleeps.append(target)
        self.now = max(self.now, target) + self.wake_delay

    def wait_tick(self):
        self.now += self.spin_step


def schedule(clock, period=10 * MS, margin=0, **kw):
    return PeriodicSchedule(period, margin, clock=clock, sleep_until=clock.sleep_until,
                            wait_tick=clock.wait_tick, **kw)


def test_ticks_fall_on_absolute_deadlines_t0_plus_k_ts():
    clock = FakeClock(start=5 * MS)
    s = schedule(clock)
    s.start()
    ticks = [s.wait() for _ in range(5)]
    assert [t.index for t in ticks] == [0, 1, 2, 3, 4]
    assert [t.deadline_ns for t in ticks] == [5 * MS + k * 10 * MS for k in range(5)]
    assert all(t.missed == 0 and t.late_ns == 0 for t in ticks)
    assert s.missed_steps == 0


def test_a_late_wake_up_is_reported_and_does_not_shift_later_deadlines():
    clock = FakeClock()
    s = schedule(clock)
    s.start(0)
    s.wait()                                   # tick 0 at 0
    clock.wake_delay = 3 * MS                  # the OS wakes the next one 3 ms late
    late = s.wait()
    clock.wake_delay = 0
    after = s.wait()
    assert late.deadline_ns == 10 * MS and late.late_ns == 3 * MS and late.missed == 0
    assert after.deadline_ns == 20 * MS and after.late_ns == 0   # absolute: no drift


def test_a_stall_skips_to_the_current_period_counts_the_missed_steps_and_never_replays():
    clock = FakeClock()
    s = schedule(clock)
    s.start(0)
    s.wait()
    s.wait()                                   # tick 1 at 10 ms
    clock.now = 45 * MS                        # paused (SIGSTOP) through the deadlines 20, 30, 40 ms
    tick = s.wait()
    assert tick.index == 2                     # the next step, not steps 2, 3, 4 replayed
    assert tick.missed == 2                    # 20 and 30 ms missed; 40 ms is the current period
    assert tick.deadline_ns == 40 * MS and tick.late_ns == 5 * MS
    assert s.missed_steps == 2
    nxt = s.wait()
    assert nxt.index == 3 and nxt.deadline_ns == 50 * MS and nxt.missed == 0


def test_a_wake_up_late_by_less_than_a_period_is_not_a_missed_step():
    clock = FakeClock()
    s = schedule(clock)
    s.start(0)
    clock.now = 9 * MS
    tick = s.wait()
    assert tick.missed == 0 and tick.deadline_ns == 0 and tick.late_ns == 9 * MS


def test_it_sleeps_to_the_margin_before_the_deadline_then_waits_out_the_rest():
    clock = FakeClock(spin_step=50_000)
    s = schedule(clock, margin=300_000)
    s.start(0)
    s.wait()
    tick = s.wait()
    assert clock.sleeps[-1] == 10 * MS - 300_000          # the sleep ends at the margin
    assert tick.now_ns >= tick.deadline_ns == 10 * MS     # the final wait reaches the deadline
    assert tick.late_ns < 50_000                          # within one final-wait iteration


def test_long_sleeps_are_cut_so_a_stop_request_is_seen():
    clock = FakeClock()
    s = schedule(clock, period=1000 * MS, max_sleep_ns=50 * MS)
    s.start(0)
    s.wait()
    calls = []

    def stop():
        calls.append(clock.now)
        return len(calls) > 3

    assert s.wait(stop) is None
    assert all(b - a <= 50 * MS for a, b in zip(clock.sleeps, clock.sleeps[1:]))
    assert s.index == 1                                    # a stopped wait takes no step


def test_the_first_tick_is_due_at_once():
    clock = FakeClock(start=123)
    s = schedule(clock)
    tick = s.wait()                                        # start() implied
    assert tick.index == 0 and tick.deadline_ns == 123 and clock.sleeps == []


def test_period_must_be_positive():
    with pytest.raises(ValueError):
        PeriodicSchedule(0)


def test_the_real_absolute_sleeper_returns_for_a_deadline_already_past():
    import time

    absolute_sleeper()(time.monotonic_ns() - 1_000_000)   # no duration asserted: it returns


class FakeGc:
    def __init__(self, counts):
        self.counts = counts
        self.collected = []

    def get_count(self):
        return self.counts

    def collect(self, generation):
        self.collected.append(generation)


@pytest.mark.parametrize("counts, expected", [((10, 0, 0), []), ((700, 0, 0), [0]), ((800, 10, 0), [1]),
                                              ((800, 10, 10), [2])])
def test_the_gc_safe_point_collects_the_generation_cpython_would(counts, expected):
    fake = FakeGc(counts)
    point = GcSafePoint(threshold=700, gc_module=fake)
    assert point() == bool(expected)
    assert fake.collected == expected and point.collections == len(expected)


def test_the_gc_safe_point_keeps_its_longest_collection():
    ticks = iter([0, 2_500_000, 10_000_000, 10_400_000])        # ns: a 2.5 ms and a 0.4 ms collection
    point = GcSafePoint(threshold=700, gc_module=FakeGc((700, 0, 0)), clock=lambda: next(ticks))
    assert point() and point()
    assert point.longest_us == 2500.0 and point.collections == 2


def test_an_answering_node_collects_after_an_answer_and_from_its_timer_only_when_idle():
    now = [0.0]
    fake = FakeGc((700, 0, 0))
    collector = AnswerCollector(idle_s=1.0, clock=lambda: now[0], point=GcSafePoint(gc_module=fake))
    now[0] = 0.5
    assert collector.answered() and fake.collected == [0]      # an answer is out: collect now
    now[0] = 1.2
    assert not collector.idle()                               # answered 0.7 s ago: the timer leaves it
    now[0] = 1.6
    assert collector.idle() and collector.collections == 2   # no input for 1.1 s: the timer collects


class FakeOs:
    """The OS as configure_realtime sees it; ``refuse`` maps a call to the OSError it raises."""

    def __init__(self, refuse=None, allowed=(0, 1), tids=(100, 101, 102)):
        self.refuse = refuse or {}
        self.allowed = set(allowed)
        self.tids = list(tids)
        self.calls = []

    def _maybe_refuse(self, what):
        if what in self.refuse:
            code = self.refuse[what]
            raise OSError(code, __import__("os").strerror(code))

    def threads(self):
        return self.tids

    def set_fifo(self, tid, priority):
        self._maybe_refuse("fifo")
        self.calls.append(("fifo", tid, priority))

    def max_fifo_priority(self):
        return 99

    def cpu_count(self):
        return 2

    def allowed_cpus(self):
        return self.allowed

    def set_affinity(self, tid, cpus):
        self._maybe_refuse("affinity")
        self.calls.append(("affinity", tid, tuple(cpus)))

    def mlockall(self):
        self._maybe_refuse("mlockall")
        self.calls.append(("mlockall",))

    def set_switch_interval(self, seconds):
        self.calls.append(("switch", seconds))
        return 0.005

    def gc_freeze(self):
        self.calls.append(("freeze",))
        return 1234

    def gc_disable(self):
        self.calls.append(("gc_disable",))


def test_configure_realtime_applies_what_is_permitted_and_says_so_in_one_line_each():
    fake, logged = FakeOs(), []
    report = configure_realtime(priority=80, cpu=1, lock_memory=True, gc_mode="freeze", switch_interval=0.0001,
                                loop_gc="after each step", log=logged.append, system=fake)
    assert report.applied == {"sched_fifo": True, "affinity": True, "mlockall": True, "gc": True,
                              "switch_interval": True}
    assert [c for c in fake.calls if c[0] == "fifo"] == [("fifo", t, 80) for t in (100, 101, 102)]
    assert [c for c in fake.calls if c[0] == "affinity"] == [("affinity", t, (1,)) for t in (100, 101, 102)]
    assert ("gc_disable",) in fake.calls and ("switch", 0.0001) in fake.calls
    assert len(logged) == len(report.lines) == 5
    assert all("\n" not in line and line.startswith("real time: ") for line in logged)
    assert "SCHED_FIFO priority 80 for 3 threads" in logged[0]
    assert "pinned to CPU 1" in logged[1]


def test_refusals_are_reported_with_the_reason_and_never_raise():
    fake, logged = FakeOs(refuse={"fifo": errno.EPERM, "affinity": errno.EINVAL, "mlockall": errno.ENOMEM}), []
    report = configure_realtime(priority=50, cpu=0, lock_memory=True, gc_mode="freeze", switch_interval=0.0,
                                log=logged.append, system=fake)
    assert report.applied["sched_fifo"] is False and report.applied["affinity"] is False
    assert report.applied["mlockall"] is False
    assert "SCHED_FIFO refused (EPERM: Operation not permitted): normal priority" in logged[0]
    assert "CPU affinity refused (EINVAL" in logged[1]
    assert "mlockall refused (ENOMEM" in logged[2]
    assert ("gc_disable",) not in fake.calls                 # no loop of its own: collection stays automatic
    assert "left at Python's default" in logged[4]


def test_a_cpu_outside_the_allowed_set_is_refused_without_a_call():
    fake, logged = FakeOs(allowed=(0,)), []
    report = configure_realtime(cpu=3, system=fake, log=logged.append)
    assert report.applied["affinity"] is False
    assert "cpu 3 is not among the allowed CPUs [0]" in logged[1]
    assert not [c for c in fake.calls if c[0] == "affinity"]


def test_the_defaults_change_nothing_but_the_collector_and_say_what_was_not_requested():
    fake, logged = FakeOs(), []
    report = configure_realtime(system=fake, log=logged.append)
    assert fake.calls == [("freeze",)]
    assert report.applied == {"sched_fifo": False, "affinity": False, "mlockall": False, "gc": True,
                              "switch_interval": False}
    assert "not requested" in logged[0] and "not requested" in logged[1] and "not requested" in logged[2]


def test_gc_default_leaves_the_collector_alone():
    fake = FakeOs()
    report = configure_realtime(gc_mode="default", loop_gc="after each step", system=fake)
    assert report.applied["gc"] is False and fake.calls == []


def test_the_plants_outputs_before_the_input_equal_the_step_for_a_model_without_feedthrough():
    """What the plant node prepares before a deadline (y = C x(k) by measure(), θ(k), D_δ(u))
    is bit for bit what the step at the deadline returns, on the physical model (D = 0)."""
    from deadzone_es_ros.core.config import build_config
    from deadzone_es_ros.core.dead_zone import dead_zone
    from deadzone_es_ros.core.loop import build_plant

    plant = build_plant(build_config({"plant.model": "physical"}))
    assert not plant.model.has_feedthrough
    for u in (0.0, 1.5, 3.7, -25.0, 30.0, -2.1):
        y_ahead, theta_ahead = plant.measure().copy(), float(plant.theta[0])
        u_arr = np.array([u])
        limit = plant.actuator_limit
        applied_ahead = dead_zone(np.minimum(np.maximum(u_arr, -limit), limit), plant.true_dead_zone)
        applied, y, theta = plant.step(u_arr)
        assert np.array_equal(y, y_ahead) and float(theta[0]) == theta_ahead
        assert np.array_equal(applied, applied_ahead)


def test_a_plant_that_keeps_missing_a_period_still_times_the_silent_controller_out():
    """The plant's watchdog (timeout 0.1 s, Ts = 10 ms): the controller's last u at 0 s, then
    nothing; the plant misses one period every 8 ticks (a loaded host). Its own absence is
    excused, period by period, but the controller's silence in between adds up."""
    Ts, timeout = 0.01, 0.1
    start, now, timed_out_at = 0.0, 0.0, None
    for i in range(100):
        missed = 1 if i % 8 == 7 else 0
        now += Ts * (1 + missed)
        if missed:
            start = silence_start_after_stall(start, 0.0, missed * Ts, now)
        if now - start > timeout:
            timed_out_at = now
            break
    assert timed_out_at is not None and timed_out_at < 0.13     # 0.1 s of its silence, plus the excused periods


def test_a_long_stall_of_the_plant_is_no_silence_of_the_controller():
    """SIGSTOP of the plant for 2 s, 5 ms after the last u: the controller has the rest of its
    timeout once the plant is back, and what it was silent before the stall still counts."""
    assert silence_start_after_stall(0.0, 1.0, 2.0, 3.01) == pytest.approx(3.0)
    assert silence_start_after_stall(2.5, 1.0, 2.0, 3.01) == pytest.approx(3.01)  # began asking later: never beyond now
    assert silence_start_after_stall(0.5, None, 0.02, 0.6) == pytest.approx(0.52)  # no u yet: from when it began asking
