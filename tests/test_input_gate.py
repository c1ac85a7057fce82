"""InputGate in real time: one live publisher per input, told apart from a restarted one by the
sequence numbers of the messages themselves (discovery still counts a crashed publisher until
its lease expires). Fake clock, fake subscription: no ROS processes, no wall clock."""

from deadzone_es_ros.ros.guards import InputGate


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

    def get_publishers_info_by_topic(self, topic):
        return []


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


def _feed(gate, clock, sequences, period=0.01):
    admitted = []
    for seq in sequences:
        clock.now += period
        admitted.append(gate.admit({"publication_sequence_number": seq}))
    return admitted


def test_a_restarted_publisher_is_admitted_while_discovery_still_counts_the_crashed_one():
    gate, clock = _gate(publishers=2)                  # the crashed one is still discovered
    assert all(_feed(gate, clock, range(1, 301)))      # the first publisher: #1..#300, then it crashes
    clock.now += 2.0                                   # the restart takes a while
    assert all(_feed(gate, clock, range(1, 200)))      # its successor starts a new sequence
    assert gate.refused == 0 and not gate.conflict


def test_a_successor_passing_the_crashed_ones_last_number_is_no_second_publisher():
    gate, clock = _gate(publishers=2)
    assert all(_feed(gate, clock, range(1, 301)))      # ran 3 s, crashed at #300
    clock.now += 2.0
    # its successor passes #301 (where the dead sequence would have gone on) 3 s after it started,
    # 5 s after the crash: the dead sequence has been silent for longer than forget_s by then
    assert all(_feed(gate, clock, range(1, 1001)))
    assert gate.refused == 0 and not gate.conflict


def test_two_live_publishers_are_refused_until_one_stops():
    gate, clock = _gate(publishers=2)
    assert all(_feed(gate, clock, range(1, 101)))
    interleaved = [n for pair in zip(range(101, 151), range(1, 51)) for n in pair]   # a stray one joins
    admitted = _feed(gate, clock, interleaved, period=0.005)
    assert not all(admitted) and gate.conflict
    assert any("input refused" in text for _, text in gate._node.logger.lines)
    gate.subscription.publishers = 1                    # the stray one is gone
    assert all(_feed(gate, clock, range(151, 160)))
    assert not gate.conflict
    assert any("one publisher again" in text for _, text in gate._node.logger.lines)


def test_a_sporadic_second_publisher_is_refused_too():
    gate, clock = _gate(publishers=2)
    assert _feed(gate, clock, [1], period=1.0) == [True]          # one message a second
    assert _feed(gate, clock, [1, 2], period=1.0) == [True, False]  # a stray #1, then the first's #2
    assert gate.conflict


def test_a_single_publisher_is_always_admitted_even_with_gaps():
    gate, clock = _gate(publishers=1)
    assert all(_feed(gate, clock, [1, 2, 5, 6, 9]))    # lost samples are no second publisher
    assert gate.refused == 0


def test_lockstep_admits_only_the_next_sequence_number():
    gate = InputGate(_Node(), "/u", lockstep=True, hold="")
    assert [gate.admit({"publication_sequence_number": n}) for n in (1, 2, 1, 3, 7, 4)] == \
        [True, True, False, True, False, True]


def test_the_first_admitted_message_is_said_in_the_log_once():
    gate, clock = _gate(publishers=2)
    _feed(gate, clock, [1, 2, 3])                      # one sequence: admitted
    _feed(gate, clock, [1, 4, 2, 5])                   # a second sequence interleaving: more, refused
    said = [text for level, text in gate._node.logger.lines if level == "info"]
    assert said == ["/u: first message received"]

    lockstep = InputGate(_Node(), "/u", lockstep=True, hold="motor off")
    assert lockstep.admit({"publication_sequence_number": 7}) and not lockstep.admit(
        {"publication_sequence_number": 9})
    assert [t for lv, t in lockstep._node.logger.lines if lv == "info"] == ["/u: first message received"]


def test_a_stray_publishers_first_message_is_refused_while_the_controller_is_talking():
    """``ros2 topic pub --once /u …`` during a run: its #1 comes 5 ms after the controller's last
    u, so it is a second publisher, not a restart: refused (motor off), never applied."""
    gate, clock = _gate(publishers=2)
    assert all(_feed(gate, clock, range(1, 501)))            # the controller, every 10 ms
    assert _feed(gate, clock, [1], period=0.005) == [False]  # the stray one's only message
    assert gate.conflict and any("input refused" in text for _, text in gate._node.logger.lines)
