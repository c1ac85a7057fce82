"""Output files that are either complete or absent: written beside their final name, renamed
over it once complete; and never a rename over what is not a regular file."""

from __future__ import annotations

import errno
import os
import stat
from contextlib import contextmanager
from typing import Iterator


def output_target(path: str) -> tuple[str, bool]:
    """``(where to write, in place)`` for an output ``path``: through symlinks (the link stays and
    what it names is written); ``in place`` when that is not a regular file (``/dev/null``, a
    device, a fifo, ``/dev/stdout``): it is opened and written as it is, nothing is renamed over
    it. A directory is refused (IsADirectoryError)."""
    target = os.path.realpath(path)
    try:
        mode = os.stat(target).st_mode
    except OSError:                  # absent, or under a plain file: creating it says why
        return target, False
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), path)
    return (path, True) if not stat.S_ISREG(mode) else (target, False)


@contextmanager
def replaced_atomically(path: str) -> Iterator[str]:
    """``with replaced_atomically(path) as tmp:`` write ``tmp``; on success it replaces ``path``
    (one rename), on any failure (a full disk) it is removed: no half-written file is ever left
    under ``path``, which keeps what it held before. ``tmp`` lies in the same directory and keeps
    the extension, so writers that take the format from it (matplotlib's savefig) still do.

    A symlink is written through (its target is replaced, the link stays); a path that is not a
    regular file (a device such as ``/dev/null`` or ``/dev/full``, a fifo) is written in place:
    ``tmp`` is ``path`` itself, and a write error (ENOSPC on ``/dev/full``) is the writer's."""
    target, in_place = output_target(path)
    if in_place:
        yield path
        return
    directory, name = os.path.split(target)
    stem, extension = os.path.splitext(name)
    # no extension: none in tmp either (a suffix after the last dot would read as a format)
    tmp = os.path.join(directory, f".{stem}.partial-{os.getpid()}{extension}" if extension
                       else f".{stem}-partial-{os.getpid()}")
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
