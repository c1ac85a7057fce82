"""``deadzone-es reproduce``: measure every chapter-4 number of the README table."""

from __future__ import annotations

import os


def add_arguments(parser) -> None:
    parser.add_argument("--config", metavar="FILE", help="physical model file (default: the package's)")
    parser.add_argument("--clmoesp", metavar="FILE", help="CL-MOESP overlay (default: the package's)")


def main(args) -> int:
    from ..config import default_config_path
    from ..reproduction import as_markdown, measure_all

    physical = args.config or default_config_path("physical.yaml")
    clmoesp = args.clmoesp or default_config_path("clmoesp.yaml")
    print(as_markdown(measure_all(os.path.abspath(physical), os.path.abspath(clmoesp))))
    return 0
