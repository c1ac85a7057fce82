"""Every chapter-4 number the README's reproduction table quotes, measured by the core.

:func:`measure_all` runs the simulations (about 40 s on one core) and returns rows of
(section, thesis claim, measured value); ``deadzone-es reproduce`` prints them as the
Markdown table of the README.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from typing import Any, Mapping

from .config import build_config
from .loop import plant_model
from .models import physical_continuous
from .simulation import simulate, simulate_batch, static_cost_map
from .summary import summarize_series

FIXED = {"extremum_seeker.start_time": -1.0, "simulation.t_end": 200.0}


@dataclass(frozen=True)
class Row:
    where: str
    thesis: str
    measured: str


def load_config(base: Mapping[str, Any], **overrides: Any):
    """The configuration of the flat parameter map ``base`` with dotted-name overrides."""
    return build_config({**base, **overrides})


def _limit_cycle(paths, delta_hat, **extra):
    """Peak |θ| over the last 50 s and mean J over the last 100 s of a 200 s run with fixed δ̂."""
    result = simulate(load_config(paths, **FIXED, **{"extremum_seeker.delta_hat_initial": delta_hat}, **extra))
    if result.stopped_reason:
        return float("nan"), float("nan")
    return float(np.max(np.abs(result["theta"][-5000:]))), float(result["cost"][-10000:].mean())


def _es_summary(config, result_row=None):
    r = result_row
    return summarize_series(r["theta"], r["delta_hat"], r["cost"], config.sample_time,
                            config.seeker.cost_window, config.seeker.start_step, None)


def measure_all(physical: Mapping[str, Any], clmoesp: Mapping[str, Any]) -> list[Row]:
    """Every row of the table; ``physical`` and ``clmoesp`` are the flat parameter maps of the
    two experiments (the parameter files, loaded)."""
    P, C = dict(physical), dict(clmoesp)
    rows: list[Row] = []
    params = load_config(P).parameters
    table = {k.split(".", 1)[1]: v for k, v in params.items()
             if k.startswith("physical.") and k not in ("physical.theta_state", "physical.initial_state")}
    Ac = np.asarray(physical_continuous(table).A)
    Bc = np.ravel(physical_continuous(table).B)
    rows.append(Row("eq 4.8", "A_c[2] = [104.05 0 0 0.06], A_c[3] = [-341.64 0 0 -0.37], B_c = [0 0 37.8 -232.7]",
                    f"A_c[2] = [{Ac[2, 0]:.2f} 0 0 {Ac[2, 3]:.3f}], A_c[3] = [{Ac[3, 0]:.2f} 0 0 {Ac[3, 3]:.3f}], "
                    f"B_c = [0 0 {Bc[2]:.2f} {Bc[3]:.2f}]"))
    model = plant_model(load_config(P))
    rows.append(Row("§4.3", "A[2,0] = 1.04, A[3,0] = -3.42, B = [0.002 -0.01 0.38 -2.32]",
                    f"A[2,0] = {model.A[2, 0]:.4f}, A[3,0] = {model.A[3, 0]:.4f}, "
                    f"B = [{' '.join(f'{b:.4f}' for b in model.B)}]"))
    for dh, claim in ((0.0, "0.1 rad"), (1.0, "0.05 rad"), (2.0, "vibration removed")):
        peak, _ = _limit_cycle(P, dh)
        rows.append(Row(f"§4.4.1 δ̂ = {dh:g}", claim, f"max abs(θ) = {peak:.4g} rad"))
    peak, _ = _limit_cycle(P, 0.0, **{"controller.kalman_input": "command"})
    rows.append(Row("Kalman input = command, δ̂ = 0", "—", f"max abs(θ) = {peak:.4g} rad"))

    es = load_config(P, **{"simulation.t_end": 1000.0, "extremum_seeker.start_time": 200.0})
    gains = np.array([1.0, 3.0, 10.0, 20.0, 30.0])
    sweep = simulate_batch(es, gain=gains)
    for i, K in enumerate(gains):
        s = _es_summary(es, {name: sweep[name][i] for name in ("theta", "delta_hat", "cost")})
        rows.append(Row(f"§4.4.2 physical, K = {K:g}", "δ̂ → 2.06 (K = 3)" if K == 3 else "—",
                        f"δ̂ → {s['delta_hat_final']:.3f}, J {s['cost_initial']:.3g} → {s['cost_final']:.2g}, "
                        f"within 5 % of its final value {s['convergence_time_s']:.0f} s after ES start"))
    restart = simulate(es.with_overrides(**{"extremum_seeker.mopp_fill": "restart"}))
    rows.append(Row("§4.4.2, mopp_fill = restart", "—", f"δ̂ → {restart['delta_hat'][-1]:.3f}"))

    grid = np.round(np.arange(0.0, 3.0 + 1e-9, 0.01), 2)
    for name, paths in (("physical", P), ("clmoesp", C)):
        costs = static_cost_map(load_config(paths), grid)
        rows.append(Row(f"Assumption 2, {name}", "unique minimum at δ*",
                        f"argmin J(δ̂) = {grid[np.argmin(costs)]:.2f}; J(2.1) = {costs[210]:.2g}"))

    for dh, claim in ((0.0, "0.2 rad"), (1.0, "0.05 rad")):
        peak, mean_cost = _limit_cycle(C, dh)
        rows.append(Row(f"§4.5.1 CL-MOESP δ̂ = {dh:g}", claim, f"max abs(θ) = {peak:.4g}, mean J = {mean_cost:.4g}"))
    cl = load_config(C, **{"simulation.t_end": 1000.0})
    sweep = simulate_batch(cl, gain=gains)
    for i, K in enumerate(gains):
        dh = sweep["delta_hat"][i]
        s = _es_summary(cl, {name: sweep[name][i] for name in ("theta", "delta_hat", "cost")})
        rows.append(Row(f"§4.5.2 CL-MOESP, K = {K:g}", "converges to 2" if K in (3.0, 10.0) else "—",
                        f"δ̂(1000 s) = {dh[-1]:.3f}, range over the last 100 s {np.ptp(dh[-10000:]):.3g}, "
                        f"J final {s['cost_final']:.2g}"))
    return rows


def as_markdown(rows: list[Row]) -> str:
    lines = ["| where | thesis | measured |", "|---|---|---|"]
    lines += [f"| {r.where} | {r.thesis} | {r.measured} |" for r in rows]
    return "\n".join(lines)
