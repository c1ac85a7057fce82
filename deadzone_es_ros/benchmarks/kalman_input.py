"""Which input the Kalman filter is fed (``controller.kalman_input``), measured side by side.

``python -m deadzone_es_ros.benchmarks.kalman_input`` (``scripts/kalman_input_study``) prints, for
both models (physical; CL-MOESP) and both seekers (the thesis's MOPP as printed; ``config/fast.yaml``'s
secant estimator), each input (applied, command, compensator_model): δ̂ final, J before the ES
(δ̂ = 0) and at the end, the convergence time (δ̂ within 5 % of its final value, as every summary),
and whether the loop fell (the tilt stop); then the static maps J(δ̂) (ES off, δ̂ fixed, mean J over
the last half of 100 s, one run per δ̂ with the tilt stop: :func:`static_map`), their minima and
the δ̂ at which the robot balances; the Kalman filter's estimation error at δ̂ = 1, 2, 3, and
how the actuator chatters at δ̂ = 0.5 and 2 (u's sign changes per step, RMS u_a).
``--plot PNG`` draws the maps (docs/kalman_input.png). Offline, deterministic: the numbers are
the nodes' (lockstep ≡ offline, tests/test_graph_lockstep.py).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from ..core.lqg import KALMAN_INPUTS
from ..core.models import linear_models, model_files
from ..core.simulation import simulate, static_cost_map
from ..core.summary import run_summary
from ..io.parameter_files import default_config_path, load_config

#: model -> parameter files: every registered linear model (core.models.linear_models)
MODEL_FILES = {model: model_files(model) for model in linear_models()}
SEEKER_FILES = {"thesis MOPP": (), "fast.yaml": ("fast.yaml",)}
#: the thesis experiment's schedule (§4.4.2): 1000 s, ES on at 200 s (also for fast.yaml, so the
#: rows compare; issue 18's table was measured so)
SCHEDULE = {"simulation.t_end": 1000.0, "extremum_seeker.start_time": 200.0}
GRID = np.round(np.arange(0.0, 4.0 + 1e-9, 0.05), 2)
#: δ̂ at which the filter's estimation error is shown
ERROR_AT = (1.0, 2.0, 3.0)
#: δ̂ at which the actuator's chatter is shown
CHATTER_AT = (0.5, 2.0)


def _files(model: str, seeker: str = "thesis MOPP") -> list[str]:
    return [default_config_path(name) for name in MODEL_FILES[model] + SEEKER_FILES[seeker]]


def es_rows(t_end: float = SCHEDULE["simulation.t_end"],
            start: float = SCHEDULE["extremum_seeker.start_time"]) -> list[dict]:
    rows = []
    for model in MODEL_FILES:
        for seeker in SEEKER_FILES:
            for feed in KALMAN_INPUTS:
                config = load_config(_files(model, seeker), **{"simulation.t_end": t_end,
                                                               "extremum_seeker.start_time": start,
                                                               "controller.kalman_input": feed})
                result = simulate(config)
                summary = run_summary(result.signals, config, result.wall_time_s, result.stopped_reason)
                rows.append({"model": model, "seeker": seeker, "kalman_input": feed,
                             "delta_hat_final": summary["delta_hat_final"],
                             "cost_initial": summary["cost_initial"], "cost_final": summary["cost_final"],
                             "convergence_time_s": summary["convergence_time_s"],
                             "fell": result.stopped_reason})
    return rows


def static_map(config, grid, t_end: float = 100.0, settle_fraction: float = 0.5) -> np.ndarray:
    """J(δ̂) for fixed δ̂ (ES off, no dither): mean J over the last half of ``t_end``, as
    :func:`~deadzone_es_ros.core.simulation.static_cost_map`, but one run per δ̂ with the plant's
    tilt stop, so that a δ̂ at which the robot falls is NaN (in a batch, the first row that
    diverges would end every row's run)."""
    fixed = config.with_overrides(**{"extremum_seeker.start_time": -1.0, "simulation.t_end": t_end})
    costs = []
    for delta_hat in grid:
        result = simulate(fixed.with_overrides(**{"extremum_seeker.delta_hat_initial": float(delta_hat)}))
        fell = result.stopped_reason is not None or result.steps < fixed.steps
        costs.append(np.nan if fell else float(result["cost"][int(result.steps * settle_fraction):].mean()))
    return np.array(costs)


def static_maps(grid=GRID, t_end: float = 100.0) -> dict:
    """{model: {kalman_input: J(δ̂) over ``grid``}} (NaN where the robot falls)."""
    return {model: {feed: static_map(load_config(_files(model), **{"controller.kalman_input": feed}), grid, t_end)
                    for feed in KALMAN_INPUTS}
            for model in MODEL_FILES}


def filter_error(model: str, feed: str, delta_hat: float, t_end: float = 100.0) -> float | None:
    """RMS of the Kalman filter's error ‖x(k+1) − x̂(k+1|k)‖ over the last half of a run with δ̂
    fixed (the design model is the plant's, so the states compare); None when the robot falls.
    The error is driven by B (u_a − u_f): zero input mismatch, zero error."""
    from ..core.simulation import build_loop

    config = load_config(_files(model), **{"controller.kalman_input": feed, "simulation.t_end": t_end,
                                            "extremum_seeker.start_time": -1.0,
                                            "extremum_seeker.delta_hat_initial": float(delta_hat)})
    plant, controller, seeker = build_loop(config)
    errors = []
    for k in range(config.steps):
        delta = seeker.delta
        u = controller.command(delta)
        u_applied, y, theta = plant.step(u)
        controller.update(y, u, u_applied)
        seeker.step(theta)
        if not abs(float(theta[0])) <= config.plant.tilt_limit:
            return None
        if k >= config.steps // 2:
            errors.append(float(np.linalg.norm(plant.x[0] - controller.x_hat[0])))
    return float(np.sqrt(np.mean(np.square(errors))))


def actuator_at(model: str, feed: str, delta_hat: float, t_end: float = 100.0) -> dict | None:
    """Over the last half of a run with δ̂ fixed: how often u changes sign per step (1.0 = every
    sample: chatter at the Nyquist rate, which J = RMS θ does not see) and the RMS of u_a (motor
    current); None when the robot falls."""
    config = load_config(_files(model), **{"controller.kalman_input": feed, "simulation.t_end": t_end,
                                            "extremum_seeker.start_time": -1.0,
                                            "extremum_seeker.delta_hat_initial": float(delta_hat)})
    result = simulate(config)
    if result.stopped_reason is not None:
        return None
    half = slice(result.steps // 2, None)
    u, u_applied = result["u"][half], result["u_applied"][half]
    return {"sign_changes_per_step": float(np.mean(np.sign(u[1:]) != np.sign(u[:-1]))),
            "rms_u_applied": float(np.sqrt(np.mean(u_applied ** 2)))}


def _g(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "—"
    return f"{value:.{digits}g}"


def as_markdown(rows: list[dict], maps: dict, grid=GRID) -> str:
    lines = ["| model | seeker | kalman_input | δ̂ final | J(0) | J final | convergence [s] |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        final = "fell (tilt stop)" if r["fell"] else f"{r['delta_hat_final']:.3f}"
        lines.append(f"| {r['model']} | {r['seeker']} | {r['kalman_input']} | {final} | {_g(r['cost_initial'])} "
                     f"| {_g(r['cost_final'], 2)} | {_g(r['convergence_time_s'], 4)} |")
    lines += ["", "| model | kalman_input | argmin J(δ̂) | J at the minimum | J(0) | J(1) | J(2) | J(3) "
              "| δ̂ that balance (of the grid) |", "|---|---|---|---|---|---|---|---|---|"]
    at = {v: int(np.argmin(np.abs(grid - v))) for v in (0.0, 1.0, 2.0, 3.0)}
    for model, by_feed in maps.items():
        for feed, costs in by_feed.items():
            if np.all(np.isnan(costs)):
                lines.append(f"| {model} | {feed} | — (falls at every δ̂) | — | — | — | — | — | none |")
                continue
            i = int(np.nanargmin(costs))
            held = grid[np.isfinite(costs)]
            lines.append(f"| {model} | {feed} | {grid[i]:.2f} | {_g(costs[i], 2)} | "
                         + " | ".join(_g(costs[at[v]], 2) for v in (0.0, 1.0, 2.0, 3.0)) + " | "
                         + f"{held.min():.2f}–{held.max():.2f} ({held.size} of {grid.size}) |")
    return "\n".join(lines)


def plot(maps: dict, path: str, grid=GRID) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(maps), figsize=(11, 4.2), sharey=True)
    styles = {"applied": "-", "command": "--", "compensator_model": ":"}
    for ax, (model, by_feed) in zip(axes, maps.items()):
        for feed, costs in by_feed.items():
            ax.semilogy(grid, np.clip(costs, 1e-12, None), styles.get(feed, "-"), lw=2, marker=".",
                        label=feed if np.isfinite(costs).any() else f"{feed} (falls at every δ̂)")
        ax.axvline(2.0, color="grey", lw=0.8)
        ax.set_title(f"{model} model: static map J(δ̂), true δ = 2")
        ax.set_xlabel("δ̂ (fixed, ES off)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("J (mean over the last 50 s of 100 s); 1e-12 = below")
    for ax in axes:
        ax.legend(title="controller.kalman_input", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="kalman_input_study", description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=SCHEDULE["simulation.t_end"], help="run length [s]")
    parser.add_argument("--es-start", type=float, default=SCHEDULE["extremum_seeker.start_time"],
                        help="ES on at [s]")
    parser.add_argument("--plot", metavar="PNG", help="draw the static maps here")
    parser.add_argument("--json", metavar="FILE", help="also write the rows and maps as JSON")
    args = parser.parse_args(argv)
    maps = static_maps()
    rows = es_rows(args.t_end, args.es_start)
    print(as_markdown(rows, maps))
    print("\n| model | kalman_input | " + " | ".join(f"filter error, δ̂ = {v:g}" for v in ERROR_AT)
          + " | " + " | ".join(f"u sign changes per step / RMS u_a [A], δ̂ = {v:g}" for v in CHATTER_AT) + " |")
    print("|---|---|" + "---|" * (len(ERROR_AT) + len(CHATTER_AT)))
    for model in MODEL_FILES:
        for feed in KALMAN_INPUTS:
            errors = [filter_error(model, feed, v) for v in ERROR_AT]
            actuator = [actuator_at(model, feed, v) for v in CHATTER_AT]
            print(f"| {model} | {feed} | " + " | ".join("falls" if e is None else _g(e, 2) for e in errors) + " | "
                  + " | ".join("falls" if a is None else f"{a['sign_changes_per_step']:.3f} / {a['rms_u_applied']:.3g}"
                               for a in actuator) + " |")
    if args.plot:
        plot(maps, args.plot)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump({"rows": rows, "grid": GRID.tolist(),
                       "maps": {m: {f: [None if np.isnan(c) else float(c) for c in costs] for f, costs in b.items()}
                                for m, b in maps.items()}}, handle, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
