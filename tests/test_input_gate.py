"""InputGate in real time: the node keeps following the stream it follows while that stream
stays valid and on time; another publisher's messages are refused and it is named once; a
failover only when the followed stream stops (issue 21.3). Streams are told apart by the
sequence numbers of the messages themselves (discovery still counts a crashed publisher until
its lease expires). Fake clock, fake node: no ROS processes, no wall clock."""

from deadzone_es_ros.ros.guards import InputGate, SequenceCheck


class _Logger:
    def __init__(self):
        self.lines = []

    def error(self, text):
        self.lines.append(("error", text))

    def warning(self, text):
        self.lines.append(("warning", text))

    def info(self, text):
        self.lines.append(("info", text))


class _Node:
    def __init__(self):
        self.logger = _Logger()

    def get_logger(self):
        return self.logger

    publishers = ()

    def get_publishers_info_by_topic(self, topic):
        return [_Info(name) for name in self.publishers]


class _Info:
    def __init__(self, name):
        self.node_namespace, self.node_name = "/", name


class _Subscription:
    topic_name = "/u"

    def __init__(self, publishers):
        self.publishers = publishers

    def get_publisher_count(self):
        return self.publishers


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def _gate(publishers):
    clock = _Clock()
    gate = InputGate(_Node(), "/u", lockstep=False, hold="motor off", forget_s=5.0, clock=clock)
    gate.subscription = _Subscription(publishers)
    return gate, clock


def _feed(gate, clock, sequences, period=0.01, value=0.5, check=None):
    admitted = []
    for seq in sequences:
        clock.now += period
        info = {"publication_sequence_number": seq}
        admitted.append(gate.admit(info, value))
        if admitted[-1] and check is not None:
            check(info)
        clock.now += 0.0
    return admitted


def _interleave(*runs):
    return [n for group in zip(*runs) for n in group]


def _lines(gate, level=None):
    return [text for lv, text in gate._node.logger.lines if level is None or lv == level]



def test_a_restarted_publisher_is_admitted_while_discovery_still_counts_the_crashed_one():
    gate, clock = _gate(publishers=2)                  # the crashed one is still discovered
    assert all(_feed(gate, clock, range(1, 301)))      # the first publisher: #1..#300, then it crashes
    clock.now += 2.0                                   # the restart takes a while
    assert all(_feed(gate, clock, range(1, 200)))      # its successor starts a new sequence
    assert gate.refused == 0 and gate.failovers == 1
    assert any("following the other one now" in text for text in _lines(gate, "warning"))


def test_a_successor_passing_the_crashed_ones_last_number_is_followed_throughout():
    gate, clock = _gate(publishers=2)
    assert all(_feed(gate, clock, range(1, 301)))      # ran 3 s, crashed at #300
    clock.now += 2.0
    assert all(_feed(gate, clock, range(1, 1001)))     # its successor passes #301 and goes on
    assert gate.refused == 0 and gate.failovers == 1


def test_a_stray_publisher_is_refused_while_the_followed_one_is_always_admitted():
    """The issue-21.3 case: a second process publishes on /u for 1 s (NaN and valid values)
    while the controller goes on; the controller's u is never refused, the stray's always."""
    gate, clock = _gate(publishers=2)
    gate._node.publishers = ("controller",)
    assert all(_feed(gate, clock, range(1, 101)))                      # the controller, 1 s
    gate._node.publishers = ("controller", "stray_publisher")
    admitted = []
    for k, (mine, stray) in enumerate(zip(range(101, 201), range(1, 101))):
        clock.now += 0.005
        admitted.append(("controller", gate.admit({"publication_sequence_number": mine}, 0.5)))
        clock.now += 0.005
        value = float("nan") if k % 2 else 3.0
        admitted.append(("stray", gate.admit({"publication_sequence_number": stray}, value)))
    assert all(ok for who, ok in admitted if who == "controller")
    assert not any(ok for who, ok in admitted if who == "stray")
    assert gate.refused == 100 and gate.failovers == 0
    warned = [text for text in _lines(gate, "warning") if "another publisher" in text]
    assert warned == ["/u: another publisher (/stray_publisher) is sending: its messages are refused "
                      "while the one followed stays valid and on time"]        # once, naming it
    assert not _lines(gate, "error")


