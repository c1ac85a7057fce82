#!/usr/bin/env python3
"""The figures of docs/extremum_seeking.md (issue 20), from the offline simulator, config/robust.yaml:

1. docs/es_noise_from_4.png — δ̂ under sensor noise σ = 1e-3 from δ̂0 = 4, seeds 0, 1, 2
   (the secant estimator of config/fast.yaml beside it, for comparison);
2. docs/es_tracking.png — δ̂ following a ramp of the true δ (+0.005/s for 200 s) and steps
   2 → 2.6 and 2 → 1.5, σ = 1e-3;
3. docs/es_edge_noise.png — the evidence: the static map J(δ̂) around the edge with and without
   noise, and the spread of one hold block's J (1 limit-cycle period) there.

    .venv/bin/python scripts/plot_extremum_seeking.py [OUT_DIR]      (default docs/)

Prints the numbers the page quotes.
"""

from __future__ import annotations

import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, HERE)

from deadzone_es_ros.benchmarks.es_cases import case_config, true_width  # noqa: E402
from deadzone_es_ros.core.simulation import simulate_batch  # noqa: E402
from deadzone_es_ros.io.parameter_files import default_config_path, load_config  # noqa: E402


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def noise_from_4(out: str) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True, constrained_layout=True)
    for ax, preset, title in ((axes[0], "robust.yaml", "edge (config/robust.yaml)"),
                              (axes[1], "fast.yaml", "secant (config/fast.yaml)")):
        for seed in (0, 1, 2):
            files = ["physical.yaml", preset]
            base = load_config([default_config_path(f) for f in files])
            start = float(base.parameters["extremum_seeker.start_time"])
            config = base.with_overrides(**{"measurement_noise_std": 1e-3, "seed": seed,
                                            "simulation.t_end": start + 600.0})
            result = simulate_batch(config, delta_hat_initial=np.array([4.0]))
            t = result.time - start
            ax.plot(t, result["delta_hat"][0], linewidth=0.9, label=f"seed {seed}")
            print(f"{preset} seed {seed}: final δ̂ {result['delta_hat'][0, -1]:.3f}, max after 30 s "
                  f"{np.abs(result['delta_hat'][0, t >= 30] - 2).max():.3f} from δ* = 2")
        ax.axhspan(1.9, 2.1, color="0.85", label="δ* ± 0.1")
        ax.set_xlim(-5, 600)
        ax.set_title(f"{title}: physical, σ = 1e-3, δ̂0 = 4", fontsize=10)
        ax.set_xlabel("time after the ES start [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel(r"$\hat\delta$")
    fig.savefig(os.path.join(out, "es_noise_from_4.png"), dpi=110)
    plt.close(fig)


def tracking(out: str) -> None:
    plt = _plt()
    cases = (("ramp +0.005/s for 200 s", "ramp {at:g} {end:g} 0.005"), ("step 2 → 2.6", "step {at:g} +0.6"),
             ("step 2 → 1.5", "step {at:g} -0.5"))
    fig, axes = plt.subplots(len(cases), 1, figsize=(10, 9), constrained_layout=True)
    for ax, (title, pattern) in zip(axes, cases):
        probe = case_config("physical", 1.0)
        start = float(probe.parameters["extremum_seeker.start_time"])
        at = start + 60.0
        config = case_config("physical", 320.0 if "ramp" in title else 140.0, 2.0, 1e-3, 0,
                             pattern.format(at=at, end=at + 200.0))
        result = simulate_batch(config, delta_hat_initial=np.array([4.0]))
        width = true_width(config, result.steps)
        t = result.time - start
        ax.fill_between(t, width - 0.1, width + 0.1, color="0.85", label="δ*(t) ± 0.1")
        ax.plot(t, width, color="k", linewidth=0.8, label="true δ*(t)")
        ax.plot(t, result["delta_hat"][0], linewidth=0.9, label=r"$\hat\delta$ (edge, robust.yaml)")
        after = t >= 80.0
        print(f"tracking {title}: max |δ̂ − δ*| from 20 s after the change "
              f"{np.abs(result['delta_hat'][0, after] - width[after]).max():.3f}")
        ax.set_title(f"{title} at 60 s after the ES start; physical, σ = 1e-3, δ̂0 = 4", fontsize=10)
        ax.set_ylabel(r"$\hat\delta$")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time after the ES start [s]")
    fig.savefig(os.path.join(out, "es_tracking.png"), dpi=110)
    plt.close(fig)


def edge_noise(out: str) -> None:
    """J per limit-cycle period (171 samples, the hold block) at fixed δ̂ near the edge."""
    plt = _plt()
    deltas = np.round(np.arange(1.80, 2.301, 0.02), 3)
    block = 171
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    for noise, color in ((0.0, "C0"), (1e-3, "C3")):
        base = load_config([default_config_path("physical.yaml")])
        config = base.with_overrides(**{"extremum_seeker.start_time": -1.0, "simulation.t_end": 100.0,
                                        "measurement_noise_std": noise})
        result = simulate_batch(config, delta_hat_initial=deltas)
        theta = result["theta"][:, 5000:]
        count = theta.shape[1] // block
        levels = np.sqrt(np.mean(theta[:, :count * block].reshape(len(deltas), count, block) ** 2, axis=2))
        mean, spread = levels.mean(axis=1), levels.std(axis=1)
        ax.errorbar(deltas, mean, yerr=spread, color=color, marker="o", markersize=3, capsize=2,
                    label=f"σ = {noise:g}: mean ± std of one block's J")
        for d in (1.9, 1.96, 2.0, 2.04, 2.1, 2.3):
            i = int(np.argmin(np.abs(deltas - d)))
            print(f"static map σ={noise:g}: δ̂ {deltas[i]:.2f}: J {mean[i]:.3e} ± {spread[i]:.2e} (one block)")
    ax.set_yscale("log")
    ax.axvline(2.0, color="0.5", linestyle=":", label="δ* = 2")
    ax.set_xlabel(r"$\hat\delta$ (held, no ES)")
    ax.set_ylabel("J = RMS(θ) over one limit-cycle period")
    ax.set_title("physical model: the edge is sharp under noise, the flat side is pure noise", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(os.path.join(out, "es_edge_noise.png"), dpi=110)
    plt.close(fig)


def main(argv) -> int:
    out = argv[1] if len(argv) > 1 else os.path.join(HERE, "docs")
    os.makedirs(out, exist_ok=True)
    edge_noise(out)
    noise_from_4(out)
    tracking(out)
    print(f"wrote {out}/es_noise_from_4.png, es_tracking.png, es_edge_noise.png")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
