"""Argument glue shared by the verbs that run an experiment (``simulate``, ``run``)."""

from __future__ import annotations

import argparse
import json
import os
import sys

from ...core.config import ExperimentConfig
from ...core.models import MODELS
from ...io.parameter_files import load_config, load_parameter_files

#: command-line flag -> parameter name (flags override the configuration files).
OVERRIDE_FLAGS = {
    "model": "plant.model",
    "t_end": "simulation.t_end",
    "es_start": "extremum_seeker.start_time",
    "delta_hat0": "extremum_seeker.delta_hat_initial",
    "K": "extremum_seeker.gain",
}


def add_override_arguments(parser: argparse.ArgumentParser, what: str = "overlay") -> None:
    """``--config`` (repeated), the override flags of :data:`OVERRIDE_FLAGS` and ``--set``; the
    precedence (:func:`raw_parameters`): the files in order, later ones winning, then ``--set``,
    then the flags. ``run``, ``simulate`` and ``params`` resolve the same map."""
    parser.add_argument("--config", action="append", default=[], metavar="FILE",
                        help=f"ROS 2 parameter file; repeat to {what} (later files win); without one, "
                             "every parameter has its default (deadzone-es params)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME:=VALUE", type=set_argument,
                        dest="set_parameters",
                        help="set one parameter (YAML value, as ros2's -p: --set simulation.t_end:=400.0); "
                             "repeat for more; beats every --config, the flags below beat it")
    parser.add_argument("--model", choices=tuple(MODELS), help="override 'plant.model'")
    parser.add_argument("--t-end", type=float, metavar="S", help="run length [s]")
    parser.add_argument("--es-start", type=float, metavar="S",
                        help="ES on at this time [s]; -1 keeps delta_hat fixed at --delta-hat0")
    parser.add_argument("--delta-hat0", type=float, metavar="X", help="initial delta_hat")
    parser.add_argument("--K", type=float, metavar="X", help="integrator gain K")


def add_experiment_arguments(parser: argparse.ArgumentParser) -> None:
    add_override_arguments(parser)
    parser.add_argument("--json", metavar="FILE", help="write the JSON summary here")


def set_argument(text: str) -> tuple[str, object]:
    """``--set``'s type: ``NAME:=VALUE`` (ros2's ``-p`` syntax; ``NAME=VALUE`` also) with VALUE
    read as YAML, as rcl reads ``-p`` (``400.0`` a double, ``3`` an integer, ``secant`` a string)."""
    import yaml

    name, sep, value = text.partition(":=")
    if not sep:
        name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"'{text}' is not NAME:=VALUE (e.g. simulation.t_end:=400.0)")
    try:
        parsed = yaml.safe_load(value) if value.strip() else ""
    except yaml.YAMLError:
        raise argparse.ArgumentTypeError(f"'{text}': the value is not valid YAML") from None
    if parsed is None:
        raise argparse.ArgumentTypeError(f"'{text}': the value is null; give one (e.g. {name}:=1.0)")
    return name, parsed


def overrides_from_args(args: argparse.Namespace) -> dict:
    """Parameter overrides ({dotted name: value}) given on the command line: ``--set`` in order,
    then the flags (``--t-end`` beats ``--set simulation.t_end:=…``)."""
    from ...core.parameters import canonical_names

    overrides = canonical_names(dict(getattr(args, "set_parameters", None) or []))
    overrides.update({param: getattr(args, flag) for flag, param in OVERRIDE_FLAGS.items()
                      if getattr(args, flag, None) is not None})
    return overrides


def experiment_from_args(args: argparse.Namespace) -> ExperimentConfig:
    return load_config(args.config, **overrides_from_args(args))


def raw_parameters(args: argparse.Namespace) -> dict:
    """The files merged in order (later ones win), then the command line's overrides."""
    params = load_parameter_files(args.config)
    params.update(overrides_from_args(args))
    return params


RECORDING_SUFFIXES = (".mcap", ".db3", ".zstd")   # a rosbag2 directory's storage files


