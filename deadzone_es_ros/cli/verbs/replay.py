"""``deadzone-es replay BAG``: republish a bag with its original relative timing (like ``ros2 bag play``).

Messages go out in recorded order, message n at ``(log_time_n − log_time_first) / rate`` after
the start (:func:`playback_plan`), with the QoS their publishers offered (from the bag; the
topology table's QoS where the bag has none). ``--clock`` publishes the bag's time on /clock
just before each new recorded instant (the recorded /clock is then not played), so nodes with
``use_sim_time`` follow the recording. ``--plant-outputs-only`` plays
only what the plant published (/measurement, /theta, /clock): start a live controller and
extremum seeker and they close the loop against recorded plant data. A truncated or corrupt
bag: one line says so, the readable prefix is played, exit status 1.
"""

from __future__ import annotations



import sys
import time
from dataclasses import dataclass

from ...core.topology import BY_NAME, DATA_QOS, PLANT_OUTPUT_TOPICS, QosSpec
from ...io.bag import BagError, BagReader
from ..errors import CliError
from ._common import add_namespace_argument, check_number, resolve_user_topic, table_topic
from .monitor import CLOCK_TOPIC, ensure_localhost_discovery

HELP = "republish a recorded bag with its original timing"

#: What --clock publishes on (the table's simulated-time topic).
CLOCK = CLOCK_TOPIC.name


def add_arguments(parser) -> None:
    parser.add_argument("bag", metavar="BAG", help="bag directory (or its .mcap file)")
    parser.add_argument("--rate", type=float, default=1.0, metavar="X", help="playback speed factor (default 1)")
    parser.add_argument("--loop", action="store_true", help="play again from the start until Ctrl-C")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    parser.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                        help="skip the first S seconds of the bag")
    parser.add_argument("--clock", action="store_true",
                        help=f"publish the bag's time on {CLOCK} (for nodes with use_sim_time)")
    parser.add_argument("--plant-outputs-only", action="store_true",
                        help=f"play only the plant's outputs ({', '.join(PLANT_OUTPUT_TOPICS)}), to drive a "
                             "live controller and extremum seeker with recorded plant data")
    parser.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                        help="before playing, wait (up to --wait-timeout) until every replayed topic "
                             f"has N subscribers ({CLOCK} only with --clock)")
    parser.add_argument("--wait-timeout", type=float, default=15.0, metavar="S", help="see --wait-for-subscribers")
    add_namespace_argument(parser, "the graph topics of the bag are played under it (a bag of /robot1 "
                                   "replayed with --namespace /robot2 publishes /robot2/theta …); default: the "
                                   "namespace the bag's run metadata records, else /")


def bag_namespace(reader: BagReader) -> str:
    """The namespace the bag's graph ran in (its ``deadzone_es_ros.run`` record), else /."""
    from ...core.topology import normalize_namespace

    try:
        run = reader.run_metadata() or {}
    except BagError:
        run = {}
    if not isinstance(run, dict):
        return "/"
    try:
        return normalize_namespace(run.get("namespace") or "/")
    except ValueError as exc:
        raise CliError(f"bag '{reader.path}': run record: {exc}") from None


def remap_topics(recorded, recorded_ns: str, namespace: str) -> dict[str, str]:
    """{recorded name: name to publish on}: the graph topics of ``recorded_ns`` move into
    ``namespace`` (core.topology.resolve; /clock stays global), other topics keep their name."""
    from ...core.topology import resolve

    out = {}
    for name in recorded:
        row = table_topic(name, recorded_ns)
        out[name] = resolve(row.name, namespace) if row is not None else name
    return out


