"""Where a recording comes from: the package's git revision and the run-metadata record."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any, Mapping


def git_revision(directory: str | os.PathLike | None = None) -> str:
    """``git rev-parse HEAD`` of the package checkout, or 'unknown'."""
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


__all__ = ["git_revision", "run_metadata_for"]
