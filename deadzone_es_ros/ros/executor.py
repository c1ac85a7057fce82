"""The executor of every node process, and the one module that uses rclpy's private API.

:class:`LeanExecutor` relies on rclpy internals (the wait-set and entity APIs of rclpy 7.1,
ROS 2 Jazzy). :func:`make_executor` uses it only on that rclpy and falls back to rclpy's own
``SingleThreadedExecutor`` on any other (saying so once on stderr); ``DEADZONE_ES_EXECUTOR``
= ``single`` | ``events`` | ``lean`` overrides the choice (``deadzone-es bench graph``
compares them).

Every other use of rclpy internals in the package goes through this module, behind the same
version guard (:data:`SUPPORTED_RCLPY`, :func:`private_api_supported`), each with a fallback on
another rclpy: :func:`take_queued` (taking a subscription's queued messages in the calling
thread: the real-time plant's /u, the controller's backlog; elsewhere the executor delivers
them and there is no catch-up), :func:`parameter_overrides` (the ``-p`` / parameter-file
values a node was given: unknown names, renamed parameters), :data:`RCLError` (what rcl raises
for bad ROS arguments). :func:`private_api_problems` lists what a new rclpy changed;
``tests/test_private_api.py`` fails on it loudly.
"""

from __future__ import annotations

import os
import sys
import time

from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.utilities import timeout_sec_to_nsec

#: Seconds between two polls of the QoS event handlers (incompatible QoS or type, liveliness…):
#: they are status changes, not data, and adding each one to the wait set on every wake-up cost
#: a tenth of a lockstep step (py-spy, README "Performance").
EVENT_POLL_S = 0.1

#: rclpy releases whose internals LeanExecutor was written and tested against.
SUPPORTED_RCLPY = ("7.1.",)


def rclpy_version() -> str:
    try:
        from importlib.metadata import version

        return version("ros-jazzy-rclpy")
    except Exception:  # noqa: BLE001 - a colcon/apt install: ask the ament index
        try:
            import xml.etree.ElementTree as ET

            from ament_index_python.packages import get_package_share_directory

            root = ET.parse(os.path.join(get_package_share_directory("rclpy"), "package.xml")).getroot()
            return root.findtext("version") or "unknown"
        except Exception:  # noqa: BLE001
            return "unknown"


def lean_supported() -> bool:
    return rclpy_version().startswith(SUPPORTED_RCLPY)


_SUPPORTED: bool | None = None


def private_api_supported() -> bool:
    """This rclpy is one whose internals this module was written against (cached)."""
    global _SUPPORTED
    if _SUPPORTED is None:
        _SUPPORTED = lean_supported()
    return _SUPPORTED


try:                     # rcl's error for bad ROS arguments (a RuntimeError); rclpy 7.1 has it here
    from rclpy._rclpy_pybind11 import RCLError
except ImportError:      # another rclpy: every RuntimeError
    RCLError = RuntimeError


def parameter_overrides(node) -> dict:
    """The parameter values ``node`` was given (``-p``, parameter files), name -> Parameter, the
    node's own dict (a caller may add a renamed parameter's value under its new name); {} where
    this rclpy keeps them elsewhere (then unknown names are not reported)."""
    overrides = getattr(node, "_parameter_overrides", None)
    return overrides if isinstance(overrides, dict) else {}


def can_take() -> bool:
    """Whether :func:`take_queued` works on this rclpy (otherwise it takes nothing: the
    executor delivers every message)."""
    return private_api_supported()


def private_api_problems() -> list[str]:
    """What of rclpy's private API this module uses is missing or changed (empty: all there)."""
    problems = []
    version = rclpy_version()
    if not version.startswith(SUPPORTED_RCLPY):
        problems.append(f"rclpy {version} is not one of {SUPPORTED_RCLPY}")
    try:
        from rclpy._rclpy_pybind11 import RCLError as error
        if not issubclass(error, RuntimeError):
            problems.append("rclpy._rclpy_pybind11.RCLError is no RuntimeError")
    except ImportError as exc:
        problems.append(f"rclpy._rclpy_pybind11.RCLError: {exc}")
    import inspect

    from rclpy.node import Node

    source = inspect.getsource(Subscription)
    for name in ("_callback_type", "raw", "msg_type", "handle"):
        if f"self.{name}" not in source and not hasattr(Subscription, name):
            problems.append(f"rclpy.subscription.Subscription has no {name}")
    if not hasattr(Subscription, "CallbackType"):
        problems.append("rclpy.subscription.Subscription has no CallbackType")
    if not hasattr(_rclpy, "Subscription") or not hasattr(_rclpy.Subscription, "take_message"):
        problems.append("rclpy's C extension has no Subscription.take_message")
    if not hasattr(_rclpy, "WaitSet"):
        problems.append("rclpy's C extension has no WaitSet")
    if "self._parameter_overrides" not in inspect.getsource(Node.__init__):
        problems.append("rclpy.node.Node no longer sets _parameter_overrides")
    return problems


