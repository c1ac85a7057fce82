"""Extension modules: every module in this package is imported when the model or estimator
registry is first imported (:func:`load`), in name order.

A module here is a whole extension in one file: it calls
:func:`~deadzone_es_ros.core.estimators.register_estimator` (with its ``bench_preset``) or
:func:`~deadzone_es_ros.core.models.register_model` (with its parameter ``files`` and
``linear=True`` to join ``study``, ``bench es``, its ``--cases`` and the Kalman-input study),
and :func:`~deadzone_es_ros.core.parameter_spec.register_parameters` for its own parameters.
Then every verb, the nodes and the parameter table know it (docs/design.md, "Thought
experiments"). A module that fails to import is an error at start-up, not a silent omission.
"""

from __future__ import annotations

import importlib
import pkgutil

_loaded = False


def load() -> None:
    """Import every module of this package once (re-entrant: the modules import the registries)."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")
