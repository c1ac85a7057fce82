"""Helpers shared by the three graph nodes: parameters, QoS, matching, NaN guard, ``main``.

The nodes stay thin: every algorithm is in the ROS-free core; this module only turns the
parameter table of :mod:`deadzone_es_ros.config` into declared ROS parameters, checks them
with the same :func:`~deadzone_es_ros.config.check_value` the offline tools use, and wraps
the process life cycle (clean exit 0 on SIGINT/SIGTERM, one line and a non-zero status on a
bad parameter).
"""

from __future__ import annotations

import faulthandler
import math
import os
import signal
import sys
import time
from typing import Any, Callable, Iterable

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.utilities import timeout_sec_to_nsec

from ..config import SPECS, ConfigError, ParameterSpec, check_value, specs_for

#: QoS of every data topic of the graph (README topic table).
DATA_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      depth=100, durability=DurabilityPolicy.VOLATILE)
#: /clock (the plant's writer): RELIABLE, KEEP_LAST 100, VOLATILE. A reliable writer also
#: matches rclpy TimeSource's best-effort reader, and lets the recorder and the observer
#: subscribe RELIABLE and keep every tick (a best-effort /clock lost some 0.05 % in transport).
CLOCK_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       depth=100, durability=DurabilityPolicy.VOLATILE)

MODES = ("lockstep", "realtime")

_TYPES = {"double": Parameter.Type.DOUBLE, "integer": Parameter.Type.INTEGER,
          "string": Parameter.Type.STRING, "double_array": Parameter.Type.DOUBLE_ARRAY}

#: Node-level parameters (not in the experiment table): spec and default.
NODE_PARAMETERS: dict[str, tuple[ParameterSpec, Any]] = {
    "mode": (ParameterSpec("mode", "string", "lockstep: step on each u (sim time); realtime: wall-clock timer",
                           choices=MODES), "lockstep"),
    "observers": (ParameterSpec("observers", "integer",
                                "extra subscribers (recorder, monitor) every publisher waits for", 0, 1000), 0),
    "match_timeout": (ParameterSpec("match_timeout", "double",
                                    "seconds to wait for publishers/subscribers to match", 0.0, 3600.0, True),
                      15.0),
}


class NodeExit(Exception):
    """Raised from a callback to end the process with ``status`` (e.g. 3 = tilt limit)."""

    def __init__(self, status: int, message: str = ""):
        super().__init__(message)
        self.status = status


def _descriptor(spec: ParameterSpec, read_only: bool) -> ParameterDescriptor:
    text = spec.description
    if spec.choices:
        text += f" (one of: {', '.join(spec.choices)})"
    descriptor = ParameterDescriptor(description=text, read_only=read_only)
    low, high = spec.minimum, spec.maximum
    if spec.kind == "double" and low is not None and high is not None and not (
            math.isinf(low) and math.isinf(high)):
        descriptor.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high),
                                                              step=0.0)]
    elif spec.kind == "integer" and low is not None and high is not None:
        descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    return descriptor


def _override(node: Node, name: str) -> Any:
    overrides = getattr(node, "_parameter_overrides", {})
    return overrides[name].value if name in overrides else None


def _declare(node: Node, spec: ParameterSpec, default: Any = None, read_only: bool = True) -> Any:
    """Declare one parameter (typed, no default unless given) and return its checked value."""
    value = _TYPES[spec.kind] if default is None else default
    try:
        param = node.declare_parameter(spec.name, value, _descriptor(spec, read_only))
        value = param.value
    except (InvalidParameterValueException, InvalidParameterTypeException):
        value = _override(node, spec.name)
        check_value(spec, value)          # raises the one-line ConfigError naming the parameter
        raise ConfigError(f"parameter '{spec.name}': {value!r} rejected ({spec.kind} expected)") from None
    except ParameterUninitializedException:
        value = None
    if value is None:
        raise ConfigError(f"parameter '{spec.name}' is missing ({spec.description}); "
                          "give it in the --params-file")
    if spec.kind == "double_array":
        value = list(value)
    return check_value(spec, value)


