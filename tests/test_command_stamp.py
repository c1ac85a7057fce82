"""The stamped command (issue 21.8): a u carries the stamp of the measurement it answers, so an
answer to an older measurement than the last one counts as late although it arrived inside the
period (core/command_stamp.py, RealtimePacing.command_stamped), while plain /u keeps today's
arrival rule. ROS-free, on the fake clock of tests/test_plant_loop.py: no wall-clock time."""

import numpy as np
import pytest

from deadzone_es_ros.core.command_stamp import FRESH, NO_MEASUREMENT, STALE, UNMATCHED, AnswerStamps
from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.controller_runtime import RealtimeController
from deadzone_es_ros.core.loop import build_controller
from deadzone_es_ros.core.topology import BY_NAME, topics_for

from .test_plant_loop import MS, FakeClock, FakeDriver, config, realtime


def test_a_command_is_fresh_only_if_it_answers_the_last_measurement_sent():
    stamps = AnswerStamps(live_s=0.1)
    assert stamps.judge(NO_MEASUREMENT) == (FRESH, None)          # u(0): nothing sent yet
    stamps.sent(1000, 10)
    stamps.sent(2000, 20)
    assert stamps.judge(2000) == (FRESH, 20)
    assert stamps.judge(1000) == (STALE, 10)                       # the one before the last
    assert stamps.judge(NO_MEASUREMENT) == (STALE, None)           # older than anything kept
    assert stamps.judge(3000) == (UNMATCHED, None)                 # never sent by this plant


def test_plain_u_is_ignored_only_while_stamped_commands_arrive():
    stamps = AnswerStamps(live_s=0.1)
    assert not stamps.follows_stamped(0)                            # no stamped command yet: plain /u
    stamps.stamped_arrived(1 * MS)
    assert stamps.follows_stamped(2 * MS) and stamps.follows_stamped(101 * MS)
    assert not stamps.follows_stamped(102 * MS)                     # the stamped stream stopped: plain /u again


def test_a_non_positive_liveness_is_refused():
    with pytest.raises(ValueError, match="live_s"):
        AnswerStamps(live_s=0.0)


def _one_period_behind(stamped: bool, ticks: int = 300):
    """A controller answering one measurement behind: before tick k (k ≥ 2) the u that answers
    measurement k−2 arrives, after measurement k−1 was sent (in time by arrival)."""
    cfg = build_config({"simulation.t_end": 100.0, "command_timeout": 1.0, "plant.late_window": 0.5,
                        "plant.late_warn_fraction": 0.2, "plant.late_recover_fraction": 0.05})
    clock = FakeClock()
    lines = []
    loop, pacing, outputs, schedule = realtime(FakeDriver(), clock, cfg)
    loop.log = lambda level, line: lines.append((level, line))
    for _ in range(ticks):
        tick = schedule.wait()
        sent = outputs.of("measurement")
        if tick.index == 0:
            pacing.command_stamped(0.0, NO_MEASUREMENT, clock()) if stamped else pacing.command(0.0, clock())
        elif tick.index >= 2:
            answered = sent[tick.index - 2][1]                      # the stamp of measurement k−2
            if stamped:
                pacing.command_stamped(0.1, answered, clock())
            pacing.command(0.1, clock())                            # /u: the same u, no stamp
        pacing.tick(tick)
    return loop, lines


def test_an_answer_to_the_measurement_before_the_last_counts_late_although_it_arrives_in_time():
    loop, lines = _one_period_behind(stamped=True)
    assert loop.late_controls >= 290                                # every tick: no answer to its last measurement
    assert loop.stale_answers >= 290 and loop.plain_u_ignored >= 290
    assert any(level == "warning" and line.startswith("falling behind") and "older measurement" in line
               for level, line in lines)
    assert loop.late_warnings == 1
    # the latency counts from the measurement answered: more than a period
    assert loop.latencies_us.percentiles()["p50"] > 10_000


def test_the_same_loop_on_plain_u_looks_healthy():
    """What the stamp fixes: by arrival alone, the loop a period behind is never late."""
    loop, lines = _one_period_behind(stamped=False)
    assert loop.late_controls <= 2 and loop.late_warnings == 0
    assert not any(line.startswith("falling behind") for _, line in lines)


def test_a_fresh_stamped_answer_is_on_time_and_its_plain_copy_applies_nothing_twice():
    clock = FakeClock()
    loop, pacing, outputs, schedule = realtime(FakeDriver(), clock, config())
    for _ in range(50):
        tick = schedule.wait()
        sent = outputs.of("measurement")
        stamp = sent[-1][1] if sent else NO_MEASUREMENT
        clock.now += 1 * MS // 2                                     # the answer, 0.5 ms after the tick's wait
        pacing.command_stamped(float(tick.index), stamp, clock())
        pacing.command(float(tick.index), clock())
        pacing.tick(tick)
    assert loop.late_controls == 0 and loop.stale_answers == 0
    assert loop.plain_u_ignored == 50
    assert loop.latencies_us.n == 49                             # one per answer, not two


