"""``deadzone-es``: small composable verbs over the core (argument glue only).

Each verb lives in ``deadzone_es_ros.verbs.<name>`` and provides ``add_arguments(parser)``
and ``main(args) -> int``. Verb modules import only argument glue at module level; the heavy
imports (python-control, rclpy, matplotlib) happen inside ``main``, so building the parser is
cheap and ``simulate`` never imports rclpy.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .config import ConfigError

VERBS = {
    "simulate": "run the closed loop offline (no ROS) and write series, PNG and JSON summary",
    "run": "run the three-node ROS 2 graph (lockstep or real time) and summarise it",
    "reproduce": "measure every chapter-4 number of the README's reproduction table (offline)",
    "bench": "benchmarks: 'offline' simulator throughput, 'graph' node-graph timing",
    "replay": "republish a recorded bag with its original timing",
    "monitor": "list / hz / echo / dashboard for a running graph (no ros2 CLI needed)",
    "plot": "draw Fig 4.5-style panels from a bag",
    "summarize": "compute the run summary from a bag alone",
}


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="deadzone-es", description="Dead-zone compensation by discrete-time extremum seeking.")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    sub.required = True
    for name, help_text in VERBS.items():
        verb = sub.add_parser(name, help=help_text, description=help_text)
        module = importlib.import_module(f"deadzone_es_ros.verbs.{name}")
        module.add_arguments(verb)
        verb.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._module.main(args) or 0)
    except (ConfigError, CliError) as exc:
        print(f"deadzone-es {args.verb}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"deadzone-es {args.verb}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    # Run through the package module so verbs raise the same CliError class that main catches.
    from deadzone_es_ros.cli import main as package_main

    sys.exit(package_main())