def take_queued(sub, drain: bool = True) -> int:
    """Take the queued messages of subscription ``sub`` (one, or all with ``drain``) and run its
    callback on each, oldest first, in the calling thread. Returns how many. The executor's way
    of handling a ready subscription, and the real-time plant's way of reading /u at a tick.
    On an rclpy this module does not know: 0 (:func:`can_take`; the executor delivers them)."""
    if not private_api_supported():
        return 0
    handled = 0
    while True:
        try:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
        except InvalidHandle:
            break
        if taken is None:
            break
        if sub._callback_type is Subscription.CallbackType.MessageOnly:
            sub.callback(taken[0])
        else:
            sub.callback(*taken)
        handled += 1
        if not drain:
            break
    return handled


class LeanExecutor(SingleThreadedExecutor):
    """SingleThreadedExecutor that keeps one wait set and rebuilds it only when entities change.

    rclpy's ``spin_once`` gathers every entity through callback-group checks, enters each
    handle, allocates a new ``WaitSet`` and makes a Task per ready entity — and re-triggers its
    own guard condition after every callback, so each message costs two or three waits. Here
    the entity lists (and their handle pointers) are rebuilt only when the executor is woken
    (``Node`` creating/destroying a subscription, timer or service, ``add_node``); each
    iteration re-adds the cached handles to the same wait set, waits once and runs every ready
    timer, subscription, service, client, guard condition and event handler in rclpy's order
    (QoS event handlers are polled every :data:`EVENT_POLL_S` only).
    Callbacks run inline (plain functions, as in every node of this package), one thread;
    entities are destroyed by the spinning thread or after ``spin`` returned (the wait does
    not hold their handles, only the executor's guard conditions and the context).
    Shutdown behaves as in rclpy: a signal (context shut down) raises ExternalShutdownException
    from ``spin``; ``shutdown()`` makes ``spin`` return.
    """

    def __init__(self, *, context=None, drain: bool = False):
        super().__init__(context=context)
        self._stale = True
        self._wait_set = None
        self._next_events = 0.0
        #: take every queued message of a ready subscription per wake-up, not one: a reader that
        #: falls behind (the recorder on a busy host) then pays one wait per burst, not per message
        self.drain = drain
        #: topic -> wake-ups at which the periodic poll found messages the wait had not signalled
        self.unsignalled: dict[str, int] = {}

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
            # a subscription its node takes itself (the real-time plant's /u) is not waited on
            subs += [s for s in node.subscriptions if not getattr(s, "taken_by_owner", False)]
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
        # Never an unbounded wait: every EVENT_POLL_S at the latest spin_once polls the event
        # handlers and, after a wait that found nothing, takes what the middleware holds unsignalled.
        while self._context.ok() and not self._is_shutdown:
            self.spin_once(timeout_sec=EVENT_POLL_S)

    def _unsignalled(self, sub) -> None:
        """Count a message found by the poll, not by the wait; say so once per topic."""
        topic = sub.topic_name
        self.unsignalled[topic] = self.unsignalled.get(topic, 0) + 1
        if self.unsignalled[topic] == 1:
            print(f"executor: a message on {topic} was waiting unsignalled by the middleware; taken by "
                  f"the {EVENT_POLL_S:g} s poll (counted, said once per topic)", file=sys.stderr, flush=True)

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
            now = time.monotonic()
            poll_events = now >= self._next_events
            if poll_events:
                self._next_events = now + EVENT_POLL_S
                for waitable in self._waitables:
                    waitable.add_to_wait_set(ws)
            elif self._waitables:               # wake up for the next event poll at the latest
                left = self._next_events - now
                timeout_sec = left if timeout_sec is None or timeout_sec < 0 else min(timeout_sec, left)
            ws.wait(timeout_sec_to_nsec(timeout_sec))
        if self._is_shutdown:
            return
        if not self._context.ok():
            raise ExternalShutdownException()
        ready_waitables = [w for w in self._waitables if w.is_ready(ws)] if poll_events else []
        ready_guards = ws.get_ready_entities("guard_condition")
        by_pointer = self._by_pointer
        # A callback may destroy an entity that is ready too (InvalidHandle): skip it; the
        # destruction woke this executor, so the next iteration rebuilds the lists.
        timers = by_pointer["timer"]
        ready_timers = ws.get_ready_entities("timer")
        for pointer in ready_timers:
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
        drain = self.drain
        ready_subs = ws.get_ready_entities("subscription")
        for pointer in ready_subs:
            take_queued(subs[pointer], drain)
        if poll_events and not ready_subs and not ready_timers and not ready_guards:
            # The wait timed out with nothing ready: a message the middleware holds without
            # having signalled it is taken here, within EVENT_POLL_S. Seen (counted by this poll)
            # on the real-time plant's /u after a SIGSTOP/SIGCONT; what tipped the robot over
            # there was a reliable reader's in-order hold-up (qos.command_reader_qos).
            for sub in subs.values():
                if take_queued(sub, True):
                    self._unsignalled(sub)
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


def make_executor(context, drain: bool = False):
    """The executor of a node process (see the module docstring); ``drain``: see
    :attr:`LeanExecutor.drain` (rclpy's executors take one message per wake-up)."""
    kind = os.environ.get("DEADZONE_ES_EXECUTOR", "")
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    if kind != "lean" and not lean_supported():
        print(f"deadzone_es_ros: rclpy {rclpy_version()} is not one LeanExecutor was tested with "
              f"({', '.join(v + 'x' for v in SUPPORTED_RCLPY)}): using rclpy's SingleThreadedExecutor",
              file=sys.stderr, flush=True)
        return SingleThreadedExecutor(context=context)
    return LeanExecutor(context=context, drain=drain)
