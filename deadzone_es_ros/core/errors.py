"""The one exception the core raises for bad user input."""


class ConfigError(ValueError):
    """A parameter is of the wrong type, out of range or inconsistent; the message names it.

    Every verb and node turns it into one line on stderr and exit status 2.
    """
