"""``deadzone-es replay BAG``: republish a bag with its original relative timing (like ``ros2 bag play``).

Messages go out in recorded order, message n at ``(log_time_n − log_time_first) / rate`` after
the start, with the QoS their publishers offered (from the bag). ``--clock`` publishes the
bag's time on /clock just before each new recorded instant (the recorded /clock is then not
played), so nodes with ``use_sim_time`` follow the recording. ``--plant-outputs-only`` plays
only what the plant published (/measurement, /theta, /clock): start a live controller and
extremum seeker and they close the loop against recorded plant data. A truncated or corrupt
bag: one line says so, the readable prefix is played, exit status 1.
"""


from __future__ import annotations

HELP = "republish a recorded bag with its original timing"

import sys
import time

from ...io.bag import PLANT_OUTPUT_TOPICS, BagError, BagReader
from ..errors import CliError
from .monitor import ensure_localhost_discovery


def add_arguments(parser) -> None:
    parser.add_argument("bag", metavar="BAG", help="bag directory (or its .mcap file)")
    parser.add_argument("--rate", type=float, default=1.0, metavar="X", help="playback speed factor (default 1)")
    parser.add_argument("--loop", action="store_true", help="play again from the start until Ctrl-C")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    parser.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                        help="skip the first S seconds of the bag")
    parser.add_argument("--clock", action="store_true",
                        help="publish the bag's time on /clock (for nodes with use_sim_time)")
    parser.add_argument("--plant-outputs-only", action="store_true",
                        help="play only the plant's outputs (/measurement, /theta, /clock), to drive a "
                             "live controller and extremum seeker with recorded plant data")
    parser.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                        help="before playing, wait (up to --wait-timeout) until every replayed topic "
                             "has N subscribers (/clock only with --clock)")
    parser.add_argument("--wait-timeout", type=float, default=15.0, metavar="S", help="see --wait-for-subscribers")


def qos_from_profiles(profiles, topic: str):
    """A publisher QoS reproducing the recorded offer (reliability, durability; depth ≥ 100)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    offer = profiles[0] if profiles else {}
    reliability = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}.get(
        offer.get("reliability"), ReliabilityPolicy.BEST_EFFORT if topic == "/clock" else ReliabilityPolicy.RELIABLE)
    durability = {"transient_local": DurabilityPolicy.TRANSIENT_LOCAL}.get(offer.get("durability"),
                                                                            DurabilityPolicy.VOLATILE)
    depth = offer.get("depth") or 0
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(int(depth), 100), reliability=reliability,
                      durability=durability)


def select_topics(args, available) -> list[str]:
    topics = list(available)
    if args.plant_outputs_only:
        topics = [t for t in topics if t in PLANT_OUTPUT_TOPICS]
    if args.topics:
        missing = [t for t in args.topics if t not in available]
        if missing:
            raise CliError(f"topic(s) {', '.join(missing)} not in the bag (it has {', '.join(available)})")
        topics = [t for t in topics if t in args.topics]
    if args.clock and "/clock" not in topics:
        topics.append("/clock")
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


def _sleep_until(target: float, context) -> bool:
    while True:
        if not context.ok():
            return False
        remaining = target - time.monotonic()
        if remaining <= 0:
            return True
        time.sleep(min(remaining, 0.05))


def main(args) -> int:
    if args.rate <= 0:
        raise CliError(f"--rate must be > 0, got {args.rate:g}")
    if args.start_offset < 0:
        raise CliError(f"--start-offset must be >= 0, got {args.start_offset:g}")
    try:
        reader = BagReader(args.bag)
        info = reader.topics()
    except BagError as exc:
        raise CliError(str(exc)) from None
    topics = select_topics(args, [t for t in info if info[t].count > 0 or t == "/clock"])
    played = [t for t in topics if not (args.clock and t == "/clock")]
    messages = load_messages(reader, played, args.start_offset)
    truncation = reader.truncation
    if truncation:
        print(f"deadzone-es replay: warning: bag '{args.bag}' is {truncation}; playing the readable part",
              file=sys.stderr, flush=True)
    if not messages:
        raise CliError(f"bag '{args.bag}' has no messages to play on {', '.join(played)}")

    ensure_localhost_discovery()
    import importlib

    import rclpy

    rclpy.init()
    node = rclpy.create_node("replay")
    status = 0
    try:
        publishers = {}
        for topic in topics:
            entry = info.get(topic)
            type_name = entry.type if entry else "rosgraph_msgs/msg/Clock"
            package, kind, name = type_name.split("/")
            cls = getattr(importlib.import_module(f"{package}.{kind}"), name)
            publishers[topic] = node.create_publisher(cls, topic, qos_from_profiles(
                entry.qos_profiles if entry else [], topic))
        if args.wait_for_subscribers > 0:
            # /clock only counts with --clock: a recorded /clock has no consumer in a wall-time graph
            waited = {t: p for t, p in publishers.items() if t != "/clock" or args.clock}
            deadline = time.monotonic() + args.wait_timeout
            while any(p.get_subscription_count() < args.wait_for_subscribers for p in waited.values()):
                if time.monotonic() > deadline:
                    short = [t for t, p in waited.items() if p.get_subscription_count() < args.wait_for_subscribers]
                    raise CliError(f"no {args.wait_for_subscribers} subscriber(s) within {args.wait_timeout:g} s "
                                   f"on {', '.join(short)}")
                if not _sleep_until(time.monotonic() + 0.02, node.context):
                    return 0
        clock_pub = publishers.get("/clock") if args.clock else None
        if clock_pub is not None:
            from rosgraph_msgs.msg import Clock
        count = 0
        interrupted = False
        while not interrupted:
            start = time.monotonic()
            first = messages[0][0]
            last_clock = None
            for log_time, topic, data in messages:
                if not _sleep_until(start + (log_time - first) / 1e9 / args.rate, node.context):
                    interrupted = True
                    break
                if clock_pub is not None and log_time != last_clock:
                    tick = Clock()
                    tick.clock.sec, tick.clock.nanosec = divmod(log_time, 1_000_000_000)
                    clock_pub.publish(tick)
                    last_clock = log_time
                publishers[topic].publish(data)   # raw CDR bytes, published as recorded
                count += 1
            if not args.loop:
                break
        if not interrupted:
            # let reliable readers take the last samples before the publishers go away
            _sleep_until(time.monotonic() + 0.3, node.context)
        span = (messages[-1][0] - messages[0][0]) / 1e9
        print(f"replayed {count} messages{' (interrupted)' if interrupted else ''} of "
              f"{span:.2f} s of bag time at rate {args.rate:g} on {', '.join(topics)}", file=sys.stderr)
        if truncation and not interrupted:
            status = 1
    except KeyboardInterrupt:
        status = 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return status