def _part_of_recording(bag_dir: str, path: str) -> bool:
    """Whether ``path`` (resolved) is one of the recording's own files in ``bag_dir``: its
    metadata.yaml or a storage file, or a directory of it. What a verb wrote there before (an
    identified model, a plot, a summary) is not, and may be written again."""
    if os.path.commonpath([bag_dir, path]) != bag_dir or path == bag_dir:
        return False
    if os.path.isdir(path):
        return True
    name = os.path.basename(path)
    return name == "metadata.yaml" or name.endswith(RECORDING_SUFFIXES)


def check_output(path: str | None, what: str, directory: bool = False, inputs: tuple = ()) -> None:
    """Before a run: fail with one line unless ``path`` (a file, or a ``directory``) can be
    created and written, so that no result is lost after the run; never over one of ``inputs``
    (a bag's file, or a file of a bag directory: the recording would be destroyed)."""
    if not path:
        return
    from ..errors import CliError

    out = os.path.realpath(path)
    for given in inputs:
        source = os.path.realpath(given)
        if out == source or (os.path.isdir(source) and _part_of_recording(source, out)):
            raise CliError(f"{what} '{path}' would overwrite the input '{given}'; give another path")

    if not directory and os.path.isdir(path):
        raise CliError(f"{what} '{path}' is a directory; give a file name")
    if not directory:
        from ...io.atomic_file import output_target

        written, in_place = output_target(path)      # through a symlink; a device or fifo: in place
        if in_place:
            if not os.access(written, os.W_OK):
                raise CliError(f"{what} '{path}' is not writable")
            return
        target = os.path.dirname(written)
    else:
        target = os.path.abspath(path)
    try:
        os.makedirs(target, exist_ok=True)
    except OSError as exc:
        raise CliError(f"{what} '{path}': cannot create directory '{target}': {exc.strerror or exc}") from None
    if not os.access(target, os.W_OK | os.X_OK):
        raise CliError(f"{what} '{path}': directory '{target}' is not writable")


def check_number(value, flag: str, minimum: float | None = None, exclusive: bool = False,
                 integer: bool = False, maximum: float | None = None):
    """One line (CliError) unless ``value`` (None: not given) is a finite number >= ``minimum``
    (> with ``exclusive``) and <= ``maximum``."""
    import math

    if value is None:
        return value
    from ..errors import CliError

    relation = ">" if exclusive else ">="
    bound = "" if minimum is None else f" {relation} {minimum:g}"
    if maximum is not None:
        bound += f"{' and' if bound else ''} <= {maximum:g}"
    if (not math.isfinite(value) or (minimum is not None and (value < minimum or (exclusive and value == minimum)))
            or (maximum is not None and value > maximum)):
        raise CliError(f"{flag} must be a finite {'integer' if integer else 'number'}{bound}, got {value:g}")
    return value


def name_list(text: str, flag: str, choices) -> list[str]:
    """A comma-separated list of names out of ``choices``, at least one: else one line (CliError)."""
    from ..errors import CliError

    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise CliError(f"{flag} '{text}': give at least one of {', '.join(choices)}")
    unknown = [n for n in names if n not in choices]
    if unknown:
        raise CliError(f"{flag}: '{unknown[0]}' is not one of {', '.join(choices)}")
    return names


def number_list(text: str, flag: str, parameter: str | None = None) -> list[float]:
    """A comma-separated list of finite numbers, at least one, each in the range of the parameter
    table's ``parameter`` when given: else one line (CliError)."""
    import math

    from ...core.errors import ConfigError
    from ...core.parameters import SPECS, check_value
    from ..errors import CliError

    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CliError(f"{flag} '{text}': give comma-separated numbers") from None
    if not values:
        raise CliError(f"{flag} '{text}': give at least one number")
    for value in values:
        if not math.isfinite(value):
            raise CliError(f"{flag}: {value:g} is not a finite number")
        if parameter is not None:
            try:
                check_value(SPECS[parameter], value)
            except ConfigError as exc:
                raise CliError(f"{flag} {value:g}: {exc}") from None
    return values


