"""Python message classes from ``pkg/msg/Type`` names (the topology table's types)."""

from __future__ import annotations

import importlib
from functools import lru_cache


class UnknownMessageType(LookupError):
    """The type's package is not installed (or the name is malformed); the message says which."""


@lru_cache(maxsize=None)
def message_class(type_name: str):
    """The class of ``pkg/msg/Type`` (``pkg/srv/Type`` too)."""
    parts = type_name.split("/")
    if len(parts) != 3 or not all(parts):
        raise UnknownMessageType(f"message type '{type_name}' is not of the form pkg/msg/Type")
    package, kind, name = parts
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError):
        raise UnknownMessageType(f"message type '{type_name}' is not installed here") from None
