"""``deadzone-es summarize BAG``: the run summary (same keys and maths as ``simulate``) from a bag.

Sample time, cost window and ES start come from the bag's ``deadzone_es_ros.run`` metadata;
θ, δ̂ and J are the n-th messages of /theta, /delta_hat and /cost (step n). A truncated bag
is summarised over its readable prefix, reported in ``stopped_reason``, and exits 1. A bag
whose run record was read from nodes that disagree on a parameter has ``parameter_conflicts``
(``{name: {node: value}}``) in its summary, and a warning line says so.
"""

from __future__ import annotations

import json
import sys

from ...core.summary import run_summary
from ._common import add_namespace_argument, check_output, load_run, write_json

HELP = "compute the run summary from a bag alone"


def add_arguments(parser) -> None:
    parser.add_argument("bag", metavar="BAG", help="bag directory (or its .mcap file)")
    add_namespace_argument(parser, "default: the one the bag's run metadata records, else /")
    parser.add_argument("--json", metavar="FILE", help="write the JSON summary here")


def main(args) -> int:
    check_output(args.json, "--json", inputs=(args.bag,))    # before the bag is read: one line, exit 2
    run = load_run(args.bag, "summarize", namespace=args.namespace)
    summary = run_summary(run.signals, run.config, run.wall_time_s,
                          str(run.truncation) if run.truncation else None)
    conflicts = (run.run_metadata or {}).get("parameter_conflicts")
    if conflicts:        # the graph's nodes ran with different values: the summary says which
        summary["parameter_conflicts"] = conflicts
    print(json.dumps(summary, indent=2, sort_keys=True), flush=True)     # the result first: then the file
    write_json(args.json, summary)
    if run.truncation:
        print(f"deadzone-es summarize: warning: bag '{args.bag}' is {run.truncation}; "
              f"summarised the readable {run.steps} steps", file=sys.stderr)
        return 1
    return 0