def test_a_newcomer_discovery_has_not_named_yet_is_named_once_it_has():
    gate, clock = _gate(publishers=2)
    gate._node.publishers = ("controller",)
    _feed(gate, clock, range(1, 11))
    _feed(gate, clock, _interleave(range(11, 16), range(1, 6)), period=0.005)   # its name is not known yet
    assert not [t for t in _lines(gate, "warning") if "another publisher" in t]
    gate._node.publishers = ("controller", "late_name")
    _feed(gate, clock, _interleave(range(16, 31), range(6, 21)), period=0.005)
    assert [t for t in _lines(gate, "warning") if "another publisher" in t] == [
        "/u: another publisher (/late_name) is sending: its messages are refused while the one followed "
        "stays valid and on time"]


def test_the_newcomer_is_followed_once_the_followed_stream_stops():
    gate, clock = _gate(publishers=2)
    assert all(_feed(gate, clock, range(1, 101)))
    assert _feed(gate, clock, [1, 101, 2, 102], period=0.005) == [False, True, False, True]
    clock.now += 0.5                                   # the followed one stops after #102
    assert all(_feed(gate, clock, range(3, 50)))       # the other one is followed from its next message
    assert gate.failovers == 1 and gate.refused == 2


def test_a_followed_stream_that_sends_only_nan_gives_way_to_a_valid_one():
    gate, clock = _gate(publishers=2)
    assert all(_feed(gate, clock, range(1, 101)))
    nan = float("nan")
    # the followed stream goes on, but with NaN only (its samples are admitted: the NaN guard counts them)
    decisions = []
    for mine, other in zip(range(101, 131), range(1, 31)):
        clock.now += 0.005
        decisions.append(gate.admit({"publication_sequence_number": mine}, nan))
        clock.now += 0.005
        decisions.append(gate.admit({"publication_sequence_number": other}, 0.5))
    assert gate.failovers == 1
    assert decisions[-1] and not decisions[1]          # the valid one: refused at first, followed at last


def test_a_nan_newcomer_is_never_a_failover_target():
    gate, clock = _gate(publishers=2)
    assert all(_feed(gate, clock, range(1, 101)))
    clock.now += 1.0                                   # the followed one stops
    assert not any(_feed(gate, clock, range(1, 20), value=float("nan")))
    assert gate.failovers == 0


def test_a_sporadic_second_publisher_is_refused_and_the_first_goes_on():
    gate, clock = _gate(publishers=2)
    assert _feed(gate, clock, [1], period=0.05) == [True]
    assert _feed(gate, clock, [1, 2, 3], period=0.05) == [False, True, True]   # a stray #1 between #1 and #2


def test_a_single_publisher_is_always_admitted_even_with_gaps():
    gate, clock = _gate(publishers=1)
    assert all(_feed(gate, clock, [1, 2, 5, 6, 9]))    # lost samples are no second publisher
    assert gate.refused == 0


def test_a_publisher_that_lost_samples_in_a_stall_stays_the_one_followed():
    gate, clock = _gate(publishers=2)
    assert all(_feed(gate, clock, range(1, 101)))
    clock.now += 0.05                                  # 50 ms stall: 5 samples overwritten in the reader
    assert all(_feed(gate, clock, range(106, 120)))
    assert gate.refused == 0 and gate.failovers == 0


def test_a_stray_started_long_before_with_higher_numbers_is_no_continuation():
    gate, clock = _gate(publishers=2)
    assert all(_feed(gate, clock, range(1, 101)))
    admitted = _feed(gate, clock, _interleave(range(101, 151), range(5000, 5050)), period=0.005)
    assert admitted == [True, False] * 50


def test_refused_messages_are_not_counted_as_lost_nor_is_a_failover():
    """Issue 22.6: "/u: 9 message(s) missing before #N" after a refused publisher, though nothing was lost."""
    gate, clock = _gate(publishers=2)
    check = SequenceCheck(gate._node, "/u")
    assert all(_feed(gate, clock, range(1, 101), check=check))
    _feed(gate, clock, _interleave(range(101, 131), range(1, 31)), period=0.005, check=check)
    gate.subscription.publishers = 1                   # the stray one is gone
    assert all(_feed(gate, clock, range(131, 160), check=check))
    clock.now += 1.0                                   # the followed one stops; a successor that
    _feed(gate, clock, range(500, 520), check=check)   # had been refused #1..#499 is followed
    assert gate.failovers == 1
    assert check.lost == 0 and not [t for t in _lines(gate) if "missing" in t]
    assert check.count == 100 + 30 + 29 + 20


