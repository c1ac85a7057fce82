"""``deadzone-es``: small composable verbs over the core (argument glue only).

Each verb is a module of :mod:`deadzone_es_ros.cli.verbs` with a one-line ``HELP``,
``add_arguments(parser)`` and ``main(args) -> int``; :data:`VERBS` lists them. Verb modules
import only argument glue at module level; the heavy imports (python-control, rclpy,
matplotlib) happen inside ``main``, so building the parser is cheap and ``simulate`` never
imports rclpy. Errors a verb raises as :class:`CliError` or ``ConfigError`` become one line
on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys

from .errors import CliError, ConfigError
from .verbs import (bench, check_driver, identify, monitor, params, plot, replay, reproduce, run,  # noqa: F401
                    simulate, study, summarize)

#: verb name -> module, in the order ``deadzone-es --help`` lists them.
#: A module's ``_`` is a ``-`` in the verb's name (check_driver: ``check-driver``).
VERBS = {module.__name__.rsplit(".", 1)[1].replace("_", "-"): module
         for module in (simulate, run, params, reproduce, bench, study, replay, monitor, plot, summarize,
                        identify, check_driver)}


class OneLineParser(argparse.ArgumentParser):
    """An argument error is one line and exit status 2, as every other bad input (``--help``
    still shows the usage)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="deadzone-es", description="Dead-zone compensation by discrete-time extremum seeking.")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    sub.required = True
    for name, module in VERBS.items():
        verb = sub.add_parser(name, help=module.HELP, description=module.HELP)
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
    except BrokenPipeError:
        # the reader of stdout went away (deadzone-es … | head): end quietly, as a Unix tool does
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


__all__ = ["CliError", "VERBS", "build_parser", "main"]
