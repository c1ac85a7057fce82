"""Errors a verb reports to the user: one line on stderr and exit status 2."""

from ..core.errors import ConfigError


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


__all__ = ["CliError", "ConfigError"]
