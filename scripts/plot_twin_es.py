#!/usr/bin/env python3
"""The figure of docs/extremum_seeking.md's section "On the nonlinear twin" (issue 20 on the twin):
docs/twin_es.png, from the offline simulator.

1. the twin's static map J(δ̂) (config/twin.yaml, ES off; J = RMS(θ) per block of the edge seeker's
   hold, ± its blocks' standard deviation) for the widths as configured and shifted by +0.6 / −0.5
   (plant.dead_zone_schedule), with the argmin δ*_twin of each (es_twin.twin_static_map);
2. δ̂(t) of config/robust.yaml's edge seeker on the twin from δ̂0 = 0, 1, 3, 4 (seed 0), the band
   ±0.1 around δ*_twin;
and prints J ± the blocks' spread at a few δ̂ with twin.yaml's sensors and with ideal sensors (the
actuator's non-idealities kept), to tell sensor noise from the loop's own irregular motion.

    .venv/bin/python scripts/plot_twin_es.py [OUT_DIR]      (default docs/)
"""

from __future__ import annotations

import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, HERE)

from deadzone_es_ros.benchmarks.es_cases import STARTS  # noqa: E402
from deadzone_es_ros.benchmarks.es_twin import case_config, map_shift, run, twin_static_map  # noqa: E402

#: twin.yaml's sensors made ideal (the actuator's non-idealities kept): is the spread of J sensor noise?
IDEAL_SENSORS = {"plant.gyro_noise_density": 0.0, "plant.gyro_bias": 0.0, "plant.gyro_bias_walk": 0.0,
                 "plant.accel_noise_std": 0.0, "plant.encoder_counts": 0, "plant.theta_source": "state"}
POINTS = np.array([0.0, 0.5, 1.0, 1.5, 1.9, 1.95, 2.0, 2.1, 3.0])


def main() -> int:
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "docs")
    os.makedirs(out, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from deadzone_es_ros.core.simulation import build_loop, run_loop

    probe = case_config(1.0)
    plant, controller, seeker = build_loop(probe, len(STARTS), delta_hat_initial=np.asarray(STARTS))
    run_loop(plant, controller, seeker, probe.seeker.start_step + 1)
    print(f"the edge seeker's hold period P on the twin (auto_tune, δ̂0 = {', '.join(f'{s:g}' for s in STARTS)}): "
          f"{', '.join(str(int(p)) for p in seeker.estimator.period)} samples (the cost window N = "
          f"{probe.parameters['extremum_seeker.cost_window']} is the fallback: no clear period in θ)")
    maps = map_shift()
    full = twin_static_map(0.0, POINTS)
    ideal = twin_static_map(0.0, POINTS, **IDEAL_SENSORS)
    print("| δ̂ | J ± σ (twin.yaml) | J ± σ (twin.yaml, ideal sensors) |")
    print("|---|---|---|")
    for i, x in enumerate(POINTS):
        print(f"| {x:.2f} | {full['J'][i]:.4f} ± {full['sigma'][i]:.2g} | {ideal['J'][i]:.4f} ± {ideal['sigma'][i]:.2g} |")
    target = maps[0.0]["argmin"]
    config = case_config(120.0, 0)
    result, wall = run(config, STARTS)
    print(f"δ*_twin {target:.2f}; the runs took {wall:.1f} s wall; final δ̂ "
          + ", ".join(f"{v:.3f}" for v in result["delta_hat"][:, -1]))
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    for offset, m in maps.items():
        line, = ax[0].semilogy(m["grid"], m["J"], lw=1.0, label=f"widths {offset:+g}: argmin {m['argmin']:.2f}")
        ax[0].fill_between(m["grid"], np.maximum(m["J"] - m["sigma"], 1e-4), m["J"] + m["sigma"],
                           color=line.get_color(), alpha=0.2, lw=0)
        ax[0].axvline(m["argmin"], color=line.get_color(), lw=0.6, ls="--")
    ax[0].set_xlabel("δ̂ [A] (fixed)")
    ax[0].set_ylabel("J = RMS(θ) per 1.8 s block (mean ± std)")
    ax[0].set_title("The twin's static map (twin.yaml δ+ 2.2 / δ− 1.8, shifted)")
    ax[0].legend(fontsize=8)
    t = result.time
    for i, start in enumerate(STARTS):
        ax[1].plot(t, result["delta_hat"][i], lw=1.0, label=f"δ̂0 = {start:g}")
    ax[1].axhspan(target - 0.1, target + 0.1, color="green", alpha=0.15, label=f"δ*_twin ± 0.1 ({target:.2f})")
    ax[1].axvline(config.seeker.start_step * config.sample_time, color="grey", lw=0.6, ls=":")
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("δ̂ [A]")
    ax[1].set_title("robust.yaml's edge seeker on the twin (seed 0)")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    path = os.path.join(out, "twin_es.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
