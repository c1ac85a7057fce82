"""``deadzone-es``: small composable verbs over the core (argument glue only).

Each verb is a module of :mod:`deadzone_es_ros.cli.verbs` with a one-line ``HELP``,
``add_arguments(parser)`` and ``main(args) -> int``; :data:`VERBS` lists them. Verb modules
import only argument glue at module level; the heavy imports (python-control, rclpy,
matplotlib) happen inside ``main``, so building the parser is cheap and ``simulate`` never
imports rclpy. Errors a verb raises as :class:`CliError` or ``ConfigError`` become one line
on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import sys

from .errors import CliError, ConfigError
from .verbs import (bench, check_driver, identify, monitor, params, plot, replay, reproduce, run,  # noqa: F401
                    simulate, study, summarize)

#: verb name -> module, in the order ``deadzone-es --help`` lists them.
#: A module's ``_`` is a ``-`` in the verb's name (check_driver: ``check-driver``).
VERBS = {module.__name__.rsplit(".", 1)[1].replace("_", "-"): module
         for module in (simulate, run, params, reproduce, bench, study, replay, monitor, plot, summarize,
                        identify, check_driver)}


class OneLineParser(argparse.ArgumentParser):
    """An argument error is one line and exit status 2, as every other bad input (``--help``
    still shows the usage)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="deadzone-es", description="Dead-zone compensation by discrete-time extremum seeking.")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    sub.required = True
    for name, module in VERBS.items():
        verb = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(verb)
        verb.set_defaults(_module=module)
    return parser


#: a write that failed for want of room or of a working device: the output is lost, not the input bad
_OUTPUT_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO}


def _stdout_lost(verb: str, exc: OSError) -> int:
    """Standard output could not be written (``deadzone-es params > /dev/full``): one line, exit 1;
    stdout goes to /dev/null so that the interpreter's own last flush does not fail again."""
    import os

    print(f"deadzone-es {verb}: error: cannot write the output: {exc.strerror or exc}", file=sys.stderr)
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return 1


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised in the main thread like Ctrl-C: every ``finally`` of the verb
    runs, so the processes it started (a benchmark's echo, a graph's nodes) end with it."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


#: The signals recorded while a verb is inside :func:`signals_deferred` (None: outside).
_deferred: list[int] | None = None


def _signal_exception(signum: int) -> BaseException:
    import signal

    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def _raise_terminated(signum, frame):
    if _deferred is not None:
        _deferred.append(signum)
        return
    raise _signal_exception(signum)


@contextlib.contextmanager
def signals_deferred():
    """A section a signal must not cut in two — ``import rclpy`` (an exception raised inside the C
    extension's initialisation becomes "ImportError: initialization failed"), ``rclpy.init()``
    and the first node (rclpy's handler shuts the context down and rcl refuses the node): a
    SIGINT/SIGTERM/SIGHUP arriving inside is recorded, and raised when the section ends, so the
    verb ends as that signal ends it (exit 130 / 128 + N), never in a traceback of what it broke."""
    global _deferred
    if _deferred is not None:                        # nested: the outer section raises
        yield
        return
    _deferred = []
    try:
        yield
    except Exception:
        if _deferred:                                # what the signal broke gives way to the signal
            raise _signal_exception(_deferred[0]) from None
        raise
    finally:
        caught, _deferred = _deferred, None
    if caught:
        raise _signal_exception(caught[0])


def _terminate_like_ctrl_c() -> dict:
    """SIGTERM/SIGHUP -> :class:`Terminated`, SIGINT -> KeyboardInterrupt as Python's own handler,
    both deferred inside :func:`signals_deferred` (a verb may arm its own handlers over these);
    returns the previous handlers."""
    import signal

    previous = {}
    for name in ("SIGTERM", "SIGHUP", "SIGINT"):
        signum = getattr(signal, name, None)
        if signum is None or signal.getsignal(signum) is signal.SIG_IGN:
            continue
        if signum == signal.SIGINT and signal.getsignal(signum) is not signal.default_int_handler:
            continue                                 # somebody else's SIGINT handler: keep it
        previous[signum] = signal.signal(signum, _raise_terminated)
    return previous


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    import signal
    import threading

    previous = _terminate_like_ctrl_c() if threading.current_thread() is threading.main_thread() else {}
    try:
        return _main(args)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _main(args) -> int:
    try:
        status = int(args._module.main(args) or 0)
        sys.stdout.flush()                     # a full stdout is this verb's failure, not the interpreter's
        return status
    except (ConfigError, CliError) as exc:
        print(f"deadzone-es {args.verb}: error: {exc}", file=sys.stderr)
        return getattr(exc, "exit_status", 2)
    except Terminated as exc:
        import signal

        print(f"deadzone-es {args.verb}: terminated ({signal.Signals(exc.signum).name})", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print(f"deadzone-es {args.verb}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout went away (deadzone-es … | head): end quietly, as a Unix tool does
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:
        if exc.errno not in _OUTPUT_ERRNOS:
            raise
        return _stdout_lost(args.verb, exc)


__all__ = ["CliError", "VERBS", "build_parser", "main"]
