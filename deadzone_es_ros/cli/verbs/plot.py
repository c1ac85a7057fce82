"""``deadzone-es plot BAG``: Fig 4.5 / 4.7-style panels (δ̂, θ, J, ξ) from a recorded run.

A truncated bag: the readable prefix is plotted, one line says so, and the exit status is 1.
"""

from __future__ import annotations

import os
import sys

from ...io.plotting import extra_panels, plot_run
from ..errors import CliError
from ._common import add_namespace_argument, check_output, load_run
from ._plot_output import check_plot_output

HELP = "draw Fig 4.5-style panels from a bag"


def add_arguments(parser) -> None:
    parser.add_argument("bag", metavar="BAG", help="bag directory (or its .mcap file)")
    add_namespace_argument(parser, "default: the one the bag's run metadata records, else /")
    parser.add_argument("--out", metavar="PNG", help="output image (default: <bag>.png next to the bag)")


def main(args) -> int:
    check_plot_output(args.out, "--out", inputs=(args.bag,))    # before the bag is read: one line, exit 2
    run = load_run(args.bag, "plot", namespace=args.namespace)
    out = args.out or os.path.normpath(str(run.bag)).removesuffix(".mcap") + ".png"
    check_output(out, "--out", inputs=(args.bag, str(run.bag)))
    es_start = run.es_start_step * run.sample_time if run.es_start_step >= 0 else None
    title = f"{run.model} model, {run.mode or '?'} run, true δ = {run.true_dead_zone:g}"
    if run.truncation:
        title += " (truncated)"
    try:
        plot_run(run.time, run["delta_hat"], run["theta"], run["cost"], run["gradient"], out, title=title,
                 true_dead_zone=run.true_dead_zone, es_start_s=es_start, extra=extra_panels(run.signals))
    except OSError as exc:
        raise CliError(f"cannot write '{out}': {exc.strerror or exc}") from None
    print(out)
    if run.truncation:
        print(f"deadzone-es plot: error: bag '{args.bag}' is {run.truncation}; "
              f"plotted only the readable {run.steps} steps ({run.steps * run.sample_time:g} s) to {out}",
              file=sys.stderr)
        return 1
    return 0