def declare_node_parameters(node: Node, node_kind: str, extra: Iterable[str] = ()) -> dict[str, Any]:
    """Declare the experiment parameters of ``node_kind`` plus the node-level ones.

    Returns the checked flat ``{name: value}`` map. Every parameter is read-only: a running
    loop cannot change its model, gains or windows; a validating set-callback rejects any
    out-of-range value that would still get through.
    """
    values: dict[str, Any] = {}
    for spec in specs_for(node_kind):
        values[spec.name] = _declare(node, spec)
    for name in extra:
        values[name] = _declare(node, SPECS[name])
    for name, (spec, default) in NODE_PARAMETERS.items():
        values[name] = _declare(node, spec, default)
    checked = {**{s.name: s for s in specs_for(node_kind)}, **{n: SPECS[n] for n in extra},
               **{n: s for n, (s, _) in NODE_PARAMETERS.items()}}

    def on_set(params):
        for param in params:
            spec = checked.get(param.name)
            if spec is None:
                continue
            try:
                check_value(spec, list(param.value) if spec.kind == "double_array" else param.value)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def wait_until_matched(node: Node, publishers: Iterable[tuple[Any, int]], timeout: float) -> None:
    """Block (without spinning) until each publisher has matched at least its subscriber count.

    Raises ``TimeoutError`` naming the topics still short, or ExternalShutdownException when
    SIGINT/SIGTERM shut the context down during the wait.
    """
    publishers = list(publishers)
    deadline = time.monotonic() + timeout
    while True:
        if not node.context.ok():
            raise ExternalShutdownException()
        short = [(pub.topic_name, pub.get_subscription_count(), need) for pub, need in publishers
                 if pub.get_subscription_count() < need]
        if not short:
            return
        if time.monotonic() > deadline:
            detail = ", ".join(f"{topic} has {have}/{need} subscribers" for topic, have, need in short)
            raise TimeoutError(f"{node.get_name()}: no match within match_timeout {timeout:g} s: {detail}")
        time.sleep(0.01)


class NanGuard:
    """Rejects non-finite samples; logs once per burst of bad samples and counts them all."""

    def __init__(self, node: Node, topic: str, action: str):
        self._logger = node.get_logger()
        self.topic = topic
        self.action = action
        self.rejected = 0
        self._burst = 0

    def accept(self, *values: float) -> bool:
        if all(math.isfinite(v) for v in values):
            if self._burst:
                self._logger.warning(f"{self.topic}: finite samples again after {self._burst} rejected")
                self._burst = 0
            return True
        self.rejected += 1
        if self._burst == 0:
            self._logger.error(f"{self.topic}: rejected non-finite sample {values!r}; {self.action}")
        self._burst += 1
        return False


class SequenceCheck:
    """Counts the messages of one topic and logs a gap in the DDS publication sequence numbers."""

    def __init__(self, node: Node, topic: str):
        self._logger = node.get_logger()
        self.topic = topic
        self.count = 0
        self.gaps = 0
        self._last = None

    def __call__(self, info) -> int:
        """Register one message (``info`` = rclpy MessageInfo); return its index (0-based)."""
        seq = info.get("publication_sequence_number") if info else None
        if seq and self._last is not None and seq > self._last + 1:
            self.gaps += 1
            self._logger.warning(f"{self.topic}: {seq - self._last - 1} message(s) missing before #{seq}")
        if seq:
            self._last = seq
        index = self.count
        self.count += 1
        return index


