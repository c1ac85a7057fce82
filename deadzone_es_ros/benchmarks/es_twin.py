"""``deadzone-es bench es --cases twin``: issue 20's goals on the nonlinear twin, against the
minimum of the twin's own static map (issue 19's ``config/twin.yaml``, docs/twin.md).

The target is not the nominal dead-zone. On the twin (asymmetric δ+ 2.2 / δ− 1.8, Coulomb
friction, one sample of input delay, MEMS sensors, the firmware's complementary θ) J(δ̂) has its
minimum where :func:`twin_static_map` finds it, δ*_twin. So every goal here is measured against

* δ*_twin = argmin of J(δ̂) at fixed δ̂ (ES off), J the ``edge`` estimator's own measure: RMS(θ)
  over blocks of the seeker's hold length (its P falls back to the cost window N = 180 samples on
  the twin: θ there has no clear period), averaged over the last ``SETTLE_FRACTION`` of the run;
  the noise of J is the standard deviation of those blocks at δ*_twin (what one block of the
  seeker sees);
* with ``plant.dead_zone_schedule``, the map of the shifted widths (δ± + Δδ): a step's new
  minimum is the argmin of that map; a ramp's target is δ*_twin + Δδ(t), the map moving with
  the widths (:func:`map_shift`; the argmins are printed after the table).

The settings of the goals are those of ``es_cases`` (robust.yaml's edge estimator on top of
physical.yaml + twin.yaml). The edge estimator runs on the step objects (the compiled kernels
run only the MOPP), the map on the twin's compiled loop (ES off: the estimator never acts).
"""

from __future__ import annotations

import time

import numpy as np

from ..io.parameter_files import default_config_path, load_config
from .es_cases import CONVERGED_S, STARTS, TOL, _fmt, _row, hour_statistics, settle_time

FILES = ("physical.yaml", "twin.yaml")
PRESET = "robust.yaml"
#: the map's δ̂ grid [A] and its run: 100 s at fixed δ̂, J over the last half (docs/twin.md's map)
GRID = np.round(np.arange(0.0, 4.5001, 0.01), 4)
MAP_T_END = 100.0
SETTLE_FRACTION = 0.5
SEEDS = (0, 1, 2)
STEPS = (+0.6, -0.5)
RAMP = 0.005
#: the long run [s of ES]: 1 h (its wall time is printed)
LONG_S = 3600.0


def map_config(offset: float = 0.0, seed: int = 0, t_end: float = MAP_T_END, **overrides):
    """physical.yaml + twin.yaml with ES off and the widths shifted by ``offset`` from k = 0 (the
    plant's own schedule arithmetic: max(δ± + Δδ, 0))."""
    paths = [default_config_path(name) for name in FILES]
    schedule = f"step 0 {offset:+.6g}" if offset else ""
    return load_config(paths, **{"extremum_seeker.start_time": -1.0, "simulation.t_end": float(t_end),
                                 "seed": int(seed), "plant.dead_zone_schedule": schedule, **overrides})


def block_rms(theta: np.ndarray, begin: int, block: int) -> np.ndarray:
    """RMS(θ) over consecutive blocks of ``block`` samples from ``begin`` (rows × blocks)."""
    theta = np.atleast_2d(theta)[:, begin:]
    n = theta.shape[1] // block
    return np.sqrt(np.mean(theta[:, :n * block].reshape(theta.shape[0], n, block) ** 2, axis=2))


def twin_static_map(offset: float = 0.0, grid=GRID, seed: int = 0, block: int | None = None,
                    t_end: float = MAP_T_END, **overrides) -> dict:
    """The twin's static map J(δ̂) at fixed δ̂ (twin.yaml, ES off) and its minimum.

    Returns grid, J (mean block RMS(θ)), sigma (std of the blocks), cost (the seeker's cost signal's
    tail mean: docs/twin.md's map), and argmin / J_min / sigma_min / the δ̂ range whose J is within
    2σ_min of J_min (the points one block cannot tell from the minimum). ``overrides``: parameters set
    over twin.yaml (e.g. ideal sensors)."""
    from ..core.simulation import simulate_batch

    config = map_config(offset, seed, t_end, **overrides)
    block = int(block or config.parameters["extremum_seeker.cost_window"])
    grid = np.asarray(grid, float)
    result = simulate_batch(config, delta_hat_initial=grid)
    begin = int(result.steps * (1.0 - SETTLE_FRACTION))
    blocks = block_rms(result["theta"], begin, block)
    J, sigma = blocks.mean(axis=1), blocks.std(axis=1, ddof=1)
    i = int(np.argmin(J))
    near = grid[J <= J[i] + 2.0 * sigma[i]]
    j = min(i + int(round(0.05 / max(float(np.min(np.diff(grid))), 1e-9))), grid.size - 1) if grid.size > 1 else i
    return {"offset": offset, "above": float(J[j]), "sigma_above": float(sigma[j]), "grid": grid, "J": J, "sigma": sigma, "block": block, "path": result.extra["path"],
            "cost": result["cost"][:, begin:].mean(axis=1), "argmin": float(grid[i]), "J_min": float(J[i]),
            "sigma_min": float(sigma[i]), "near": (float(near.min()), float(near.max())), "J0": float(J[0])}