def qos_spec_from_profiles(profiles, topic: str) -> QosSpec:
    """The publisher QoS reproducing the recorded offer (reliability, durability; keep last,
    depth ≥ the graph's); what the offer leaves open (or names ``system_default`` …) is the
    topology table's QoS of ``topic`` (a data topic's for topics outside the table)."""
    graph = BY_NAME[topic].qos if topic in BY_NAME else DATA_QOS
    offer = profiles[0] if profiles else {}
    reliability = offer.get("reliability")
    durability = offer.get("durability")
    return QosSpec(reliability=reliability if reliability in ("reliable", "best_effort") else graph.reliability,
                   durability=durability if durability in ("volatile", "transient_local") else graph.durability,
                   history="keep_last", depth=max(int(offer.get("depth") or 0), graph.depth))


def qos_from_profiles(profiles, topic: str):
    """:func:`qos_spec_from_profiles` as an rclpy profile."""
    from ...ros.qos import qos_profile

    return qos_profile(qos_spec_from_profiles(profiles, topic))


def select_topics(args, available, recorded_ns: str = "/") -> list[str]:
    """The recorded topics to play. ``--topics`` names are recorded names, or table names
    (``/theta``, ``theta``) resolved in the bag's namespace ``recorded_ns``."""
    topics = list(available)
    if args.plant_outputs_only:
        topics = [t for t in topics if (row := table_topic(t, recorded_ns)) is not None
                  and row.name in PLANT_OUTPUT_TOPICS]
    if args.topics:
        wanted = {t if t in available else resolve_user_topic(t, recorded_ns) for t in args.topics}
        missing = [t for t in args.topics if t not in available and resolve_user_topic(t, recorded_ns) not in available]
        if missing:
            raise CliError(f"topic(s) {', '.join(missing)} not in the bag (it has {', '.join(available)})")
        topics = [t for t in topics if t in wanted]
    if args.clock and CLOCK not in topics:
        topics.append(CLOCK)
    if not topics:
        raise CliError("no topics to play")
    return topics


def load_messages(reader: BagReader, topics, start_offset: float):
    """(log_time, topic, raw CDR) of the selected topics from ``start_offset`` on."""
    messages = [(m.log_time, m.topic, m.data) for m in reader.messages(topics)]
    if messages and start_offset > 0:
        first = messages[0][0]
        messages = [m for m in messages if m[0] - first >= start_offset * 1e9]
    return messages


@dataclass(frozen=True)
class Send:
    """One publication of a playback pass."""

    due_s: float           # after the start of the pass: bag time since the first message / rate
    topic: str
    stamp_ns: int          # the message's recorded log time (bag time)
    data: bytes | None     # raw CDR as recorded; None: a --clock tick of ``stamp_ns``


def playback_plan(messages, rate: float = 1.0, clock: bool = False) -> list[Send]:
    """What one pass publishes, in order and when: ``messages`` are (log_time_ns, topic, data)
    in recorded order; with ``clock``, a tick of the bag time goes out just before the first
    message of each new recorded instant."""
    if not messages:
        return []
    first = messages[0][0]
    plan, last_instant = [], None
    for log_time, topic, data in messages:
        due = (log_time - first) / 1e9 / rate
        if clock and log_time != last_instant:
            plan.append(Send(due, CLOCK, log_time, None))
            last_instant = log_time
        plan.append(Send(due, topic, log_time, data))
    return plan


def _sleep_until(target: float, context) -> bool:
    while True:
        if not context.ok():
            return False
        remaining = target - time.monotonic()
        if remaining <= 0:
            return True
        time.sleep(min(remaining, 0.05))


#: Playback speed factors accepted: a thousand times slower to a thousand times faster (a rate
#: of 1e-300 was accepted and never ended).
MIN_RATE, MAX_RATE = 1e-3, 1e3


