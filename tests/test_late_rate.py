"""The late-control rate warning (core.late_rate, issue 21.8): said once when the loop falls
behind, once when it recovers, never per tick."""

import pytest

from deadzone_es_ros.core.late_rate import LateControlRate


def _events(rate, pattern):
    return [(k, e) for k, late in enumerate(pattern) if (e := rate.tick(late))]


def test_a_controller_stalled_every_other_tick_is_reported_once_and_its_recovery_once():
    rate = LateControlRate(window=100, warn_fraction=0.1, recover_fraction=0.02)
    pattern = [False] * 200 + [k % 2 == 0 for k in range(500)] + [False] * 300
    events = _events(rate, pattern)
    assert [e for _, e in events] == ["behind", "recovered"]
    behind_at, recovered_at = events[0][0], events[1][0]
    assert 200 < behind_at <= 220            # 10 late in the window: within 20 ticks of the stalls
    assert 700 < recovered_at <= 800         # back to ≤ 2 late in the last 100
    assert rate.warnings == 1


def test_isolated_late_controls_on_a_healthy_loop_never_warn():
    rate = LateControlRate(window=100, warn_fraction=0.1)
    pattern = [k % 20 == 0 for k in range(10_000)]           # 5 % late, spread out
    assert _events(rate, pattern) == []


def test_a_loop_a_whole_period_behind_is_behind_from_its_first_full_window():
    rate = LateControlRate(window=50, warn_fraction=0.1)
    assert _events(rate, [True] * 60) == [(49, "behind")]
    assert rate.fraction == 1.0


@pytest.mark.parametrize("window, warn, recover", [(0, 0.1, 0.02), (100, 0.1, 0.1), (100, 1.5, 0.0), (100, 0.1, -0.1)])
def test_an_impossible_window_or_threshold_is_refused(window, warn, recover):
    with pytest.raises(ValueError):
        LateControlRate(window, warn, recover)