def _widths(offset: float) -> tuple[float, float]:
    """twin.yaml's (δ+, δ−) shifted by ``offset``."""
    config = map_config(offset)
    return (float(config.parameters["plant.dead_zone_positive"]) + offset,
            float(config.parameters["plant.dead_zone_negative"]) + offset)


def map_shift(offsets=STEPS) -> dict:
    """The maps of each widths' offset: {offset: map}, 0 included (on GRID; a shifted map on the part
    of GRID within 1 A of the unshifted argmin + offset, where its minimum has to be if the map moves
    with the widths: the printed argmins show it does)."""
    maps = {0.0: twin_static_map(0.0)}
    for offset in offsets:
        centre = maps[0.0]["argmin"] + offset
        maps[offset] = twin_static_map(offset, GRID[np.abs(GRID - centre) <= 1.0 + 1e-9])
    return maps


def case_config(es_time: float, seed: int = 0, schedule: str = ""):
    """robust.yaml on physical.yaml + twin.yaml (twin.yaml's sensor noise, seeded by ``seed``)."""
    paths = [default_config_path(name) for name in FILES + (PRESET,)]
    base = load_config(paths)
    start = float(base.parameters["extremum_seeker.start_time"])
    return base.with_overrides(**{"seed": int(seed), "plant.dead_zone_schedule": schedule,
                                  "simulation.t_end": start + float(es_time)})


def run(config, starts):
    from ..core.simulation import simulate_batch

    begin = time.perf_counter()
    result = simulate_batch(config, delta_hat_initial=np.asarray(starts, float))
    return result, time.perf_counter() - begin


