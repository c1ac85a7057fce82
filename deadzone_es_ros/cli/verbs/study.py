"""``deadzone-es study PARAM``: the thesis's parameter studies (§4.5.3, Figs 4.9–4.21) offline.

One curve per value of PARAM ∈ {K, phase, L, a, delta_hat0, true_dead_zone, noise}; gain,
amplitude, δ̂(0) and the true δ run as rows of one batched simulation, the others one run per
value. Writes DIR/study.png (J, θ, δ̂, ξ panels), DIR/study.json and DIR/study.md (value →
final δ̂, final J, time until δ̂ stays within ±0.1 of δ).
"""

from __future__ import annotations

import contextlib
import json
import os

import numpy as np

HELP = ("parameter study (thesis §4.5.3): one curve per value of K, phase, L, a, delta_hat0, true_dead_zone, "
        "noise, or of a non-ideality of the nonlinear twin (input_delay, encoder_counts, gyro_noise, gyro_bias, "
        "coulomb, dead_zone_positive/negative; with --config config/twin.yaml)")

#: PARAM -> (parameter name, batched keyword of simulate_batch or None, default values, unit note)
STUDIES = {
    "K": ("extremum_seeker.gain", "gain", (1.0, 3.0, 10.0, 20.0, 30.0), "K"),
    "phase": ("extremum_seeker.phase", None, (0.1, 1.0, 10.0, 30.0, 100.0, 200.0), "φ [samples]"),
    "L": ("extremum_seeker.period", None, (1.0, 5.0, 10.0, 20.0, 30.0, 100.0), "L [× N]"),
    "a": ("extremum_seeker.amplitude", "amplitude", (0.1, 0.3, 0.5, 0.55, 1.0, 10.0), "a [× 0.1134]"),
    "delta_hat0": ("extremum_seeker.delta_hat_initial", "delta_hat_initial", (0.0, 1.0, 3.0, 4.0), "δ̂(0)"),
    "true_dead_zone": ("true_dead_zone", "true_dead_zone", (1.0, 2.0, 3.0), "δ"),
    "noise": ("measurement_noise_std", None, (0.0, 1e-4, 1e-3, 1e-2), "σ"),
    # the nonlinear twin's non-idealities (plant.model: nonlinear, e.g. --config config/twin.yaml; docs/twin.md)
    "input_delay": ("plant.input_delay", None, (0.0, 1.0, 2.0), "d [samples]"),
    "encoder_counts": ("plant.encoder_counts", None, (0.0, 4096.0, 1024.0, 256.0), "counts/rev"),
    "gyro_noise": ("plant.gyro_noise_density", None, (0.0, 1e-4, 1e-3, 1e-2), "rad/s/√Hz"),
    "gyro_bias": ("plant.gyro_bias", None, (0.0, 0.005, 0.01, 0.05), "rad/s"),
    "coulomb": ("plant.coulomb_friction", None, (0.0, 0.01, 0.025, 0.05), "τ_c [N m]"),
    "dead_zone_positive": ("plant.dead_zone_positive", None, (1.8, 2.0, 2.2, 2.5), "δ+ [A]"),
    "dead_zone_negative": ("plant.dead_zone_negative", None, (1.8, 2.0, 2.2, 2.5), "δ− [A]"),
}
#: the thesis's a for the amplitude study: J(δ̂ = 0) on CL-MOESP (§4.5.3)
THESIS_AMPLITUDE = 0.1134


def add_arguments(parser) -> None:
    parser.add_argument("param", choices=tuple(STUDIES), help="the parameter varied")
    from ...core.models import linear_models

    parser.add_argument("--model", choices=linear_models(), default="clmoesp",
                        help="plant model, a registered linear one (the thesis's studies are on CL-MOESP)")
    parser.add_argument("--values", help="comma-separated values (default: the thesis's; L in multiples of N, "
                                         "a in multiples of 0.1134)")
    parser.add_argument("--estimator", default="mopp", help="gradient estimator (its bench preset is used)")
    parser.add_argument("--config", action="append", default=[], metavar="FILE",
                        help="extra parameter file(s) after the model's and the estimator's preset")
    parser.add_argument("--t-end", type=float, metavar="S", help="run length [s] (default: the configuration's)")
    parser.add_argument("--K", type=float, metavar="X",
                        help="integrator gain of the baseline (default: the thesis's K = 3 for mopp)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")