def test_a_real_loss_is_still_counted_per_stream():
    gate, clock = _gate(publishers=1)
    check = SequenceCheck(gate._node, "/u")
    _feed(gate, clock, [1, 2, 3, 7, 8], check=check)
    assert check.lost == 3 and any("3 message(s) missing before #7" in t for t in _lines(gate))


def test_lockstep_admits_only_the_next_sequence_number():
    gate = InputGate(_Node(), "/u", lockstep=True, hold="")
    assert [gate.admit({"publication_sequence_number": n}) for n in (1, 2, 1, 3, 7, 4)] == \
        [True, True, False, True, False, True]


def test_the_first_admitted_message_is_said_in_the_log_once():
    gate, clock = _gate(publishers=2)
    _feed(gate, clock, [1, 2, 3])                      # one sequence: admitted
    _feed(gate, clock, [1, 4, 2, 5])                   # a second sequence interleaving: refused
    assert _lines(gate, "info") == ["/u: first message received"]

    lockstep = InputGate(_Node(), "/u", lockstep=True, hold="motor off")
    assert lockstep.admit({"publication_sequence_number": 7}) and not lockstep.admit(
        {"publication_sequence_number": 9})
    assert [t for lv, t in lockstep._node.logger.lines if lv == "info"] == ["/u: first message received"]


def test_a_stray_publishers_first_message_is_refused_while_the_controller_is_talking():
    """``ros2 topic pub --once /u …`` during a run: its #1 comes 5 ms after the controller's last
    u: refused, never applied; the controller's next u is admitted."""
    gate, clock = _gate(publishers=2)
    assert all(_feed(gate, clock, range(1, 501)))            # the controller, every 10 ms
    assert _feed(gate, clock, [1], period=0.005) == [False]  # the stray one's only message
    assert _feed(gate, clock, [501], period=0.005) == [True]


def test_a_newcomer_gone_quiet_is_said_and_forgotten():
    gate, clock = _gate(publishers=2)
    _feed(gate, clock, range(1, 11))
    _feed(gate, clock, _interleave(range(11, 21), range(1, 11)), period=0.005)
    clock.now += 6.0
    _feed(gate, clock, range(21, 23))                  # the followed one pauses 6 s: it is still followed
    assert any("the other publisher has been silent for 5 s (10 message(s) of it refused)" in t
               for t in _lines(gate, "info"))
    assert gate.failovers == 0


def test_the_established_stream_is_followed_again_when_it_resumes_after_a_stall():
    """A loaded host stalls the controller for 0.3 s while a stray one publishes valid values:
    the stray one is followed only while the controller is silent."""
    gate, clock = _gate(publishers=2)
    assert all(_feed(gate, clock, range(1, 101)))                          # the controller
    assert _feed(gate, clock, [1, 101, 2, 102], period=0.005) == [False, True, False, True]
    during = _feed(gate, clock, range(3, 33))                              # the controller stalls 0.3 s
    assert not during[0] and all(during[10:]) and gate.failovers == 1      # followed after 0.1 s
    assert _feed(gate, clock, [103, 33, 104, 34], period=0.005) == [True, False, True, False]
    assert any("the publisher followed before is back" in t for t in _lines(gate, "warning"))


def test_a_node_that_takes_its_input_late_does_not_see_the_followed_publisher_as_silent():
    """The real-time plant takes u at its ticks: after a 0.5 s stall of its own loop, the queued
    messages are judged by when they arrived (the reception stamp), not when they are taken."""
    gate, clock = _gate(publishers=2)

    def message(seq, arrived):
        return {"publication_sequence_number": seq, "received_timestamp": int((gate._wall_offset_s + arrived) * 1e9)}

    for k in range(1, 101):
        clock.now = 0.01 * k
        assert gate.admit(message(k, clock.now), 0.5)
    clock.now = 1.5                                     # the loop wakes up 0.5 s late; in its queue:
    queued = [message(1, 1.005), message(101, 1.01), message(2, 1.015), message(102, 1.02)]
    assert [gate.admit(info, 0.5) for info in queued] == [False, True, False, True]
    assert gate.failovers == 0
