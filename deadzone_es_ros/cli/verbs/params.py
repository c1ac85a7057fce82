"""``deadzone-es params``: every parameter with its default and description, as a parameter file;
with ``--config``/``--set``/flags, the values ``simulate`` and ``run`` resolve from them (one merged
file for ``ros2 run … --params-file``: docs/parameters.md)."""

from __future__ import annotations

HELP = "print every parameter (defaults, or the values of --config/--set/flags merged) as one ROS 2 parameter file"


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
    from ._common import add_override_arguments

    # the same files, --set and flags as run and simulate: the file printed is what their nodes get
    add_override_arguments(parser, what="merge")
    parser.add_argument("--node", default="/**", metavar="NAME", type=node_pattern,
                        help="node name the file's block applies to (default: /** = every node)")


def main(args) -> int:
    from ...core.config import build_config
    from ...io.parameter_files import parameter_file_text
    from ._common import raw_parameters

    # every parameter resolved as simulate and run resolve it (files in order, --set, flags): one
    # file a plain `ros2 run … --params-file` gets the same precedence from
    print(parameter_file_text(build_config(raw_parameters(args)).parameters, args.node), end="")
    return 0
