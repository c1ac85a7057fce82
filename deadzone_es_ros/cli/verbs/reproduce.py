"""``deadzone-es reproduce``: measure every chapter-4 number of the README table."""

from __future__ import annotations

HELP = "measure every chapter-4 number of the README's reproduction table (offline)"


def add_arguments(parser) -> None:
    parser.add_argument("--config", metavar="FILE", help="physical model file (default: the package's)")
    parser.add_argument("--clmoesp", metavar="FILE", help="CL-MOESP overlay (default: the package's)")


def main(args) -> int:
    from ...core.reproduction import as_markdown, measure_all
    from ...io.parameter_files import default_config_path, load_parameter_files

    physical = args.config or default_config_path("physical.yaml")
    clmoesp = args.clmoesp or default_config_path("clmoesp.yaml")
    print(as_markdown(measure_all(load_parameter_files([physical]), load_parameter_files([physical, clmoesp]))))
    return 0
