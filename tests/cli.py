"""``deadzone-es`` run in the test process, where the process boundary is not what a test checks.

A verb's subprocess costs 1.5–6 s of interpreter start-up and imports (numpy, scipy, numba's
kernels, matplotlib) before it does anything; in-process the imports are paid once per test
worker. What a test sees is what a subprocess would give it: the exit status (``main``'s return
value, or the status of a ``SystemExit`` argparse raises), and stdout and stderr as text. An
exception a verb lets escape is not turned into a status: it fails the test with its traceback,
as strictly as a test that checks a subprocess printed none. Tests of signals, of exit codes set
by the interpreter, of stdout being a closed pipe or of a child process's environment keep
their subprocess.
"""

from __future__ import annotations

import contextlib
import io
import os
from dataclasses import dataclass


@dataclass
class Completed:
    """What ``subprocess.run(..., capture_output=True, text=True)`` would have returned."""

    args: list[str]
    returncode: int
    stdout: str
    stderr: str


def cli(*args: str, cwd: str | None = None) -> Completed:
    """Run ``deadzone-es ARGS`` in this process (optionally in ``cwd``) and return its outcome."""
    from deadzone_es_ros.cli import main

    out, err = io.StringIO(), io.StringIO()
    previous = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = main(list(args))
            except SystemExit as exc:            # argparse: --help (0) or a usage error (2)
                status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        os.chdir(previous)
    return Completed(list(args), int(status or 0), out.getvalue(), err.getvalue())