def test_a_plain_u_controller_is_followed_again_once_stamped_commands_stop():
    clock = FakeClock()
    cfg = config(command_timeout=0.05)          # liveness max(command_timeout, 0.1) = 10 ticks
    loop, pacing, outputs, schedule = realtime(FakeDriver(), clock, cfg)
    driver = loop.driver
    for _ in range(60):
        tick = schedule.wait()
        k = tick.index
        sent = outputs.of("measurement")
        if k < 20:                          # a stamped controller: 1.0
            pacing.command_stamped(1.0, sent[-1][1] if sent else NO_MEASUREMENT, clock())
        else:                               # then only a controller of plain /u: 2.0
            pacing.command(2.0, clock())
        pacing.tick(tick)
    applied = driver.commands
    assert set(applied[1:21]) == {1.0}
    assert 2.0 not in applied[:30]          # within the stamped stream's liveness: /u is the same command, ignored
    assert applied[-1] == 2.0               # after it: the plain controller is in charge, fresh by arrival
    assert loop.late_controls <= 31


def test_an_older_answer_never_replaces_the_answer_to_the_last_measurement():
    clock = FakeClock()
    loop, pacing, outputs, schedule = realtime(FakeDriver(), clock, config())
    for _ in range(3):
        tick = schedule.wait()
        sent = outputs.of("measurement")
        if len(sent) >= 2:
            pacing.command_stamped(1.0, sent[-1][1], clock())      # the answer to the last measurement
            pacing.command_stamped(2.0, sent[-2][1], clock())      # then one to the measurement before
        else:
            pacing.command_stamped(0.0, sent[-1][1] if sent else NO_MEASUREMENT, clock())
        pacing.tick(tick)
    assert loop.driver.commands[-1] == 1.0 and loop.stale_answers == 1 and loop.late_controls == 0


def test_a_stamped_answer_to_a_measurement_never_sent_is_applied_and_said_once():
    clock = FakeClock()
    lines = []
    loop, pacing, outputs, schedule = realtime(FakeDriver(), clock, config())
    loop.log = lambda level, line: lines.append((level, line))
    for _ in range(5):
        tick = schedule.wait()
        pacing.command_stamped(0.5, 10**18 + tick.index, clock())   # the first: nothing sent yet
        pacing.tick(tick)
    assert loop.unmatched_answers == 4 and loop.driver.commands[-1] == 0.5
    assert sum("never sent" in line for _, line in lines) == 1


def test_the_controller_answers_with_the_stamp_of_the_newest_measurement_it_took():
    cfg = build_config({"mode": "realtime"})
    sent, stamps = [], []
    now = [10**9]
    runtime = None
    backlog = [(2_000, 2), (3_000, 3)]

    def take_backlog():
        while backlog:
            stamp, _ = backlog.pop(0)
            runtime.measurement(np.zeros((1, runtime.outputs)), 0.0, stamp, None)
        return 2

    runtime = RealtimeController(cfg, build_controller(cfg), lambda u, r: (sent.append(u),
                                                                          stamps.append(runtime.answers_ns)),
                                 take_backlog=take_backlog, wall_clock_ns=lambda: now[0])
    runtime.start()
    assert stamps == [NO_MEASUREMENT]                                # u(0) answers nothing
    runtime.measurement(np.zeros((1, runtime.outputs)), 0.0, now[0], None)
    assert stamps[-1] == now[0]
    runtime.measurement(np.zeros((1, runtime.outputs)), 0.0, 1_000, None)     # old: a backlog behind it
    assert stamps[-1] == 3_000 and len(stamps) == 3                  # one answer, to the newest


def test_the_stamped_command_is_a_real_time_topic_of_the_controller_and_lockstep_is_unchanged():
    topic = BY_NAME["/u_stamped"]
    assert topic.type == "sensor_msgs/msg/JointState" and topic.publisher == "controller"
    assert topic.subscribers == ("plant",) and topic.realtime_only
    assert "/u_stamped" not in {t.name for t in topics_for("lockstep")}
    assert "/u_stamped" in {t.name for t in topics_for("realtime")}
    assert "/clock" not in {t.name for t in topics_for("realtime")}
    assert [t.name for t in topics_for("lockstep")] == ["/clock", "/measurement", "/theta", "/u", "/excitation",
                                                       "/delta", "/delta_hat", "/cost", "/gradient"]
