"""``deadzone-es monitor list|hz|echo|dashboard|foxglove``: look at a running graph without the ros2 CLI.

* ``list`` — every topic with its types and publisher/subscriber counts (after discovery).
* ``hz TOPIC...`` — mean/min/max/std of the period over the last ``--window`` messages,
  printed every second like ``ros2 topic hz`` (``--use-sim-time``: periods in /clock time).
* ``echo TOPIC`` — print decoded messages (``--count N`` stops after N).
* ``dashboard`` — a live terminal view of θ, u, δ̂, J and every graph topic's rate.
* ``foxglove`` — a Foxglove WebSocket server (``--host``, default loopback; ``--port``, default
  8765) serving every graph topic with its ROS 2 schema and CDR bytes (``io.foxglove``), so the
  Foxglove app plots θ, δ̂, J and ξ live (layout: ``config/foxglove_layout.json``). Its ROS
  subscriptions take the table's QoS (reliable, as ``ros2 bag record``): a client sees every
  message. ``--use-sim-time`` stamps messages with the last /clock and serves that time.

Topic names, types and QoS come from the topology table (``core.topology``). The monitor
subscribes with a topic's graph QoS made best effort, so it never slows a publisher down; its
subscriptions do count as matched subscribers (give the graph ``observers`` ≥ 1 for lockstep). Ctrl-C or
``--duration`` ends it (exit 0). ROS_AUTOMATIC_DISCOVERY_RANGE defaults to LOCALHOST.
"""

from __future__ import annotations

import os
import sys
import time
from collections import deque

from dataclasses import replace

from ...core.topology import BY_NAME, DATA_QOS, TOPICS, resolve
from ...io.cdr import cdr_float64, clock_stamp_ns
from ..errors import CliError
from ._common import add_namespace_argument, check_number, resolve_user_topic, table_topic

HELP = "list / hz / echo / dashboard / foxglove for a running graph (no ros2 CLI needed)"

DISCOVERY_WAIT_S = 3.0
#: The simulated-time topic of the table (``hz --use-sim-time``, the dashboard's sim time).
CLOCK_TOPIC = next(t for t in TOPICS if t.type == "rosgraph_msgs/msg/Clock")


