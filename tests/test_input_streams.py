"""The follow-the-established-stream policy itself (core/input_streams.py, no ROS): messages are
sorted into streams by their sequence numbers alone; the followed stream is kept while it is
valid and on time; failover only when it stops; failback when it resumes."""

from deadzone_es_ros.core.input_streams import StreamPolicy


def _run(policy, messages):
    """messages: (sequence, time, valid) -> [(admitted, event)]"""
    return [(d.admit, d.event) for d in (policy.decide(seq, t, ok) for seq, t, ok in messages)]


def test_the_first_stream_heard_is_followed_and_an_interleaving_one_refused_once_said():
    policy = StreamPolicy()
    got = _run(policy, [(1, 0.00, True), (2, 0.01, True), (1, 0.015, True), (3, 0.02, True), (2, 0.025, True)])
    assert got == [(True, "first"), (True, None), (False, "newcomer"), (True, None), (False, None)]
    assert [s.refused for s in policy.streams] == [0, 2]


def test_a_lost_sample_continues_the_stream_and_an_impossible_jump_begins_another():
    policy = StreamPolicy()
    _run(policy, [(k, 0.01 * k, True) for k in range(1, 101)])              # 100 Hz for 1 s
    assert policy.decide(104, 1.04, True).admit                             # 3 lost: the same stream
    assert not policy.decide(5000, 1.045, True).admit                       # 4896 in 5 ms: another one
    assert len(policy.streams) == 2


def test_no_failover_to_an_invalid_stream_and_none_while_the_followed_is_on_time():
    policy = StreamPolicy(stop_s=0.1)
    _run(policy, [(k, 0.01 * k, True) for k in range(1, 11)])
    assert policy.decide(1, 0.15, True).admit is False                      # 0.05 s silent: on time
    assert policy.decide(2, 0.30, False).admit is False                     # silent 0.2 s, but NaN
    decision = policy.decide(3, 0.31, True)
    assert decision.admit and decision.event == "failover" and round(decision.silent_s, 3) == 0.21


def test_the_established_stream_is_followed_again_when_it_resumes():
    policy = StreamPolicy(stop_s=0.1)
    _run(policy, [(k, 0.01 * k, True) for k in range(1, 11)])
    _run(policy, [(1, 0.25, True)])                                         # failover
    # the one followed meanwhile is another publisher now: refused, and said once
    assert _run(policy, [(11, 0.26, True), (2, 0.265, True)]) == [(True, "failback"), (False, "newcomer")]


def test_an_unknown_sequence_number_is_followed_as_it_comes():
    policy = StreamPolicy()
    assert all(policy.decide(None, t, True).admit for t in (0.0, 0.01))
    assert not policy.streams
