"""Errors a verb reports to the user: one line on stderr; exit status 2 for bad input, 1 for an
output that could not be written after the work was done (a full disk, /dev/full)."""

from ..core.errors import ConfigError


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""

    exit_status = 2


class OutputError(CliError):
    """A result that could not be written (ENOSPC, EFBIG, EIO …): one line, exit status 1; the
    input was fine, the work was done, the output is what failed."""

    exit_status = 1


__all__ = ["CliError", "ConfigError", "OutputError"]
