"""The controller and seeker runtimes (core/controller_runtime.py, core/seeker_runtime.py),
ROS-free: what each pacing publishes for its inputs. No wall-clock time: clocks are injected."""

import dataclasses

import numpy as np
import pytest

from deadzone_es_ros.core.config import build_config
from deadzone_es_ros.core.controller_runtime import CONTROLLER_PACINGS, LockstepController, RealtimeController
from deadzone_es_ros.core.extremum_seeker import SeekerOutput
from deadzone_es_ros.core.loop import build_controller, build_seeker
from deadzone_es_ros.core.seeker_runtime import SEEKER_PACINGS, LockstepSeeker, RealtimeSeeker, seeker_series
from deadzone_es_ros.core.topology import MODES, Topic, published_by

MS = 1_000_000


def controller(pacing, **kw):
    config = build_config({})
    sent = []
    runtime = pacing(config, build_controller(config), lambda u, r: sent.append(u), **kw)
    return runtime, sent


def test_each_mode_has_a_controller_and_a_seeker_pacing():
    assert set(CONTROLLER_PACINGS) == set(MODES) == set(SEEKER_PACINGS)


def test_lockstep_u_k_waits_for_delta_k_and_measurement_k_minus_1():
    runtime, sent = controller(LockstepController)
    runtime.start()
    runtime.delta(0.5)                         # δ(0): u(0) goes out
    runtime.delta(0.6)                         # δ(1) held: measurement(0) not processed yet
    assert len(sent) == 1
    runtime.measurement(np.zeros((1, 2)), 0.0, 0, None)
    assert len(sent) == 2 and runtime.k == 2


def test_a_rejected_delta_is_replaced_by_the_last_valid_one():
    runtime, sent = controller(LockstepController)
    runtime.start()
    runtime.delta(None)                        # no δ yet: 0
    runtime.measurement(None, 0.0, 0, None)
    runtime.delta(None)
    assert len(sent) == 2 and sent[0] == sent[1] == 0.0


def test_real_time_answers_each_measurement_and_takes_a_backlog_behind_a_stale_one():
    now = [10 * MS]
    taken = []

    def take_backlog():
        runtime.measurement(np.zeros((1, 2)), 0.0, now[0], None)    # one queued behind: updates, no answer
        taken.append(1)
        return 1

    runtime, sent = controller(RealtimeController, take_backlog=take_backlog, wall_clock_ns=lambda: now[0])
    runtime.start()                             # u(0) with δ = 0
    runtime.measurement(np.zeros((1, 2)), 0.0, now[0] - 1 * MS, now[0])      # 1 ms old: answered
    runtime.measurement(np.zeros((1, 2)), 0.0, now[0] - 20 * MS, now[0])     # 20 ms old: a backlog
    assert len(sent) == 3 and taken == [1] and runtime.backlog_skipped == 1
    assert runtime.report()["answer_us"]["n"] == 2


def seeker(pacing, **overrides):
    config = build_config({"extremum_seeker.start_time": 0.0, **overrides})
    return pacing(config, build_seeker(config)), build_seeker(config)


def test_the_seeker_publishes_every_series_of_its_topics_from_the_step():
    runtime, reference = seeker(LockstepSeeker)
    for theta in (0.01, -0.02, 0.03):
        values = runtime.theta(theta)
        out = reference.step(np.array([theta]))
        assert values == {t.series: float(getattr(out, t.series)[0]) for t in published_by("extremum_seeker")}


def test_a_rejected_theta_holds_every_series_but_the_dither():
    runtime, _ = seeker(LockstepSeeker)
    first = runtime.theta(0.01)
    held = runtime.theta(None)
    assert held["cost"] == first["cost"] and held["gradient"] == first["gradient"]
    assert held["delta_hat"] == first["delta_hat"] and held["delta"] != first["delta"]     # the dither moved on


def test_a_series_topic_without_the_field_that_computes_it_is_refused_by_name():
    extra = Topic("/curvature", "std_msgs/msg/Float64", "extremum_seeker", (), "d2J", series="curvature")
    with pytest.raises(ValueError, match=r"/curvature .*'curvature'.*SeekerOutput"):
        seeker_series(published_by("extremum_seeker") + (extra,))
    assert seeker_series() == tuple(f.name for f in dataclasses.fields(SeekerOutput))


def test_the_real_time_seeker_freezes_adaptation_after_silent_theta():
    now = [0.0]
    config = build_config({"extremum_seeker.start_time": 0.0})
    runtime = RealtimeSeeker(config, build_seeker(config), clock_s=lambda: now[0])
    runtime.theta(0.01)
    now[0] += 10.0
    runtime.check_stale()
    assert runtime.seeker.stale and runtime.seeker.refill == config.seeker.cost_window
