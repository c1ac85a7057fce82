"""``deadzone-es summarize BAG``: the run summary (same keys and maths as ``simulate``) from a bag.

Sample time, cost window and ES start come from the bag's ``deadzone_es_ros.run`` metadata;
θ, δ̂ and J are the n-th messages of /theta, /delta_hat and /cost (step n). A truncated bag
is summarised over its readable prefix, reported in ``stopped_reason``, and exits 1.
"""


from __future__ import annotations

HELP = "compute the run summary from a bag alone"

import json
import sys

from ...io.bag import BagError
from ...io.recorded_run import load_recorded_run
from ..errors import CliError
from ...core.summary import run_summary
from ._common import write_json


def add_arguments(parser) -> None:
    parser.add_argument("bag", metavar="BAG", help="bag directory (or its .mcap file)")
    parser.add_argument("--json", metavar="FILE", help="write the JSON summary here")


def main(args) -> int:
    try:
        run = load_recorded_run(args.bag)
    except BagError as exc:
        raise CliError(str(exc)) from None
    if run.warning:
        print(f"deadzone-es summarize: warning: {run.warning}", file=sys.stderr)
    summary = run_summary(run.signals, run.config, run.wall_time_s,
                          str(run.truncation) if run.truncation else None)
    write_json(args.json, summary)
    print(json.dumps(summary, indent=2, sort_keys=True))
    if run.truncation:
        print(f"deadzone-es summarize: warning: bag '{args.bag}' is {run.truncation}; "
              f"summarised the readable {run.steps} steps", file=sys.stderr)
        return 1
    return 0