def ensure_localhost_discovery() -> None:
    """Keep discovery on this host unless the caller chose otherwise (set before rclpy loads)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="monitor_command", metavar="COMMAND")
    sub.required = True
    p_list = sub.add_parser("list", help="topics, types, publisher and subscriber counts")
    p_list.add_argument("--wait", type=float, default=DISCOVERY_WAIT_S, metavar="S",
                        help=f"discovery time before listing (default {DISCOVERY_WAIT_S:g} s)")
    p_hz = sub.add_parser("hz", help="message rate of topics (like ros2 topic hz)")
    p_hz.add_argument("topics", nargs="+", metavar="TOPIC")
    p_hz.add_argument("--window", type=int, default=10000, metavar="N", help="periods averaged (default 10000)")
    p_hz.add_argument("--use-sim-time", action="store_true", help="measure periods in /clock time")
    p_hz.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p_echo = sub.add_parser("echo", help="print the messages of a topic")
    p_echo.add_argument("topic", metavar="TOPIC")
    p_echo.add_argument("--count", type=int, metavar="N", help="stop after N messages")
    p_echo.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p_dash = sub.add_parser("dashboard", help="live view of θ, u, δ̂, J and topic rates")
    p_dash.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p_dash.add_argument("--refresh", type=float, default=0.5, metavar="S", help="redraw period (default 0.5 s)")
    p_fox = sub.add_parser("foxglove", help="serve the graph's topics to the Foxglove app (WebSocket)")
    p_fox.add_argument("--host", default="127.0.0.1", metavar="ADDR",
                       help="address to listen on (default 127.0.0.1, loopback only; 0.0.0.0: every interface)")
    p_fox.add_argument("--port", type=int, default=8765, metavar="PORT",
                       help="TCP port (default 8765, Foxglove's; 0: any free port, printed)")
    p_fox.add_argument("--use-sim-time", action="store_true",
                       help="stamp messages with the last /clock (simulated time) and serve that time")
    p_fox.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    for sub_parser in (p_list, p_hz, p_echo, p_dash, p_fox):
        add_namespace_argument(sub_parser, "topics given as 'theta' or as the table's '/theta' resolve into it "
                                           "(list: only the namespace's topics and /clock); default /")


# ----------------------------------------------------------------------------------------------
# ROS-free pieces
# ----------------------------------------------------------------------------------------------

class RateWindow:
    """Arrival times of one topic; period statistics over the last ``window`` periods."""

    def __init__(self, window: int):
        self.times: deque[float] = deque(maxlen=window + 1)
        self.count = 0

    def add(self, t: float) -> None:
        self.times.append(t)
        self.count += 1

    def stats(self) -> dict | None:
        """mean rate [Hz], min/max/std of the period [s], periods in the window; None if < 2 samples."""
        from ...core.summary import period_stats

        return period_stats(self.times)


def format_hz(topic: str, stats: dict | None) -> str:
    if stats is None:
        return f"{topic}: no new messages"
    return (f"{topic}: average rate: {stats['rate']:.3f}\n"
            f"\tmin: {stats['min']:.6f}s max: {stats['max']:.6f}s std dev: {stats['std']:.6f}s "
            f"window: {stats['window']}")


def format_message(message, indent: str = "") -> str:
    """YAML-like text of a ROS message (nested messages and arrays included)."""
    lines = []
    fields = message.get_fields_and_field_types() if hasattr(message, "get_fields_and_field_types") else None
    if fields is None:
        return f"{indent}{message!r}"
    for name in fields:
        value = getattr(message, name)
        if hasattr(value, "get_fields_and_field_types"):
            lines.append(f"{indent}{name}:")
            lines.append(format_message(value, indent + "  "))
        elif isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
            items = value.tolist() if hasattr(value, "tolist") else list(value)
            lines.append(f"{indent}{name}: {items!r}")
        else:
            lines.append(f"{indent}{name}: {value!r}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# ROS side
# ----------------------------------------------------------------------------------------------

def _start(node_name: str):
    ensure_localhost_discovery()
    from ._common import init_and_create_node

    return init_and_create_node(node_name, start_parameter_services=False)


def _message_class(type_name: str):
    from ...ros.message_types import UnknownMessageType, message_class

    try:
        return message_class(type_name)
    except UnknownMessageType as exc:
        raise CliError(str(exc)) from None


def _namespace(args) -> str:
    from ...core.topology import normalize_namespace

    return normalize_namespace(getattr(args, "namespace", None) or "/")


def _monitor_qos(topic: str, namespace: str = "/"):
    """The topic's graph QoS (the table's; a data topic's for others), made best effort."""
    from ...ros.qos import qos_profile

    row = table_topic(topic, namespace)
    spec = row.qos if row is not None else DATA_QOS
    return qos_profile(replace(spec, reliability="best_effort"))


def _topic_type(node, topic: str, namespace: str = "/") -> str:
    """The topic's type: from the graph table, else discovered (deadline DISCOVERY_WAIT_S)."""
    row = table_topic(topic, namespace)
    if row is not None:
        return row.type
    deadline = time.monotonic() + DISCOVERY_WAIT_S
    while time.monotonic() < deadline:
        for name, types in node.get_topic_names_and_types():
            if name == topic and types:
                return types[0]
        time.sleep(0.1)
    raise CliError(f"topic '{topic}' not found: not a graph topic and nobody publishes it")


def _spin_until(rclpy, node, stop_at: float | None, tick, tick_period: float) -> None:
    """Spin until ``stop_at``, ``tick()`` returns False, or Ctrl-C / SIGTERM. rclpy's handler of
    those signals shuts the context down; one that lands between the ``ok()`` check and the wait
    makes rcl refuse the wait set (RCLError): that is the signal too, not a failure."""
    from ...ros.executor import RCLError
    from rclpy.executors import ExternalShutdownException

    next_tick = time.monotonic() + tick_period
    try:
        while rclpy.ok(context=node.context):
            now = time.monotonic()
            if stop_at is not None and now >= stop_at:
                break
            rclpy.spin_once(node, timeout_sec=max(0.0, min(next_tick - now, 0.05)))
            if time.monotonic() >= next_tick:
                next_tick += tick_period
                if tick() is False:
                    break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok(context=node.context):
            raise


def _finish(rclpy, node) -> None:
    node.destroy_node()
    rclpy.try_shutdown()