def study_values(param: str, text: str | None, cost_window: int) -> list[float]:
    import math

    from ..errors import CliError

    try:
        values = [float(v) for v in text.split(",") if v.strip()] if text else list(STUDIES[param][2])
    except ValueError:
        raise CliError(f"--values {text!r}: expected comma-separated numbers") from None
    if not values:
        raise CliError(f"--values {text!r}: no value given")
    bad = [v for v in values if not math.isfinite(v) or (v < 0 and param != "delta_hat0")]
    if bad:
        raise CliError(f"--values: {bad[0]:g} is not a finite number" + ("" if not math.isfinite(bad[0])
                                                                        else " >= 0") + f" for {param}")
    if param == "L":
        scaled = [v * cost_window for v in values]
    elif param == "a":
        scaled = [v * THESIS_AMPLITUDE for v in values]
    else:
        scaled = values
    for typed, value in zip(values, scaled):          # the parameter's range, as for --K X
        check_parameter_value(param, value, typed)
    return scaled


def study_value(name: str, value: float):
    """The value a study sets parameter ``name`` to (phase and period are whole samples)."""
    return int(round(value)) if name in ("extremum_seeker.phase", "extremum_seeker.period") else float(value)


def check_parameter_value(param: str, value: float, typed: float | None = None) -> None:
    """One line (CliError) unless ``value`` is in the range of PARAM's parameter (the check a
    single value, e.g. ``--K``, gets); ``typed``: the --values entry it came from."""
    from ...core.errors import ConfigError
    from ...core.parameters import SPECS, check_value
    from ..errors import CliError

    name = STUDIES[param][0]
    try:
        check_value(SPECS[name], study_value(name, value))
    except (ConfigError, OverflowError) as exc:
        shown = f"{typed:g}" if typed is not None else f"{value:g}"
        raise CliError(f"--values: {shown} for {param}: {exc}") from None


def base_config(args):
    from ...benchmarks.es import model_config
    from ...io.parameter_files import load_parameter_files

    overrides = load_parameter_files(args.config) if args.config else {}
    if args.estimator == "mopp" and args.K is None and args.param != "K":
        overrides.setdefault("extremum_seeker.gain", 3.0)        # the baseline of Figs 4.14–4.21
    if args.K is not None:
        overrides["extremum_seeker.gain"] = args.K
    if args.t_end is not None:
        overrides["simulation.t_end"] = args.t_end
    config = model_config(args.model, args.estimator, 0.0, **overrides)
    if args.t_end is None and "simulation.t_end" not in overrides:
        config = config.with_overrides(**{"simulation.t_end": float(load_parameter_files(
            [_model_file(args.model)]).get("simulation.t_end", 1000.0))})
    return config


def _model_file(model: str) -> str:
    """The model's first parameter file (physical.yaml for the thesis's models): its t_end."""
    from ...core.models import model_files
    from ...io.parameter_files import default_config_path

    return default_config_path(model_files(model)[0])


def run_study(config, param: str, values: list[float]) -> dict:
    """Simulate every value; returns {'values', 'runs': [{value, time, signals…}], 'rows': table}."""
    from ...benchmarks.es import convergence_time
    from ...core.errors import ConfigError
    from ...core.simulation import simulate, simulate_batch

    name, batched, _, _ = STUDIES[param]
    curves, rows = [], []
    if batched is not None:
        from ..errors import CliError

        for v in values:                # every row as a single run would be checked (cross-checks too)
            try:
                config.with_overrides(**{name: float(v)})
            except ConfigError as exc:
                raise CliError(f"--values: {v:g} for {param}: {exc}") from None
        result = simulate_batch(config, **{batched: np.asarray(values, float)})
        true = np.asarray(values, float) if param == "true_dead_zone" else config.plant.true_dead_zone
        series = [{k: result[k][i] for k in ("cost", "theta", "delta_hat", "gradient")} for i in range(len(values))]
        targets = np.broadcast_to(np.asarray(true, float), (len(values),))
        results = [(v, s, float(t), result.time, None) for v, s, t in zip(values, series, targets)]
    else:
        results = []
        for v in values:
            value = study_value(name, v)
            try:
                single = simulate(config.with_overrides(**{name: value}))
            except ConfigError as exc:
                results.append((value, None, config.plant.true_dead_zone, None, str(exc)))
                continue
            results.append((value, single.signals, config.plant.true_dead_zone, single.time, single.stopped_reason))
    start = config.seeker.start_step
    for value, signals, true, t, note in results:
        if signals is None:
            rows.append({"value": value, "refused": note})
            continue
        conv = float(convergence_time(signals["delta_hat"], true, max(start, 0), config.sample_time)[0])
        if np.isnan(conv):
            note = ES_NEVER_STARTED
        tail = max(1, len(t) // 20)
        rows.append({"value": value, "final_delta_hat": float(signals["delta_hat"][-1]),
                     "final_cost": float(np.mean(signals["cost"][-tail:])),
                     "time_to_0.1_s": None if not np.isfinite(conv) else conv,
                     "max_abs_theta": float(np.max(np.abs(signals["theta"]))), "note": note})
        curves.append((value, t, signals))
    return {"param": param, "parameter": name, "values": [r["value"] for r in rows], "rows": rows,
            "curves": curves}


def plot_study(study: dict, path: str, title: str, es_start: float | None, true_dead_zone: float) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ...io.plotting import save_figure

    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    labels = (("cost", "J"), ("theta", "θ [rad]"), ("delta_hat", "δ̂"), ("gradient", "ξ"))
    unit = STUDIES[study["param"]][3]
    for value, t, signals in study["curves"]:
        for ax, (key, _) in zip(axes, labels):
            ax.plot(t, signals[key], lw=0.8, label=f"{study['param']} = {value:g}")
    for ax, (_, label) in zip(axes, labels):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if es_start is not None:
            ax.axvline(es_start, color="k", lw=0.6, ls=":")
    axes[2].axhline(true_dead_zone, color="k", lw=0.6, ls="--")
    axes[0].legend(fontsize=7, ncol=3, title=unit, title_fontsize=7)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    try:
        save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)
    return path


