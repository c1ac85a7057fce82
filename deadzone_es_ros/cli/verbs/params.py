"""``deadzone-es params``: every parameter with its default and description, as a parameter file."""

from __future__ import annotations

HELP = "print every parameter (defaults or a configuration's values) as a ROS 2 parameter file"


def node_pattern(value: str) -> str:
    """``--node``'s type: a node name a parameter file's block can carry (``/**``, ``plant``,
    ``/robot1/controller``, ``/**/plant``); anything else is one line (argparse)."""
    import argparse

    from ...core.topology import is_name_token

    tokens = [token for token in value.split("/") if token]
    if not tokens or not all(token in ("*", "**") or is_name_token(token) for token in tokens):
        raise argparse.ArgumentTypeError(f"'{value}' is not a node name or pattern (e.g. /**, plant, /**/plant)")
    return value


def add_arguments(parser) -> None:
    parser.add_argument("--config", action="append", default=[], metavar="FILE",
                        help="show the values of these parameter files (later files win) instead of the defaults")
    parser.add_argument("--node", default="/**", metavar="NAME", type=node_pattern,
                        help="node name the file's block applies to (default: /** = every node)")


def main(args) -> int:
    from ...core.config import build_config
    from ...io.parameter_files import load_parameter_files, parameter_file_text

    values = build_config(load_parameter_files(args.config)).parameters if args.config else None
    print(parameter_file_text(values, args.node), end="")
    return 0