class LeanExecutor(SingleThreadedExecutor):
    """SingleThreadedExecutor that keeps one wait set and rebuilds it only when entities change.

    rclpy's ``spin_once`` gathers every entity through callback-group checks, enters each
    handle, allocates a new ``WaitSet`` and makes a Task per ready entity — and re-triggers its
    own guard condition after every callback, so each message costs two or three waits. Here
    the entity lists (and their handle pointers) are rebuilt only when the executor is woken
    (``Node`` creating/destroying a subscription, timer or service, ``add_node``); each
    iteration re-adds the cached handles to the same wait set, waits once and runs every ready
    timer, subscription, service, client, guard condition and event handler in rclpy's order.
    Callbacks run inline (plain functions, as in every node of this package), one thread;
    entities are destroyed by the spinning thread or after ``spin`` returned (the wait does
    not hold their handles, only the executor's guard conditions and the context).
    Shutdown behaves as in rclpy: a signal (context shut down) raises ExternalShutdownException
    from ``spin``; ``shutdown()`` makes ``spin`` return.
    """

    def __init__(self, *, context=None):
        super().__init__(context=context)
        self._stale = True
        self._wait_set = None

    def wake(self) -> None:
        self._stale = True
        super().wake()

    def add_node(self, node) -> bool:
        self._stale = True
        return super().add_node(node)

    def remove_node(self, node) -> None:
        self._stale = True
        super().remove_node(node)

    def _rebuild(self) -> None:
        self._stale = False
        subs, timers, clients, services, guards, waitables = [], [], [], [], [], []
        for node in self.get_nodes():
            subs += node.subscriptions
            timers += node.timers
            clients += node.clients
            services += node.services
            guards += node.guards
            waitables += node.waitables
        events = sum(w.get_num_entities().num_events for w in waitables)
        if any(w.get_num_entities().num_subscriptions or w.get_num_entities().num_timers
               or w.get_num_entities().num_clients or w.get_num_entities().num_services
               or w.get_num_entities().num_guard_conditions for w in waitables):
            raise NotImplementedError("LeanExecutor: waitables other than event handlers")
        self._subs = [(s.handle, s) for s in subs]
        self._timers = [(t.handle, t) for t in timers]
        self._clients = [(c.handle, c) for c in clients]
        self._services = [(s.handle, s) for s in services]
        self._node_guards = guards
        self._guard_handles = [g.handle for g in guards] + [self._guard.handle, self._sigint_gc.handle]
        self._waitables = waitables
        self._by_pointer = {kind: {h.pointer: e for h, e in entries} for kind, entries in (
            ("subscription", self._subs), ("timer", self._timers), ("client", self._clients),
            ("service", self._services))}
        self._wait_set = _rclpy.WaitSet(len(subs), len(self._guard_handles), len(timers), len(clients),
                                        len(services), events, self._context.handle)

    def spin(self) -> None:
        while self._context.ok() and not self._is_shutdown:
            self.spin_once()

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Wait (at most ``timeout_sec``; None = until something is ready) and run what is ready."""
        if self._is_shutdown:
            return
        if self._stale:
            self._rebuild()
        ws = self._wait_set
        guard, sigint = self._guard, self._sigint_gc
        if guard is None or sigint is None:           # shutdown() raced this call
            return
        # The executor's own guard conditions and the context are held during the wait, so a
        # shutdown() from another thread defers their destruction (entities of the nodes are
        # destroyed by the spinning thread itself, after spin).
        with guard.handle, sigint.handle, self._context.handle:
            ws.clear_entities()
            for handle, _ in self._subs:
                ws.add_subscription(handle)
            for handle, _ in self._clients:
                ws.add_client(handle)
            for handle, _ in self._services:
                ws.add_service(handle)
            for handle, _ in self._timers:
                ws.add_timer(handle)
            for handle in self._guard_handles:
                ws.add_guard_condition(handle)
            for waitable in self._waitables:
                waitable.add_to_wait_set(ws)
            ws.wait(timeout_sec_to_nsec(timeout_sec))
        if self._is_shutdown:
            return
        if not self._context.ok():
            raise ExternalShutdownException()
        ready_waitables = [w for w in self._waitables if w.is_ready(ws)]
        ready_guards = ws.get_ready_entities("guard_condition")
        by_pointer = self._by_pointer
        # A callback may destroy an entity that is ready too (InvalidHandle): skip it; the
        # destruction woke this executor, so the next iteration rebuilds the lists.
        timers = by_pointer["timer"]
        for pointer in ws.get_ready_entities("timer"):
            timer = timers[pointer]
            try:
                with timer.handle:
                    if not timer.handle.is_timer_ready():   # rcl reports cancelled timers ready
                        continue
                    timer.handle.call_timer()
            except InvalidHandle:
                continue
            timer.callback()
        subs = by_pointer["subscription"]
        for pointer in ws.get_ready_entities("subscription"):
            sub = subs[pointer]
            try:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
            except InvalidHandle:
                continue
            if taken is not None:
                if sub._callback_type is Subscription.CallbackType.MessageOnly:
                    sub.callback(taken[0])
                else:
                    sub.callback(*taken)
        for gc in self._node_guards:
            if gc.handle.pointer in ready_guards and gc.callback is not None:
                gc.callback()
        clients = by_pointer["client"]
        for pointer in ws.get_ready_entities("client"):
            client = clients[pointer]
            try:
                with client.handle:
                    header, response = client.handle.take_response(client.srv_type.Response)
            except InvalidHandle:
                continue
            if header is not None:
                try:
                    future = client.get_pending_request(header.request_id.sequence_number)
                except KeyError:
                    continue                      # the request was cancelled
                future._set_executor(self)
                future.set_result(response)
        services = by_pointer["service"]
        for pointer in ws.get_ready_entities("service"):
            srv = services[pointer]
            try:
                with srv.handle:
                    request, header = srv.handle.service_take_request(srv.srv_type.Request)
            except InvalidHandle:
                continue
            if header is not None:
                srv.send_response(srv.callback(request, srv.srv_type.Response()), header)
        for waitable in ready_waitables:
            coroutine = waitable.execute(waitable.take_data())
            try:
                coroutine.send(None)
            except StopIteration:
                pass
            else:
                coroutine.close()


def make_executor(context):
    """The executor of a node process: :class:`LeanExecutor`; ``DEADZONE_ES_EXECUTOR=single``
    selects rclpy's SingleThreadedExecutor and ``events`` rclpy's EventsExecutor (see
    ``deadzone-es bench graph``)."""
    kind = os.environ.get("DEADZONE_ES_EXECUTOR", "lean")
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    return LeanExecutor(context=context)


def run_node(node_factory: Callable[[], Node], args=None, name: str = "node") -> int:
    """``main`` of a node process.

    Exit status: 0 on SIGINT/SIGTERM (no traceback), 2 with one line on stderr for a bad
    parameter or a failed match, or the status of a :class:`NodeExit` raised by the node.
    """
    status = 0
    node = None
    # A stuck node can be asked for its stacks (the orchestrator does before it SIGKILLs one).
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    signal.signal(signal.SIGINT, signal.default_int_handler)     # rclpy.init chains its own handlers
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    rclpy.init(args=args)
    try:
        node = node_factory()
        name = node.get_name()
        node.start()
        executor = make_executor(node.context)
        executor.add_node(node)
        executor.spin()
    except (ConfigError, TimeoutError, ValueError) as exc:
        print(f"{name}: error: {exc}", file=sys.stderr, flush=True)
        status = 2
    except NodeExit as exc:
        status = exc.status
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 0
    except Exception as exc:  # noqa: BLE001
        if node is None:      # e.g. the LQG design failed for these parameters
            print(f"{name}: error: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
            status = 2
        elif rclpy.ok(context=node.context):
            raise
        else:
            status = 0        # a publish racing the signal-triggered shutdown: still a clean stop
    finally:
        if node is not None:
            try:
                node.finish()
            except Exception as exc:  # noqa: BLE001 - never turn a clean stop into a traceback
                print(f"{name}: error while stopping: {exc}", file=sys.stderr, flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def main_for(node_class, args=None) -> None:
    """Console-script entry: run the node and exit with its status."""
    sys.exit(run_node(node_class, args, node_class.NODE_NAME))
