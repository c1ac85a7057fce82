"""``deadzone-es bench es --cases …``: the goals of a seeker left running all day (issue 20).

Each case runs ``config/robust.yaml`` (the ``edge`` estimator) on top of the model's parameter
file and prints one line per setting with the goal beside the result:

* ``noise-free`` — both models, δ* ∈ {1, 2, 3}, δ̂0 ∈ {0, 1, 3, 4}: within ±0.1 of δ* in ≤ 15 s
  and staying there (60 s of ES);
* ``noise`` — physical, sensor noise σ = 1e-3, seeds 0–2, every δ̂0: within ±0.1 in ≤ 30 s and
  staying there (120 s of ES);
* ``step`` — the true δ steps 2 → 2.6 and 2 → 1.5 (``plant.dead_zone_schedule``) 60 s after the
  ES start: back within ±0.1 of the new δ* in ≤ 20 s, staying (60 s after the step);
* ``ramp`` — the true δ ramps at ±0.005/s for 200 s from 60 s after the start: tracking error
  ≤ 0.1 once caught up (from 20 s after the ramp starts to 60 s after it ends);
* ``hour`` — 1 h of ES, σ = 1e-3, δ* = 2, δ̂0 = 4: after the first convergence (the start of the
  first 30 s inside ±0.1; a pass through the band during the first descent does not count), the time
  outside ±0.1 ≤ 1 %, never beyond ±0.3, no trend (the means of the two halves within 0.02);
  the histogram of δ̂ − δ* is printed;
* ``twin`` — the same goals on the nonlinear twin (``config/twin.yaml``, its sensor noise on)
  against the minimum of the twin's own static map (:mod:`.es_twin`).

δ*(t) is the plant's width max(δ + Δδ(t), 0) of the schedule, sample by sample.
"""

from __future__ import annotations

import time

import numpy as np

from ..cli.errors import CliError
from ..io.parameter_files import default_config_path, load_config
from ..core.models import linear_models, model_files

PRESET = "robust.yaml"
TOL = 0.1
#: the settings of the cases, documented in the module docstring
NOISE = 1e-3
STARTS = (0.0, 1.0, 3.0, 4.0)


def case_config(model: str, es_time: float, true_dead_zone: float = 2.0, noise: float = 0.0, seed: int = 0,
                schedule: str = ""):
    """``config/robust.yaml`` on ``model`` with the plant's δ, noise and schedule set."""
    paths = [default_config_path(name) for name in model_files(model) + (PRESET,)]
    base = load_config(paths)
    start = float(base.parameters["extremum_seeker.start_time"])
    return base.with_overrides(**{"true_dead_zone": float(true_dead_zone), "measurement_noise_std": float(noise),
                                  "seed": int(seed), "plant.dead_zone_schedule": schedule,
                                  "simulation.t_end": start + float(es_time)})


def true_width(config, steps: int) -> np.ndarray:
    """δ*(k) the plant applies at each sample (the schedule's width; constant without one)."""
    schedule = config.plant.dead_zone_schedule
    base = config.plant.true_dead_zone
    if schedule is None:
        return np.full(steps, base)
    return np.maximum(base + schedule.offsets(np.arange(steps), config.sample_time), 0.0)


def run(config, starts):
    from ..core.simulation import simulate_batch

    result = simulate_batch(config, delta_hat_initial=np.asarray(starts, float))
    return result["delta_hat"], true_width(config, result.steps)


def settle_time(error: np.ndarray, begin: int, sample_time: float, tol: float = TOL) -> np.ndarray:
    """Per row: seconds after sample ``begin`` from which |error| ≤ tol to the end (∞ if outside
    at the end): :func:`~.es.convergence_time` of the error against 0."""
    from .es import convergence_time

    return convergence_time(error, 0.0, begin, sample_time, tol)


def _fmt(values) -> str:
    return ", ".join("—" if not np.isfinite(v) else f"{v:.1f}" for v in values)