def run_list(args) -> int:
    rclpy, node = _start("monitor_list")
    try:
        deadline = time.monotonic() + max(args.wait, 0.0)
        while time.monotonic() < deadline and rclpy.ok(context=node.context):
            time.sleep(0.05)
        rows = []
        namespace = _namespace(args)
        for name, types in sorted(node.get_topic_names_and_types()):
            if namespace != "/" and not (name.startswith(namespace + "/") or name == CLOCK_TOPIC.name):
                continue
            pubs = node.count_publishers(name)
            subs = node.count_subscribers(name)
            rows.append((name, ", ".join(types), pubs, subs))
        width = max([len(r[0]) for r in rows] + [5])
        twidth = max([len(r[1]) for r in rows] + [4])
        print(f"{'topic':<{width}}  {'type':<{twidth}}  pubs  subs")
        for name, types, pubs, subs in rows:
            print(f"{name:<{width}}  {types:<{twidth}}  {pubs:>4}  {subs:>4}")
    finally:
        _finish(rclpy, node)
    return 0


class _SimClock:
    """Latest /clock value (s), from our own /clock subscription."""

    def __init__(self):
        self.now = None

    def on_clock(self, msg) -> None:
        self.now = msg.clock.sec + msg.clock.nanosec * 1e-9


def run_hz(args) -> int:
    if args.window < 1:
        raise CliError(f"--window must be >= 1, got {args.window}")
    namespace = _namespace(args)
    topics = [resolve_user_topic(topic, namespace) for topic in args.topics]
    rclpy, node = _start("monitor_hz")
    try:
        windows = {topic: RateWindow(args.window) for topic in topics}
        sim = _SimClock()
        if args.use_sim_time:
            node.create_subscription(_message_class(CLOCK_TOPIC.type), CLOCK_TOPIC.name, sim.on_clock,
                                     _monitor_qos(CLOCK_TOPIC.name))

        def stamp() -> float | None:
            return sim.now if args.use_sim_time else time.monotonic()

        for topic in topics:
            def callback(_data, topic=topic):
                t = stamp()
                if t is not None:
                    windows[topic].add(t)
            node.create_subscription(_message_class(_topic_type(node, topic, namespace)), topic, callback,
                                     _monitor_qos(topic, namespace), raw=True)
        seen = {topic: 0 for topic in topics}

        def report():
            for topic, window in windows.items():
                print(format_hz(topic, window.stats() if window.count != seen[topic] else None), flush=True)
                seen[topic] = window.count

        stop_at = time.monotonic() + args.duration if args.duration else None
        _spin_until(rclpy, node, stop_at, report, 1.0)
    finally:
        _finish(rclpy, node)
    return 0


def run_echo(args) -> int:
    rclpy, node = _start("monitor_echo")
    try:
        received = [0]
        limit = args.count

        def callback(msg):
            if limit is not None and received[0] >= limit:
                return
            received[0] += 1
            print(format_message(msg) + "\n---", flush=True)

        namespace = _namespace(args)
        topic = resolve_user_topic(args.topic, namespace)
        node.create_subscription(_message_class(_topic_type(node, topic, namespace)), topic, callback,
                                 _monitor_qos(topic, namespace))
        stop_at = time.monotonic() + args.duration if args.duration else None
        _spin_until(rclpy, node, stop_at, lambda: not (limit is not None and received[0] >= limit), 0.05)
    finally:
        _finish(rclpy, node)
    return 0


def render_dashboard(latest: dict, windows: dict, sim_time: float | None, elapsed: float) -> str:
    """The dashboard's text: the latest value of every labelled topic of the table, then each
    watched topic's count, rate and worst period."""
    lines = [f"deadzone_es_ros dashboard   wall {elapsed:7.1f} s   sim time "
             + (f"{sim_time:9.3f} s" if sim_time is not None else "     —   "), ""]
    for topic in TOPICS:
        if not topic.label:
            continue
        value = latest.get(topic.name)
        lines.append(f"  {topic.label:<8} {value:+.6g}" if value is not None else f"  {topic.label:<8} —")
    lines += ["", f"  {'topic':<13} {'count':>8} {'rate [Hz]':>10} {'max period [ms]':>16}"]
    for topic, window in windows.items():
        stats = window.stats()
        rate = f"{stats['rate']:10.1f}" if stats else f"{'—':>10}"
        worst = f"{stats['max'] * 1e3:16.1f}" if stats else f"{'—':>16}"
        lines.append(f"  {topic:<13} {window.count:>8} {rate} {worst}")
    lines.append("\n  Ctrl-C to quit")
    return "\n".join(lines)