ES_NEVER_STARTED = "extremum seeking never started: its start_time is at or after the run's end"


def markdown_table(study: dict) -> str:
    lines = [f"| {study['param']} | final δ̂ | final J | time to ±0.1 of δ [s] |", "|---|---|---|---|"]
    for row in study["rows"]:
        if "refused" in row:
            lines.append(f"| {row['value']:g} | refused: {row['refused']} | | |")
            continue
        conv = "—" if row["time_to_0.1_s"] is None else f"{row['time_to_0.1_s']:.1f}"
        if row["note"] == ES_NEVER_STARTED:
            conv = "— (ES never started)"
        lines.append(f"| {row['value']:g} | {row['final_delta_hat']:.4f} | {row['final_cost']:.3g} | {conv} |")
    return "\n".join(lines) + "\n"


def main(args) -> int:
    from ..errors import CliError
    from ._common import check_output

    check_output(args.out, "--out", directory=True)    # before the study runs: one line, exit 2
    config = base_config(args)
    values = study_values(args.param, args.values, config.seeker.cost_window)
    study = run_study(config, args.param, values)
    es_start = config.seeker.start_step * config.sample_time if config.seeker.start_step >= 0 else None
    title = (f"{args.model}: {args.param} study, estimator {config.seeker.estimator}, "
             f"K = {config.seeker.gain:g}, L = {config.seeker.period}, φ = {config.seeker.phase}, "
             f"a = {config.seeker.amplitude:g}")
    if not study["curves"]:
        refused = " ".join(str(study["rows"][0]["refused"]).split())
        raise CliError(f"--values: every value of {args.param} was refused, nothing to study; "
                       f"{study['rows'][0]['value']:g}: {refused}")
    table = markdown_table(study)
    print(table, end="", flush=True)                 # the result first: then the files
    if any(row.get("note") == ES_NEVER_STARTED for row in study["rows"]):   # part of the result: stdout
        print(f"note: extremum seeking starts at {es_start if es_start is not None else 'never'} s, after the "
              f"run's end at {config.t_end:g} s: no row was sought (give a longer --t-end)", flush=True)
    png = os.path.join(args.out, "study.png")
    summary = {k: v for k, v in study.items() if k != "curves"}
    summary.update({"model": args.model, "estimator": config.seeker.estimator, "png": png,
                    "es_start_s": es_start, "t_end_s": config.t_end})
    with _writing(os.path.join(args.out, "study.md")) as path:
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(f"{title}\n\n{table}")
    with _writing(os.path.join(args.out, "study.json")) as path:
        with open(path, "w", encoding="utf-8") as handle:
            json.dump(summary, handle, indent=1)
    with _writing(png) as path:
        plot_study(study, path, title, es_start, config.plant.true_dead_zone)
    return 0


@contextlib.contextmanager
def _writing(path: str):
    """Write ``path`` complete or not at all (a temporary beside it, renamed); a failed write
    (disk full, file size limit …) is one line (CliError)."""
    from ...io.atomic_file import replaced_atomically
    from ..errors import OutputError

    try:
        with replaced_atomically(path) as tmp:
            yield tmp
    except OSError as exc:
        raise OutputError(f"cannot write '{path}': {exc.strerror or exc}") from None