def _row(case: str, setting: str, goal: str, result: str, met: bool) -> dict:
    print(f"| {case} | {setting} | {goal} | {result} | {'yes' if met else '**no**'} |", flush=True)
    return {"case": case, "setting": setting, "goal": goal, "result": result, "met": bool(met)}


def case_noise_free():
    rows = []
    for model in linear_models():
        for target in (1.0, 2.0, 3.0):
            config = case_config(model, 60.0, target)
            delta_hat, width = run(config, STARTS)
            times = settle_time(delta_hat - width, config.seeker.start_step, config.sample_time)
            rows.append(_row("noise-free", f"{model}, δ*={target:g}, δ̂0=0,1,3,4", "≤ 15 s, staying (60 s)",
                             f"{_fmt(times)} s", bool(np.all(times <= 15.0))))
    return rows


def case_noise():
    rows = []
    for seed in (0, 1, 2):
        config = case_config("physical", 120.0, 2.0, NOISE, seed)
        delta_hat, width = run(config, STARTS)
        times = settle_time(delta_hat - width, config.seeker.start_step, config.sample_time)
        rows.append(_row("noise", f"physical, σ=1e-3, seed {seed}, δ̂0=0,1,3,4", "≤ 30 s, staying (120 s)",
                         f"{_fmt(times)} s; final {', '.join(f'{v:.3f}' for v in delta_hat[:, -1])}",
                         bool(np.all(times <= 30.0))))
    return rows


def case_step():
    rows = []
    for model, noise in (("physical", 0.0), ("clmoesp", 0.0), ("physical", NOISE)):
        for size in (+0.6, -0.5):
            probe = case_config(model, 1.0)
            at = float(probe.parameters["extremum_seeker.start_time"]) + 60.0
            config = case_config(model, 120.0, 2.0, noise, 0, f"step {at:g} {size:+g}")
            delta_hat, width = run(config, (0.0, 4.0))
            step = int(round(at / config.sample_time))
            times = settle_time(delta_hat - width, step, config.sample_time)
            label = f"{model}{', σ=1e-3' if noise else ''}, 2→{2 + size:g} at +60 s, δ̂0=0,4"
            rows.append(_row("step", label, "back in ±0.1 ≤ 20 s, staying (60 s)", f"{_fmt(times)} s",
                             bool(np.all(times <= 20.0))))
    return rows


def case_ramp():
    rows = []
    for model, noise in (("physical", 0.0), ("physical", NOISE), ("clmoesp", 0.0)):
        for rate in (+0.005, -0.005):
            probe = case_config(model, 1.0)
            at = float(probe.parameters["extremum_seeker.start_time"]) + 60.0
            config = case_config(model, 320.0, 2.0, noise, 0, f"ramp {at:g} {at + 200:g} {rate:g}")
            delta_hat, width = run(config, (4.0,))
            begin = int(round((at + 20.0) / config.sample_time))
            error = (delta_hat - width)[:, begin:]
            worst = float(np.abs(error).max())
            outside = float(np.mean(np.abs(error) > TOL)) * 100
            label = f"{model}{', σ=1e-3' if noise else ''}, {rate:+g}/s for 200 s, δ̂0=4"
            rows.append(_row("ramp", label, "error ≤ 0.1 from 20 s after the ramp start",
                             f"max {worst:.3f}, outside ±0.1 {outside:.1f} %", worst <= TOL))
    return rows


#: the first convergence of the hour case: the start of the first stay of this long inside ±0.1
#: (a pass through the band during the first descent is not a convergence)
CONVERGED_S = 30.0


