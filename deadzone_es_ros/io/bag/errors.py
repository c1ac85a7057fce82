"""The one exception of the bag package."""

from __future__ import annotations


class BagError(Exception):
    """A bag cannot be written or read; the message names the bag and the problem."""


__all__ = ["BagError"]
