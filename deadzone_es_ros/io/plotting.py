"""Fig 4.5 / 4.7-style panels: δ̂, θ, J and ξ against time (matplotlib, headless)."""

from __future__ import annotations

import numpy as np


def extra_panels(signals, steps: int | None = None) -> dict:
    """The series of the topology table marked ``panel`` (beyond the thesis's four), from
    ``signals`` (name -> values), cut to ``steps``: what :func:`plot_run` adds below Fig 4.5's
    panels. A marked series missing from ``signals`` is a ValueError naming it (never a blank panel)."""
    from ..core.topology import TOPICS

    panels = {}
    for topic in TOPICS:
        if topic.panel:
            if topic.series not in signals:
                raise ValueError(f"series '{topic.series}' ({topic.name}) is marked for a plot panel but the run "
                                 "has no such series")
            values = signals[topic.series]
            panels[topic.label or topic.series] = values if steps is None else values[:steps]
    return panels


def plot_run(time, delta_hat, theta, cost, gradient, path: str, title: str = "",
             true_dead_zone: float | None = None, es_start_s: float | None = None, extra=None) -> str:
    """Write a PNG of Fig 4.5's 4 panels (δ̂, θ, J, ξ), plus one per ``extra`` series (label ->
    values, :func:`extra_panels`), to ``path`` and return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    time = np.asarray(time, dtype=float)
    panels = [
        (delta_hat, r"$\hat\delta$", "(a) tuned dead-zone compensator parameter"),
        (theta, r"$\theta$ [rad]", "(b) body angle"),
        (cost, r"$J$", r"(c) cost function (RMS of $\theta$ over N samples)"),
        (gradient, r"$\xi$", "(d) estimated gradient (MOPP filter output)"),
    ]
    for i, (label, values) in enumerate((extra or {}).items()):
        panels.append((values, label, f"({chr(ord('e') + i)}) {label}"))
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.5 * len(panels)), sharex=True, constrained_layout=True)
    for ax, (values, label, caption) in zip(axes, panels):
        ax.plot(time, values, linewidth=0.8)
        ax.set_ylabel(label)
        ax.set_title(caption, fontsize=9, loc="left")
        ax.grid(True, alpha=0.3)
        if es_start_s is not None and es_start_s >= 0:
            ax.axvline(es_start_s, color="0.6", linestyle=":", linewidth=0.8)
    if true_dead_zone is not None:
        axes[0].axhline(true_dead_zone, color="C3", linestyle="--", linewidth=0.8, label=r"true $\delta$")
        axes[0].legend(loc="lower right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=11)
    from .atomic_file import replaced_atomically

    try:
        with replaced_atomically(path) as tmp:       # a full disk leaves no half-written PNG
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return path