def hour_statistics(error: np.ndarray, sample_time: float, converged_s: float = CONVERGED_S) -> dict:
    """After the first convergence (the start of the first ``converged_s`` inside ±0.1): time
    outside ±0.1 [%], max |error|, the two halves' means, the least-squares slope [per hour] and a
    histogram (0.025 bins over ±0.3)."""
    window = max(int(round(converged_s / sample_time)), 1)
    outside = np.concatenate([np.abs(error) > TOL, [True]]).astype(int)
    runs = np.convolve(outside, np.ones(window, int), "valid")[:error.size]   # outside samples per window
    quiet = np.flatnonzero(runs[:max(error.size - window + 1, 0)] == 0)
    first = int(quiet[0]) if quiet.size else error.size
    tail = error[first:]
    half = tail.size // 2
    edges = np.round(np.arange(-0.3, 0.3001, 0.025), 3)
    counts, _ = np.histogram(np.clip(tail, -0.3, 0.3), edges)
    hours = np.arange(tail.size) * sample_time / 3600.0
    slope = float(np.polyfit(hours, tail, 1)[0]) if tail.size > 2 else float("nan")
    return {"first_s": first * sample_time, "outside_percent": float(np.mean(np.abs(tail) > TOL) * 100) if tail.size else float("nan"),
            "max_abs": float(np.abs(tail).max()) if tail.size else float("inf"),
            "halves": (float(tail[:half].mean()), float(tail[half:].mean())) if half else (np.nan, np.nan),
            "slope_per_hour": slope, "edges": edges.tolist(), "counts": counts.tolist()}


def case_hour():
    config = case_config("physical", 3600.0, 2.0, NOISE, 0)
    delta_hat, width = run(config, (4.0,))
    start = config.seeker.start_step
    stats = hour_statistics((delta_hat - width)[0, start:], config.sample_time)
    a, b = stats["halves"]
    rows = [
        _row("hour", "physical, σ=1e-3, δ̂0=4, 1 h", "outside ±0.1 ≤ 1 %",
             f"{stats['outside_percent']:.2f} % (converged after {stats['first_s']:.1f} s)",
             stats["outside_percent"] <= 1.0),
        _row("hour", "", "never beyond ±0.3", f"max error {stats['max_abs']:.3f}", stats["max_abs"] <= 0.3),
        _row("hour", "", "no trend: half means within 0.02",
             f"{a:+.4f} / {b:+.4f} (slope {stats['slope_per_hour']:+.4f} per h)", abs(a - b) <= 0.02),
    ]
    print("histogram of δ̂ − δ* after the first convergence (bin: lower edge, share of time):")
    total = max(sum(stats["counts"]), 1)
    for edge, count in zip(stats["edges"], stats["counts"]):
        if count:
            print(f"  {edge:+.3f}  {100 * count / total:6.2f} %  " + "#" * int(round(60 * count / total)))
    rows[0]["histogram"] = {"edges": stats["edges"], "counts": stats["counts"]}
    return rows


def case_twin():
    """The goals on the nonlinear twin against its own static map's minimum (es_twin.py)."""
    from .es_twin import case_twin as run_twin

    return run_twin()


CASES = {"noise-free": case_noise_free, "noise": case_noise, "step": case_step, "ramp": case_ramp,
         "hour": case_hour, "twin": case_twin}
#: the original estimator table (es.py) is the case "table"
ALL = ("table", *CASES)


def parse_cases(text: str) -> list[str]:
    """The comma-separated case names of ``--cases`` (a CliError, one line, for a bad list)."""
    names = [name.strip() for name in str(text).split(",") if name.strip()]
    unknown = [name for name in names if name not in ALL]
    if unknown or not names:
        raise CliError(f"--cases: unknown case(s) {', '.join(unknown) or '(none given)'}; "
                       f"choose from {', '.join(ALL)}")
    return list(dict.fromkeys(names))


def run_cases(names) -> tuple[list[dict], float]:
    begin = time.perf_counter()
    print("robust.yaml (edge estimator): goals of issue 20 beside the results (times after the ES start "
          "or the change; — = outside at the end)")
    print("| case | setting | goal | result | met |")
    print("|---|---|---|---|---|")
    rows = []
    for name in names:
        rows.extend(CASES[name]())
    return rows, time.perf_counter() - begin


__all__ = ["CASES", "ALL", "parse_cases", "run_cases", "settle_time", "hour_statistics", "case_config",
           "true_width"]