def main(args) -> int:
    if not (MIN_RATE <= args.rate <= MAX_RATE):                   # NaN fails both
        raise CliError(f"--rate must be a number in [{MIN_RATE:g}, {MAX_RATE:g}], got {args.rate:g}")
    check_number(args.start_offset, "--start-offset", 0.0)
    check_number(args.wait_timeout, "--wait-timeout", 0.0)
    check_number(args.wait_for_subscribers, "--wait-for-subscribers", 0, integer=True)
    try:
        reader = BagReader(args.bag)
        info = reader.topics()
    except BagError as exc:
        raise CliError(str(exc)) from None
    if reader.warning:
        print(f"deadzone-es replay: warning: {reader.warning}", file=sys.stderr)
    if not info:
        raise CliError(f"'{args.bag}' holds no readable topic"
                       + (f": {reader.truncation.reason}" if reader.truncation else ""))
    recorded_ns = bag_namespace(reader)
    topics = select_topics(args, [t for t in info if info[t].count > 0 or t == "/clock"], recorded_ns)
    played = [t for t in topics if not (args.clock and t == CLOCK)]
    messages = load_messages(reader, played, args.start_offset)
    truncation = reader.truncation
    if truncation:
        print(f"deadzone-es replay: warning: bag '{args.bag}' is {truncation}; playing the readable part",
              file=sys.stderr, flush=True)
    if not messages:
        raise CliError(f"bag '{args.bag}' has no messages to play on {', '.join(played)}")

    ensure_localhost_discovery()
    from ...ros.message_types import UnknownMessageType, message_class

    from ...core.topology import normalize_namespace

    names = remap_topics(topics, recorded_ns, normalize_namespace(args.namespace) if args.namespace else recorded_ns)
    from ._common import init_and_create_node

    rclpy, node = init_and_create_node("replay")
    status = 0
    try:
        publishers = {}
        for topic in topics:
            entry = info.get(topic)
            type_name = entry.type if entry else BY_NAME[topic].type       # --clock without a recorded one
            try:
                cls = message_class(type_name)
            except UnknownMessageType as exc:
                raise CliError(f"{topic}: {exc}") from None
            row = table_topic(topic, recorded_ns)
            publishers[topic] = node.create_publisher(cls, names[topic], qos_from_profiles(
                entry.qos_profiles if entry else [], row.name if row is not None else topic))
        if args.wait_for_subscribers > 0:
            # the clock only counts with --clock: a recorded /clock has no consumer in a wall-time graph
            waited = {t: p for t, p in publishers.items() if t != CLOCK or args.clock}
            deadline = time.monotonic() + args.wait_timeout
            while any(p.get_subscription_count() < args.wait_for_subscribers for p in waited.values()):
                if time.monotonic() > deadline:
                    short = [t for t, p in waited.items() if p.get_subscription_count() < args.wait_for_subscribers]
                    raise CliError(f"no {args.wait_for_subscribers} subscriber(s) within {args.wait_timeout:g} s "
                                   f"on {', '.join(short)}")
                if not _sleep_until(time.monotonic() + 0.02, node.context):
                    return 0
        plan = playback_plan(messages, args.rate, clock=args.clock)
        Clock = message_class(CLOCK_TOPIC.type) if args.clock else None
        count = 0
        interrupted = False
        while not interrupted:
            start = time.monotonic()
            for send in plan:
                if not _sleep_until(start + send.due_s, node.context):
                    interrupted = True
                    break
                if send.data is None:
                    tick = Clock()
                    tick.clock.sec, tick.clock.nanosec = divmod(send.stamp_ns, 1_000_000_000)
                    publishers[send.topic].publish(tick)
                else:
                    publishers[send.topic].publish(send.data)   # raw CDR bytes, published as recorded
                    count += 1
            if not args.loop:
                break
        if not interrupted:
            # let reliable readers take the last samples before the publishers go away
            _sleep_until(time.monotonic() + 0.3, node.context)
        span = (messages[-1][0] - messages[0][0]) / 1e9
        print(f"replayed {count} messages{' (interrupted)' if interrupted else ''} of "
              f"{span:.2f} s of bag time at rate {args.rate:g} on {', '.join(names[t] for t in topics)}",
              file=sys.stderr)
        if truncation and not interrupted:
            status = 1
    except KeyboardInterrupt:
        status = 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return status