def write_json(path: str | None, payload: dict) -> None:
    """``payload`` as JSON in ``path`` (None: nothing), complete or not at all; a failure is one line."""
    if not path:
        return
    from ..errors import OutputError

    from ...io.atomic_file import replaced_atomically

    try:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with replaced_atomically(path) as tmp, open(tmp, "w", encoding="utf-8") as handle:
            json.dump(payload, handle, indent=2, sort_keys=True)
            handle.write("\n")
    except OSError as exc:
        raise OutputError(f"cannot write '{path}': {exc.strerror or exc}") from None


def namespace_argument(value: str) -> str:
    """``--namespace``'s type: a valid ROS namespace, or one line (argparse) naming the bad token."""
    from ...core.topology import normalize_namespace

    try:
        normalize_namespace(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return value


def add_namespace_argument(parser, default_help: str) -> None:
    """``--namespace NS``: the graph's ROS namespace (topic names resolve through core.topology)."""
    parser.add_argument("--namespace", metavar="NS", default=None, type=namespace_argument,
                        help="ROS namespace of the graph (/robot1: /robot1/theta …; /clock stays global); "
                             + default_help)


def table_topic(name: str, namespace: str = "/"):
    """The topology table's row for ``name`` as it appears in ``namespace`` (``/robot1/theta``
    in /robot1, ``/theta`` in the root, ``/clock`` anywhere); None for another topic."""
    from ...core.topology import TOPICS, resolve

    for topic in TOPICS:
        if resolve(topic.name, namespace) == name:
            return topic
    return None


def resolve_user_topic(name: str, namespace: str = "/") -> str:
    """A topic name typed by the user, in ``namespace``: relative names (``theta``) and the
    table's root names (``/theta``) resolve into it (core.topology.resolve), other absolute
    names (``/robot2/theta``, ``/rosout``) stay as given."""
    from ...core.topology import BY_NAME, resolve

    if name in BY_NAME or not name.startswith("/"):
        return resolve(name, namespace)
    return name


def load_run(bag: str, verb: str, namespace: str | None = None):
    """The recorded run of ``bag`` (:func:`~deadzone_es_ros.io.recorded_run.load_recorded_run`,
    its topics in ``namespace``, default the one the bag records);
    a bag that cannot be read is one line (CliError), what the reader worked around a warning."""
    import sys

    from ...io.bag import BagError
    from ...io.recorded_run import load_recorded_run
    from ..errors import CliError

    try:
        run = load_recorded_run(bag, namespace=namespace)
    except BagError as exc:
        raise CliError(str(exc)) from None
    if run.warning:
        print(f"deadzone-es {verb}: warning: {run.warning}", file=sys.stderr)
    conflicts = (run.run_metadata or {}).get("parameter_conflicts")
    if conflicts:           # a graph whose nodes ran with different values (read from the nodes)
        from ...io.bag import describe_conflicts

        print(f"deadzone-es {verb}: warning: the graph's nodes disagree on {describe_conflicts(conflicts)}; "
              "the run record (and this result) takes the first node's value (plant, controller, "
              "extremum_seeker)", file=sys.stderr)
    return run


def init_and_create_node(node_name: str, **node_options):
    """``import rclpy``, ``rclpy.init()`` and the verb's node, with a signal that lands in between
    deferred to the end (:func:`deadzone_es_ros.cli.signals_deferred`): the verb then ends as
    that signal ends it, not in rcl's "rcl_shutdown() was called" or a failed import."""
    from .. import signals_deferred

    node = None
    try:
        with signals_deferred():
            import rclpy

            rclpy.init()
            node = rclpy.create_node(node_name, **node_options)
    except BaseException:
        if node is not None:
            node.destroy_node()
        if "rclpy" in sys.modules:                   # not when importing it was what failed
            sys.modules["rclpy"].try_shutdown()
        raise
    return rclpy, node
