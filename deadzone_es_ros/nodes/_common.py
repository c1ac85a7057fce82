"""Helpers shared by the three graph nodes: parameters, QoS, matching, NaN guard, ``main``.

The nodes stay thin: every algorithm is in the ROS-free core; this module only turns the
parameter table of :mod:`deadzone_es_ros.config` into declared ROS parameters, checks them
with the same :func:`~deadzone_es_ros.config.check_value` the offline tools use, and wraps
the process life cycle (clean exit 0 on SIGINT/SIGTERM, one line and a non-zero status on a
bad parameter).
"""

from __future__ import annotations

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
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..config import SPECS, ConfigError, ParameterSpec, check_value, specs_for

#: QoS of every data topic of the graph (README topic table).
DATA_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      depth=100, durability=DurabilityPolicy.VOLATILE)
#: /clock: the profile rclpy's TimeSource subscribes with (best effort, depth 1).
CLOCK_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST,
                       depth=1, durability=DurabilityPolicy.VOLATILE)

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


def make_executor(context):
    """The executor of a node process: SingleThreadedExecutor, or rclpy's EventsExecutor
    when ``DEADZONE_ES_EXECUTOR=events`` (see ``deadzone-es bench graph`` for which is faster)."""
    if os.environ.get("DEADZONE_ES_EXECUTOR", "single") == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def run_node(node_factory: Callable[[], Node], args=None, name: str = "node") -> int:
    """``main`` of a node process.

    Exit status: 0 on SIGINT/SIGTERM (no traceback), 2 with one line on stderr for a bad
    parameter or a failed match, or the status of a :class:`NodeExit` raised by the node.
    """
    status = 0
    node = None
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
