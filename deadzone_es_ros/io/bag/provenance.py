"""Where a recording comes from: the package's git revision and the run-metadata record."""

from __future__ import annotations

import functools
import os
import subprocess
from pathlib import Path
from typing import Any, Mapping

from ...core.topology import NODES as GRAPH_NODES


@functools.lru_cache(maxsize=None)
def git_revision(directory: str | os.PathLike | None = None) -> str:
    """``git rev-parse HEAD`` of the package checkout, or 'unknown'; asked once per process (the
    revision of the code this process loaded; a recorder's stop does not wait for a git process)."""
    where = directory or Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True,
                             timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    revision = out.stdout.strip()
    return revision if out.returncode == 0 and revision else "unknown"


def run_metadata_for(parameters: Mapping[str, Any], mode: str, **extra: Any) -> dict:
    """The ``deadzone_es_ros.run`` record for a configuration (flat parameter map) and a mode.

    ``parameters`` is stored as given; ``model`` and ``seed`` are the effective values (old
    names renamed, missing names at their defaults)."""
    from ... import __version__
    from ...core.parameters import canonical_names, defaults

    effective = {**defaults(), **canonical_names(parameters)}
    record = {
        "parameters": dict(parameters),
        "model": effective.get("plant.model"),
        "mode": mode,
        "seed": effective.get("seed"),
        "package_version": __version__,
        "git_revision": git_revision(),
    }
    record.update(extra)
    return record


# GRAPH_NODES (the topology table's order) is also the order in which values are preferred when two
# nodes disagree: the plant first (it owns the loop's clock: its sample time is the samples').


def run_metadata_from_nodes(node_parameters: Mapping[str, Mapping[str, Any]], namespace: str = "/",
                            source: str = "the nodes' parameter services") -> dict | None:
    """The ``deadzone_es_ros.run`` record of a graph read from its running nodes.

    ``node_parameters``: ``{node name: {parameter: value}}`` (names relative to ``namespace``:
    ``plant``, ``controller``, ``extremum_seeker``), as each node's parameter service lists
    them. The record's ``parameters`` is their union restricted to the parameter table (ROS's own
    ``use_sim_time``, ``qos_overrides.*`` dropped); a parameter two nodes hold with different
    values takes the first node's value in :data:`GRAPH_NODES` order and is listed in
    ``parameter_conflicts`` (``{name: {node: value}}``), so that a bag of an inconsistent graph
    says so. ``node_parameters`` (each node's table parameters), ``missing_nodes`` and
    ``parameters_source`` are stored too. None when no node answered."""
    from ...core.parameters import RENAMED, SPECS

    known = {name: dict(values) for name, values in node_parameters.items() if values is not None}
    if not known:
        return None
    order = [n for n in GRAPH_NODES if n in known] + sorted(n for n in known if n not in GRAPH_NODES)
    per_node = {node: {k: v for k, v in sorted(known[node].items()) if k in SPECS or k in RENAMED}
                for node in order}
    merged: dict[str, Any] = {}
    holders: dict[str, dict[str, Any]] = {}
    for node in order:
        for name, value in per_node[node].items():
            merged.setdefault(name, value)
            holders.setdefault(name, {})[node] = value
    conflicts = {name: values for name, values in sorted(holders.items())
                 if any(v != merged[name] for v in values.values())}
    return run_metadata_for(merged, str(merged.get("mode", "unknown")), namespace=namespace,
                            parameters_source=source, node_parameters=per_node,
                            parameter_conflicts=conflicts,
                            missing_nodes=[n for n in GRAPH_NODES if n not in known])


def describe_conflicts(conflicts: Mapping[str, Mapping[str, Any]], limit: int = 3) -> str:
    """One line: ``sample_time (plant 0.01, controller 0.02), …`` of a record's conflicts."""
    def ordered(values):            # the graph's order (a stored record's keys are sorted)
        return sorted(values.items(), key=lambda item: (GRAPH_NODES + (item[0],)).index(item[0]))

    parts = [f"{name} ({', '.join(f'{node} {value!r}' for node, value in ordered(values))})"
             for name, values in list(conflicts.items())[:limit]]
    more = len(conflicts) - limit
    return ", ".join(parts) + (f" and {more} more" if more > 0 else "")


__all__ = ["git_revision", "run_metadata_for", "run_metadata_from_nodes", "describe_conflicts", "GRAPH_NODES"]
