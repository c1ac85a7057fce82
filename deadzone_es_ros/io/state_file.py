"""The extremum seeker's state file: its estimate δ̂, kept across restarts (JSON, written atomically)."""

from __future__ import annotations

import json
import math
import os
import time

from ..core.errors import ConfigError
from .atomic_file import replaced_atomically


class StateFileError(ConfigError):
    """The state file cannot be read or written; the message says which and why."""


def read_delta_hat(path: str) -> float | None:
    """δ̂ from ``path``; None when there is no file yet. A damaged file is a StateFileError."""
    try:
        with open(path, encoding="utf-8") as handle:
            value = json.load(handle)["delta_hat"]
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise StateFileError(f"state file '{path}' is unreadable ({exc}); remove it or fix it") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise StateFileError(f"state file '{path}': delta_hat {value!r} is not a finite number")
    return float(value)


def write_delta_hat(path: str, delta_hat: float) -> None:
    """Replace ``path`` with ``{"delta_hat": …, "time": …}`` (a crash leaves the old file or the new)."""
    try:
        directory = os.path.dirname(os.path.abspath(path))
        os.makedirs(directory, exist_ok=True)
        with replaced_atomically(path) as tmp, open(tmp, "w", encoding="utf-8") as handle:
            json.dump({"delta_hat": float(delta_hat), "time": time.time()}, handle)
    except OSError as exc:
        raise StateFileError(f"cannot write state file '{path}': {exc.strerror or exc}") from None