def case_twin():
    rows = []
    maps = map_shift()
    base = maps[0.0]
    target = base["argmin"]
    # starts, three seeds of the sensor noise
    for seed in SEEDS:
        config = case_config(120.0, seed)
        result, wall = run(config, STARTS)
        times = settle_time(result["delta_hat"] - target, config.seeker.start_step, config.sample_time)
        final = ", ".join(f"{v:.3f}" for v in result["delta_hat"][:, -1])
        rows.append(_row("twin", f"twin.yaml, seed {seed}, δ̂0=0,1,3,4, δ*_twin={target:.2f}",
                         "≤ 30 s, staying (120 s)", f"{_fmt(times)} s; final {final} ({wall:.0f} s wall)",
                         bool(np.all(times <= 30.0))))
    # steps of the twin's dead-zone (both widths) 60 s after the ES start
    for size in STEPS:
        probe = case_config(1.0)
        at = float(probe.parameters["extremum_seeker.start_time"]) + 60.0
        config = case_config(120.0, 0, f"step {at:g} {size:+g}")
        result, wall = run(config, (0.0, 4.0))
        step = int(round(at / config.sample_time))
        new = maps[size]["argmin"]
        goal_of = np.where(np.arange(result.steps) < step, target, new)
        times = settle_time(result["delta_hat"] - goal_of, step, config.sample_time)
        final = ", ".join(f"{v:.3f}" for v in result["delta_hat"][:, -1])
        rows.append(_row("twin", f"widths {size:+g} at +60 s (δ*_twin {target:.2f}→{new:.2f}), δ̂0=0,4",
                         "back in ±0.1 ≤ 20 s, staying (60 s)", f"{_fmt(times)} s; final {final} ({wall:.0f} s wall)",
                         bool(np.all(times <= 20.0))))
    # ramps of the widths: target δ*_twin + Δδ(t)
    for rate in (+RAMP, -RAMP):
        probe = case_config(1.0)
        at = float(probe.parameters["extremum_seeker.start_time"]) + 60.0
        config = case_config(320.0, 0, f"ramp {at:g} {at + 200:g} {rate:g}")
        result, wall = run(config, (4.0,))
        offsets = config.plant.dead_zone_schedule.offsets(np.arange(result.steps), config.sample_time)
        begin = int(round((at + 20.0) / config.sample_time))
        error = (result["delta_hat"] - (target + offsets))[:, begin:]
        worst = float(np.abs(error).max())
        outside = float(np.mean(np.abs(error) > TOL)) * 100
        rows.append(_row("twin", f"widths {rate:+g}/s for 200 s (target δ*_twin + Δδ), δ̂0=4",
                         "error ≤ 0.1 from 20 s after the ramp start",
                         f"max {worst:.3f}, outside ±0.1 {outside:.1f} % ({wall:.0f} s wall)", worst <= TOL))
    # the long run
    config = case_config(LONG_S, 0)
    result, wall = run(config, (4.0,))
    error = result["delta_hat"][0, config.seeker.start_step:] - target
    stats = hour_statistics(error, config.sample_time)      # converged: the first 30 s inside ±0.1
    entered = stats["first_s"] < error.size * config.sample_time
    if not entered:          # never converged: the statistics of the whole ES run instead
        half = error.size // 2
        edges = np.round(np.arange(-0.3, 0.3001, 0.025), 3)
        counts, _ = np.histogram(np.clip(error, -0.3, 0.3), edges)
        stats = {"first_s": float("nan"), "outside_percent": 100.0, "max_abs": float(np.abs(error).max()),
                 "halves": (float(error[:half].mean()), float(error[half:].mean())),
                 "edges": edges.tolist(), "counts": counts.tolist(),
                 "slope_per_hour": float(np.polyfit(np.arange(error.size) * config.sample_time / 3600.0, error, 1)[0])}
    a, b = stats["halves"]
    label = f"twin.yaml, δ̂0=4, {LONG_S / 3600:g} h ({wall:.0f} s wall)"
    first = (f"converged after {stats['first_s']:.1f} s" if entered else
             f"never {CONVERGED_S:g} s in ±0.1: the whole run; final δ̂ {result['delta_hat'][0, -1]:.3f}")
    rows += [
        _row("twin", label, "outside ±0.1 ≤ 1 %", f"{stats['outside_percent']:.2f} % ({first})",
             entered and stats["outside_percent"] <= 1.0),
        _row("twin", "", "never beyond ±0.3", f"max error {stats['max_abs']:.3f}", entered and stats["max_abs"] <= 0.3),
        _row("twin", "", "no trend: half means within 0.02",     # after a convergence: vacuous without one
             f"{a:+.4f} / {b:+.4f} (slope {stats['slope_per_hour']:+.4f} per h)", entered and abs(a - b) <= 0.02),
    ]
    print("twin: config/physical.yaml + config/twin.yaml + config/robust.yaml, twin.yaml's sensor noise on (so the "
          "noisy goal ≤ 30 s applies); δ*_twin = argmin of the twin's own static map (J = RMS(θ) per block of "
          f"{base['block']} samples at fixed δ̂, mean over the last {SETTLE_FRACTION * MAP_T_END:g} of "
          f"{MAP_T_END:g} s, seed 0; ± = the blocks' standard deviation):")
    for offset, m in maps.items():
        p, n = _widths(offset)
        print(f"  widths δ+ {p:g} / δ− {n:g} (Δδ {offset:+g}): argmin {m['argmin']:.2f}, "
              f"J min {m['J_min']:.4g} ± {m['sigma_min']:.2g}, J within 2σ of J min on [{m['near'][0]:.2f}, "
              f"{m['near'][1]:.2f}], J(argmin + 0.05) {m['above']:.4g} ± {m['sigma_above']:.2g}")
    print(f"  J(δ̂ = 0) = {base['J0']:.4g} ± {base['sigma'][0]:.2g}")
    total = max(sum(stats["counts"]), 1)
    print(f"twin: histogram of δ̂ − δ*_twin {'after the first convergence' if entered else 'over the whole run'} "
          "(bin: lower edge, clipped to ±0.3; share of time):")
    for edge, count in zip(stats["edges"], stats["counts"]):
        if count:
            print(f"  {edge:+.3f}  {100 * count / total:6.2f} %  " + "#" * int(round(60 * count / total)))
    rows[0]["static_map"] = {str(k): {"argmin": m["argmin"], "J_min": m["J_min"], "sigma_min": m["sigma_min"],
                                      "near": list(m["near"])} for k, m in maps.items()}
    return rows


__all__ = ["twin_static_map", "map_shift", "case_twin", "block_rms", "map_config", "case_config"]
