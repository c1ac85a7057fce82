"""``deadzone-es bench controller-kill``: does a controller crash tip the robot? (issue 21.2)

Each run starts a fresh real-time graph with the thesis's tilt stop (``tilt_limit`` 1 rad) and
watchdog (``command_timeout`` 0.1 s), lets the loop balance, SIGKILLs the controller at a
random moment (``--seed``) and starts it again at once with the same command, as a supervisor
does. Per run it prints, measured from the kill:

* **first u**: when the orchestrator's observer receives the new controller's first u (the
  first /u sample its writer stamped after the kill): the gap the plant had to bridge;
* **peak |θ| in the gap**: the largest |θ| the observer saw from the kill to that first u, and
  **after**: in the 2 s after it (the new controller's filter starts from x̂ = 0);
* **tilt**: whether the plant reached ``tilt_limit`` (its tilt stop, exit status 3);
* the plant's fallback takeovers (``plant.on_command_loss``: fallback, the default; run it with
  ``--on-command-loss motor_off`` to see what the watchdog alone does).
"""

from __future__ import annotations

import os
import random
import tempfile
import time

AFTER_S = 2.0


def add_arguments(parser) -> None:
    parser.add_argument("--config", action="append", metavar="FILE",
                        help="parameter file(s) (default: the package's config/physical.yaml)")
    parser.add_argument("--runs", type=int, default=10, metavar="N", help="kill-and-restart runs (default 10)")
    parser.add_argument("--on-command-loss", choices=("fallback", "motor_off"), default="fallback",
                        help="plant.on_command_loss for the runs (default fallback)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the kill moments (default 0)")
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")


def _check(args) -> None:
    from ..cli.errors import CliError
    from ..cli.verbs._common import check_output

    check_output(args.json, "--json")
    if not 1 <= args.runs <= 1000:
        raise CliError(f"--runs must lie in [1, 1000], not {args.runs}")


def _theta_between(obs, start: float, end: float) -> float:
    """max |θ| of the observer's /theta samples received in [start, end] (monotonic s)."""
    with obs.lock:
        pairs = list(zip(obs.times["/theta"], obs.values["theta"]))
    return max((abs(v) for t, v in pairs if start <= t <= end), default=float("nan"))


def run_once(configs, on_command_loss: str, delay_s: float, logs: str, timeout_s: float = 120.0) -> dict:
    from ..ros.orchestration.graph import Graph
    from ..ros.orchestration.processes import wait_until
    from .restart import WriterStamps

    g = Graph(configs, {"simulation.t_end": 1000.0, "plant.on_command_loss": on_command_loss},
              mode="realtime", log_dir=logs, match_timeout=timeout_s)
    g.start()
    try:
        obs = g.observer
        stamps = WriterStamps(g)
        wait_until(lambda: stamps.count("/u") > 0 and obs.count("/theta") >= 100, timeout_s, "the loop running")
        time.sleep(delay_s)                      # the random moment of the crash
        plant = g.processes["plant"]
        known = stamps.count("/u")
        gone, gone_wall = time.monotonic(), time.time()
        g.restart("controller")                  # SIGKILL, reaped, the same command again
        first = None
        while time.monotonic() - gone < timeout_s and plant.poll() is None:
            first = stamps.first_after("/u", int(gone_wall * 1e9), known)
            if first is not None:
                break
            time.sleep(0.01)
        end = (first or time.monotonic()) + AFTER_S
        while time.monotonic() < end and plant.poll() is None:
            time.sleep(0.05)
        row = {"kill_after_s": delay_s, "first_u_s": None if first is None else first - gone,
               "peak_theta_gap": _theta_between(obs, gone, first or time.monotonic()),
               "peak_theta_after": _theta_between(obs, first, end) if first is not None else None}
    finally:
        result = g.stop()
    report = result.reports.get("plant") or {}
    row.update(tilt=result.exit_codes.get("plant") == 3 or "tilt limit exceeded" in result.logs.get("plant", ""),
               fallback_takeovers=report.get("fallback_takeovers"), fallback_ticks=report.get("fallback_ticks"),
               plant_exit=result.exit_codes.get("plant"))
    return row


def _fmt(value, unit="", digits=3) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}{unit}"


def main(args) -> int:
    from ..io.parameter_files import default_config_path

    _check(args)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    configs = args.config or [default_config_path()]
    rng = random.Random(args.seed)
    load = os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-controller-kill-") as logs:
        for n in range(args.runs):
            row = run_once(configs, args.on_command_loss, rng.uniform(0.0, 2.0), os.path.join(logs, str(n)))
            rows.append(row)
            print(f"run {n + 1:2d}: kill {row['kill_after_s']:.2f} s into the run, new controller's first u "
                  f"{_fmt(row['first_u_s'], ' s', 2)}, peak |theta| in the gap {_fmt(row['peak_theta_gap'], ' rad')}, "
                  f"in the {AFTER_S:g} s after {_fmt(row['peak_theta_after'], ' rad')}, tilt limit reached: "
                  f"{'YES' if row['tilt'] else 'no'} (fallback takeovers {row['fallback_takeovers']}, "
                  f"ticks {row['fallback_ticks']})", flush=True)
    tipped = sum(r["tilt"] for r in rows)
    firsts = [r["first_u_s"] for r in rows if r["first_u_s"] is not None]
    peaks = [r["peak_theta_gap"] for r in rows if r["peak_theta_gap"] == r["peak_theta_gap"]]
    print(f"plant.on_command_loss {args.on_command_loss}: {len(rows) - tipped} of {len(rows)} runs never reached "
          f"the tilt limit; first u after {min(firsts, default=float('nan')):.2f}-"
          f"{max(firsts, default=float('nan')):.2f} s; peak |theta| in the gap "
          f"{max(peaks, default=float('nan')):.3f} rad at most")
    print(f"({os.cpu_count()} cpus, load average {load:.2f} at start)")
    if args.json:
        from ..cli.verbs._common import write_json
        write_json(args.json, {"on_command_loss": args.on_command_loss, "runs": rows, "tipped": tipped,
                               "load_average_at_start": load, "cpus": os.cpu_count()})
    return 0
