"""One row of the parameter table (:class:`ParameterSpec`) and the hook extension modules
register their own rows with (:func:`register_parameters`).

A leaf module: an estimator or model module in :mod:`deadzone_es_ros.core.extensions` imports
it while :mod:`.parameters` may itself still be importing; the rows it registers join
:data:`.parameters.PARAMETERS` and :data:`.parameters.SPECS` as soon as the table exists (the
nodes declare them, ``check_parameters`` validates them, ``params`` prints them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: type (``bool``, ``double``, ``integer``, ``string``, ``double_array``), default, range.

    ``choices`` may be a callable so that registries filled at import time (models,
    gradient estimators) give the current list.
    """

    name: str
    kind: str
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] = ()
    nodes: tuple[str, ...] = ("plant", "controller", "extremum_seeker")

    def allowed(self) -> tuple[str, ...]:
        return tuple(self.choices()) if callable(self.choices) else self.choices


_pending: list[ParameterSpec] = []
_sink: Callable[[ParameterSpec], None] | None = None


def register_parameters(*specs: ParameterSpec) -> None:
    """Add rows to the parameter table (an extension module's own parameters, e.g. a model's
    ``<name>.*`` keys or an estimator's ``extremum_seeker.<name>_*`` keys)."""
    for spec in specs:
        if _sink is None:
            _pending.append(spec)
        else:
            _sink(spec)


def attach(sink: Callable[[ParameterSpec], None]) -> None:
    """Called once by :mod:`.parameters` when its table exists: the rows registered so far,
    then every later one, go to ``sink``."""
    global _sink
    _sink = sink
    while _pending:
        sink(_pending.pop(0))