def run_dashboard(args) -> int:
    rclpy, node = _start("monitor_dashboard")
    try:
        windows = {topic.name: RateWindow(200) for topic in TOPICS}
        latest: dict[str, float] = {}
        sim = [None]
        namespace = _namespace(args)
        for topic in TOPICS:
            def callback(data, topic=topic):
                windows[topic.name].add(time.monotonic())
                if topic is CLOCK_TOPIC:
                    sim[0] = clock_stamp_ns(data) * 1e-9
                elif topic.series:                         # a Float64 series topic
                    latest[topic.name] = cdr_float64(data)
            full = resolve(topic.name, namespace)
            node.create_subscription(_message_class(topic.type), full, callback, _monitor_qos(full, namespace),
                                     raw=True)
        start = time.monotonic()
        tty = sys.stdout.isatty()

        def redraw():
            text = render_dashboard(latest, windows, sim[0], time.monotonic() - start)
            sys.stdout.write(("\x1b[H\x1b[2J" if tty else "") + text + "\n")
            sys.stdout.flush()

        stop_at = time.monotonic() + args.duration if args.duration else None
        _spin_until(rclpy, node, stop_at, redraw, args.refresh)
    finally:
        _finish(rclpy, node)
    return 0


def run_foxglove(args) -> int:
    """The Foxglove server: every table topic (in ``--namespace``) subscribed with the graph's
    QoS, its CDR bytes sent on as they came, stamped with the receive time or (``--use-sim-time``)
    the last /clock. Ctrl-C / SIGTERM stop it (exit 0)."""
    from ...io.foxglove import LISTENING, FoxgloveServerError, LiveServer, channel_specs
    from ...ros.qos import qos_profile

    namespace = _namespace(args)
    specs = channel_specs(namespace)
    say = lambda text: print(text, flush=True)  # noqa: E731
    try:
        server = LiveServer(specs, host=args.host, port=args.port, sim_time=args.use_sim_time, on_event=say)
    except FoxgloveServerError as exc:
        raise CliError(str(exc)) from None
    try:
        rclpy, node = _start("monitor_foxglove")
        try:
            sim = [None]
            for spec in specs:
                def callback(data, spec=spec):
                    if spec.table_name == CLOCK_TOPIC.name:
                        sim[0] = clock_stamp_ns(data)
                        if args.use_sim_time:
                            server.broadcast_time(sim[0])
                    server.log(spec.topic, data, (sim[0] or 0) if args.use_sim_time else None)
                node.create_subscription(_message_class(spec.type), spec.topic, callback,
                                         qos_profile(BY_NAME[spec.table_name].qos), raw=True)
            say(f"{LISTENING} {len(specs)} topics of namespace {namespace} on {server.url} (Ctrl-C to stop)")
            stop_at = time.monotonic() + args.duration if args.duration else None
            _spin_until(rclpy, node, stop_at, lambda: None, 0.5)
        finally:
            _finish(rclpy, node)
    finally:
        server.stop()
    return 0


def check_arguments(args) -> None:
    """Every number the monitor is given: one line and exit 2 before rclpy starts."""
    check_number(getattr(args, "duration", None), "--duration", 0.0, exclusive=True)
    check_number(getattr(args, "wait", None), "--wait", 0.0)
    check_number(getattr(args, "refresh", None), "--refresh", 0.0, exclusive=True)
    check_number(getattr(args, "count", None), "--count", 1, integer=True)
    check_number(getattr(args, "window", None), "--window", 1, integer=True)
    port = getattr(args, "port", None)
    if port is not None and not 0 <= port <= 65535:
        raise CliError(f"--port must be an integer in [0, 65535] (0: any free port), got {port}")


def main(args) -> int:
    check_arguments(args)
    return {"list": run_list, "hz": run_hz, "echo": run_echo, "dashboard": run_dashboard,
            "foxglove": run_foxglove}[args.monitor_command](args)
